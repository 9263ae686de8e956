//! Property test of the admissible heuristics on random small tasks (5 facts, preconditions with
//! negative literals, 1-3 outcomes, conditional effects, costs 1-3 or unit costs, dead ends): in
//! every one of the 32 states,
//! - h_max ≤ LM-cut ≤ h+ (the optimal delete-relaxed plan cost, found by brute force over the 2^10
//!   relaxed atom sets);
//! - LM-cut ≤ V*(s), the exact optimal expected cost of value iteration from s (conditioned on
//!   reaching the goal, lexicographic dead ends), wherever the goal can be reached;
//! - LM-cut = +inf only where the goal cannot be reached (P*(s) = 0);
//! - LRTDP with LM-cut, with h_max and with the zero heuristic find the same value and goal
//!   probability as value iteration at the start.

mod common;

use common::{N, bits, lits, random_task, sparse};
use proptest::prelude::*;
use proptest::test_runner::TestCaseError;
use tandem_mdp::heuristic::HMax;
use tandem_mdp::lmcut::LmCut;
use tandem_mdp::{Criterion, DeadEnds, HeuristicKind, Objective, PlanConfig, Policy, SolverKind};
use tandem_ppddl::{Condition, Effect, GroundAction, Outcome, State, Task};

/// (cond pos, cond neg, add, del): one effect; cond masks 0 = unconditional.
type Eff = (u32, u32, u32, u32);
/// (weight, cost, effects)
type Out = (u32, u8, Vec<Eff>);
type Act = (u32, u32, Vec<Out>);

fn build(acts: &[Act], goal: u32, init: u32, unit: bool) -> Task {
    let actions = acts
        .iter()
        .enumerate()
        .map(|(i, (pp, pn, outs))| {
            let wsum: u32 = outs.iter().map(|o| o.0).sum();
            GroundAction {
                name: format!("a{i}"),
                schema: 0,
                args: vec![],
                pre: lits(*pp, *pn),
                outcomes: outs
                    .iter()
                    .map(|(w, c, effs)| Outcome {
                        prob: *w as f64 / wsum as f64,
                        effects: effs
                            .iter()
                            .enumerate()
                            .map(|(k, &(cp, cn, add, del))| Effect {
                                cond: if cp | cn == 0 {
                                    Condition::True
                                } else {
                                    lits(cp, cn)
                                },
                                add: bits(add),
                                del: bits(del),
                                // The cost is carried by the first effect, unconditionally.
                                reward: if k == 0 && !unit { -(*c as f64) } else { 0.0 },
                            })
                            .collect(),
                    })
                    .collect(),
            }
        })
        .collect();
    random_task(actions, goal, init, 0.0, !unit)
}

fn arb_task() -> impl Strategy<Value = Task> {
    // The first effect is unconditional (it carries the cost); further ones are conditional.
    let eff = (sparse(), sparse(), sparse(), sparse());
    let out = (1u32..5, 1u8..4, prop::collection::vec(eff, 1..4)).prop_map(|(w, c, mut es)| {
        es[0].0 = 0;
        es[0].1 = 0;
        (w, c, es)
    });
    let act = (sparse(), sparse(), prop::collection::vec(out, 1..4));
    (
        prop::collection::vec(act, 1..9),
        1u32..32,
        0u32..32,
        any::<bool>(),
    )
        .prop_map(|(a, g, i, unit)| build(&a, g, i, unit))
}

/// h+(s): the least cost of a delete-relaxed plan, by Dijkstra over the sets of relaxed atoms
/// (atom 2f: f true, 2f + 1: f false; a conditional effect fires when its condition's atoms are
/// in the set before the action).
fn h_plus(t: &Task, obj: &Objective, s: &State) -> f64 {
    let atoms = |c: &Condition| -> u32 {
        match c {
            Condition::True => 0,
            Condition::Lits { pos, neg } => {
                pos.iter().map(|&f| 1 << (2 * f)).sum::<u32>()
                    + neg.iter().map(|&f| 1 << (2 * f + 1)).sum::<u32>()
            }
            other => panic!("the builder makes literal conditions only: {other:?}"),
        }
    };
    let mut start = 0u32;
    for f in 0..N {
        start |= if s.get(f) { 1 } else { 2 } << (2 * f);
    }
    let goal = atoms(&t.goal);
    let n = 1usize << (2 * N);
    let mut dist = vec![f64::INFINITY; n];
    let mut done = vec![false; n];
    dist[start as usize] = 0.0;
    loop {
        let Some(r) = (0..n)
            .filter(|&r| !done[r] && dist[r].is_finite())
            .min_by(|&a, &b| dist[a].total_cmp(&dist[b]))
        else {
            return f64::INFINITY;
        };
        done[r] = true;
        let r32 = r as u32;
        if r32 & goal == goal {
            return dist[r];
        }
        for a in &t.actions {
            let pre = atoms(&a.pre);
            if r32 & pre != pre {
                continue;
            }
            for o in &a.outcomes {
                let cost = if obj.unit_cost {
                    1.0
                } else {
                    tandem_mdp::objective::least_cost(o, obj.reward_sign).max(0.0)
                };
                let mut next = r32;
                for e in &o.effects {
                    let c = atoms(&e.cond);
                    if r32 & c == c {
                        for &f in &e.add {
                            next |= 1 << (2 * f);
                        }
                        for &f in &e.del {
                            next |= 1 << (2 * f + 1);
                        }
                    }
                }
                let d = dist[r] + cost;
                if d < dist[next as usize] {
                    dist[next as usize] = d;
                }
            }
        }
    }
}

