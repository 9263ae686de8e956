//! The determinisation replanner (FF-Replan) on triangle-tireworld: it reaches the goal of problem
//! p0n with probability 0.5^(2n-1) (the README's figure), exactly and in 2000 simulated runs; the
//! probabilistic planners reach it surely. Also: the generator reproduces the competition problems.

mod common;

use tandem_mdp::tireworld::triangle_tireworld;
use tandem_mdp::{Criterion, SolverKind};

fn check_replanner(task: &tandem_ppddl::Task, n: i32, what: &str) {
    let want = 0.5f64.powi(2 * n - 1);
    let mut pol = common::solve(task, SolverKind::Replan, Criterion::Cost);
    let e = pol.evaluate().unwrap();
    assert!(
        (e.goal_probability - want).abs() < 1e-9,
        "{what}: exact {e:?}"
    );
    let runs = 2000;
    let sim = pol.simulate(runs, 42 + n as u64, 1000).unwrap();
    let sigma = (want * (1.0 - want) / runs as f64).sqrt();
    eprintln!(
        "{what}: replanner exact {:.5}, simulated {:.5} ({} of {runs}), 4 sigma = {:.4}",
        e.goal_probability,
        sim.success_rate,
        sim.successes,
        4.0 * sigma
    );
    assert!(
        (sim.success_rate - want).abs() <= 4.0 * sigma,
        "{what}: {sim:?}"
    );
    let mut opt = common::solve(task, SolverKind::Lrtdp, Criterion::Cost);
    assert!((opt.evaluate().unwrap().goal_probability - 1.0).abs() < 1e-12);
}

#[test]
fn replanner_on_generated_triangle_tireworld() {
    for n in 1..=3 {
        let task =
            tandem_ppddl::load_str(&triangle_tireworld(n as usize), "gen.pddl", None).unwrap();
        check_replanner(&task, n, &format!("generated p0{n}"));
    }
}

#[test]
fn replanner_on_competition_triangle_tireworld() {
    let Some(dir) = common::shared_ppddl("replanner_on_competition_triangle_tireworld") else {
        return;
    };
    for n in 1..=3 {
        let task = common::load(&dir.join(format!("triangle-tireworld-p0{n}.pddl")));
        check_replanner(&task, n, &format!("IPPC p0{n}"));
    }
}

#[test]
fn generator_gives_the_known_optimum() {
    // README: 6.25, 11.8594, 19.2178 expected actions (unit cost, optimal).
    for (n, want) in [(1, 6.25), (2, 11.8594), (3, 19.2178)] {
        let task = tandem_ppddl::load_str(&triangle_tireworld(n), "gen.pddl", None).unwrap();
        let mut p = common::solve(&task, SolverKind::Lrtdp, Criterion::Cost);
        let e = p.evaluate().unwrap();
        assert!(
            (e.expected_steps.unwrap() - want).abs() < 1e-3,
            "n={n}: {e:?}"
        );
    }
}

#[test]
fn generator_matches_the_competition_files() {
    let Some(dir) = common::shared_ppddl("generator_matches_the_competition_files") else {
        return;
    };
    for n in 1..=3 {
        let file =
            std::fs::read_to_string(dir.join(format!("triangle-tireworld-p0{n}.pddl"))).unwrap();
        let norm = |s: &str| s.split_whitespace().collect::<Vec<_>>().join(" ");
        assert_eq!(norm(&triangle_tireworld(n)), norm(&file), "p0{n}");
    }
}
