//! Diagnostic probe: runs the episodes of one experiment condition and lists the seeds that did
//! not end fitted or crossed a safety bound; with a single seed it prints the episode's narration.
//!
//! `cargo run --release -p tandem-exec --example probe -- recovery 1 0 200`
//! (experiment, condition index in [`tandem_exec::experiments::conditions`] order, first seed,
//! number of episodes, optionally the model error). Run from the workspace root (the primitives are cached in `out/`).

use tandem_exec::experiments::{ExperimentKind, conditions};
use tandem_exec::narrate::narrate;
use tandem_exec::system::{LibraryOptions, PrimitiveLibrary, run_scenario};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let a: Vec<String> = std::env::args().collect();
    let kind = match a.get(1).map(String::as_str) {
        Some("ask") => ExperimentKind::Ask,
        Some("speed") => ExperimentKind::Speed,
        _ => ExperimentKind::Recovery,
    };
    let idx: usize = a.get(2).map_or(Ok(0), |s| s.parse())?;
    let seed0: u64 = a.get(3).map_or(Ok(1), |s| s.parse())?;
    let n: u64 = a.get(4).map_or(Ok(1), |s| s.parse())?;
    let (lib, _) = PrimitiveLibrary::load_or_learn(&LibraryOptions::default())?;
    let mut sc = conditions(kind)
        .into_iter()
        .nth(idx)
        .ok_or("no such condition")?;
    if let Some(x) = a.get(5) {
        sc.model_error = x.parse()?;
    }
    let t0 = std::time::Instant::now();
    let (mut fitted, mut sim) = (0, 0.0);
    for seed in seed0..seed0 + n {
        if std::env::var_os("PROBE_SCENE").is_some() {
            let c = tandem_sim::WorldConfig::with_random_scene(seed);
            let h = c
                .garment
                .ee_for_garment(&c.scene.garment_stand)
                .translation
                .vector;
            let sh = nalgebra::Vector3::from(tandem_exec::body::SHOULDER);
            println!(
                "seed {seed}: grasp pose {:.3} m from the shoulder",
                (h - sh).norm()
            );
            continue;
        }
        let out = run_scenario(&lib, &sc, seed, None)?;
        let s = &out.summary;
        sim += s.sim_time;
        fitted += usize::from(s.fitted);
        if n == 1 {
            for l in &out.log {
                if let Some(text) = narrate(l) {
                    println!("{text}");
                }
            }
        }
        if !s.fitted || s.violations > 0 || n == 1 {
            println!(
                "seed {seed}: fitted {} reason {:?} actions {} replans {} violations {} max F {:.1} N max v {:.3} m/s sim {:.1} s",
                s.fitted,
                s.reason,
                s.actions,
                s.replans,
                s.violations,
                s.max_force,
                s.max_speed_near_part,
                s.sim_time
            );
        }
    }
    println!(
        "{}: {fitted}/{n} fitted, sim {sim:.0} s in {:.1} s wall",
        sc.label,
        t0.elapsed().as_secs_f64()
    );
    Ok(())
}