fn solve(t: &Task, solver: SolverKind, heuristic: HeuristicKind) -> Policy {
    Policy::solve(
        t.clone(),
        PlanConfig {
            solver,
            criterion: Criterion::Cost,
            dead_ends: DeadEnds::Lexicographic,
            heuristic,
            seed: 3,
            ..PlanConfig::default()
        },
    )
    .expect("solve")
}

/// Returns (some state has LM-cut > h_max, some state has 0 < LM-cut < +inf).
fn check(t: &Task) -> Result<(bool, bool), TestCaseError> {
    let obj = Objective::new(t, Criterion::Cost, DeadEnds::Lexicographic).unwrap();
    let lm = LmCut::new(t, &obj);
    let hm = HMax::new(t, &obj);
    let (mut stronger, mut informative) = (false, false);
    for m in 0..(1u32 << N) {
        let mut s = State::empty(N as usize);
        for b in 0..N {
            s.set(b, m >> b & 1 == 1);
        }
        let (l, h, hp) = (lm.eval_lmcut(&s), hm.eval(&s), h_plus(t, &obj, &s));
        prop_assert!(h <= l + 1e-9, "state {m:05b}: h_max {h} > LM-cut {l}");
        prop_assert!(l <= hp + 1e-9, "state {m:05b}: LM-cut {l} > h+ {hp}");
        stronger |= l > h + 1e-9;
        informative |= l > 0.0 && l.is_finite();
        let mut ts = t.clone();
        ts.init = s.clone();
        let mut vi = solve(&ts, SolverKind::Vi, HeuristicKind::default());
        let p = vi.goal_probability(&s).unwrap();
        let v = vi.value(&s).unwrap();
        if p > 0.0 {
            prop_assert!(l.is_finite(), "state {m:05b}: LM-cut +inf, P* {p}");
            prop_assert!(
                l <= v + 1e-9 * (1.0 + v.abs()),
                "state {m:05b}: LM-cut {l} > V* {v} (P* {p})"
            );
        }
    }
    // LRTDP with every heuristic agrees with value iteration at the start.
    let mut vi = solve(t, SolverKind::Vi, HeuristicKind::default());
    let (v0, p0) = (
        vi.value(&t.init).unwrap(),
        vi.goal_probability(&t.init).unwrap(),
    );
    for kind in [
        HeuristicKind::LmCut,
        HeuristicKind::HMax,
        HeuristicKind::Zero,
    ] {
        let mut lr = solve(t, SolverKind::Lrtdp, kind);
        let got = (
            lr.value(&t.init).unwrap(),
            lr.goal_probability(&t.init).unwrap(),
        );
        same_as_vi(&format!("{kind:?}"), got, (v0, p0))?;
    }
    Ok((stronger, informative))
}

#[test]
fn lmcut_is_between_hmax_and_h_plus_and_below_the_optimal_expected_cost() {
    let mut runner = proptest::test_runner::TestRunner::new(ProptestConfig {
        cases: 200,
        ..ProptestConfig::default()
    });
    let (stronger, informative) = (std::cell::Cell::new(0), std::cell::Cell::new(0));
    runner
        .run(&arb_task(), |t| {
            let (s, i) = check(&t)?;
            stronger.set(stronger.get() + s as usize);
            informative.set(informative.get() + i as usize);
            Ok(())
        })
        .unwrap();
    eprintln!(
        "random tasks: LM-cut > h_max somewhere in {} of 200, informative in {}",
        stronger.get(),
        informative.get()
    );
    // The test must exercise the cases where LM-cut is stronger than h_max.
    assert!(stronger.get() >= 10, "too few: {}", stronger.get());
    assert!(informative.get() >= 50, "too few: {}", informative.get());
}

