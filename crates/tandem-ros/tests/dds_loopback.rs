//! The DDS transport between two tandem nodes over loopback: typed round trips, the sensor and
//! reliable profiles, the topic bundles at 1 kHz, a topic with the wrong type, bad names, what
//! the participants advertise and join, and clean shutdown. Every wait is bounded.

use std::time::{Duration, Instant};
use tandem_ros::config::RosConfig;
use tandem_ros::dds::{DdsError, ExecTopics, Qos, RobotTopics, RosNode};
use tandem_ros::msg::{Float64MultiArray, Header, JointState, StringMsg};
use tandem_testkit::dds_domain;

const WAIT: Duration = Duration::from_secs(15);

fn joint_state(t: f64, q: f64) -> JointState {
    JointState {
        header: Header::at(t, "base_link"),
        name: vec!["j1".into(), "j2".into()],
        position: vec![q, -q],
        velocity: vec![0.5, 0.25],
        effort: vec![1.0, 2.0],
    }
}

#[test]
fn a_joint_state_and_a_string_cross_between_two_nodes() {
    let domain = dds_domain(0);
    let mut a = RosNode::with_domain("tandem_test_pub", domain).unwrap();
    let mut b = RosNode::with_domain("tandem_test_sub", domain).unwrap();
    let js_pub = a
        .publisher::<JointState>("/joint_states", Qos::SensorData)
        .unwrap();
    let say_pub = a.publisher::<StringMsg>("/tts/say", Qos::Reliable).unwrap();
    let js_sub = b
        .subscription::<JointState>("/joint_states", Qos::SensorData)
        .unwrap();
    let say_sub = b
        .subscription::<StringMsg>("/tts/say", Qos::Reliable)
        .unwrap();
    assert!(a.wait_for_subscriptions::<JointState>("/joint_states", 1, WAIT));
    assert!(a.wait_for_subscriptions::<StringMsg>("/tts/say", 1, WAIT));
    assert!(b.wait_for_publishers::<JointState>("/joint_states", 1, WAIT));

    // Best effort: publish until one arrives (discovery may still be settling on the writer).
    let end = Instant::now() + WAIT;
    let got = loop {
        js_pub.publish(joint_state(1.25, 0.75)).unwrap();
        if let Some(s) = js_sub.recv_timeout(Duration::from_millis(100)) {
            break s;
        }
        assert!(Instant::now() < end, "no joint state within {WAIT:?}");
    };
    assert_eq!(got.msg, joint_state(1.25, 0.75));
    assert!(got.source_time_ns.is_some_and(|t| t > 0));

    // Reliable: every sample arrives, in order.
    std::thread::sleep(Duration::from_millis(200));
    for i in 0..5 {
        say_pub
            .publish(StringMsg {
                data: format!("hello {i}"),
            })
            .unwrap();
    }
    let mut heard = Vec::new();
    let end = Instant::now() + WAIT;
    while heard.len() < 5 && Instant::now() < end {
        heard.extend(say_sub.take().into_iter().map(|s| s.msg.data));
        if heard.len() < 5
            && let Some(s) = say_sub.recv_timeout(Duration::from_millis(200))
        {
            heard.push(s.msg.data);
        }
    }
    assert_eq!(
        heard,
        (0..5).map(|i| format!("hello {i}")).collect::<Vec<_>>()
    );
    assert_eq!(say_sub.stats().rejected, 0);
    assert!(a.type_conflicts().is_empty() && b.type_conflicts().is_empty());
    a.shutdown();
    b.shutdown();
}

