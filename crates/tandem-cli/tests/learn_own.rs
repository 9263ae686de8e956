//! Your own demonstrations, end to end through the binary: CSV files with named columns learned
//! into one model set that `tandem run --models` takes as it is; a missing primitive is a typed
//! error naming it; a bag recorded by `tandem run --bag` is a source of demos (its /tf); demos
//! recorded as rosbag2 /tf give the same reproduction as the same demos in JSON.

mod common;

use common::{TempDir, run_tandem};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use std::fmt::Write as _;
use tandem_sim::{GarmentGeometry, Primitive, Teacher, TeacherConfig};

fn teacher() -> Teacher {
    Teacher::new(
        TeacherConfig::default(),
        GarmentGeometry::default(),
        tandem_sim::world::home_pose(),
    )
    .unwrap()
}

const FRAMES: [&str; 3] = ["base", "foot", "shoe"];

/// A teacher demonstration as a CSV file with named columns (what a user's recorder writes).
fn demo_csv(d: &tandem_sim::Demo) -> String {
    let mut s = String::from("t,x,y,z,vx,vy,vz,qw,qx,qy,qz");
    for f in FRAMES {
        for c in ["x", "y", "z", "qw", "qx", "qy", "qz"] {
            write!(s, ",{f}.{c}").unwrap();
        }
    }
    s.push('\n');
    for t in 0..d.len() {
        let (p, v, q) = (d.pos[t], d.vel[t], d.quat[t]);
        write!(
            s,
            "{},{},{},{},{},{},{},{},{},{},{}",
            d.t[t], p.x, p.y, p.z, v.x, v.y, v.z, q.w, q.i, q.j, q.k
        )
        .unwrap();
        for f in &d.frames[t] {
            write!(
                s,
                ",{},{},{},{},{},{},{}",
                f.b.x, f.b.y, f.b.z, f.q.w, f.q.i, f.q.j, f.q.k
            )
            .unwrap();
        }
        s.push('\n');
    }
    s
}

fn learn_flags() -> Vec<&'static str> {
    vec![
        "-k",
        "8",
        "--coupling",
        "independent-features",
        "--end-dwell",
        "50",
        "--reg",
        "4e-6",
        "--init-reg",
        "1e-4",
        "--max-iter",
        "60",
    ]
}

/// CSV demos of every primitive → one model set → an episode to the goal with `run --models`;
/// without one primitive the run is refused naming it; the bag of the episode is learned from.
#[test]
fn csv_demos_learned_into_a_set_run_an_episode_and_its_bag_is_a_demo_source() {
    let d = TempDir::new("learn_own_csv");
    let all = teacher().all_demos(6, 7).unwrap();
    for (prim, demos) in &all {
        let mut args: Vec<String> = Vec::new();
        for (i, demo) in demos.iter().enumerate() {
            let name = format!("{}-{i}.csv", name_of(*prim));
            d.write(&name, demo_csv(demo));
            args.push(name);
        }
        let mut full = args.clone();
        full.insert(0, "learn".into());
        full.extend(learn_flags().iter().map(|s| s.to_string()));
        full.extend(["--name".into(), name_of(*prim), "--add".into()]);
        full.extend(["-o".into(), "set.json".into()]);
        let (code, out, err) = run_tandem(&d.0, &full);
        assert!(matches!(code, Some(0) | Some(3)), "{out}\n{err}");
        assert!(out.contains("frames: base, foot, shoe"), "{out}");
        if *prim == Primitive::Release {
            // A set without `retreat`: refused with the primitive named.
            std::fs::copy(d.path("set.json"), d.path("partial.json")).unwrap();
        }
    }
    let (code, _, err) = run_tandem(&d.0, ["run", "--quiet", "--models", "partial.json"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("partial.json") && err.contains("\"retreat\"") && err.contains("insert_foot"),
        "{err}"
    );
    let before = std::fs::read(d.path("set.json")).unwrap();
    let (code, out, err) = run_tandem(
        &d.0,
        ["run", "--quiet", "--models", "set.json", "--bag", "ep.mcap"],
    );
    assert_eq!(
        code,
        Some(0),
        "the episode must end with the shoe fitted:\n{out}\n{err}"
    );
    eprintln!("run --models set.json (learned from CSV files):\n{out}");
    assert!(!err.contains("learned the motion primitives"), "{err}");
    assert_eq!(
        std::fs::read(d.path("set.json")).unwrap(),
        before,
        "a user's model set is never rewritten"
    );
    // The recorded bag: the tool in the base, foot and shoe frames from /tf.
    let (code, out, err) = run_tandem(
        &d.0,
        [
            "learn",
            "ep.mcap",
            "--frames",
            "base_link,foot,shoe",
            "--tip",
            "tool0",
            "-k",
            "4",
            "-o",
            "bag.json",
            "--max-iter",
            "20",
        ],
    );
    assert!(matches!(code, Some(0) | Some(3)), "{out}\n{err}");
    assert!(out.contains("frames: base_link, foot, shoe"), "{out}");
    let (code, _, err) = run_tandem(
        &d.0,
        [
            "learn",
            "ep.mcap",
            "--frames",
            "base_link,hand",
            "--tip",
            "tool0",
            "-k",
            "4",
        ],
    );
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("ep.mcap") && err.contains("\"hand\""), "{err}");
}

