//! Profiling aid: solves the shoe domain (medium, informative) N times with LRTDP and reports the
//! mean time per solve and per replanning query from a new state:
//! `cargo run --release -p tandem-mdp --example shoe_loop -- N [vi|lrtdp]`.

use std::time::Instant;

use tandem_mdp::{Criterion, PlanConfig, Policy, SolverKind};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let n: usize = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(1000);
    let task = tandem_ppddl::load_str(
        include_str!("../../../tasks/shoe/domain.ppddl"),
        "domain.ppddl",
        Some((
            include_str!("../../../tasks/shoe/problems/medium-informative.ppddl"),
            "p.ppddl",
        )),
    )?;
    let mut s = tandem_ppddl::State::empty(task.facts.len());
    for f in [
        "(shoe-near-foot)",
        "(foot-moving)",
        "(repeated-failure)",
        "(failed)",
        "(informed)",
    ] {
        s.set(task.fact_index(f).ok_or("fact")?, true);
    }
    let solver = match std::env::args().nth(2).as_deref() {
        Some("vi") => SolverKind::Vi,
        _ => SolverKind::Lrtdp,
    };
    let cfg = PlanConfig {
        solver,
        criterion: Criterion::Reward,
        ..PlanConfig::default()
    };
    let (mut t_solve, mut t_query) = (0.0, 0.0);
    for _ in 0..n {
        let t0 = Instant::now();
        let mut p = Policy::solve(task.clone(), cfg)?;
        let t1 = Instant::now();
        let a = p.best_action(&s);
        t_query += t1.elapsed().as_secs_f64();
        t_solve += (t1 - t0).as_secs_f64();
        std::hint::black_box(a);
    }
    println!(
        "solve {:.1} µs, new-state query {:.1} µs",
        t_solve / n as f64 * 1e6,
        t_query / n as f64 * 1e6
    );
    Ok(())
}
