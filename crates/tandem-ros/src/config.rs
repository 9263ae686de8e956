//! The ROS 2 side's configuration: topic names, frame names, rates, QoS, watchdog and command
//! limits, read from a TOML file whose every key has a documented default ([`RosConfig::default`];
//! `tandem ros config` prints them). Unknown keys are refused, so a misspelt topic is an error
//! with its line and column, never a silently unused setting.

use serde::{Deserialize, Serialize};
use std::path::Path;

/// Everything the ROS 2 nodes (and the bag recorder) are configured by.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RosConfig {
    /// The DDS domain (ROS_DOMAIN_ID), 0..=232.
    pub domain_id: u16,
    /// Topic names.
    pub topics: Topics,
    /// Frame names (`header.frame_id`, tf children).
    pub frames: Frames,
    /// Publication rates of the robot (simulation) node.
    pub rates: Rates,
    /// The executive's watchdog: how long a silent sensor may stay silent.
    pub watchdog: Watchdog,
    /// Limits the executive's node enforces on every command before it is sent.
    pub limits: Limits,
}

/// Topic names (absolute ROS 2 names) and their types.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Topics {
    /// `sensor_msgs/JointState`, robot → executive, sensor-data QoS: encoders and joint torques.
    pub joint_states: String,
    /// `geometry_msgs/WrenchStamped`, robot → executive, sensor-data QoS: the wrist F/T sensor.
    pub wrench: String,
    /// `geometry_msgs/PoseStamped`, perception → executive, sensor-data QoS: the tracked foot.
    pub part_pose: String,
    /// `geometry_msgs/PoseStamped`, perception → executive, sensor-data QoS: the shoe.
    pub garment_pose: String,
    /// `sensor_msgs/JointState`, robot → executive: the gripper (names `gripper`, `holding`,
    /// `slipping`; `position`: opening 1 open / 0 closed / 0.5 moving, then the two flags 0/1;
    /// `velocity[0]`: +1 opening, −1 closing; see [`crate::bridge::gripper_message`]).
    pub gripper_state: String,
    /// `tf2_msgs/TFMessage`: the arm's links, the foot and the shoe.
    pub tf: String,
    /// `std_msgs/Float64MultiArray`, executive → robot: joint torques (N m), in the order of
    /// `joint_states` (what ros2_control's forward command controllers take).
    pub torque_command: String,
    /// `std_msgs/String`, executive → robot: `open` or `close`.
    pub gripper_command: String,
    /// `std_msgs/String`, executive → text-to-speech: what the robot says.
    pub say: String,
    /// `std_msgs/String`, speech recognizer → executive: what the user said.
    pub heard: String,
    /// `std_msgs/String` (one JSON object), executive → anyone: the current action, plan and
    /// replans.
    pub status: String,
    /// `visualization_msgs/MarkerArray`: the primitive's HSMM product Gaussians as ellipsoids.
    pub markers: String,
    /// `nav_msgs/Path`: the LQT reference of the running primitive.
    pub reference: String,
}

impl Default for Topics {
    fn default() -> Self {
        Topics {
            joint_states: "/joint_states".into(),
            wrench: "/wrist_ft/wrench".into(),
            part_pose: "/perception/foot_pose".into(),
            garment_pose: "/perception/shoe_pose".into(),
            gripper_state: "/gripper/state".into(),
            tf: "/tf".into(),
            torque_command: "/effort_controller/commands".into(),
            gripper_command: "/gripper/command".into(),
            say: "/tts/say".into(),
            heard: "/speech/heard".into(),
            status: "/tandem/status".into(),
            markers: "/tandem/hsmm_gaussians".into(),
            reference: "/tandem/lqt_reference".into(),
        }
    }
}

/// Frame names.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Frames {
    /// The robot's base (world) frame, parent of everything on `/tf`.
    pub base: String,
    /// The tool (end-effector) frame; the wrist wrench is expressed in it.
    pub tool: String,
    /// The tracked foot (toe-tip frame).
    pub part: String,
    /// The shoe.
    pub garment: String,
    /// Prefix of the arm's link frames on `/tf` (`link1`, `link2`, ...).
    pub link_prefix: String,
}

impl Default for Frames {
    fn default() -> Self {
        Frames {
            base: "base_link".into(),
            tool: "tool0".into(),
            part: "foot".into(),
            garment: "shoe".into(),
            link_prefix: "link".into(),
        }
    }
}

/// Publication rates, Hz.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Rates {
    /// Joint states, wrench and gripper state (the control rate).
    pub joint_states: f64,
    /// The camera (foot and shoe poses).
    pub camera: f64,
    /// `/tf`.
    pub tf: f64,
    /// The executive's status.
    pub status: f64,
}

