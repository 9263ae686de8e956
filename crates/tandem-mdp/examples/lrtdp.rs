//! Solves a PPDDL problem with LRTDP under each heuristic (or the ones named) and prints the value,
//! the solve time and the states interned and expanded, for comparing heuristics:
//! `cargo run --release -p tandem-mdp --example lrtdp -- FILE [PROBLEM] [--penalty D]
//! [--heuristic lmcut|hmax|zero]...` (cost criterion, unit costs where the domain has no action
//! rewards; lexicographic dead ends without `--penalty`).

use std::time::Instant;

use tandem_mdp::{Criterion, DeadEnds, HeuristicKind, PlanConfig, Policy, SolverKind};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut files = Vec::new();
    let mut kinds = Vec::new();
    let mut dead_ends = DeadEnds::Lexicographic;
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--penalty" => {
                let d: f64 = it.next().ok_or("--penalty needs a value")?.parse()?;
                dead_ends = DeadEnds::Penalty(d);
            }
            "--heuristic" => kinds.push(match it.next().map(String::as_str) {
                Some("lmcut") => HeuristicKind::LmCut,
                Some("hmax") => HeuristicKind::HMax,
                Some("zero") => HeuristicKind::Zero,
                other => return Err(format!("unknown heuristic {other:?}").into()),
            }),
            _ => files.push(a.clone()),
        }
    }
    let Some(domain) = files.first() else {
        eprintln!("usage: lrtdp FILE [PROBLEM] [--penalty D] [--heuristic lmcut|hmax|zero]...");
        std::process::exit(2);
    };
    if kinds.is_empty() {
        kinds = vec![HeuristicKind::LmCut, HeuristicKind::HMax];
    }
    let task = tandem_ppddl::load_files(domain.as_ref(), files.get(1).map(|p| p.as_ref()))?;
    println!(
        "{} facts, {} ground actions",
        task.facts.len(),
        task.actions.len()
    );
    for kind in kinds {
        let t0 = Instant::now();
        let mut p = Policy::solve(
            task.clone(),
            PlanConfig {
                solver: SolverKind::Lrtdp,
                criterion: Criterion::Cost,
                dead_ends,
                heuristic: kind,
                ..PlanConfig::default()
            },
        )?;
        let dt = t0.elapsed().as_secs_f64();
        let init = p.task().init.clone();
        println!(
            "{:6} {:.4} s  value {:.6}  P(goal) {:.6}  trials {}  interned {}  expanded {}",
            kind.name(),
            dt,
            p.value(&init)?,
            p.goal_probability(&init)?,
            p.stats.iterations,
            p.store().len(),
            p.stats.states_expanded,
        );
    }
    Ok(())
}