#[test]
fn a_publisher_of_another_type_is_reported_and_its_samples_refused() {
    let domain = dds_domain(1);
    let mut a = RosNode::with_domain("tandem_test_wrong", domain).unwrap();
    let mut b = RosNode::with_domain("tandem_test_right", domain).unwrap();
    let wrong = a
        .publisher::<StringMsg>("/joint_states", Qos::SensorData)
        .unwrap();
    let sub = b
        .subscription::<JointState>("/joint_states", Qos::SensorData)
        .unwrap();
    let end = Instant::now() + WAIT;
    let conflicts = loop {
        let c = b.type_conflicts();
        if !c.is_empty() {
            break c;
        }
        assert!(
            Instant::now() < end,
            "no type conflict seen within {WAIT:?}"
        );
        std::thread::sleep(Duration::from_millis(20));
    };
    assert_eq!(conflicts[0].topic, "/joint_states");
    assert_eq!(conflicts[0].ours, "sensor_msgs/msg/JointState");
    assert_eq!(conflicts[0].theirs, "std_msgs/msg/String");
    assert_eq!(conflicts[0].remote, "publisher");
    let e = b.check_types().unwrap_err().to_string();
    assert!(
        e.contains("/joint_states") && e.contains("std_msgs/msg/String"),
        "{e}"
    );
    // The other side sees our subscription as the conflict.
    let end = Instant::now() + WAIT;
    while a.type_conflicts().is_empty() {
        assert!(Instant::now() < end);
        std::thread::sleep(Duration::from_millis(20));
    }
    assert_eq!(a.type_conflicts()[0].remote, "subscription");

    // RustDDS matches by topic name, so the String samples do reach the JointState reader:
    // refused and counted, never a panic, never a sample.
    let end = Instant::now() + WAIT;
    while sub.stats().rejected == 0 {
        wrong.publish(StringMsg { data: "x".into() }).unwrap();
        assert!(sub.recv_timeout(Duration::from_millis(50)).is_none());
        assert!(sub.take().is_empty());
        assert!(Instant::now() < end, "the wrong-type samples never arrived");
    }
    let stats = sub.stats();
    assert_eq!(stats.received, 0);
    let why = stats.last_rejection.unwrap();
    assert!(matches!(why, DdsError::Decode { .. }), "{why:?}");
    let why = why.to_string();
    assert!(
        why.contains("/joint_states") && why.contains("sensor_msgs/msg/JointState"),
        "{why}"
    );
}

#[test]
fn the_topic_bundles_carry_a_1khz_command_stream_without_blocking() {
    let mut config = RosConfig {
        domain_id: dds_domain(2),
        ..RosConfig::default()
    };
    config.topics.say = "/robot/say".into();
    let mut robot_node = RosNode::new("tandem_test_robot", &config).unwrap();
    let mut exec_node = RosNode::new("tandem_test_exec", &config).unwrap();
    let robot = RobotTopics::new(&mut robot_node, &config).unwrap();
    let exec = ExecTopics::new(&mut exec_node, &config).unwrap();
    let t = &config.topics;
    assert!(exec_node.wait_for_subscriptions::<Float64MultiArray>(&t.torque_command, 1, WAIT));
    assert!(robot_node.wait_for_subscriptions::<JointState>(&t.joint_states, 1, WAIT));
    assert!(exec_node.wait_for_subscriptions::<StringMsg>("/robot/say", 1, WAIT));
    std::thread::sleep(Duration::from_millis(200));

    // 1000 commands at 1 kHz (reliable, keep last 10): none refused, all delivered in order.
    let n = 1000;
    let start = Instant::now();
    let mut got = Vec::new();
    let mut would_block = 0;
    let mut worst_publish = Duration::ZERO;
    let mut states = Vec::new();
    for i in 0..n {
        let t0 = Instant::now();
        match exec
            .torque_command
            .publish(Float64MultiArray::vector("torque", vec![i as f64, 0.5]))
        {
            Ok(()) => {}
            Err(DdsError::WouldBlock { .. }) => would_block += 1,
            Err(e) => panic!("{e}"),
        }
        worst_publish = worst_publish.max(t0.elapsed());
        robot
            .joint_states
            .publish(joint_state(i as f64 * 1e-3, 0.1))
            .unwrap();
        got.extend(
            robot
                .torque_command
                .take()
                .into_iter()
                .map(|s| s.msg.data[0]),
        );
        states.extend(
            exec.joint_states
                .take()
                .into_iter()
                .map(|s| s.msg.header.stamp),
        );
        let next = start + Duration::from_micros(1000 * (i as u64 + 1));
        if let Some(d) = next.checked_duration_since(Instant::now()) {
            std::thread::sleep(d);
        }
    }
    let end = Instant::now() + Duration::from_secs(5);
    while got.len() < n - would_block && Instant::now() < end {
        if let Some(s) = robot
            .torque_command
            .recv_timeout(Duration::from_millis(100))
        {
            got.push(s.msg.data[0]);
        }
    }
    eprintln!(
        "1 kHz reliable command stream: {} of {n} delivered, {would_block} refused, \
         slowest publish {worst_publish:?}",
        got.len()
    );
    assert_eq!(would_block, 0, "the reliable window filled at 1 kHz");
    assert_eq!(got, (0..n).map(|i| i as f64).collect::<Vec<_>>());
    assert!(
        worst_publish < Duration::from_millis(20),
        "{worst_publish:?}"
    );
    // Best-effort joint states: (on loopback) nearly all arrive, in order.
    states.extend(
        exec.joint_states
            .take()
            .into_iter()
            .map(|s| s.msg.header.stamp),
    );
    eprintln!(
        "1 kHz best-effort joint states: {} of {n} delivered",
        states.len()
    );
    assert!(states.len() > n / 2, "{} of {n}", states.len());
    assert!(states.windows(2).all(|w| w[0].nanos() < w[1].nanos()));
    assert_eq!(exec.joint_states.stats().received, states.len() as u64);
}