impl Default for Rates {
    fn default() -> Self {
        Rates {
            joint_states: 1000.0,
            camera: 30.0,
            tf: 50.0,
            status: 10.0,
        }
    }
}

/// The executive's watchdog, milliseconds.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Watchdog {
    /// No joint state for this long: hold still with damping, log, stop the episode.
    pub joint_states_ms: f64,
    /// No wrench for this long: the same.
    pub wrench_ms: f64,
    /// Until the first joint state arrives, wait at most this long before giving up.
    pub startup_ms: f64,
}

impl Default for Watchdog {
    fn default() -> Self {
        Watchdog {
            joint_states_ms: 50.0,
            wrench_ms: 100.0,
            startup_ms: 10_000.0,
        }
    }
}

/// Command limits, enforced before anything is sent.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Limits {
    /// Fraction of each joint's torque limit (from the robot's model) a command may reach, 0..1.
    pub torque_fraction: f64,
    /// Largest change of a joint torque from one command to the next, N m.
    pub max_torque_step: f64,
    /// The speed guard: the control thread brakes the arm (in place of the executive's torques)
    /// when the end effector, from the joint state on the nominal model, moves faster than this
    /// near the perceived foot, m/s. The default (0.38) sits between the executive's monitor
    /// trip (0.36 m/s) and the safety bound (0.40 m/s).
    pub guard_speed: f64,
    /// The speed guard's distance: `guard_speed` applies within this distance of the perceived
    /// foot (as the body measures it), metres; 0 leaves only the guard's bound anywhere
    /// (`exec_node::GUARD_FAR_SPEED`).
    pub guard_distance: f64,
}

impl Default for Limits {
    fn default() -> Self {
        Limits {
            torque_fraction: 1.0,
            max_torque_step: 40.0,
            guard_speed: 0.38,
            guard_distance: 0.25,
        }
    }
}

/// One line of documentation per key, for [`RosConfig::default_toml`].
const KEY_DOCS: &[(&str, &str)] = &[
    (
        "domain_id",
        "DDS domain (ROS_DOMAIN_ID), 0..=232; discovery is unicast on 127.0.0.1",
    ),
    (
        "topics.joint_states",
        "sensor_msgs/JointState, robot -> executive, sensor-data QoS: encoders, velocities, joint torques",
    ),
    (
        "topics.wrench",
        "geometry_msgs/WrenchStamped, robot -> executive, sensor-data QoS: wrist F/T sensor, tool frame",
    ),
    (
        "topics.part_pose",
        "geometry_msgs/PoseStamped, perception -> executive, sensor-data QoS: the tracked foot (stamp = capture)",
    ),
    (
        "topics.garment_pose",
        "geometry_msgs/PoseStamped, perception -> executive, sensor-data QoS: the shoe (stamp = capture)",
    ),
    (
        "topics.gripper_state",
        "sensor_msgs/JointState, robot -> executive: names [gripper, holding, slipping]",
    ),
    (
        "topics.tf",
        "tf2_msgs/TFMessage: base -> links -> tool, base -> foot, base -> shoe",
    ),
    (
        "topics.torque_command",
        "std_msgs/Float64MultiArray, executive -> robot at 1 kHz: joint torques, N m, joint_states order",
    ),
    (
        "topics.gripper_command",
        "std_msgs/String, executive -> robot: open | close",
    ),
    (
        "topics.say",
        "std_msgs/String, executive -> text-to-speech: what the robot says",
    ),
    (
        "topics.heard",
        "std_msgs/String, speech recognizer -> executive: what the user said",
    ),
    (
        "topics.status",
        "std_msgs/String, one JSON object: action, primitives, plan, replans, state",
    ),
    (
        "topics.markers",
        "visualization_msgs/MarkerArray: the running primitive's HSMM product Gaussians (2-sigma ellipsoids)",
    ),
    (
        "topics.reference",
        "nav_msgs/Path: the running primitive's LQT reference",
    ),
    (
        "frames.base",
        "the robot's base frame, parent of everything on /tf",
    ),
    (
        "frames.tool",
        "the end-effector frame; the wrench is expressed in it",
    ),
    ("frames.part", "the tracked body part (the foot)"),
    ("frames.garment", "the garment (the shoe)"),
    (
        "frames.link_prefix",
        "prefix of the arm's link frames (link1, link2, ...)",
    ),
    (
        "rates.joint_states",
        "Hz: joint states, wrench and gripper state (the control rate)",
    ),
    (
        "rates.camera",
        "Hz: foot and shoe poses (the simulated camera's capture rate)",
    ),
    ("rates.tf", "Hz: /tf"),
    ("rates.status", "Hz: the status when nothing changes"),
    (
        "watchdog.joint_states_ms",
        "no joint state for this long: hold with damping, log, stop the episode",
    ),
    ("watchdog.wrench_ms", "no wrench for this long: the same"),
    (
        "watchdog.startup_ms",
        "wait at most this long for the first joint state",
    ),
    (
        "limits.torque_fraction",
        "fraction (0..1] of each joint's URDF effort limit a command may reach",
    ),
    (
        "limits.max_torque_step",
        "largest change of a joint torque between two commands, N m",
    ),
    (
        "limits.guard_speed",
        "the control thread brakes when the end effector moves faster than this near the foot, m/s",
    ),
    (
        "limits.guard_distance",
        "the guard speed applies within this distance of the perceived foot, m (0: nowhere)",
    ),
];