/// (V*, P*) of `s` by value iteration (cost criterion).
fn vi_at(t: &Task, dead_ends: DeadEnds, s: &State) -> (f64, f64) {
    let mut ts = t.clone();
    ts.init = s.clone();
    let mut vi = Policy::solve(
        ts,
        PlanConfig {
            solver: SolverKind::Vi,
            criterion: Criterion::Cost,
            dead_ends,
            ..PlanConfig::default()
        },
    )
    .expect("vi");
    (vi.value(s).unwrap(), vi.goal_probability(s).unwrap())
}

/// A search's (value, goal probability) at the start equals value iteration's (the value only
/// where the goal is reachable).
fn same_as_vi(what: &str, (v, p): (f64, f64), (v0, p0): (f64, f64)) -> Result<(), TestCaseError> {
    prop_assert!((p - p0).abs() < 1e-9, "{what}: P {p} vs vi {p0}");
    if p0 > 0.0 {
        prop_assert!(
            (v - v0).abs() < 1e-6 * (1.0 + v0.abs()),
            "{what}: value {v} vs vi {v0}"
        );
    }
    Ok(())
}

/// Solves `t` under `dead_ends` with LRTDP guided by max(h_max, PDB), the pattern database built
/// at the first expansion; returns (value, goal probability) at the start.
fn lrtdp_pdb_now(t: &Task, dead_ends: DeadEnds) -> (f64, f64) {
    use tandem_mdp::{Lrtdp, Solver, StateStore};
    if t.is_goal(&t.init) {
        return (0.0, 1.0);
    }
    let mut lr =
        Lrtdp::with_heuristic(t, Criterion::Cost, dead_ends, 3, HeuristicKind::Pdb).expect("lrtdp");
    lr.pdb_after = 0;
    let mut store = StateStore::new(t, 100_000);
    let s0 = store.intern(t, &t.init).expect("intern");
    lr.solve(t, &mut store, s0).expect("solve");
    let i = s0 as usize;
    (lr.values().v[i], lr.values().p[i])
}

fn check_pdb(t: &Task) -> Result<bool, TestCaseError> {
    use tandem_mdp::pdb::Pdb;
    let mut stronger = false;
    for dead_ends in [DeadEnds::Lexicographic, DeadEnds::Penalty(20.0)] {
        let obj = Objective::new(t, Criterion::Cost, dead_ends).unwrap();
        let Some(pdb) = Pdb::build(t, &obj) else {
            continue;
        };
        let hm = HMax::new(t, &obj);
        for m in 0..(1u32 << N) {
            let mut s = State::empty(N as usize);
            for b in 0..N {
                s.set(b, m >> b & 1 == 1);
            }
            let h = pdb.eval(&s);
            let (v, p) = vi_at(t, dead_ends, &s);
            // Penalty model: a bound on V*. Lexicographic: on the cost of the proper policies
            // where P* = 1, and +inf only where P* < 1.
            let bound = match dead_ends {
                DeadEnds::Penalty(_) => Some(v),
                DeadEnds::Lexicographic => (p > 1.0 - 1e-12).then_some(v),
            };
            if let Some(v) = bound {
                prop_assert!(
                    h <= v + 1e-9 * (1.0 + v.abs()),
                    "{dead_ends:?}, state {m:05b}: PDB {h} > V* {v} (P* {p})"
                );
            }
            if h.is_infinite() {
                prop_assert!(p < 1.0, "state {m:05b}: PDB +inf where P* = 1");
            }
            stronger |= h.is_finite() && h > hm.eval(&s) + 1e-9;
        }
        // LRTDP guided by it finds the optimum.
        same_as_vi(
            &format!("{dead_ends:?}"),
            lrtdp_pdb_now(t, dead_ends),
            vi_at(t, dead_ends, &t.init),
        )?;
    }
    Ok(stronger)
}

#[test]
fn pattern_database_is_admissible_and_lrtdp_with_it_is_exact() {
    let stronger = common::count_cases(150, &arb_task(), |t| check_pdb(&t));
    eprintln!("random tasks: PDB > h_max somewhere in {} of 150", stronger);
    assert!(stronger >= 10, "too few: {}", stronger);
}

