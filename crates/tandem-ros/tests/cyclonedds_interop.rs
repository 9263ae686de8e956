//! Interop with an independent DDS implementation: CycloneDDS's Python binding
//! (`tests/py/cyclonedds_peer.py`, loopback only, no multicast) plays the robot against tandem's
//! executive node. It publishes a `geometry_msgs/PoseStamped` and a `sensor_msgs/JointState` that
//! tandem receives, reads tandem's torque command, speech and status with the ROS 2 type names,
//! publishes a `std_msgs/String` on tandem's wrench topic, which tandem must report as a type
//! conflict, and a string under the `PoseStamped` type name on the shoe topic, whose samples
//! tandem must refuse without failing. Bounded: 25 s at most.

use std::io::{BufRead, BufReader};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};
use tandem_ros::config::RosConfig;
use tandem_ros::dds::{ExecTopics, RosNode};
use tandem_ros::msg::{Float64MultiArray, JointState, PoseStamped, StringMsg};

/// The Python peer; killed and reaped if the test ends before it does.
struct Peer(Child);

impl Drop for Peer {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

#[test]
fn cyclonedds_exchanges_ros2_messages_with_tandem() {
    let Some(python) = tandem_testkit::python("cyclonedds_interop") else {
        return;
    };
    let config = RosConfig {
        domain_id: tandem_testkit::dds_domain(0),
        ..RosConfig::default()
    };
    let mut node = RosNode::new("tandem_executive", &config).unwrap();
    let topics = ExecTopics::new(&mut node, &config).unwrap();

    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/py/cyclonedds_peer.py");
    let mut peer = Peer(
        Command::new(&python)
            .arg(script)
            .arg(config.domain_id.to_string())
            .arg("20")
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .unwrap(),
    );
    let stdout = peer.0.stdout.take().unwrap();
    let (tx, rx) = mpsc::channel::<String>();
    let reader = std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines().map_while(Result::ok) {
            let _ = tx.send(line);
        }
    });

    let mut part: Option<PoseStamped> = None;
    let mut joints: Option<JointState> = None;
    let mut lines: Vec<serde_json::Value> = Vec::new();
    let mut status = None;
    let mut garment = Vec::new();
    let end = Instant::now() + Duration::from_secs(25);
    while Instant::now() < end {
        if let Some(s) = topics.part_pose.take_latest() {
            part = Some(s.msg);
        }
        if let Some(s) = topics.joint_states.take_latest() {
            joints = Some(s.msg);
        }
        garment.extend(topics.garment_pose.take());
        topics
            .torque_command
            .publish(Float64MultiArray::vector("torque", vec![1.5, -2.25, 3.0]))
            .unwrap();
        topics
            .say
            .publish(StringMsg {
                data: "Please lift your foot".into(),
            })
            .unwrap();
        let st = serde_json::json!({
            "action": "approach",
            "foot": part.is_some(),
            "joints": joints.is_some(),
            "refused_shoe": topics.garment_pose.stats().rejected > 0,
        });
        topics
            .status
            .publish(StringMsg {
                data: st.to_string(),
            })
            .unwrap();
        while let Ok(l) = rx.try_recv() {
            lines.push(serde_json::from_str(&l).unwrap_or_else(|_| panic!("not JSON: {l}")));
        }
        if let Some(s) = peer.0.try_wait().unwrap() {
            status = Some(s);
            break;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    if status.is_none() {
        let _ = peer.0.kill();
        status = peer.0.wait().ok();
    }
    reader.join().unwrap();
    lines.extend(rx.try_iter().map(|l| serde_json::from_str(&l).unwrap()));
    let conflicts = node.type_conflicts();
    let find = |kind: &str| {
        lines
            .iter()
            .find(|l| l["kind"] == kind)
            .unwrap_or_else(|| panic!("CycloneDDS printed no {kind}: {lines:#?}"))
    };
    assert!(
        status.is_some_and(|s| s.success()),
        "the CycloneDDS peer failed ({status:?}): {lines:#?}"
    );
    find("done");

    // What tandem received from CycloneDDS.
    let part = part.expect("no foot pose from CycloneDDS");
    assert_eq!(part.header.frame_id, "camera");
    assert_eq!(
        (part.header.stamp.sec, part.header.stamp.nanosec),
        (12, 345_000_000)
    );
    let p = part.pose.position;
    assert_eq!((p.x, p.y, p.z), (0.1, -0.2, 0.3));
    let q = part.pose.orientation;
    assert_eq!((q.x, q.y, q.z, q.w), (0.0, 0.0, 0.6, 0.8));
    let joints = joints.expect("no joint state from CycloneDDS");
    assert_eq!(joints.name[0], "joint1");
    assert_eq!(joints.name.len(), 7);
    for i in 0..7 {
        let k = (i + 1) as f64;
        assert_eq!(joints.position[i], 0.1 * k);
        assert_eq!(joints.velocity[i], -0.01 * k);
        assert_eq!(joints.effort[i], 1.5 * k);
    }

    // What CycloneDDS received from tandem.
    let torque = find("torque");
    assert_eq!(torque["data"], serde_json::json!([1.5, -2.25, 3.0]));
    assert_eq!(torque["label"], serde_json::json!(["torque"]));
    assert_eq!(find("say")["data"], "Please lift your foot");
    let st: serde_json::Value =
        serde_json::from_str(find("status")["data"].as_str().unwrap()).unwrap();
    assert_eq!(st["action"], "approach");

    // tandem's writers as CycloneDDS discovered them: ROS 2 topic and type names.
    let type_of = |topic: &str| {
        lines
            .iter()
            .find(|l| l["kind"] == "publication" && l["topic"] == topic)
            .map(|l| l["type"].as_str().unwrap_or("").to_string())
            .unwrap_or_else(|| panic!("CycloneDDS did not discover {topic}: {lines:#?}"))
    };
    assert_eq!(
        type_of("rt/effort_controller/commands"),
        "std_msgs::msg::dds_::Float64MultiArray_"
    );
    assert_eq!(type_of("rt/tts/say"), "std_msgs::msg::dds_::String_");
    assert_eq!(type_of("rt/tandem/status"), "std_msgs::msg::dds_::String_");

    // CycloneDDS's String on tandem's wrench topic: reported, and nothing broke.
    assert!(
        conflicts.iter().any(|c| c.topic == "/wrist_ft/wrench"
            && c.ours == "geometry_msgs/msg/WrenchStamped"
            && c.theirs == "std_msgs/msg/String"
            && c.remote == "publisher"),
        "{conflicts:?}"
    );
    assert!(topics.wrench.take().is_empty());
    let w = topics.wrench.stats();
    eprintln!(
        "wrench topic: {} received, {} refused (last: {:?})",
        w.received, w.rejected, w.last_rejection
    );
    // CycloneDDS refuses to match a reader of another type name, so nothing came.
    assert_eq!(w.received, 0);
    // Its fake PoseStamped (a string under the PoseStamped name) does match: every sample of it
    // is refused as undecodable, none handed out.
    garment.extend(topics.garment_pose.take());
    let s = topics.garment_pose.stats();
    eprintln!(
        "shoe topic: {} received, {} refused (last: {:?})",
        s.received, s.rejected, s.last_rejection
    );
    assert!(garment.is_empty() && s.received == 0, "{garment:?}");
    assert!(s.rejected > 0);
    let why = s.last_rejection.unwrap().to_string();
    assert!(
        why.contains("/perception/shoe_pose") && why.contains("geometry_msgs/msg/PoseStamped"),
        "{why}"
    );
    // Everything CycloneDDS advertised to tandem is on loopback.
    for l in node.peer_locators() {
        assert!(l.ip().is_loopback(), "{l}");
    }
}