/// Errors reading a configuration.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The error.
        source: std::io::Error,
    },
    /// The TOML is malformed or has a wrong key or type (the message gives line and column).
    #[error("{path}: {message}")]
    Parse {
        /// The file.
        path: String,
        /// What `toml` said, with the line, the column and a caret.
        message: String,
    },
    /// A value is out of its range.
    #[error("{path}: {key}: {message}")]
    Invalid {
        /// The file.
        path: String,
        /// The dotted key.
        key: String,
        /// What is expected.
        message: String,
    },
}

impl RosConfig {
    /// Reads and checks a configuration file.
    pub fn read(path: &Path) -> Result<RosConfig, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Io {
            path: path.display().to_string(),
            source,
        })?;
        RosConfig::parse(&text, &path.display().to_string())
    }

    /// Parses and checks configuration text; `origin` names it in errors.
    pub fn parse(text: &str, origin: &str) -> Result<RosConfig, ConfigError> {
        let text = text.strip_prefix('\u{feff}').unwrap_or(text);
        let cfg: RosConfig = toml::from_str(text).map_err(|e| ConfigError::Parse {
            path: origin.to_string(),
            message: e.to_string().trim_end().to_string(),
        })?;
        cfg.check().map_err(|(key, message)| ConfigError::Invalid {
            path: origin.to_string(),
            key,
            message,
        })?;
        Ok(cfg)
    }

    /// The defaults as TOML text with a comment on every key (what `tandem ros config` prints).
    pub fn default_toml() -> String {
        let text = toml::to_string(&RosConfig::default()).unwrap_or_default();
        let mut out = String::from(
            "# tandem's ROS 2 configuration (`tandem ros config` prints these defaults).\n\
             # Every key is optional; unknown keys are refused.\n",
        );
        let mut section = String::new();
        for line in text.lines() {
            if let Some(name) = line.strip_prefix('[').and_then(|l| l.strip_suffix(']')) {
                section = name.to_string();
            } else if let Some((key, _)) = line.split_once(" = ") {
                let dotted = if section.is_empty() {
                    key.to_string()
                } else {
                    format!("{section}.{key}")
                };
                if let Some(c) = KEY_DOCS.iter().find(|(k, _)| *k == dotted).map(|(_, c)| c) {
                    out.push_str("# ");
                    out.push_str(c);
                    out.push('\n');
                }
            }
            out.push_str(line);
            out.push('\n');
        }
        out
    }

    /// Checks ranges and names: `Err((key, what is expected))`.
    pub fn check(&self) -> Result<(), (String, String)> {
        if self.domain_id > 232 {
            return Err(("domain_id".into(), "a DDS domain id 0..=232".into()));
        }
        let t = &self.topics;
        let topics = [
            ("joint_states", &t.joint_states),
            ("wrench", &t.wrench),
            ("part_pose", &t.part_pose),
            ("garment_pose", &t.garment_pose),
            ("gripper_state", &t.gripper_state),
            ("tf", &t.tf),
            ("torque_command", &t.torque_command),
            ("gripper_command", &t.gripper_command),
            ("say", &t.say),
            ("heard", &t.heard),
            ("status", &t.status),
            ("markers", &t.markers),
            ("reference", &t.reference),
        ];
        for (i, (k, name)) in topics.iter().enumerate() {
            if let Err(m) = check_topic_name(name) {
                return Err((format!("topics.{k}"), m));
            }
            if let Some((k2, _)) = topics[..i].iter().find(|(_, n)| n == name) {
                return Err((
                    format!("topics.{k}"),
                    format!("a topic of its own (topics.{k2} is also {name:?})"),
                ));
            }
        }
        let f = &self.frames;
        for (k, name) in [
            ("base", &f.base),
            ("tool", &f.tool),
            ("part", &f.part),
            ("garment", &f.garment),
            ("link_prefix", &f.link_prefix),
        ] {
            if name.is_empty() || name.chars().any(|c| c.is_whitespace()) {
                return Err((
                    format!("frames.{k}"),
                    "a non-empty frame name without spaces".into(),
                ));
            }
        }
        let r = &self.rates;
        for (k, v, max) in [
            ("joint_states", r.joint_states, 10_000.0),
            ("camera", r.camera, 1000.0),
            ("tf", r.tf, 1000.0),
            ("status", r.status, 1000.0),
        ] {
            if !(v.is_finite() && v > 0.0 && v <= max) {
                return Err((format!("rates.{k}"), format!("a rate in (0, {max}] Hz")));
            }
        }
        let w = &self.watchdog;
        for (k, v) in [
            ("joint_states_ms", w.joint_states_ms),
            ("wrench_ms", w.wrench_ms),
            ("startup_ms", w.startup_ms),
        ] {
            if !(v.is_finite() && (1.0..=600_000.0).contains(&v)) {
                return Err((format!("watchdog.{k}"), "1 ..= 600000 ms".into()));
            }
        }
        let l = &self.limits;
        if !(l.torque_fraction.is_finite() && l.torque_fraction > 0.0 && l.torque_fraction <= 1.0) {
            return Err((
                "limits.torque_fraction".into(),
                "a fraction in (0, 1]".into(),
            ));
        }
        if !(l.max_torque_step.is_finite() && l.max_torque_step > 0.0) {
            return Err((
                "limits.max_torque_step".into(),
                "a positive torque step, N m".into(),
            ));
        }
        if !(l.guard_speed.is_finite() && l.guard_speed > 0.0 && l.guard_speed <= 2.0) {
            return Err(("limits.guard_speed".into(), "a speed in (0, 2] m/s".into()));
        }
        if !(l.guard_distance.is_finite() && (0.0..=2.0).contains(&l.guard_distance)) {
            return Err((
                "limits.guard_distance".into(),
                "a distance in [0, 2] m".into(),
            ));
        }
        Ok(())
    }
}

