//! `tandem task new/check` and `tandem run --task`: the skeleton is a valid package that runs,
//! the shipped shoe package checks, and a bad package is an error naming the file, not a panic.

mod common;

use common::{TempDir, run_tandem};
use std::path::Path;

fn garment() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tasks/shoe")
}

#[test]
fn the_garment_package_checks_and_says_what_it_resolved() {
    let d = TempDir::new("task_check_shoe");
    let (code, out, err) = run_tandem(
        &d.0,
        ["task".as_ref(), "check".as_ref(), garment().as_os_str()],
    );
    assert_eq!(code, Some(0), "{out}{err}");
    for want in [
        "task shoe",
        "success: the simulated world's evaluator",
        "(shoe-grasped) <- holding and not gripper_open and gripper_to_shoe < 0.03 (until > 0.05)",
        "release_shoe    motion at ?speed: open, primitive release_shoe (release); primitive retreat (retreat); achieves (shoe-released); near the person",
        "ask_bring_foot  ask",
        "monitors: speed <= 0.4 m/s within 0.2 m of foot",
        "ok: 15 ground actions of domain.ppddl bound for each of the 6 user profiles",
    ] {
        assert!(out.contains(want), "{want:?} not in\n{out}");
    }
}

#[test]
fn task_new_writes_a_skeleton_that_checks_and_runs_and_refuses_to_overwrite() {
    let d = TempDir::new("task_new");
    let (code, out, err) = run_tandem(&d.0, ["task", "new", "mytask"]);
    assert_eq!(code, Some(0), "{out}{err}");
    assert!(d.path("mytask/task.toml").is_file());
    assert!(
        d.path("mytask/problems/quick-non-informative.ppddl")
            .is_file()
    );
    let toml = std::fs::read_to_string(d.path("mytask/task.toml")).unwrap();
    assert!(
        toml.contains("name = \"mytask\"") && toml.contains("# "),
        "{toml}"
    );
    // Refused the second time, unless --force.
    let (code, _, err) = run_tandem(&d.0, ["task", "new", "mytask"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("exists; refusing to overwrite it (give --force)"),
        "{err}"
    );
    let (code, _, err) = run_tandem(&d.0, ["task", "new", "mytask", "--force"]);
    assert_eq!(code, Some(0), "{err}");
    let (code, out, err) = run_tandem(&d.0, ["task", "check", "mytask"]);
    assert_eq!(code, Some(0), "{out}{err}");
    assert!(out.contains("ok: 5 ground actions"), "{out}");
    // It runs to its goal in the simulated world (the robot's perceived verdict).
    let (code, out, err) = run_tandem(
        &d.0,
        [
            "run", "--task", "mytask", "--seed", "3", "--quiet", "--log", "ep.jsonl",
        ],
    );
    assert_eq!(code, Some(0), "{out}{err}");
    assert!(
        out.contains("FITTED") && out.contains("0 safety violations"),
        "{out}"
    );
    let log = std::fs::read_to_string(d.path("ep.jsonl")).unwrap();
    assert!(log.contains("\"action\":\"pick medium\""), "{log}");
    assert!(log.contains("I am going to pick it up."), "{log}");
}

#[test]
fn a_bad_package_is_an_error_naming_file_and_key() {
    let d = TempDir::new("task_bad");
    let (code, _, err) = run_tandem(&d.0, ["task", "new", "bad"]);
    assert_eq!(code, Some(0), "{err}");
    let p = d.path("bad/task.toml");
    let t = std::fs::read_to_string(&p).unwrap();
    for (edit, want) in [
        (
            t.replace("primitive = \"pick_item\"", "primitive = \"wave\""),
            "actions.pick.motion[0].primitive: primitive `wave`",
        ),
        (
            t.replace("fact = \"part-away\"", "fact = \"hat-on\""),
            "predicates[1] (hat-on).fact: `hat-on` is not a 0-ary predicate",
        ),
        (
            t.replace("near = \"part\"", "near = \"elbow\""),
            "monitors.near: frame `elbow`: not declared in [frames]",
        ),
        (
            t.replace("near_radius = 0.20", "near_radius = [1]"),
            "near_radius",
        ),
        (t.replace("version = 1", "version = 7"), "version = 7"),
    ] {
        std::fs::write(&p, &edit).unwrap();
        for args in [
            vec!["task", "check", "bad"],
            vec!["run", "--task", "bad", "--quiet"],
        ] {
            let (code, out, err) = run_tandem(&d.0, &args);
            assert_eq!(code, Some(2), "{args:?}: {out}{err}");
            assert!(
                err.contains("bad/task.toml") && err.contains(want),
                "{want:?} not in {err}"
            );
        }
    }
    let (code, _, err) = run_tandem(&d.0, ["task", "check", "nowhere"]);
    assert_eq!(code, Some(2));
    assert!(err.contains("nowhere/task.toml: cannot read"), "{err}");
}

/// The embedded hat checks by name and names its world and primitives; the adaptive planner,
/// which plans with the default package's profiles, is refused with another package before
/// anything is learned or written.
#[test]
fn the_hat_checks_by_name_and_adapt_is_refused_with_it() {
    let d = TempDir::new("task_hat");
    let (code, out, err) = run_tandem(&d.0, ["task", "check", "hat"]);
    assert_eq!(code, Some(0), "{out}{err}");
    for want in [
        "task hat (embedded:tasks/hat)",
        "world: the simulation's body part `head` and garment `hat`, configured by world.toml",
        "lower_hat (insert)",
    ] {
        assert!(out.contains(want), "{want:?} not in\n{out}");
    }
    let (code, out, err) = run_tandem(&d.0, ["run", "--task", "hat", "--adapt", "--quiet"]);
    assert_eq!(code, Some(2), "{out}{err}");
    assert!(
        err.contains("--task hat") && err.contains("--adapt"),
        "{err}"
    );
    assert!(
        !d.path("out").exists(),
        "nothing is written before the refusal"
    );
}