/// On the IPPC triangle-tireworlds the projection onto {vehicle-at, not-flattire, hasspare}
/// charges each move the expected cost of a flat tyre: well above h_max, below V*.
#[test]
fn pattern_database_sees_the_flat_tyres_of_triangle_tireworld() {
    use tandem_mdp::pdb::Pdb;
    let text = tandem_mdp::tireworld::triangle_tireworld(2);
    let t = tandem_ppddl::load_str(&text, "gen.pddl", None).expect("generated problem");
    let obj = Objective::new(&t, Criterion::Cost, DeadEnds::Penalty(500.0)).unwrap();
    let pdb = Pdb::build(&t, &obj).expect("a pattern fits");
    let names: Vec<&str> = pdb
        .pattern()
        .iter()
        .map(|&f| t.facts[f as usize].as_str())
        .collect();
    assert!(
        names.iter().any(|n| n.starts_with("(hasspare")),
        "{names:?}"
    );
    assert!(
        !names.iter().any(|n| n.starts_with("(spare-in")),
        "{names:?}"
    );
    let (h, hm) = (pdb.eval(&t.init), HMax::new(&t, &obj).eval(&t.init));
    let mut vi = Policy::solve(
        t.clone(),
        PlanConfig {
            solver: SolverKind::Vi,
            criterion: Criterion::Cost,
            dead_ends: DeadEnds::Penalty(500.0),
            ..PlanConfig::default()
        },
    )
    .expect("vi");
    let v = vi.value(&t.init).unwrap();
    eprintln!("triangle-tireworld 2: h_max {hm}, PDB {h}, V* {v}");
    assert!(h >= 1.5 * hm, "PDB {h} vs h_max {hm}");
    assert!(h <= v + 1e-9, "PDB {h} > V* {v}");
}

/// The default heuristic builds its pattern database once LRTDP has expanded 2048 states, and on
/// triangle-tireworld p03 then expands fewer states than h_max alone, for the same value.
#[test]
fn default_heuristic_builds_the_pattern_database_on_a_large_search() {
    let text = tandem_mdp::tireworld::triangle_tireworld(3);
    let t = tandem_ppddl::load_str(&text, "gen.pddl", None).expect("generated problem");
    let mut runs = Vec::new();
    for kind in [HeuristicKind::default(), HeuristicKind::HMax] {
        let mut p = Policy::solve(
            t.clone(),
            PlanConfig {
                solver: SolverKind::Lrtdp,
                criterion: Criterion::Cost,
                dead_ends: DeadEnds::Penalty(500.0),
                heuristic: kind,
                ..PlanConfig::default()
            },
        )
        .expect("solve");
        runs.push((
            p.value(&t.init).unwrap(),
            p.stats.states_expanded,
            p.stats.pattern_database,
        ));
    }
    eprintln!("pdb / hmax: {runs:?}");
    assert_eq!(HeuristicKind::default(), HeuristicKind::Pdb);
    let pdb = runs[0].2.expect("the database is built");
    assert!(pdb.facts > 0 && pdb.abstract_states > 1, "{pdb:?}");
    assert!(runs[1].2.is_none(), "h_max alone builds none");
    assert!((runs[0].0 - runs[1].0).abs() < 1e-6, "{runs:?}");
    assert!(runs[0].1 < runs[1].1, "{runs:?}");
}

/// A task a random draw of `pattern_database_is_admissible_and_lrtdp_with_it_is_exact` found
/// (one action, three outcomes, init {f0, f2, f4}, goal {f1, f2, f3, f4}, dead-end penalty 20):
/// acting and giving up both cost 20 (up to rounding), and LRTDP gave up (goal probability 0)
/// where value iteration breaks the tie toward the higher goal probability (0.245). LRTDP now gives
/// up only where acting costs more than the penalty beyond value iteration's tolerance.
#[test]
fn lrtdp_with_the_pattern_database_finds_the_goal_probability_of_value_iteration() {
    let t = build(
        &[(
            0,
            0,
            vec![
                (3, 1, vec![(0, 0, 0, 0b00100)]),
                (
                    4,
                    3,
                    vec![(0, 0, 0b00010, 0b00011), (0b10001, 0b00100, 0b01100, 0)],
                ),
                (3, 3, vec![(0, 0, 0, 0), (0, 0b00100, 0, 0b00011)]),
            ],
        )],
        0b11110,
        0b10101,
        false,
    );
    for dead_ends in [DeadEnds::Penalty(20.0), DeadEnds::Lexicographic] {
        let got = lrtdp_pdb_now(&t, dead_ends);
        let want = vi_at(&t, dead_ends, &t.init);
        same_as_vi(&format!("{dead_ends:?}"), got, want).unwrap();
    }
}