/// Checks a ROS 2 topic name (absolute form): `/` then tokens of `[A-Za-z0-9_]` separated by
/// single `/`, a token not starting with a digit, no trailing `/`.
pub fn check_topic_name(name: &str) -> Result<(), String> {
    let Some(rest) = name.strip_prefix('/') else {
        return Err(format!(
            "an absolute topic name starting with '/', not {name:?}"
        ));
    };
    if rest.is_empty()
        || rest.split('/').any(|tok| {
            tok.is_empty()
                || tok.starts_with(|c: char| c.is_ascii_digit())
                || !tok.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
        })
    {
        return Err(format!(
            "a topic name of '/'-separated tokens of letters, digits and '_' (not starting \
             with a digit), not {name:?}"
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_round_trip_through_their_toml() {
        let t = RosConfig::default_toml();
        assert_eq!(
            RosConfig::parse(&t, "defaults").unwrap(),
            RosConfig::default()
        );
        // Every key is documented.
        let keys = t
            .lines()
            .filter(|l| !l.starts_with('#') && l.contains(" = "))
            .count();
        assert_eq!(keys, KEY_DOCS.len(), "{t}");
        for l in t
            .lines()
            .filter(|l| !l.starts_with('#') && l.contains(" = "))
        {
            let above = t.lines().take_while(|x| *x != l).last().unwrap_or_default();
            assert!(above.starts_with("# "), "no comment above {l:?}");
        }
    }

    #[test]
    fn a_partial_file_keeps_the_other_defaults() {
        let c = RosConfig::parse("[topics]\nsay = \"/robot/say\"\n", "f.toml").unwrap();
        assert_eq!(c.topics.say, "/robot/say");
        assert_eq!(c.topics.joint_states, "/joint_states");
    }

    #[test]
    fn bad_files_name_the_place_and_what_is_expected() {
        let e = RosConfig::parse("[topics]\nsay = 3\n", "f.toml")
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("f.toml: ") && e.contains("line 2"), "{e}");
        let e = RosConfig::parse("[topcs]\n", "f.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("unknown field"), "{e}");
        let e = RosConfig::parse("[topics]\nsay = \"tts\"\n", "f.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("topics.say") && e.contains("absolute"), "{e}");
        let e = RosConfig::parse("[topics]\nsay = \"/tf\"\n", "f.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("topics.tf is also"), "{e}");
        let e = RosConfig::parse("[rates]\ncamera = -1.0\n", "f.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("rates.camera"), "{e}");
        assert!(RosConfig::parse("domain_id = 300\n", "f").is_err());
        assert!(check_topic_name("/a//b").is_err());
        assert!(check_topic_name("/a/1b").is_err());
        assert!(check_topic_name("/a/b_2").is_ok());
    }
}
