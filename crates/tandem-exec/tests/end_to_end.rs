//! A short seeded end-to-end episode: learned primitives, planner, simulated world; it fits the shoe.

use tandem_exec::log::{Record, parse_log};
use tandem_exec::narrate::narrate;
use tandem_exec::system::{LibraryOptions, PrimitiveLibrary, RunExtras, Scenario, run_scenario};

fn small_lib() -> PrimitiveLibrary {
    let opts = LibraryOptions {
        cache: false,
        max_iter: 30,
        ..LibraryOptions::default()
    };
    PrimitiveLibrary::learn(&opts).expect("learning the primitives")
}

#[test]
fn seeded_episode_fits_the_garment() {
    let lib = small_lib();
    let sc = Scenario::default();
    let out = run_scenario(
        &lib,
        &sc,
        3,
        Some(RunExtras {
            trace: true,
            ..RunExtras::default()
        }),
    )
    .unwrap();
    for l in &out.log {
        if let Some(s) = narrate(l) {
            eprintln!("{s}");
        }
    }
    eprintln!("{:?}", out.summary);
    assert!(out.summary.fitted, "{:?}", out.summary);
    assert!(matches!(
        out.log.last().map(|l| &l.record),
        Some(Record::EpisodeEnd { fitted: true, .. })
    ));
    assert_eq!(out.summary.violations, 0);
    let text: String = out
        .log
        .iter()
        .map(|l| serde_json::to_string(l).unwrap() + "\n")
        .collect();
    assert_eq!(parse_log(&text).unwrap().len(), out.log.len());
}

/// The hardest conditions for the safety layers, with the default primitives: the planner drives a
/// slow user at quick speed (scares, withdrawals and force stops at speed), and a medium,
/// non-informative user whose tired foot sinks. With the models of commit 2b33c4c, mismatch seed 3
/// crossed the 30 N force bound (a saturated shoulder let the arm fall onto the foot while it
/// yielded: 41 violations, 30.7 N) and medium,non-informative seed 10 the 0.40 m/s speed bound (a
/// near-singular wrist spun up: 91 violations, 0.53 m/s); the torque-feasible OSC scaling and the
/// latched brake keep both within bounds.
#[test]
fn hard_episodes_stay_within_the_safety_bounds() {
    use tandem_exec::experiments::{ExperimentKind, conditions};
    let lib = PrimitiveLibrary::learn(&LibraryOptions {
        cache: false,
        ..LibraryOptions::default()
    })
    .expect("learning the primitives");
    let speed = conditions(ExperimentKind::Speed);
    let mismatch = speed.last().expect("the mismatch condition");
    assert!(mismatch.label.contains("MISMATCH"), "{}", mismatch.label);
    let medium_quiet = speed
        .iter()
        .find(|s| s.label.contains("medium,non-informative"))
        .expect("the medium,non-informative condition");
    for (sc, seed) in [(mismatch, 3), (medium_quiet, 10)] {
        let s = run_scenario(&lib, sc, seed, None).unwrap().summary;
        eprintln!("{}: {s:?}", sc.label);
        assert_eq!(s.violations, 0, "{} seed {seed}: {s:?}", sc.label);
        assert!(s.max_force < 30.0 && s.max_speed_near_part < 0.40, "{s:?}");
    }
}
