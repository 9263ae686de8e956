//! The calibration reader never panics: mutated episode logs (bytes flipped, inserted, deleted,
//! lines dropped, duplicated or swapped, the file cut anywhere) are read or refused with an error
//! naming the file and line; whatever is read calibrates to distributions that sum to 1 and a
//! task that plans. Cases: `TANDEM_FUZZ_CASES` (default 300).

use proptest::prelude::*;
use tandem_exec::calibrate::{Calibration, CalibrationError, Calibrator, calibrated_task};
use tandem_exec::log::{LOG_FORMAT_VERSION, LogLine, PredictedOutcome, Record};
use tandem_exec::planner::load_task;
use tandem_exec::user::UserModel;

fn line(r: Record) -> String {
    serde_json::to_string(&LogLine {
        t_sim: 1.0,
        t_wall: 0.0,
        record: r,
    })
    .unwrap()
        + "\n"
}

fn v(x: &[&str]) -> Vec<String> {
    x.iter().map(|s| s.to_string()).collect()
}

fn step(action: &str, pre: &[&str], post: &[&str], quality: bool) -> Vec<Record> {
    let speed = action.split(' ').nth(1).map(String::from);
    let prim = action.split(' ').next().unwrap_or("").to_string();
    let mut rs = vec![
        Record::Observe { facts: v(pre) },
        Record::Action {
            step: 0,
            action: action.into(),
            speed: speed.clone(),
            primitives: if speed.is_some() {
                vec![prim.clone()]
            } else {
                vec![]
            },
            predicted: vec![PredictedOutcome {
                prob: 0.9,
                facts: v(post),
            }],
        },
    ];
    if quality {
        rs.push(Record::MotionQuality {
            action: action.into(),
            speed: speed.unwrap_or_default(),
            primitive: prim,
            steps: 300,
            loglik_per_step: -12.5,
        });
    }
    rs.push(Record::Outcome {
        action: action.into(),
        observed: v(post),
        expected: v(post),
        status: "expected".into(),
        prob: 0.9,
        duration: 5.0,
    });
    rs
}

/// A log of the real format with every record kind: two episodes of two profiles.
fn seed_log() -> String {
    let mut rs = Vec::new();
    for m in ["medium,informative", "slow,non-informative"] {
        let um: UserModel = m.parse().unwrap();
        let sp = um.speed.to_string();
        rs.push(Record::EpisodeStart {
            seed: 3,
            user_model: m.into(),
            user_true: m.into(),
            problem: format!("{}-{}", um.speed, um.verbosity_name()),
            replanning: true,
            domain: "shoe-fitting".into(),
            log_version: LOG_FORMAT_VERSION,
        });
        rs.extend(step("inform", &[], &["(informed)"], false));
        rs.extend(step(
            &format!("grasp_shoe {sp}"),
            &["(informed)"],
            &["(shoe-grasped)"],
            true,
        ));
        rs.push(Record::UserEvent {
            event: "lets the tired foot sink".into(),
        });
        rs.extend(step(
            &format!("approach_foot {sp}"),
            &["(shoe-grasped)"],
            &["(shoe-grasped)", "(foot-away)", "(failed)"],
            true,
        ));
        rs.push(Record::Replan {
            reason: "predicted outcome".into(),
            next_action: Some("ask_bring_foot".into()),
        });
        rs.extend(step(
            "ask_bring_foot",
            &["(shoe-grasped)", "(foot-away)", "(failed)"],
            &["(shoe-grasped)", "(failed)"],
            false,
        ));
        rs.push(Record::EpisodeEnd {
            fitted: false,
            reason: Default::default(),
            detail: "cut short".into(),
            actions: 4,
            replans: 1,
            asks: 1,
            informs: 1,
            scares: 0,
            trips: 0,
            violations: 0,
        });
    }
    rs.into_iter().map(line).collect()
}

#[derive(Clone, Debug)]
enum Mutation {
    Flip(usize, u8),
    Insert(usize, u8),
    Delete(usize, usize),
    Truncate(usize),
    DropLine(usize),
    DupLine(usize),
    SwapLines(usize, usize),
    Crlf,
    Bom,
    Splice(usize, String),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        (any::<usize>(), any::<u8>()).prop_map(|(i, b)| Mutation::Flip(i, b)),
        (any::<usize>(), any::<u8>()).prop_map(|(i, b)| Mutation::Insert(i, b)),
        (any::<usize>(), 1usize..40).prop_map(|(i, n)| Mutation::Delete(i, n)),
        any::<usize>().prop_map(Mutation::Truncate),
        any::<usize>().prop_map(Mutation::DropLine),
        any::<usize>().prop_map(Mutation::DupLine),
        (any::<usize>(), any::<usize>()).prop_map(|(a, b)| Mutation::SwapLines(a, b)),
        Just(Mutation::Crlf),
        Just(Mutation::Bom),
        (
            any::<usize>(),
            prop::sample::select(vec![
                "\"quick\"".to_string(),
                "\"(foot-moving)\"".into(),
                "\"insert_foot slow\"".into(),
                "null".into(),
                "1e309".into(),
                "-0".into(),
                "\"log_version\":3,".into(),
                "\"domain\":\"x\",".into(),
                "{}".into(),
                "\u{feff}".into(),
                "\r".into(),
            ])
        )
            .prop_map(|(i, s)| Mutation::Splice(i, s)),
    ]
}

