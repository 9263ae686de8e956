//! Interop with an independent reader: a second of the simulated world, recorded by
//! `EpisodeRecorder`, read back by the `rosbags` Python library (`tests/py/read_bag.py`), which
//! builds its types from the definitions in the bag; what it decodes must be what was written.
//! Skipped visibly without `TANDEM_PYTHON` (`.ci/run` makes the venv), fails under CI without it.

use nalgebra::Isometry3;
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command as Process;
use tandem_control::PoseTarget;
use tandem_ros::config::RosConfig;
use tandem_ros::msg::Time;
use tandem_ros::record::{EpisodeRecorder, RecorderOptions, Status, lqt_reference};
use tandem_sim::{
    Command, Faults, GripperCommand, Observation, UserParams, UserProfile, World, WorldConfig,
};

fn scratch(test: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("tandem-ros-{}-{test}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn read_with_rosbags(python: &Path, bag: &Path) -> Value {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/py/read_bag.py");
    let out = Process::new(python)
        .arg(&script)
        .arg(bag)
        .output()
        .expect("run python");
    assert!(
        out.status.success(),
        "read_bag.py failed on {}:\n{}",
        bag.display(),
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("read_bag.py prints JSON")
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-12 * (1.0 + a.abs().max(b.abs()))
}

fn floats(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

/// Runs the world for `ticks` ms under a hold command (closing the gripper from 0.6 s), recording
/// every tick, and returns the observations.
fn drive(rec: &mut EpisodeRecorder, ticks: usize) -> Vec<Observation> {
    let mut world = World::new(
        WorldConfig::default(),
        UserProfile::default(),
        UserParams::calm(),
        Faults::default(),
        7,
    )
    .unwrap();
    let mut seen = Vec::with_capacity(ticks);
    for k in 0..ticks {
        let g = if k >= 600 {
            GripperCommand::Close
        } else {
            GripperCommand::Keep
        };
        world.step(&Command::hold().with_gripper(g));
        let obs = world.observe();
        rec.tick(&obs, &obs.tau_measured, g).unwrap();
        seen.push(obs);
    }
    seen
}

fn robot() -> tandem_control::Robot {
    World::new(
        WorldConfig::default(),
        UserProfile::default(),
        UserParams::calm(),
        Faults::default(),
        7,
    )
    .unwrap()
    .robot()
    .clone()
}

#[test]
fn rosbags_reads_what_tandem_wrote() {
    let Some(python) = tandem_testkit::python("rosbags_reads_what_tandem_wrote") else {
        return;
    };
    let dir = scratch("interop");
    let bag = dir.join("episode.mcap");
    let cfg = RosConfig::default();
    let robot = robot();
    let opts = RecorderOptions::from_config(&cfg);
    let mut rec = EpisodeRecorder::create(&bag, false, &cfg, &robot, &opts).unwrap();
    let seen = drive(&mut rec, 1000);
    rec.say(0.2, "I will put your shoe on now.").unwrap();
    rec.heard(0.4, "ok").unwrap();
    let status = Status {
        t: 0.3,
        state: "running".into(),
        action: Some("grasp_shoe".into()),
        plan: vec!["grasp_shoe".into(), "insert_foot".into()],
        replans: 2,
        ..Status::default()
    };
    rec.status(0.3, &status).unwrap();
    let targets: Vec<PoseTarget> = (0..4)
        .map(|i| {
            let p = Isometry3::translation(0.4, 0.0, 0.3 + 0.01 * i as f64);
            PoseTarget::at_pose(&p, 1e4, 1e3)
        })
        .collect();
    let reference = lqt_reference(&targets, &[0, 0, 1, 1, 2, 3, 3]);
    rec.primitive(0.5, &targets, &reference, 0.01).unwrap();
    let summary = rec.finish().unwrap();

    let got = read_with_rosbags(&python, &bag);
    let topics = got["topics"].as_object().unwrap();
    for (topic, ty) in [
        ("/joint_states", "sensor_msgs/msg/JointState"),
        ("/wrist_ft/wrench", "geometry_msgs/msg/WrenchStamped"),
        ("/perception/foot_pose", "geometry_msgs/msg/PoseStamped"),
        ("/tf", "tf2_msgs/msg/TFMessage"),
        (
            "/effort_controller/commands",
            "std_msgs/msg/Float64MultiArray",
        ),
        ("/tts/say", "std_msgs/msg/String"),
        ("/tandem/status", "std_msgs/msg/String"),
        (
            "/tandem/hsmm_gaussians",
            "visualization_msgs/msg/MarkerArray",
        ),
        ("/tandem/lqt_reference", "nav_msgs/msg/Path"),
    ] {
        assert_eq!(topics[topic][0], ty, "{topic}");
    }
    for (name, ty, n) in &summary.topics {
        assert_eq!(topics[name][0].as_str(), Some(ty.as_str()), "{name}");
        assert_eq!(topics[name][1].as_u64(), Some(*n), "{name}");
    }
    assert_eq!(got["message_count"].as_u64(), Some(summary.message_count));
    assert!(
        got["qos"]["/joint_states"][0]
            .as_str()
            .unwrap()
            .contains("BEST_EFFORT")
    );
    assert!(
        got["qos"]["/tandem/status"][0]
            .as_str()
            .unwrap()
            .contains("RELIABLE")
    );

    // Joint states: 100 Hz over one second, each the observation of its tick.
    let joints = got["joints"].as_array().unwrap();
    assert_eq!(joints.len(), 100);
    let names: Vec<&str> = robot.chain.joint_names();
    for js in joints {
        let t = js["t"].as_u64().unwrap();
        let obs = seen
            .iter()
            .find(|o| Time::from_secs(o.t).nanos() == t)
            .expect("a joint state at a tick's time");
        assert_eq!(js["stamp"].as_u64(), Some(t));
        let q = floats(&js["position"]);
        assert_eq!(q.len(), 7);
        for (i, (a, b)) in q.iter().zip(obs.arm.q.iter()).enumerate() {
            assert!(close(*a, *b), "q[{i}] at {t}");
        }
        let e = floats(&js["effort"]);
        assert!(close(e[3], obs.tau_measured[3]));
        let n: Vec<&str> = js["name"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_str().unwrap())
            .collect();
        assert_eq!(n, names);
    }

    // The foot: one pose per camera measurement, stamped at its capture.
    let mut stamps: Vec<f64> = seen
        .iter()
        .filter_map(|o| o.part)
        .map(|m| m.stamp)
        .collect();
    stamps.dedup();
    let part = got["foot"].as_array().unwrap();
    assert_eq!(part.len(), stamps.len());
    assert!(part.len() >= 50, "a 100 Hz camera over a second");
    for f in part {
        let st = f["stamp"].as_u64().unwrap();
        let m = seen
            .iter()
            .filter_map(|o| o.part)
            .find(|m| Time::from_secs(m.stamp).nanos() == st)
            .expect("a measurement with this stamp");
        assert_eq!(f["frame"], "base_link");
        let p = floats(&f["p"]);
        for (a, b) in p.iter().zip(m.pose.translation.vector.iter()) {
            assert!(close(*a, *b));
        }
        let q = floats(&f["q"]);
        assert!(close(q[3], m.pose.rotation.quaternion().w));
        assert!(
            f["t"].as_u64().unwrap() >= st,
            "logged when it arrived, after capture"
        );
    }

    assert_eq!(got["say"][0][1], "I will put your shoe on now.");
    assert_eq!(got["say"][0][0].as_u64(), Some(200_000_000));
    assert_eq!(got["heard"][0][1], "ok");
    let st = &got["status"][0][1];
    assert_eq!(st["action"], "grasp_shoe");
    assert_eq!(st["plan"][1], "insert_foot");
    assert_eq!(st["replans"], 2);

    let tf: Vec<&str> = got["tf"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_str().unwrap())
        .collect();
    for edge in [
        "base_link>link1",
        "link3>link4",
        "link6>link7",
        "link7>tool0",
        "base_link>foot",
        "base_link>shoe",
    ] {
        assert!(tf.contains(&edge), "{edge} not in {tf:?}");
    }

    // DELETEALL, then four spheres of 2-sigma diameter 4 cm (sigma 1 cm).
    let m = got["markers"][0].as_array().unwrap();
    assert_eq!(m.len(), 5);
    assert_eq!(m[0][0], 3);
    for s in &m[1..] {
        assert_eq!((s[0].as_i64(), s[1].as_i64()), (Some(0), Some(2)));
        for d in floats(&Value::Array(s.as_array().unwrap()[2..].to_vec())) {
            assert!(close(d, 0.04), "{d}");
        }
    }
    assert_eq!(got["path"][0], 7);
    assert_eq!(got["wrench"][0][0], "tool0");
    assert_eq!(floats(&got["torque"][0]).len(), 7);
    let g = &got["gripper"][0];
    assert_eq!(g[0][0], "gripper");
    assert!(floats(&g[1])[0] < 1.0, "closing from 0.6 s");
}

#[test]
fn rosbags_reads_a_bag_whose_writer_was_dropped() {
    let Some(python) = tandem_testkit::python("rosbags_reads_a_bag_whose_writer_was_dropped")
    else {
        return;
    };
    let dir = scratch("dropped");
    let bag = dir.join("dropped.mcap");
    let cfg = RosConfig::default();
    let robot = robot();
    let written = {
        let mut rec = EpisodeRecorder::create(
            &bag,
            false,
            &cfg,
            &robot,
            &RecorderOptions::from_config(&cfg),
        )
        .unwrap();
        drive(&mut rec, 200);
        rec.say(0.1, "stopping").unwrap();
        rec.bag().message_count()
        // Dropped here without finish, as an early return would.
    };
    let got = read_with_rosbags(&python, &bag);
    assert_eq!(got["message_count"].as_u64(), Some(written));
    assert_eq!(got["say"][0][1], "stopping");
    assert_eq!(got["joints"].as_array().unwrap().len(), 20);
}