/// Four teacher demonstrations of `grasp_shoe` for training and one held out.
fn grasp_demos() -> (Vec<tandem_sim::Demo>, tandem_sim::Demo) {
    let t = teacher();
    let mut rng = <rand::rngs::SmallRng as rand::SeedableRng>::seed_from_u64(5);
    let mut demos: Vec<tandem_sim::Demo> = (0..5)
        .map(|_| {
            let scene = TeacherConfig::default().ranges.sample(&mut rng);
            t.demonstrate(Primitive::Grasp, &scene, &mut rng).unwrap()
        })
        .collect();
    let held = demos.pop().unwrap();
    (demos, held)
}

fn iso(p: Vector3<f64>, q: UnitQuaternion<f64>) -> Isometry3<f64> {
    Isometry3::from_parts(Translation3::from(p), q)
}

/// link1 hangs 0.3 m above the base, turned; tool0 is given relative to it.
fn link1() -> Isometry3<f64> {
    iso(
        Vector3::new(0.0, 0.0, 0.3),
        UnitQuaternion::from_euler_angles(0.0, 0.0, 0.7),
    )
}

/// A stamped transform parent ← child: (parent, child, pose).
type Edge = (&'static str, &'static str, Isometry3<f64>);

/// The /tf of sample k of a demo (stamped 10 s + t): base_link → link1 → tool0, base_link →
/// foot, base_link → shoe, as (parent, child, pose).
fn tf_of(demo: &tandem_sim::Demo, k: usize) -> (f64, Vec<Edge>) {
    let tool = iso(demo.pos[k], demo.quat[k]);
    let f = &demo.frames[k];
    (
        10.0 + demo.t[k],
        vec![
            ("base_link", "link1", link1()),
            ("link1", "tool0", link1().inverse() * tool),
            ("base_link", "foot", iso(f[1].b, f[1].q)),
            ("base_link", "shoe", iso(f[2].b, f[2].q)),
        ],
    )
}

/// The training demos as one TP JSON file and the held-out scene's frames, in `d`.
fn write_json_and_held(d: &TempDir, train: &[tandem_sim::Demo], held: &tandem_sim::Demo) {
    let mat = |f: &tandem_sim::FramePose| {
        (0..3)
            .map(|r| (0..3).map(|c| f.a[(r, c)]).collect::<Vec<_>>())
            .collect::<Vec<_>>()
    };
    let rows = |v: &[Vector3<f64>]| v.iter().map(|p| vec![p.x, p.y, p.z]).collect::<Vec<_>>();
    let demos: Vec<serde_json::Value> = train
        .iter()
        .map(|demo| {
            let f0 = &demo.frames[0];
            serde_json::json!({
                "x": rows(&demo.pos),
                "dx": rows(&demo.vel),
                "q": demo.quat.iter().map(|q| vec![q.w, q.i, q.j, q.k]).collect::<Vec<_>>(),
                "A": [f0.iter().map(mat).collect::<Vec<_>>()],
                "b": [f0.iter().map(|f| vec![f.b.x, f.b.y, f.b.z]).collect::<Vec<_>>()],
                "Q": [f0.iter().map(|f| vec![f.q.w, f.q.i, f.q.j, f.q.k]).collect::<Vec<_>>()],
            })
        })
        .collect();
    d.write(
        "demos.json",
        serde_json::json!({"frames": ["base_link", "foot", "shoe"], "dt": 0.01, "demos": demos})
            .to_string(),
    );
    let frames: Vec<serde_json::Value> = held.frames[0]
        .iter()
        .map(|f| {
            serde_json::json!({"A": mat(f), "b": [f.b.x, f.b.y, f.b.z], "q": [f.q.w, f.q.i, f.q.j, f.q.k]})
        })
        .collect();
    d.write(
        "held.json",
        serde_json::json!({ "frames": frames }).to_string(),
    );
}