fn apply(text: &str, ms: &[Mutation]) -> Vec<u8> {
    let mut b = text.as_bytes().to_vec();
    for m in ms {
        let n = b.len().max(1);
        match m {
            Mutation::Flip(i, x) if !b.is_empty() => b[i % n] ^= x,
            Mutation::Insert(i, x) => b.insert(i % (b.len() + 1), *x),
            Mutation::Delete(i, k) if !b.is_empty() => {
                let s = i % n;
                b.drain(s..(s + k).min(b.len()));
            }
            Mutation::Truncate(i) => b.truncate(i % (b.len() + 1)),
            Mutation::Splice(i, s) => {
                let at = i % (b.len() + 1);
                b.splice(at..at, s.bytes());
            }
            Mutation::DropLine(_)
            | Mutation::DupLine(_)
            | Mutation::SwapLines(_, _)
            | Mutation::Crlf
            | Mutation::Bom => {
                let t = String::from_utf8_lossy(&b).into_owned();
                let mut lines: Vec<String> = t.split('\n').map(String::from).collect();
                let k = lines.len();
                match m {
                    Mutation::DropLine(i) => {
                        lines.remove(i % k);
                    }
                    Mutation::DupLine(i) => {
                        let l = lines[i % k].clone();
                        lines.insert(i % k, l);
                    }
                    Mutation::SwapLines(x, y) => lines.swap(x % k, y % k),
                    Mutation::Crlf => lines = lines.into_iter().map(|l| l + "\r").collect(),
                    _ => lines.insert(0, "\u{feff}".into()),
                }
                b = lines.join("\n").into_bytes();
            }
            _ => {}
        }
    }
    b
}

fn cases() -> u32 {
    std::env::var("TANDEM_FUZZ_CASES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(300)
}

#[test]
fn the_seed_log_calibrates() {
    let mut c = Calibrator::new(2.0).unwrap();
    c.add_log_text(&seed_log(), "seed.jsonl").unwrap();
    let cal = c.finish().unwrap();
    assert_eq!(cal.episodes, 2);
    assert_eq!(cal.profiles.len(), 2);
    let grasp = cal
        .primitives
        .iter()
        .find(|p| p.primitive == "grasp_shoe")
        .unwrap();
    assert_eq!((grasp.runs, grasp.quality_runs), (1, 1));
    assert_eq!(grasp.mean_loglik_success, Some(-12.5));
}

proptest! {
    #![proptest_config(ProptestConfig { cases: cases(), ..ProptestConfig::default() })]

    #[test]
    fn mutated_logs_never_panic(ms in prop::collection::vec(mutation(), 1..5)) {
        let bytes = apply(&seed_log(), &ms);
        let mut c = Calibrator::new(2.0).unwrap();
        match c.add_log_bytes(&bytes, "m.jsonl") {
            Ok(()) => {
                let cal = c.finish().unwrap();
                for w in c.warnings() {
                    prop_assert!(w.starts_with("m.jsonl:"), "{}", w);
                }
                for p in &cal.profiles {
                    for e in &p.entries {
                        let s: f64 = e.successors.iter().map(|x| x.posterior).sum();
                        prop_assert!((s - 1.0).abs() < 1e-9, "{} sums to {}", e.action, s);
                    }
                    let m: UserModel = p.profile.parse().unwrap();
                    calibrated_task(&load_task(m).unwrap(), p).unwrap();
                }
                // The file it writes reads back.
                prop_assert_eq!(Calibration::from_json(&cal.to_json(), "c.json").unwrap(), cal);
            }
            Err(CalibrationError::Line { file, line, .. }) => {
                prop_assert_eq!(file, "m.jsonl");
                prop_assert!(line >= 1);
            }
            Err(e) => prop_assert!(false, "unexpected error kind: {}", e),
        }
    }

    #[test]
    fn mutated_calibration_files_never_panic(
        ms in prop::collection::vec(mutation(), 1..4)
    ) {
        let mut c = Calibrator::new(2.0).unwrap();
        c.add_log_text(&seed_log(), "seed.jsonl").unwrap();
        let text = c.finish().unwrap().to_json();
        let bytes = apply(&text, &ms);
        if let Ok(t) = std::str::from_utf8(&bytes) {
            // Either a calibration that plans, or an error: never a panic.
            if let Ok(cal) = Calibration::from_json(t, "c.json") {
                for p in &cal.profiles {
                    let m: UserModel = p.profile.parse().unwrap();
                    calibrated_task(&load_task(m).unwrap(), p).unwrap();
                }
            }
        }
    }
}
