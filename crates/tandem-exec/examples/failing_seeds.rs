//! Lists the episodes of an experiment's condition that fail or cross a safety bound:
//! `cargo run --release -p tandem-exec --example failing_seeds -- recovery 0 200 0.2 [LOG_DIR]`
//! (experiment, condition index, episodes, model error). For finding what to look at with
//! `tandem run --seed N`.
use tandem_exec::experiments::{ExperimentKind, conditions};
use tandem_exec::log::EpisodeLog;
use tandem_exec::system::{LibraryOptions, PrimitiveLibrary, RunExtras, Scenario, run_scenario};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let a: Vec<String> = std::env::args().skip(1).collect();
    let kind = match a.first().map(String::as_str) {
        Some("ask") => ExperimentKind::Ask,
        Some("speed") => ExperimentKind::Speed,
        _ => ExperimentKind::Recovery,
    };
    let c: usize = a.get(1).map_or(Ok(0), |s| s.parse())?;
    let n: u64 = a.get(2).map_or(Ok(200), |s| s.parse())?;
    let x: f64 = a.get(3).map_or(Ok(0.15), |s| s.parse())?;
    // Optional 5th argument: a folder for the logs of the listed episodes.
    let dir = a
        .get(4)
        .filter(|s| !s.is_empty())
        .map(std::path::PathBuf::from);
    let lib = PrimitiveLibrary::learn(&LibraryOptions::default())?;
    let conds = conditions(kind);
    let sc = Scenario {
        model_error: x,
        ..conds[c].clone()
    };
    println!("{}: model error {x}", sc.label);
    let first: u64 = a.get(5).map_or(Ok(1), |s| s.parse())?;
    for seed in first..=n {
        let s = run_scenario(&lib, &sc, seed, None)?.summary;
        if !s.fitted || s.violations > 0 {
            println!(
                "seed {seed}: {:?}, {} violations, max v {:.3}, max F {:.1}",
                s.reason, s.violations, s.max_speed_near_part, s.max_force
            );
            if let Some(d) = &dir {
                let log = EpisodeLog::create(&d.join(format!("seed-{seed}.jsonl")), true)?;
                let extras = RunExtras {
                    log: Some(log),
                    ..RunExtras::default()
                };
                run_scenario(&lib, &sc, seed, Some(extras))?;
            }
        }
    }
    Ok(())
}
