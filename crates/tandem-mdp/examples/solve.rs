//! Solves a PPDDL file with every solver and prints the exact figures:
//! `cargo run --release -p tandem-mdp --example solve -- FILE [PROBLEM] [reward|cost]`.

use std::time::Instant;

use tandem_mdp::{Criterion, PlanConfig, Policy, SolverKind};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let Some(domain) = args.first() else {
        eprintln!("usage: solve FILE [PROBLEM] [reward|cost]");
        std::process::exit(2);
    };
    let crit = if args.iter().any(|a| a == "cost") {
        Criterion::Cost
    } else {
        Criterion::Reward
    };
    let problem = args.get(1).filter(|a| *a != "cost" && *a != "reward");
    let task = tandem_ppddl::load_files(domain.as_ref(), problem.map(|p| p.as_ref()))?;
    println!(
        "{} facts, {} ground actions",
        task.facts.len(),
        task.actions.len()
    );
    for kind in [SolverKind::Vi, SolverKind::Lrtdp, SolverKind::Replan] {
        let t0 = Instant::now();
        let mut p = Policy::solve(
            task.clone(),
            PlanConfig {
                solver: kind,
                criterion: crit,
                ..PlanConfig::default()
            },
        )?;
        let dt = t0.elapsed().as_secs_f64();
        let e = p.evaluate()?;
        println!(
            "{:6} {:.4}s iterations {} interned {} expanded {}  P(goal) {:.6}  steps {:?}  value {:?}  fallback {:?}",
            kind.name(),
            dt,
            p.stats.iterations,
            p.store().len(),
            p.stats.states_expanded,
            e.goal_probability,
            e.expected_steps,
            e.value,
            p.stats.fallback
        );
    }
    Ok(())
}