/// Learns `out_name` from `sources` (bags: with `--tip tool0`), reproduces it for the held-out
/// frames with `--trajectory` and returns the distance of the path's end from `end`; checks the
/// frames, dt and the refusal to overwrite the trajectory.
fn learn_and_track(d: &TempDir, sources: &[String], out_name: &str, end: &Vector3<f64>) -> f64 {
    let mut a: Vec<String> = vec!["learn".into()];
    a.extend(sources.iter().cloned());
    a.extend(learn_flags().iter().map(|s| s.to_string()));
    a.extend(["--frames", "base_link,foot,shoe", "-o", out_name].map(String::from));
    if sources[0].ends_with(".mcap") {
        a.extend(["--tip".to_string(), "tool0".to_string()]);
    }
    let (code, out, err) = run_tandem(&d.0, &a);
    assert!(matches!(code, Some(0) | Some(3)), "{out}\n{err}");
    assert!(out.contains("frames: base_link, foot, shoe"), "{out}");
    assert!(out.contains("(dt 0.01 s)"), "{out}");
    let traj = format!("{out_name}.traj.csv");
    let args = [
        "reproduce",
        out_name,
        "--frames",
        "held.json",
        "--trajectory",
        &traj,
        "-o",
        "/dev/null",
        "--force",
    ];
    let (code, _, err) = run_tandem(&d.0, args);
    assert_eq!(code, Some(0), "{err}");
    let text = std::fs::read_to_string(d.path(&traj)).unwrap();
    assert!(
        text.starts_with("t,state,x,y,z,vx,vy,vz,qw,qx,qy,qz\n"),
        "{text:.80}"
    );
    let last: Vec<f64> = text
        .lines()
        .last()
        .unwrap()
        .split(',')
        .map(|v| v.parse().unwrap())
        .collect();
    // Refused without --force.
    let (code, _, err) = run_tandem(&d.0, &args[..6]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("already exists"), "{err}");
    (Vector3::new(last[2], last[3], last[4]) - end).norm()
}

/// The teacher's demos of a primitive written as rosbag2 bags (tf tree base_link → link1 →
/// tool0, base_link → foot, base_link → shoe) and as one JSON file: learned from either, the
/// tracked reproductions for a held-out scene end at the held-out demo's end point within the
/// same error.
#[test]
fn mcap_tf_demos_reproduce_as_the_same_demos_in_json() {
    use tandem_ros::bag::{BagWriter, Qos};
    use tandem_ros::msg::{Header, TFMessage, Transform, TransformStamped};
    let d = TempDir::new("learn_own_mcap");
    let (train, held) = grasp_demos();
    let mut bags = Vec::new();
    for (i, demo) in train.iter().enumerate() {
        let name = format!("demo{i}.mcap");
        let mut b = BagWriter::create(&d.path(&name), false).unwrap();
        b.declare::<TFMessage>("/tf", Qos::TF).unwrap();
        for k in 0..demo.len() {
            let (tk, trs) = tf_of(demo, k);
            let m = TFMessage {
                transforms: trs
                    .iter()
                    .map(|(parent, child, x)| TransformStamped {
                        header: Header::at(tk, parent),
                        child_frame_id: child.to_string(),
                        transform: Transform::from(x),
                    })
                    .collect(),
            };
            b.write("/tf", (tk * 1e9).round() as u64, &m).unwrap();
        }
        b.finish().unwrap();
        bags.push(name);
    }
    write_json_and_held(&d, &train, &held);
    let end = held.pos.last().unwrap();
    let errs = [
        learn_and_track(&d, &bags, "bag_model.json", end),
        learn_and_track(&d, &["demos.json".into()], "json_model.json", end),
    ];
    eprintln!("end-point errors (bag, json): {errs:?}");
    assert!(errs.iter().all(|&e| e < 0.02), "{errs:?}");
    assert!((errs[0] - errs[1]).abs() < 0.002, "{errs:?}");
}

