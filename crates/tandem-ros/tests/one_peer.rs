//! One robot per executive: a second robot node on the executive's domain is a link error, not
//! a stream mixed into the first one's (found when a test's robot node met a running episode's
//! executive on a shared domain: 899 safety violations before the gripper gave up).

use std::time::{Duration, Instant};
use tandem_ros::config::RosConfig;
use tandem_ros::dds_link::{DdsExecLink, DdsRobotLink};
use tandem_ros::link::{ExecLink, LinkError, RobotLink, ToExec};
use tandem_ros::msg::{Header, JointState};

fn joint_state(t: f64) -> ToExec {
    ToExec::JointState(JointState {
        header: Header::at(t, "base_link"),
        name: vec!["joint1".into()],
        position: vec![0.1],
        velocity: vec![0.0],
        effort: vec![0.0],
    })
}

#[test]
fn a_second_robot_on_the_executives_domain_is_refused() {
    let cfg = RosConfig {
        domain_id: tandem_testkit::dds_domain(0),
        ..RosConfig::default()
    };
    let mut exec = DdsExecLink::new("tandem_test_exec", &cfg).unwrap();
    let mut one = DdsRobotLink::new("tandem_test_robot_a", &cfg).unwrap();
    // With one robot: joint states arrive and nothing is refused.
    let t0 = Instant::now();
    let mut got = 0;
    while t0.elapsed() < Duration::from_secs(10) && got < 5 {
        one.send(joint_state(t0.elapsed().as_secs_f64())).unwrap();
        if let Ok(Some(ToExec::JointState(_))) = exec.recv(Duration::from_millis(20)) {
            got += 1;
        }
    }
    assert_eq!(got, 5, "one robot's joint states reach the executive");
    // A second robot appears: within discovery's time the executive's link refuses.
    let mut two = DdsRobotLink::new("tandem_test_robot_b", &cfg).unwrap();
    let t1 = Instant::now();
    let err = loop {
        assert!(
            t1.elapsed() < Duration::from_secs(15),
            "a second publisher on /joint_states went unnoticed for 15 s"
        );
        let t = t1.elapsed().as_secs_f64();
        one.send(joint_state(t)).unwrap();
        two.send(joint_state(t)).unwrap();
        if let Err(e) = exec.recv(Duration::from_millis(20)) {
            break e;
        }
    };
    match err {
        LinkError::Transport(m) => {
            assert!(m.contains("2 publishers on /joint_states"), "{m}");
            assert!(m.contains("--domain"), "{m}");
        }
        e => panic!("expected a transport error, got {e:?}"),
    }
}