#[test]
fn bad_names_are_refused_with_what_is_expected() {
    let e = RosNode::with_domain("9lives", dds_domain(3))
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("9lives"), "{e}");
    let e = RosNode::with_domain("tandem", 300)
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("300"), "{e}");
    let mut n = RosNode::with_domain("tandem_test_names", dds_domain(3)).unwrap();
    let e = n
        .publisher::<StringMsg>("relative/name", Qos::Reliable)
        .err()
        .unwrap();
    assert!(matches!(e, DdsError::TopicName { .. }), "{e}");
    assert!(e.to_string().contains("relative/name"));
    let e = n
        .subscription::<StringMsg>("/double__underscore", Qos::Reliable)
        .err()
        .unwrap();
    assert!(e.to_string().contains("/double__underscore"), "{e}");
}

/// Threads of this process whose name starts with `prefix` (Linux truncates names to 15 bytes).
fn threads_named(prefix: &str) -> usize {
    std::fs::read_dir("/proc/self/task")
        .map(|d| {
            d.filter_map(|e| e.ok())
                .filter_map(|e| std::fs::read_to_string(e.path().join("comm")).ok())
                .filter(|c| c.trim_end().starts_with(prefix))
                .count()
        })
        .unwrap_or(0)
}

#[test]
fn shutdown_joins_the_spinner_and_only_loopback_is_advertised() {
    let domain = dds_domain(4);
    let mut a = RosNode::with_domain("zz_a", domain).unwrap();
    let mut b = RosNode::with_domain("zz_b", domain).unwrap();
    let _p = a
        .publisher::<StringMsg>("/tandem/status", Qos::Reliable)
        .unwrap();
    let _s = b
        .subscription::<StringMsg>("/tandem/status", Qos::Reliable)
        .unwrap();
    assert!(a.wait_for_subscriptions::<StringMsg>("/tandem/status", 1, WAIT));
    assert!(b.wait_for_publishers::<StringMsg>("/tandem/status", 1, WAIT));

    // What each side may send to: 127.0.0.1 unicast only, no multicast locator.
    for n in [&a, &b] {
        let locators = n.peer_locators();
        assert!(!locators.is_empty());
        for l in &locators {
            assert!(l.ip().is_loopback() && !l.ip().is_multicast(), "{l}");
        }
    }
    // No membership of the SPDP multicast group 239.255.0.1 on any interface but lo.
    if let Ok(igmp) = std::fs::read_to_string("/proc/net/igmp") {
        let mut device = String::new();
        for line in igmp.lines().skip(1) {
            if !line.starts_with('\t') {
                device = line.split_whitespace().nth(1).unwrap_or("").to_string();
            } else if line.trim_start().starts_with("0100FFEF") {
                assert_eq!(device, "lo", "239.255.0.1 joined on {device}:\n{igmp}");
            }
        }
    }

    assert_eq!(threads_named("spin zz_"), 2);
    let t0 = Instant::now();
    a.shutdown();
    drop(b);
    assert!(t0.elapsed() < Duration::from_secs(5));
    assert_eq!(threads_named("spin zz_"), 0);
}