/// The same with bags written by the independent `rosbags` Python library (rosbag2 directory,
/// MCAP storage, the Humble typestore's `tf2_msgs/msg/TFMessage`; `tests/py/tf_bag.py`).
#[test]
fn rosbags_written_tf_demos_reproduce_as_the_same_demos_in_json() {
    let Some(python) =
        tandem_testkit::python("rosbags_written_tf_demos_reproduce_as_the_same_demos_in_json")
    else {
        return;
    };
    let d = TempDir::new("learn_own_rosbags");
    let (train, held) = grasp_demos();
    let script = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/py/tf_bag.py");
    let mut bags = Vec::new();
    for (i, demo) in train.iter().enumerate() {
        let samples: Vec<serde_json::Value> = (0..demo.len())
            .map(|k| {
                let (tk, trs) = tf_of(demo, k);
                serde_json::json!({"t": tk, "transforms": trs.iter().map(|(p, c, x)| {
                    let (v, q) = (x.translation.vector, x.rotation);
                    serde_json::json!([p, c, [v.x, v.y, v.z], [q.w, q.i, q.j, q.k]])
                }).collect::<Vec<_>>()})
            })
            .collect();
        let src = d.write(
            &format!("tf{i}.json"),
            serde_json::json!({ "samples": samples }).to_string(),
        );
        let dir = d.path(&format!("demo{i}"));
        let out = std::process::Command::new(&python)
            .arg(&script)
            .arg(&src)
            .arg(&dir)
            .output()
            .expect("python runs");
        assert!(
            out.status.success(),
            "tf_bag.py: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let mcap = String::from_utf8_lossy(&out.stdout).trim().to_string();
        assert!(mcap.ends_with(".mcap"), "{mcap}");
        bags.push(mcap);
    }
    write_json_and_held(&d, &train, &held);
    let end = held.pos.last().unwrap();
    let errs = [
        learn_and_track(&d, &bags, "bag_model.json", end),
        learn_and_track(&d, &["demos.json".into()], "json_model.json", end),
    ];
    eprintln!("end-point errors (rosbags bag, json): {errs:?}");
    assert!(errs.iter().all(|&e| e < 0.02), "{errs:?}");
    assert!((errs[0] - errs[1]).abs() < 0.002, "{errs:?}");
}

/// `run --models`: a cache of the executive's format before model-file version 2 is re-learned
/// and rewritten; a model file of an unknown version and a set whose primitive cannot drive the
/// executive (a plain HSMM) are refused with the file, the primitive and what is expected.
#[test]
fn run_models_old_cache_unknown_version_and_unusable_primitive() {
    let d = TempDir::new("learn_own_models");
    d.write(
        "old.json",
        r#"{"format": 2, "hash": "0", "dt": 0.01, "models": [], "demos": {"in_foot": {}}}"#,
    );
    let (code, _, err) = run_tandem(&d.0, ["run", "--quiet", "--models", "old.json"]);
    assert_eq!(code, Some(0), "{err}");
    assert!(err.contains("learned the motion primitives"), "{err}");
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.path("old.json")).unwrap()).unwrap();
    assert_eq!(
        (v["format"].as_str(), v["version"].as_u64()),
        (Some("tandem-hsmm"), Some(2))
    );
    assert_eq!(v["provenance"]["learner"], "teacher");
    assert_eq!(v["primitives"].as_array().unwrap().len(), 5);

    d.write(
        "v3.json",
        r#"{"format": "tandem-hsmm", "version": 3, "primitives": []}"#,
    );
    let (code, _, err) = run_tandem(&d.0, ["run", "--quiet", "--models", "v3.json"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("v3.json") && err.contains("reads versions 1 and 2"),
        "{err}"
    );

    let mut csv = String::from("a,b\n");
    for t in 0..40 {
        csv += &format!("{},{}\n", t as f64 / 39.0, (t as f64 / 7.0).sin());
    }
    d.write("plain.csv", csv);
    let (code, _, err) = run_tandem(
        &d.0,
        [
            "learn",
            "plain.csv",
            "-k",
            "2",
            "--name",
            "grasp_shoe",
            "-o",
            "plain.json",
        ],
    );
    assert!(matches!(code, Some(0) | Some(3)), "{err}");
    let (code, _, err) = run_tandem(&d.0, ["run", "--quiet", "--models", "plain.json"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("plain.json") && err.contains("\"grasp_shoe\"") && err.contains("plain HSMM"),
        "{err}"
    );
}

/// The shoe package's name of a primitive role (its models' names in a model set).
fn name_of(role: Primitive) -> String {
    tandem_exec::task::TaskPackage::embedded()
        .primitive_name(role)
        .to_string()
}
