//! Fault injection: perception drop-outs, a failed grasp, the foot jumping during insertion, a
//! stuck gripper. The executive must stop safely (no safety violation) and either recover (shoe
//! fitted) or end with a clear reason; it must never panic, and the log must be complete: every
//! line parses and the last one is the episode-end record.

mod common;
use common::lib;
use tandem_exec::log::{EndReason, EpisodeLog, Record, parse_log};
use tandem_exec::system::{EpisodeOutput, RunExtras, Scenario, run_scenario};
use tandem_sim::world::{DropoutBurst, Faults};

/// Runs a faulty episode with its log streamed to a temporary file; checks the file.
fn run(name: &str, faults: Faults, seed: u64) -> EpisodeOutput {
    let dir = std::env::temp_dir().join(format!("tandem-exec-faults-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(format!("{name}.jsonl"));
    let log = EpisodeLog::create(&path, true).unwrap();
    let sc = Scenario {
        label: name.into(),
        faults,
        ..Scenario::default()
    };
    let out = run_scenario(
        lib(),
        &sc,
        seed,
        Some(RunExtras {
            log: Some(log),
            ..RunExtras::default()
        }),
    )
    .unwrap();
    assert!(out.log_error.is_none());
    let text = std::fs::read_to_string(&path).unwrap();
    let lines = parse_log(&text).expect("every log line parses");
    assert_eq!(lines.len(), out.log.len(), "the file holds every line");
    match &lines.last().unwrap().record {
        Record::EpisodeEnd {
            fitted,
            reason,
            detail,
            ..
        } => {
            assert_eq!(*fitted, out.summary.fitted);
            assert_eq!(*reason, out.summary.reason);
            assert!(!detail.is_empty());
        }
        r => panic!("last line is not the episode end: {r:?}"),
    }
    assert!(matches!(
        lines.first().unwrap().record,
        Record::EpisodeStart { .. }
    ));
    assert_eq!(out.summary.violations, 0, "{name}: safety bound crossed");
    eprintln!(
        "{name}: {:?} after {} actions, {} replans, {} trips",
        out.summary.reason, out.summary.actions, out.summary.replans, out.summary.trips
    );
    out
}

fn has_replan(out: &EpisodeOutput) -> bool {
    out.log
        .iter()
        .any(|l| matches!(l.record, Record::Replan { .. }))
}

#[test]
fn failed_grasp_is_replanned_and_recovered() {
    let out = run(
        "grasp",
        Faults {
            grasp_fails: 1,
            ..Faults::default()
        },
        4,
    );
    assert!(has_replan(&out), "the failed grasp must trigger a replan");
    let grasps = out
        .log
        .iter()
        .filter(|l| matches!(&l.record, Record::Action { action, .. } if action.starts_with("grasp_shoe")))
        .count();
    assert!(grasps >= 2, "the robot grasps again");
    assert!(out.summary.fitted, "{:?}", out.summary);
}

#[test]
fn perception_dropout_stops_or_waits_and_recovers() {
    // The camera sees nothing for 1.5 s while the shoe is brought to the foot.
    let f = Faults {
        perception_dropout_burst: Some(DropoutBurst {
            start: 7.0,
            duration: 1.5,
        }),
        ..Faults::default()
    };
    let out = run("dropout", f, 4);
    // The drop-out had an effect: the robot stopped (a monitor trip, a replan) or waited, so the
    // episode lasts longer than the same seed without it.
    let clean = run("dropout-clean", Faults::default(), 4);
    assert!(
        out.summary.trips > 0 || has_replan(&out) || out.summary.sim_time > clean.summary.sim_time,
        "no sign of the drop-out: {:?} vs fault-free {:?}",
        out.summary,
        clean.summary
    );
    assert!(out.summary.fitted, "{:?}", out.summary);
}

#[test]
fn part_jump_during_insertion_is_handled() {
    let f = Faults {
        part_jumps_during_insertion: true,
        ..Faults::default()
    };
    let out = run("jump", f, 4);
    let jumped = out
        .log
        .iter()
        .any(|l| matches!(&l.record, Record::UserEvent { event } if event.contains("jumps")));
    assert!(jumped, "the fault fired");
    // Either a monitor stopped the insertion or the outcome was not the expected one: replanning.
    assert!(has_replan(&out) || out.summary.trips > 0);
    // It recovers: the shoe ends fitted after the jump.
    assert!(out.summary.fitted, "{:?}", out.summary);
}

#[test]
fn stuck_gripper_ends_with_a_clear_fault() {
    // Stuck (open) from the start: the grasp cannot close.
    let out = run(
        "stuck",
        Faults {
            gripper_stuck: Some(0.0),
            ..Faults::default()
        },
        4,
    );
    assert!(!out.summary.fitted);
    assert_eq!(out.summary.reason, EndReason::Fault);
    match &out.log.last().unwrap().record {
        Record::EpisodeEnd { detail, .. } => assert!(detail.contains("stuck"), "{detail}"),
        _ => unreachable!(),
    }
}

#[test]
fn an_insertion_against_a_blocked_part_trips_the_force_monitor_and_yields_below_the_bound() {
    // The shoe catches half-way on (a folded heel counter) and the foot cannot give way: pushing
    // on compresses the contact. The wrist sensor must see the force rise past the monitor's
    // threshold, and the arm must yield before the true force reaches the 30 N bound.
    let f = Faults {
        blocked_at_depth: Some(0.5),
        ..Faults::default()
    };
    let out = run("blocked", f, 4);
    assert_eq!(out.summary.violations, 0, "{:?}", out.summary);
    let trips: Vec<(f64, f64)> = out
        .log
        .iter()
        .filter_map(|l| match &l.record {
            Record::MonitorTrip {
                monitor,
                value,
                bound,
                action,
                ..
            } if monitor == "safety_force" && action.starts_with("insert_foot") => {
                Some((*value, *bound))
            }
            _ => None,
        })
        .collect();
    assert!(!trips.is_empty(), "no force trip during the insertion");
    for (v, b) in &trips {
        assert!(
            v > b && *v < 30.0,
            "tripped at {v:.1} N (threshold {b:.1} N)"
        );
    }
    // The force reached is real (a compressed contact), not a constant ceiling, and it stayed
    // below the bound (run() checks the violations: 0).
    assert!(
        out.summary.max_force > 10.0 && out.summary.max_force < 30.0,
        "max force {:.1} N",
        out.summary.max_force
    );
    assert!(!out.summary.fitted, "a blocked shoe cannot be fitted");
}
