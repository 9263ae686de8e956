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
fn seeded_episode_fits_the_shoe() {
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
