//! Task packages: what the executive reads to know its task.
//!
//! A task package is a folder holding `task.toml` (format version [`TASK_FORMAT_VERSION`]), the
//! PPDDL domain and one problem per user profile. `task.toml` says where each frame comes from
//! (the robot, or perception: a topic on a ROS robot, an entity of the simulated world), which
//! scalar signals are computed from the frames and the sensors ([`Signal`]), how each observable
//! predicate of the domain is decided from the signals ([`PredicateSpec`]: thresholds with
//! hysteresis, other predicates, a confirmation time), which facts the executive keeps itself
//! ([`MemoryFacts`]), its primitives' names and their roles (`[primitives]`: each name a
//! [`Primitive`] role, what the teacher demonstrates and the body expects; [`MotionStep`]), what
//! each action schema does ([`ActionSpec`]: primitives with gripper steps at the speed argument,
//! or an utterance), the safety monitors' bounds, and the in-process simulated world it runs in
//! (`[world]`, [`SimWorld`]: which frames' entities are the world's body part and garment, and an
//! optional world file, a partial [`WorldConfig`] in TOML over the simulation's defaults; without
//! it the package does not run in simulation). Two packages are embedded in the binary
//! ([`embedded_names`], [`TaskPackage::embedded_named`]): `tasks/shoe/`, the default
//! ([`TaskPackage::embedded`]), and `tasks/hat/`.
//!
//! [`TaskPackage::load`] reads and checks a package from disk, [`TaskPackage::from_sources`] from
//! texts; every check names the file, the key and what was expected ([`TaskError`]). A package is
//! then bound to a grounded [`Task`] ([`TaskPackage::bind`]) into a per-action table
//! ([`BoundTask`]): which ground action runs which primitives at which speed, or says what. The
//! executive looks the table up by action index; it never parses action names.

use crate::abstraction::{Predicates, SchmittSense};
use crate::monitor::MonitorConfig;
use crate::user::{Speed, UserModel};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::{Arc, OnceLock};
use tandem_ppddl::Task;
use tandem_sim::{Primitive, WorldConfig};

/// The version of the `task.toml` format this build reads.
pub const TASK_FORMAT_VERSION: u32 = 1;

/// Most bytes read from one file of a package.
pub const MAX_PACKAGE_FILE_BYTES: u64 = 4 << 20;

// embedded packages: begin (the one place the executive's code names the shipped tasks: their
// folders, compiled in as data; the test `no_task_names` checks that nothing else does)
/// The shipped task packages, embedded: (name, [(relative path, text)]); the first is the
/// default of `tandem run`.
const EMBEDDED_PACKAGES: &[(&str, &[(&str, &str)])] = &[
    (
        "shoe",
        &[
            ("task.toml", include_str!("../../../tasks/shoe/task.toml")),
            (
                "reactions.json",
                include_str!("../../../tasks/shoe/reactions.json"),
            ),
            (
                "domain.ppddl",
                include_str!("../../../tasks/shoe/domain.ppddl"),
            ),
            (
                "problems/slow-informative.ppddl",
                include_str!("../../../tasks/shoe/problems/slow-informative.ppddl"),
            ),
            (
                "problems/slow-non-informative.ppddl",
                include_str!("../../../tasks/shoe/problems/slow-non-informative.ppddl"),
            ),
            (
                "problems/medium-informative.ppddl",
                include_str!("../../../tasks/shoe/problems/medium-informative.ppddl"),
            ),
            (
                "problems/medium-non-informative.ppddl",
                include_str!("../../../tasks/shoe/problems/medium-non-informative.ppddl"),
            ),
            (
                "problems/quick-informative.ppddl",
                include_str!("../../../tasks/shoe/problems/quick-informative.ppddl"),
            ),
            (
                "problems/quick-non-informative.ppddl",
                include_str!("../../../tasks/shoe/problems/quick-non-informative.ppddl"),
            ),
        ],
    ),
    (
        "hat",
        &[
            ("task.toml", include_str!("../../../tasks/hat/task.toml")),
            (
                "domain.ppddl",
                include_str!("../../../tasks/hat/domain.ppddl"),
            ),
            (
                "problems/slow-informative.ppddl",
                include_str!("../../../tasks/hat/problems/slow-informative.ppddl"),
            ),
            (
                "problems/slow-non-informative.ppddl",
                include_str!("../../../tasks/hat/problems/slow-non-informative.ppddl"),
            ),
            (
                "problems/medium-informative.ppddl",
                include_str!("../../../tasks/hat/problems/medium-informative.ppddl"),
            ),
            (
                "problems/medium-non-informative.ppddl",
                include_str!("../../../tasks/hat/problems/medium-non-informative.ppddl"),
            ),
            (
                "problems/quick-informative.ppddl",
                include_str!("../../../tasks/hat/problems/quick-informative.ppddl"),
            ),
            (
                "problems/quick-non-informative.ppddl",
                include_str!("../../../tasks/hat/problems/quick-non-informative.ppddl"),
            ),
            ("world.toml", include_str!("../../../tasks/hat/world.toml")),
        ],
    ),
];
// embedded packages: end

/// The name `names` gives a role's primitive, else the role's own name.
pub fn name_of_role(names: &[(String, Primitive)], role: Primitive) -> &str {
    names
        .iter()
        .find(|(_, r)| *r == role)
        .map(|(n, _)| n.as_str())
        .unwrap_or(role.name())
}

/// The names of the embedded packages, the default first.
pub fn embedded_names() -> Vec<&'static str> {
    EMBEDDED_PACKAGES.iter().map(|(n, _)| *n).collect()
}

/// The default embedded package's text of `rel` (e.g. `domain.ppddl`).
pub fn embedded_file(rel: &str) -> Option<&'static str> {
    embedded_file_of(EMBEDDED_PACKAGES[0].0, rel)
}

/// The text of `rel` in the embedded package `name`.
pub fn embedded_file_of(name: &str, rel: &str) -> Option<&'static str> {
    EMBEDDED_PACKAGES
        .iter()
        .find(|(n, _)| *n == name)
        .and_then(|(_, fs)| fs.iter().find(|(p, _)| *p == rel))
        .map(|(_, t)| *t)
}

/// Errors reading or checking a task package. Each names the file and, where there is one, the key
/// (`actions.grasp_shoe.motion`) and what was expected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TaskError {
    /// A file could not be read.
    #[error("{file}: cannot read: {what}")]
    Io {
        /// The file.
        file: String,
        /// Why.
        what: String,
    },
    /// The TOML is malformed, or a key is unknown or of the wrong type (`toml` gives line and
    /// column).
    #[error("{file}: {what}")]
    Syntax {
        /// The file.
        file: String,
        /// What `toml` said (line, column, caret).
        what: String,
    },
    /// A format version this build does not read.
    #[error(
        "{file}: version = {found}: this tandem reads task packages of version {TASK_FORMAT_VERSION}"
    )]
    Version {
        /// The file.
        file: String,
        /// The version found.
        found: u32,
    },
    /// An action of the domain that `[actions]` does not map to primitives or an utterance.
    #[error(
        "{file}: actions.{action}: the domain's action `{action}` has no entry (give it `motion = [...]` or `say = \"inform\"|\"ask\"`)"
    )]
    ActionWithoutDispatch {
        /// The file.
        file: String,
        /// The schema.
        action: String,
    },
    /// A predicate or fact the domain does not declare (as a 0-ary fluent).
    #[error(
        "{file}: {key}: `{fact}` is not a 0-ary predicate of the domain {domain} (or no action changes it, so grounding drops it as static)"
    )]
    UndeclaredPredicate {
        /// The file.
        file: String,
        /// The key.
        key: String,
        /// The fact named.
        fact: String,
        /// The domain file.
        domain: String,
    },
    /// A frame that is not declared in `[frames]` or that nothing provides.
    #[error("{file}: {key}: frame `{frame}`: {what}")]
    UnprovidedFrame {
        /// The file.
        file: String,
        /// The key.
        key: String,
        /// The frame.
        frame: String,
        /// Why.
        what: String,
    },
    /// A primitive the motion models do not have.
    #[error("{file}: {key}: primitive `{primitive}`: {what}")]
    MissingPrimitive {
        /// The file.
        file: String,
        /// The key.
        key: String,
        /// The primitive.
        primitive: String,
        /// What is available.
        what: String,
    },
    /// Any other invalid value.
    #[error("{file}: {key}: {what}")]
    Invalid {
        /// The file.
        file: String,
        /// The key.
        key: String,
        /// What was expected.
        what: String,
    },
    /// The domain or a problem does not parse or ground.
    #[error("{file}: {what}")]
    Domain {
        /// The problem file.
        file: String,
        /// The diagnostic.
        what: String,
    },
}

// ------------------------------------------------------------------------------------------------
// The file format (serde), checked into the resolved types below.
// ------------------------------------------------------------------------------------------------

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FileTask {
    version: u32,
    name: String,
    #[serde(default)]
    description: String,
    success: Success,
    domain: FileDomain,
    #[serde(default)]
    frames: BTreeMap<String, FileFrame>,
    #[serde(default)]
    signals: BTreeMap<String, FileSignal>,
    #[serde(default)]
    predicates: Vec<FilePredicate>,
    memory: FileMemory,
    #[serde(default)]
    actions: BTreeMap<String, FileAction>,
    #[serde(default)]
    speech: FileSpeech,
    monitors: FileMonitors,
    #[serde(default)]
    log: FileLog,
    #[serde(default)]
    primitives: BTreeMap<String, String>,
    world: Option<FileWorld>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FileWorld {
    body_part: String,
    object: String,
    file: Option<String>,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct FileLog {
    goal: Option<String>,
    goal_lost: Option<String>,
    plan_exhausted: Option<String>,
    world_disagrees: Option<String>,
}

/// What the episode log says at the task's turning points (`[log]` of `task.toml`).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct LogTexts {
    /// The episode ends with the goal holding.
    pub goal: String,
    /// The goal no longer holds after it was observed (the reason of the replan).
    pub goal_lost: String,
    /// The fixed plan has no action for the state after the goal was lost.
    pub plan_exhausted: String,
    /// Appended when the world's evaluator contradicts the robot's belief of the goal.
    pub world_disagrees: String,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FileDomain {
    file: String,
    problems: BTreeMap<String, String>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FileFrame {
    robot: Option<String>,
    body_part: Option<String>,
    object: Option<String>,
    topic: Option<String>,
    held_by: Option<String>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FileSignal {
    unseen: Option<String>,
    from_rest: Option<String>,
    speed: Option<String>,
    window: Option<f64>,
    gripper: Option<String>,
    grasp_distance: Option<String>,
    by: Option<String>,
    entry_distance: Option<[String; 2]>,
    angle_weight: Option<f64>,
    insertion: Option<[String; 2]>,
    distance: Option<[String; 2]>,
    angle: Option<[String; 2]>,
    in_box: Option<String>,
    of: Option<String>,
    min: Option<[f64; 3]>,
    max: Option<[f64; 3]>,
    force: Option<String>,
}

#[derive(Deserialize)]
#[serde(untagged)]
enum FileTerm {
    Name(String),
    Threshold(FileThreshold),
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FileThreshold {
    signal: String,
    above: Option<f64>,
    below: Option<f64>,
    until_below: Option<f64>,
    until_above: Option<f64>,
    hold_while_unseen: Option<String>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FilePredicate {
    fact: String,
    when: Vec<FileTerm>,
    #[serde(default)]
    or_when: Vec<FileTerm>,
    #[serde(default)]
    confirm: f64,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FileMemory {
    informed: String,
    failed: String,
    repeated_failure: String,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FileStep {
    primitive: String,
    #[serde(default)]
    before: Vec<GripperStep>,
    #[serde(default)]
    after: Vec<GripperStep>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FileAction {
    motion: Option<Vec<FileStep>>,
    say: Option<SayKind>,
    #[serde(default)]
    achieves: Vec<String>,
    announce: Option<String>,
    #[serde(default)]
    near_user: bool,
    regrasp_after: Option<String>,
    text: Option<String>,
    request: Option<Request>,
    until: Option<String>,
    confirm: Option<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FileSpeech {
    slow: String,
    medium: String,
    quick: String,
}

impl Default for FileSpeech {
    fn default() -> Self {
        FileSpeech {
            slow: " slowly".into(),
            medium: String::new(),
            quick: " quickly".into(),
        }
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FileMonitors {
    near: String,
    near_radius: f64,
    speed_bound: f64,
    force_bound: f64,
    lost_after: f64,
    part_fast: f64,
    slip_dist: f64,
    trip_fraction: f64,
    force_trip_fraction: f64,
}

// ------------------------------------------------------------------------------------------------
// The resolved package.
// ------------------------------------------------------------------------------------------------

/// Where a frame comes from.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum FrameSource {
    /// The robot's base.
    RobotBase,
    /// The robot's end effector (forward kinematics of the joint states).
    EndEffector,
    /// A tracked body part (perception; `entity` in the simulated world, `topic` on a robot).
    BodyPart {
        /// The simulated world's entity.
        entity: String,
        /// The pose topic on a ROS robot.
        topic: Option<String>,
    },
    /// A tracked object, perceived, or known from the gripper while `held_by` holds it.
    Object {
        /// The simulated world's entity.
        entity: String,
        /// The pose topic on a ROS robot.
        topic: Option<String>,
        /// The frame (the end effector) that holds it when grasped.
        held_by: Option<String>,
    },
}

/// A declared frame.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Frame {
    /// Its name in the package.
    pub name: String,
    /// What provides it.
    pub source: FrameSource,
}

/// The gripper states a signal reads (1 when true, else 0).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum GripperSignal {
    /// The fingers are closed on an object.
    Holding,
    /// The gripper is open (or opening).
    Open,
}

/// A scalar signal computed every observation from the perceived frames and the sensors.
#[derive(Clone, Debug, PartialEq)]
pub enum Signal {
    /// Seconds since perception last saw the frame.
    Unseen {
        /// The perceived frame.
        frame: String,
    },
    /// Distance of the frame from where perception first saw it, metres.
    FromRest {
        /// The perceived frame.
        frame: String,
    },
    /// Speed of the frame (least-squares slope over `window` seconds), m/s.
    Speed {
        /// The perceived frame.
        frame: String,
        /// The window, seconds.
        window: f64,
    },
    /// A gripper state, 1 or 0.
    Gripper(GripperSignal),
    /// Distance from `by` to the pose that grasps `object` (0 while held), metres.
    GraspDistance {
        /// The object.
        object: String,
        /// The end effector.
        by: String,
    },
    /// Distance of `object` from the entry pose of `part`, an orientation error counting
    /// `angle_weight` metres per radian; 0 once the object is partly on the part and aligned.
    EntryDistance {
        /// The object (the garment).
        object: String,
        /// The body part.
        part: String,
        /// Metres per radian.
        angle_weight: f64,
    },
    /// Fraction of `part` inside `object`, 0 to 1.
    Insertion {
        /// The object.
        object: String,
        /// The body part.
        part: String,
    },
    /// Distance between the origins of two frames, metres.
    Distance {
        /// One frame.
        a: String,
        /// The other.
        b: String,
    },
    /// Angle between the orientations of two frames, radians.
    Angle {
        /// One frame.
        a: String,
        /// The other.
        b: String,
    },
    /// 1 when `frame`'s origin, expressed in `of`, lies within the box `min`..`max` (metres), else 0.
    InBox {
        /// The frame whose position is tested.
        frame: String,
        /// The frame the box is in.
        of: String,
        /// The box's lower corner.
        min: [f64; 3],
        /// The box's upper corner.
        max: [f64; 3],
    },
    /// The wrist sensor's contact force, N.
    Force,
}

impl Signal {
    /// Whether the signal is a yes/no one (usable as a bare term of a predicate).
    pub fn is_boolean(&self) -> bool {
        matches!(self, Signal::Gripper(_) | Signal::InBox { .. })
    }

    /// The frames the signal reads.
    pub fn frames(&self) -> Vec<&str> {
        match self {
            Signal::Unseen { frame } | Signal::FromRest { frame } | Signal::Speed { frame, .. } => {
                vec![frame]
            }
            Signal::Gripper(_) | Signal::Force => vec![],
            Signal::Distance { a, b } | Signal::Angle { a, b } => vec![a, b],
            Signal::InBox { frame, of, .. } => vec![frame, of],
            Signal::GraspDistance { object, by } => vec![object, by],
            Signal::EntryDistance { object, part, .. } | Signal::Insertion { object, part } => {
                vec![object, part]
            }
        }
    }

    fn describe(&self) -> String {
        match self {
            Signal::Unseen { frame } => format!("seconds since {frame} was seen"),
            Signal::FromRest { frame } => format!("distance of {frame} from its rest pose (m)"),
            Signal::Speed { frame, window } => format!("speed of {frame} over {window} s (m/s)"),
            Signal::Gripper(GripperSignal::Holding) => "gripper holding an object (0/1)".into(),
            Signal::Gripper(GripperSignal::Open) => "gripper open (0/1)".into(),
            Signal::GraspDistance { object, by } => {
                format!("{by} to the grasp pose of {object} (m; 0 while held)")
            }
            Signal::EntryDistance {
                object,
                part,
                angle_weight,
            } => format!("{object} to the entry pose of {part} (m, {angle_weight} m/rad)"),
            Signal::Insertion { object, part } => {
                format!("fraction of {part} inside {object}")
            }
            Signal::Distance { a, b } => format!("distance {a} to {b} (m)"),
            Signal::Angle { a, b } => format!("angle between {a} and {b} (rad)"),
            Signal::InBox {
                frame,
                of,
                min,
                max,
            } => {
                format!("{frame} inside the box {min:?}..{max:?} m of {of} (0/1)")
            }
            Signal::Force => "wrist contact force (N)".into(),
        }
    }
}

/// One term of a predicate's condition.
#[derive(Clone, Debug, PartialEq)]
pub enum Term {
    /// A yes/no signal (index into [`TaskPackage::signals`]), negated when `negate`.
    Signal {
        /// The signal.
        signal: usize,
        /// `not NAME`.
        negate: bool,
    },
    /// An earlier predicate's value this observation (index into [`TaskPackage::predicates`]).
    Predicate {
        /// The predicate.
        predicate: usize,
        /// `not NAME`.
        negate: bool,
    },
    /// A threshold with hysteresis on a signal, whose state is the predicate's last value.
    Threshold {
        /// The signal.
        signal: usize,
        /// Above (true above `on`, off below `off`) or below.
        sense: SchmittSense,
        /// The threshold that turns it on.
        on: f64,
        /// The threshold that turns it off again.
        off: f64,
        /// Keep the last verdict while this `unseen` signal is above 0.
        hold_while_unseen: Option<usize>,
    },
}

/// How one observable predicate of the domain is decided.
#[derive(Clone, Debug, PartialEq)]
pub struct PredicateSpec {
    /// The domain's fact, e.g. `shoe-grasped`.
    pub fact: String,
    /// All of these hold ...
    pub when: Vec<Term>,
    /// ... or all of these (empty: no alternative).
    pub or_when: Vec<Term>,
    /// True only once the terms held this long, seconds (0: at once).
    pub confirm: f64,
}

/// The facts the executive keeps itself.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct MemoryFacts {
    /// Set by inform, cleared by a motion.
    pub informed: String,
    /// Set by a failed motion.
    pub failed: String,
    /// Set by a second failed motion.
    pub repeated_failure: String,
}

/// A gripper or alignment step around a primitive.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GripperStep {
    /// Open the gripper (a fault if it stays closed).
    Open,
    /// Open it if it is not open.
    OpenIfClosed,
    /// Close it (a fault if it stays open).
    Close,
    /// Servo onto the grasp pose of the object before closing.
    AlignToGrasp,
    /// Servo the held object onto the entry pose of the body part.
    AlignToEntry,
}

impl GripperStep {
    /// The name in `task.toml`.
    pub fn name(self) -> &'static str {
        match self {
            GripperStep::Open => "open",
            GripperStep::OpenIfClosed => "open_if_closed",
            GripperStep::Close => "close",
            GripperStep::AlignToGrasp => "align_to_grasp",
            GripperStep::AlignToEntry => "align_to_entry",
        }
    }
}

/// One primitive of a motion with its steps.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct MotionStep {
    /// The package's name of the primitive (its model's name in a model set, and in the log).
    pub name: String,
    /// Its role: what the teacher demonstrates for it and what the body expects of it.
    pub primitive: Primitive,
    /// Steps before it.
    pub before: Vec<GripperStep>,
    /// Steps after it.
    pub after: Vec<GripperStep>,
}

/// The kinds of utterance.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SayKind {
    /// Tell the user what the next motion will be.
    Inform,
    /// Ask the user to do something.
    Ask,
}

/// What an ask requests of the person (what the simulated person reacts to).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Request {
    /// Bring the body part back in front of the robot.
    BringBack,
    /// Keep the body part still.
    HoldStill,
}

/// What an action schema does.
#[derive(Clone, Debug, PartialEq)]
pub enum ActionSpec {
    /// A motion at the action's speed argument.
    Motion {
        /// The primitives in order.
        steps: Vec<MotionStep>,
        /// The predicates (indices) the motion is expected to achieve: not observed after it, it
        /// failed.
        achieves: Vec<usize>,
        /// Whether the motion comes near the person (the adaptive planner's evidence).
        near_user: bool,
        /// What `inform` says before it; `{how}` becomes the speed's words.
        announce: String,
        /// A predicate (index): once observed in the episode, this motion counts as a regrasp.
        regrasp_after: Option<usize>,
    },
    /// An utterance.
    Say {
        /// Inform or ask.
        kind: SayKind,
        /// The text (for inform: when no motion follows).
        text: String,
        /// What an ask requests of the person.
        request: Option<Request>,
        /// After an ask, wait until this predicate (index) has this value for `confirm` s.
        until: Option<(usize, bool)>,
        /// Seconds.
        confirm: f64,
    },
}

impl ActionSpec {
    /// Whether it is a motion.
    pub fn is_motion(&self) -> bool {
        matches!(self, ActionSpec::Motion { .. })
    }

    /// Whether it is an inform.
    pub fn is_inform(&self) -> bool {
        matches!(
            self,
            ActionSpec::Say {
                kind: SayKind::Inform,
                ..
            }
        )
    }
}

/// Who decides whether an episode succeeded.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Success {
    /// The simulated world's evaluator (its ground truth, never read by the control path): for
    /// `tandem-sim`'s world, the shoe fitted on the foot. The robot's belief of the goal that the
    /// world contradicts is a fault.
    World,
    /// The robot's own perception: the goal observed after the settle time (a world without an
    /// evaluator for this task; the evaluator still counts the safety figures).
    Perceived,
}

/// The speed words of announcements.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SpeedWords {
    /// For slow.
    pub slow: String,
    /// For medium.
    pub medium: String,
    /// For quick.
    pub quick: String,
}

impl SpeedWords {
    /// The words of `speed`.
    pub fn of(&self, speed: Speed) -> &str {
        match speed {
            Speed::Slow => &self.slow,
            Speed::Medium => &self.medium,
            Speed::Quick => &self.quick,
        }
    }
}

/// A checked task package.
#[derive(Clone, Debug)]
pub struct TaskPackage {
    /// Its name.
    pub name: String,
    /// One line on what the task is.
    pub description: String,
    /// Where it was read from (`embedded:tasks/shoe` for the built-in one).
    pub origin: String,
    /// The domain file (relative to the package).
    pub domain_file: String,
    /// The domain text.
    pub domain: String,
    /// Per user profile (`slow-informative`, ...): the problem file and its text.
    pub problems: BTreeMap<String, (String, String)>,
    /// The frames.
    pub frames: Vec<Frame>,
    /// The signals, by name.
    pub signals: Vec<(String, Signal)>,
    /// The observable predicates, in evaluation order.
    pub predicates: Vec<PredicateSpec>,
    /// The memory facts.
    pub memory: MemoryFacts,
    /// The action schemas (normalised: lower case, `-` as `_`).
    pub actions: BTreeMap<String, ActionSpec>,
    /// The speed words.
    pub speech: SpeedWords,
    /// The monitors' bounds.
    pub monitors: MonitorConfig,
    /// The body part the speed bound applies near.
    pub near: String,
    /// The `task.toml` file name used in messages.
    pub file: String,
    /// Who decides success.
    pub success: Success,
    /// What the log says at the task's turning points.
    pub texts: LogTexts,
    /// The package's primitives by name, each with its role (`[primitives]`; a role's own name
    /// needs no entry), in role order.
    pub primitives: Vec<(String, Primitive)>,
    /// The in-process simulated world the package runs in (`[world]`); `None`: none declared,
    /// which `run`, `experiment` and `task check` refuse (`tandem ros` runs the default package).
    pub world: Option<SimWorld>,
}

/// The simulated world of a package (`[world]` of `task.toml`): which frame is the world's body
/// part and which its garment, and the world's configuration (`file`, a partial
/// [`WorldConfig`] in TOML over the simulation's defaults).
#[derive(Clone, Debug)]
pub struct SimWorld {
    /// The entity name the body-part frame names (`body_part = NAME` of `[frames]`).
    pub body_part: String,
    /// The entity name the garment's frame names (`object = NAME`).
    pub object: String,
    /// The world file (relative to the package), if any.
    pub file: Option<String>,
    /// The configuration: the defaults with the file's values.
    pub config: WorldConfig,
}

/// The profile key of a user model (`medium-informative`).
pub fn profile_key(m: UserModel) -> String {
    format!("{}-{}", m.speed, m.verbosity_name())
}

/// The schema name of a ground action name (`Approach-Foot slow` -> `approach_foot`).
pub fn schema_of(ground_name: &str) -> String {
    ground_name
        .split_whitespace()
        .next()
        .unwrap_or("")
        .to_ascii_lowercase()
        .replace('-', "_")
}

/// The first line (1-based) whose code, before any `#` comment, contains `needle`: a comment that
/// mentions a key is not where the key is.
fn line_of(text: &str, needle: &str) -> Option<usize> {
    text.lines()
        .position(|l| {
            l.split('#')
                .next()
                .is_some_and(|code| code.contains(needle))
        })
        .map(|i| i + 1)
}

struct Ctx<'a> {
    file: String,
    text: &'a str,
}

impl Ctx<'_> {
    /// `file:line` of the first line containing `needle`, else the file.
    fn at(&self, needle: &str) -> String {
        match line_of(self.text, needle) {
            Some(l) => format!("{}:{l}", self.file),
            None => self.file.clone(),
        }
    }

    fn invalid(&self, needle: &str, key: impl Into<String>, what: impl Into<String>) -> TaskError {
        TaskError::Invalid {
            file: self.at(needle),
            key: key.into(),
            what: what.into(),
        }
    }
}

impl TaskPackage {
    /// The default embedded package (the first of [`embedded_names`]), parsed once.
    pub fn embedded() -> Arc<TaskPackage> {
        Self::embedded_named(EMBEDDED_PACKAGES[0].0)
            .unwrap_or_else(|| unreachable!("the default package is embedded"))
    }

    /// The embedded package `name` (see [`embedded_names`]), parsed once; `None` if there is none
    /// of that name.
    pub fn embedded_named(name: &str) -> Option<Arc<TaskPackage>> {
        static PARSED: OnceLock<Vec<Arc<TaskPackage>>> = OnceLock::new();
        let all = PARSED.get_or_init(|| {
            EMBEDDED_PACKAGES
                .iter()
                .map(|(n, _)| {
                    let pkg = TaskPackage::from_sources(&format!("embedded:tasks/{n}"), &|rel| {
                        embedded_file_of(n, rel)
                            .map(str::to_string)
                            .ok_or_else(|| format!("no embedded file {rel}"))
                    });
                    // The embedded packages are checked by the tests; a broken one cannot ship.
                    Arc::new(pkg.unwrap_or_else(|e| panic!("the embedded package {n}: {e}")))
                })
                .collect()
        });
        EMBEDDED_PACKAGES
            .iter()
            .position(|(n, _)| *n == name)
            .map(|i| all[i].clone())
    }

    /// Reads and checks the package in `dir` (its `task.toml` and the files it names).
    pub fn load(dir: &Path) -> Result<TaskPackage, TaskError> {
        let origin = dir.display().to_string();
        let read = |rel: &str| -> Result<String, String> {
            let p: PathBuf = dir.join(rel);
            let meta = std::fs::metadata(&p).map_err(|e| e.to_string())?;
            if !meta.is_file() {
                return Err("not a regular file".into());
            }
            if meta.len() > MAX_PACKAGE_FILE_BYTES {
                return Err(format!(
                    "{} bytes, more than the {MAX_PACKAGE_FILE_BYTES} read",
                    meta.len()
                ));
            }
            std::fs::read_to_string(&p).map_err(|e| e.to_string())
        };
        TaskPackage::from_sources(&origin, &read)
    }

    /// Checks a package whose files `read` returns by relative path (`task.toml` first);
    /// `origin` prefixes the file names in messages.
    pub fn from_sources(
        origin: &str,
        read: &dyn Fn(&str) -> Result<String, String>,
    ) -> Result<TaskPackage, TaskError> {
        let file = format!("{}/task.toml", origin.trim_end_matches('/'));
        let text = read("task.toml").map_err(|what| TaskError::Io {
            file: file.clone(),
            what,
        })?;
        let ctx = Ctx {
            file: file.clone(),
            text: &text,
        };
        // The version first, so that a newer file is refused for its version, not a new key.
        #[derive(Deserialize)]
        struct VersionOnly {
            version: Option<u32>,
        }
        let v: Option<VersionOnly> = toml::from_str::<toml::Table>(&text)
            .ok()
            .and_then(|t| t.try_into().ok());
        if let Some(VersionOnly {
            version: Some(found),
        }) = v
            && found != TASK_FORMAT_VERSION
        {
            return Err(TaskError::Version {
                file: ctx.at("version"),
                found,
            });
        }
        let f: FileTask = toml::from_str(&text).map_err(|e| {
            let mut what = e.to_string();
            if what.contains("untagged enum FileTerm") {
                what.push_str(
                    "a predicate term is a name (a yes/no signal or an earlier predicate, `not NAME` \
                     negates it) or a table { signal = NAME, above = X, until_below = Y } / \
                     { signal = NAME, below = X, until_above = Y }",
                );
            }
            TaskError::Syntax {
                file: file.clone(),
                what: what.trim_end().to_string(),
            }
        })?;
        if f.version != TASK_FORMAT_VERSION {
            return Err(TaskError::Version {
                file: ctx.at("version"),
                found: f.version,
            });
        }
        let origin_dir = origin.trim_end_matches('/');
        let dfile = format!("{origin_dir}/{}", f.domain.file);
        let domain = read(&f.domain.file).map_err(|what| TaskError::Io {
            file: dfile.clone(),
            what,
        })?;
        let mut problems = BTreeMap::new();
        for (k, p) in &f.domain.problems {
            let known = UserModel::all().into_iter().any(|m| profile_key(m) == *k);
            if !known {
                return Err(ctx.invalid(
                    &format!("problems.{k}"),
                    format!("domain.problems.{k}"),
                    "a user profile SPEED-VERBOSITY (slow|medium|quick, informative|non-informative)",
                ));
            }
            let ptext = read(p).map_err(|what| TaskError::Io {
                file: format!("{origin_dir}/{p}"),
                what,
            })?;
            problems.insert(k.clone(), (p.clone(), ptext));
        }
        for m in UserModel::all() {
            let k = profile_key(m);
            if !problems.contains_key(&k) {
                return Err(ctx.invalid(
                    "[domain]",
                    format!("domain.problems.{k}"),
                    "a problem file for every user profile (the planner's user model picks one)",
                ));
            }
        }
        // Ground every problem once: the facts and actions the rest is checked against.
        let mut tasks = Vec::new();
        for (pf, ptext) in problems.values() {
            let t = crate::planner::load_task_from(&domain, ptext, &format!("{origin_dir}/{pf}"))
                .map_err(|e| TaskError::Domain {
                file: format!("{origin_dir}/{pf}"),
                what: e.to_string(),
            })?;
            tasks.push(t);
        }
        let task0 = &tasks[0];
        let has_fact = |fact: &str| {
            tasks
                .iter()
                .all(|t| t.fact_index(&format!("({fact})")).is_some())
        };
        let undeclared = |needle: &str, key: String, fact: &str| TaskError::UndeclaredPredicate {
            file: ctx.at(needle),
            key,
            fact: fact.to_string(),
            domain: dfile.clone(),
        };

        // Frames.
        let mut frames = Vec::new();
        for (name, fr) in &f.frames {
            let key = format!("frames.{name}");
            let needle = format!("{name} = ");
            let n = [&fr.robot, &fr.body_part, &fr.object]
                .iter()
                .filter(|x| x.is_some())
                .count();
            if n != 1 {
                return Err(ctx.invalid(
                    &needle,
                    key,
                    "exactly one of robot = \"base\"|\"end_effector\", body_part = ENTITY, object = ENTITY",
                ));
            }
            let source = if let Some(r) = &fr.robot {
                if fr.topic.is_some() || fr.held_by.is_some() {
                    return Err(ctx.invalid(&needle, key, "a robot frame has no topic or held_by"));
                }
                match r.as_str() {
                    "base" => FrameSource::RobotBase,
                    "end_effector" => FrameSource::EndEffector,
                    _ => {
                        return Err(TaskError::UnprovidedFrame {
                            file: ctx.at(&needle),
                            key: format!("{key}.robot"),
                            frame: name.clone(),
                            what: format!(
                                "the robot provides \"base\" and \"end_effector\", not {r:?}"
                            ),
                        });
                    }
                }
            } else if let Some(e) = &fr.body_part {
                if fr.held_by.is_some() {
                    return Err(ctx.invalid(&needle, key, "a body part is not held (held_by)"));
                }
                FrameSource::BodyPart {
                    entity: e.clone(),
                    topic: fr.topic.clone(),
                }
            } else {
                FrameSource::Object {
                    entity: fr.object.clone().unwrap_or_default(),
                    topic: fr.topic.clone(),
                    held_by: fr.held_by.clone(),
                }
            };
            frames.push(Frame {
                name: name.clone(),
                source,
            });
        }
        let frame = |name: &str| frames.iter().find(|x| x.name == name);
        for fr in &frames {
            if let FrameSource::Object {
                held_by: Some(h), ..
            } = &fr.source
                && !matches!(frame(h).map(|x| &x.source), Some(FrameSource::EndEffector))
            {
                return Err(TaskError::UnprovidedFrame {
                    file: ctx.at(&format!("{} = ", fr.name)),
                    key: format!("frames.{}.held_by", fr.name),
                    frame: h.clone(),
                    what: "held_by names the end-effector frame (robot = \"end_effector\")".into(),
                });
            }
        }
        let want = |key: &str, needle: &str, name: &str, kind: &str| -> Result<(), TaskError> {
            let ok = match (frame(name).map(|x| &x.source), kind) {
                (None, _) => {
                    return Err(TaskError::UnprovidedFrame {
                        file: ctx.at(needle),
                        key: key.to_string(),
                        frame: name.to_string(),
                        what: format!(
                            "not declared in [frames] (declared: {})",
                            frames
                                .iter()
                                .map(|x| x.name.as_str())
                                .collect::<Vec<_>>()
                                .join(", ")
                        ),
                    });
                }
                (Some(FrameSource::BodyPart { .. }), "part" | "perceived") => true,
                (Some(FrameSource::Object { .. }), "object" | "perceived") => true,
                (Some(FrameSource::EndEffector), "ee") => true,
                (
                    Some(
                        FrameSource::EndEffector
                        | FrameSource::BodyPart { .. }
                        | FrameSource::Object { .. },
                    ),
                    "geometric",
                ) => true,
                _ => false,
            };
            if ok {
                Ok(())
            } else {
                Err(TaskError::UnprovidedFrame {
                    file: ctx.at(needle),
                    key: key.to_string(),
                    frame: name.to_string(),
                    what: match kind {
                        "part" => "a body part frame (body_part = ...) is expected here".into(),
                        "object" => "an object frame (object = ...) is expected here".into(),
                        "ee" => "the end-effector frame is expected here".into(),
                        "geometric" => "the end effector, a body part or an object is expected here (the base is the robot's reference, not a signal's frame)".into(),
                        _ => "a perceived frame (body_part or object) is expected here".into(),
                    },
                })
            }
        };

        // Signals.
        let mut signals = Vec::new();
        for (name, s) in &f.signals {
            let key = format!("signals.{name}");
            let needle = format!("{name} = ");
            let kinds = [
                s.unseen.is_some(),
                s.from_rest.is_some(),
                s.speed.is_some(),
                s.gripper.is_some(),
                s.grasp_distance.is_some(),
                s.entry_distance.is_some(),
                s.insertion.is_some(),
                s.distance.is_some(),
                s.angle.is_some(),
                s.in_box.is_some(),
                s.force.is_some(),
            ];
            if kinds.iter().filter(|x| **x).count() != 1 {
                return Err(ctx.invalid(
                    &needle,
                    key,
                    "exactly one of unseen, from_rest, speed, gripper, grasp_distance, entry_distance, insertion, distance, angle, in_box, force",
                ));
            }
            let extra = |ok: bool, what: &str| -> Result<(), TaskError> {
                if ok {
                    Ok(())
                } else {
                    Err(ctx.invalid(&needle, format!("signals.{name}"), what.to_string()))
                }
            };
            extra(
                s.window.is_none() || s.speed.is_some(),
                "`window` belongs to a speed signal",
            )?;
            extra(
                s.by.is_none() || s.grasp_distance.is_some(),
                "`by` belongs to a grasp_distance signal",
            )?;
            extra(
                s.angle_weight.is_none() || s.entry_distance.is_some(),
                "`angle_weight` belongs to an entry_distance signal",
            )?;
            extra(
                (s.of.is_none() && s.min.is_none() && s.max.is_none()) || s.in_box.is_some(),
                "`of`, `min` and `max` belong to an in_box signal",
            )?;
            let sig = if let Some(fr) = &s.unseen {
                // The body computes these for the body part (the simulated world has one).
                want(&format!("{key}.unseen"), &needle, fr, "part")?;
                Signal::Unseen { frame: fr.clone() }
            } else if let Some(fr) = &s.from_rest {
                want(&format!("{key}.from_rest"), &needle, fr, "part")?;
                Signal::FromRest { frame: fr.clone() }
            } else if let Some(fr) = &s.speed {
                want(&format!("{key}.speed"), &needle, fr, "part")?;
                let window = s.window.unwrap_or(0.2);
                if !(window.is_finite() && window > 0.0 && window <= 5.0) {
                    return Err(ctx.invalid(&needle, format!("{key}.window"), "seconds in (0, 5]"));
                }
                Signal::Speed {
                    frame: fr.clone(),
                    window,
                }
            } else if let Some(g) = &s.gripper {
                Signal::Gripper(match g.as_str() {
                    "holding" => GripperSignal::Holding,
                    "open" => GripperSignal::Open,
                    _ => {
                        return Err(ctx.invalid(
                            &needle,
                            format!("{key}.gripper"),
                            format!("\"holding\" or \"open\", not {g:?}"),
                        ));
                    }
                })
            } else if let Some(o) = &s.grasp_distance {
                want(&format!("{key}.grasp_distance"), &needle, o, "object")?;
                let by = s.by.clone().unwrap_or_else(|| "ee".into());
                want(&format!("{key}.by"), &needle, &by, "ee")?;
                Signal::GraspDistance {
                    object: o.clone(),
                    by,
                }
            } else if let Some([o, p]) = &s.entry_distance {
                want(&format!("{key}.entry_distance"), &needle, o, "object")?;
                want(&format!("{key}.entry_distance"), &needle, p, "part")?;
                let angle_weight = s.angle_weight.unwrap_or(0.0);
                if !(angle_weight.is_finite() && angle_weight >= 0.0) {
                    return Err(ctx.invalid(
                        &needle,
                        format!("{key}.angle_weight"),
                        "metres per radian, >= 0",
                    ));
                }
                Signal::EntryDistance {
                    object: o.clone(),
                    part: p.clone(),
                    angle_weight,
                }
            } else if let Some([a, b]) = s.distance.as_ref().or(s.angle.as_ref()) {
                for fr in [a, b] {
                    want(&key, &needle, fr, "geometric")?;
                }
                if s.distance.is_some() {
                    Signal::Distance {
                        a: a.clone(),
                        b: b.clone(),
                    }
                } else {
                    Signal::Angle {
                        a: a.clone(),
                        b: b.clone(),
                    }
                }
            } else if let Some(fr) = &s.in_box {
                want(&format!("{key}.in_box"), &needle, fr, "geometric")?;
                let of = s.of.clone().ok_or_else(|| {
                    ctx.invalid(&needle, format!("{key}.of"), "the frame the box is in")
                })?;
                want(&format!("{key}.of"), &needle, &of, "geometric")?;
                let (Some(min), Some(max)) = (s.min, s.max) else {
                    return Err(ctx.invalid(
                        &needle,
                        key,
                        "the box's corners min = [x, y, z] and max = [x, y, z] (metres)",
                    ));
                };
                if !(0..3).all(|k| min[k].is_finite() && max[k].is_finite() && min[k] <= max[k]) {
                    return Err(ctx.invalid(
                        &needle,
                        key,
                        format!("finite corners with min <= max, not {min:?}..{max:?}"),
                    ));
                }
                Signal::InBox {
                    frame: fr.clone(),
                    of,
                    min,
                    max,
                }
            } else if let Some(f) = &s.force {
                if f != "contact" {
                    return Err(ctx.invalid(
                        &needle,
                        format!("{key}.force"),
                        format!("\"contact\" (the wrist sensor's contact force), not {f:?}"),
                    ));
                }
                Signal::Force
            } else if let Some([o, p]) = &s.insertion {
                want(&format!("{key}.insertion"), &needle, o, "object")?;
                want(&format!("{key}.insertion"), &needle, p, "part")?;
                Signal::Insertion {
                    object: o.clone(),
                    part: p.clone(),
                }
            } else {
                unreachable!("one kind was checked above")
            };
            signals.push((name.clone(), sig));
        }
        let signal_idx = |n: &str| signals.iter().position(|(s, _)| s == n);

        // Predicates, in order.
        let mut predicates: Vec<PredicateSpec> = Vec::new();
        for (i, p) in f.predicates.iter().enumerate() {
            let key = format!("predicates[{i}] ({})", p.fact);
            let needle = format!("fact = \"{}\"", p.fact);
            if !has_fact(&p.fact) {
                return Err(undeclared(&needle, format!("{key}.fact"), &p.fact));
            }
            if predicates.iter().any(|q| q.fact == p.fact) {
                return Err(ctx.invalid(&needle, key, "a second entry for the same fact"));
            }
            if p.when.is_empty() {
                return Err(ctx.invalid(&needle, format!("{key}.when"), "at least one term"));
            }
            if !(p.confirm.is_finite() && p.confirm >= 0.0 && p.confirm <= 60.0) {
                return Err(ctx.invalid(&needle, format!("{key}.confirm"), "seconds in [0, 60]"));
            }
            let terms = |list: &[FileTerm], which: &str| -> Result<Vec<Term>, TaskError> {
                let mut out = Vec::new();
                for (j, t) in list.iter().enumerate() {
                    let tkey = format!("{key}.{which}[{j}]");
                    out.push(match t {
                        FileTerm::Name(s) => {
                            let (negate, n) = match s.trim().strip_prefix("not ") {
                                Some(rest) => (true, rest.trim()),
                                None => (false, s.trim()),
                            };
                            if let Some(si) = signal_idx(n) {
                                if !signals[si].1.is_boolean() {
                                    return Err(ctx.invalid(
                                        &needle,
                                        tkey,
                                        format!("signal `{n}` is not yes/no ({}): compare it with a threshold {{ signal = \"{n}\", above = X }}", signals[si].1.describe()),
                                    ));
                                }
                                Term::Signal { signal: si, negate }
                            } else if let Some(pi) = predicates.iter().position(|q| q.fact == n) {
                                Term::Predicate {
                                    predicate: pi,
                                    negate,
                                }
                            } else if n == p.fact
                                || f.predicates.iter().any(|q| q.fact == n)
                            {
                                return Err(ctx.invalid(
                                    &needle,
                                    tkey,
                                    format!("`{n}` is decided at or after this predicate: a predicate may only use earlier ones (predicates are evaluated in order, so no cycle)"),
                                ));
                            } else {
                                return Err(ctx.invalid(
                                    &needle,
                                    tkey,
                                    format!("`{n}` is neither a signal nor an earlier predicate"),
                                ));
                            }
                        }
                        FileTerm::Threshold(th) => {
                            let Some(si) = signal_idx(&th.signal) else {
                                return Err(ctx.invalid(
                                    &needle,
                                    format!("{tkey}.signal"),
                                    format!("`{}` is not a declared signal", th.signal),
                                ));
                            };
                            let (sense, on, off) = match (th.above, th.below) {
                                (Some(on), None) => {
                                    if th.until_above.is_some() {
                                        return Err(ctx.invalid(&needle, tkey, "`above` goes with `until_below`"));
                                    }
                                    let off = th.until_below.unwrap_or(on);
                                    if off > on {
                                        return Err(ctx.invalid(
                                            &needle,
                                            tkey,
                                            format!("contradictory hysteresis: until_below = {off} is above the on threshold above = {on} (expected until_below <= above)"),
                                        ));
                                    }
                                    (SchmittSense::Above, on, off)
                                }
                                (None, Some(on)) => {
                                    if th.until_below.is_some() {
                                        return Err(ctx.invalid(&needle, tkey, "`below` goes with `until_above`"));
                                    }
                                    let off = th.until_above.unwrap_or(on);
                                    if off < on {
                                        return Err(ctx.invalid(
                                            &needle,
                                            tkey,
                                            format!("contradictory hysteresis: until_above = {off} is below the on threshold below = {on} (expected until_above >= below)"),
                                        ));
                                    }
                                    (SchmittSense::Below, on, off)
                                }
                                _ => {
                                    return Err(ctx.invalid(
                                        &needle,
                                        tkey,
                                        "exactly one of `above` or `below`",
                                    ));
                                }
                            };
                            if !(on.is_finite() && off.is_finite()) {
                                return Err(ctx.invalid(&needle, tkey, "finite thresholds"));
                            }
                            let hold_while_unseen = match &th.hold_while_unseen {
                                None => None,
                                Some(fr) => Some(
                                    signals
                                        .iter()
                                        .position(|(_, s)| {
                                            matches!(s, Signal::Unseen { frame } if frame == fr)
                                        })
                                        .ok_or_else(|| {
                                            ctx.invalid(
                                                &needle,
                                                format!("{tkey}.hold_while_unseen"),
                                                format!("needs a signal {{ unseen = \"{fr}\" }}"),
                                            )
                                        })?,
                                ),
                            };
                            Term::Threshold {
                                signal: si,
                                sense,
                                on,
                                off,
                                hold_while_unseen,
                            }
                        }
                    });
                }
                Ok(out)
            };
            let when = terms(&p.when, "when")?;
            let or_when = terms(&p.or_when, "or_when")?;
            predicates.push(PredicateSpec {
                fact: p.fact.clone(),
                when,
                or_when,
                confirm: p.confirm,
            });
        }
        if predicates.len() > Predicates::MAX {
            return Err(ctx.invalid(
                "[[predicates]]",
                "predicates",
                format!("at most {} observable predicates", Predicates::MAX),
            ));
        }
        let pred_idx = |n: &str| predicates.iter().position(|q| q.fact == n);

        // Memory.
        let memory = MemoryFacts {
            informed: f.memory.informed.clone(),
            failed: f.memory.failed.clone(),
            repeated_failure: f.memory.repeated_failure.clone(),
        };
        for (k, v) in [
            ("informed", &memory.informed),
            ("failed", &memory.failed),
            ("repeated_failure", &memory.repeated_failure),
        ] {
            if !has_fact(v) {
                return Err(undeclared(&format!("{k} = "), format!("memory.{k}"), v));
            }
            if pred_idx(v).is_some() {
                return Err(ctx.invalid(
                    &format!("{k} = "),
                    format!("memory.{k}"),
                    format!("`{v}` is also an observed predicate; a memory fact is kept by the executive"),
                ));
            }
        }

        // Actions.
        let schemas: Vec<String> = {
            let mut v: Vec<String> = task0.actions.iter().map(|a| schema_of(&a.name)).collect();
            v.dedup();
            v.sort();
            v.dedup();
            v
        };
        // [primitives]: the package's names of its primitives, each with a role.
        let mut primitives: Vec<(String, Primitive)> = Vec::new();
        for (name, role) in &f.primitives {
            let key = format!("primitives.{name}");
            let Some(r) = Primitive::from_name(role) else {
                return Err(ctx.invalid(
                    &format!("{name} "),
                    key,
                    format!(
                        "role `{role}`; expected one of {}",
                        Primitive::ALL.map(|p| p.name()).join(", ")
                    ),
                ));
            };
            if Primitive::from_name(name).is_some_and(|own| own != r) {
                return Err(ctx.invalid(
                    &format!("{name} "),
                    key,
                    format!(
                        "`{name}` is the name of another role; give the primitive its own name"
                    ),
                ));
            }
            if let Some((other, _)) = primitives.iter().find(|(_, o)| *o == r) {
                return Err(ctx.invalid(
                    &format!("{name} "),
                    key,
                    format!("role `{role}` is already `{other}`'s (one primitive per role)"),
                ));
            }
            primitives.push((name.clone(), r));
        }
        let mut actions = BTreeMap::new();
        for (raw, a) in &f.actions {
            let name = raw.to_ascii_lowercase().replace('-', "_");
            let key = format!("actions.{raw}");
            let needle = format!("[actions.{raw}]");
            if !schemas.contains(&name) {
                return Err(ctx.invalid(
                    &needle,
                    key,
                    format!(
                        "the domain {dfile} has no action `{raw}` (its actions: {})",
                        schemas.join(", ")
                    ),
                ));
            }
            let refer = |k: &str, n: &str| -> Result<usize, TaskError> {
                pred_idx(n).ok_or_else(|| {
                    if has_fact(n) {
                        ctx.invalid(
                            &needle,
                            format!("{key}.{k}"),
                            format!("`{n}` is not an observed predicate ([[predicates]])"),
                        )
                    } else {
                        undeclared(&needle, format!("{key}.{k}"), n)
                    }
                })
            };
            let spec = match (&a.motion, a.say) {
                (Some(steps), None) => {
                    if a.text.is_some()
                        || a.request.is_some()
                        || a.until.is_some()
                        || a.confirm.is_some()
                    {
                        return Err(ctx.invalid(
                            &needle,
                            key,
                            "text, request, until and confirm belong to an utterance (say = ...)",
                        ));
                    }
                    if steps.is_empty() {
                        return Err(TaskError::ActionWithoutDispatch {
                            file: ctx.at(&needle),
                            action: raw.clone(),
                        });
                    }
                    let mut out = Vec::new();
                    for (j, s) in steps.iter().enumerate() {
                        let Some(p) = primitives
                            .iter()
                            .find(|(n, _)| *n == s.primitive)
                            .map(|&(_, r)| r)
                            .or_else(|| {
                                // An undeclared name that is a role's names that role, unless
                                // [primitives] names that role's primitive otherwise.
                                Primitive::from_name(&s.primitive)
                                    .filter(|r| !primitives.iter().any(|(_, o)| o == r))
                            })
                        else {
                            return Err(TaskError::MissingPrimitive {
                                file: ctx.at(&needle),
                                key: format!("{key}.motion[{j}].primitive"),
                                primitive: s.primitive.clone(),
                                what: format!(
                                    "not in [primitives] ({}) and not a role ({})",
                                    primitives
                                        .iter()
                                        .map(|(n, _)| n.as_str())
                                        .collect::<Vec<_>>()
                                        .join(", "),
                                    Primitive::ALL.map(|p| p.name()).join(", ")
                                ),
                            });
                        };
                        out.push(MotionStep {
                            name: s.primitive.clone(),
                            primitive: p,
                            before: s.before.clone(),
                            after: s.after.clone(),
                        });
                    }
                    for t in task0.actions.iter().filter(|g| schema_of(&g.name) == name) {
                        if !t.args.iter().any(|x| Speed::from_name(x).is_some()) {
                            return Err(ctx.invalid(
                                &needle,
                                key,
                                format!("a motion's ground action needs a speed argument (slow|medium|quick); `{}` has none", t.name),
                            ));
                        }
                    }
                    let achieves = a
                        .achieves
                        .iter()
                        .map(|n| refer("achieves", n))
                        .collect::<Result<Vec<_>, _>>()?;
                    let regrasp_after = a
                        .regrasp_after
                        .as_deref()
                        .map(|n| refer("regrasp_after", n))
                        .transpose()?;
                    ActionSpec::Motion {
                        steps: out,
                        achieves,
                        near_user: a.near_user,
                        announce: a.announce.clone().unwrap_or_else(|| {
                            format!("I will {}{{how}}.", raw.replace(['_', '-'], " "))
                        }),
                        regrasp_after,
                    }
                }
                (None, Some(kind)) => {
                    if !a.achieves.is_empty()
                        || a.announce.is_some()
                        || a.near_user
                        || a.regrasp_after.is_some()
                    {
                        return Err(ctx.invalid(
                            &needle,
                            key,
                            "achieves, announce, near_user and regrasp_after belong to a motion",
                        ));
                    }
                    let text = a.text.clone().ok_or_else(|| {
                        ctx.invalid(&needle, format!("{key}.text"), "the text of the utterance")
                    })?;
                    if kind == SayKind::Inform && (a.request.is_some() || a.until.is_some()) {
                        return Err(ctx.invalid(
                            &needle,
                            key,
                            "request and until belong to an ask",
                        ));
                    }
                    let until = match &a.until {
                        None => None,
                        Some(u) => {
                            let (neg, n) = match u.trim().strip_prefix("not ") {
                                Some(r) => (true, r.trim()),
                                None => (false, u.trim()),
                            };
                            Some((refer("until", n)?, !neg))
                        }
                    };
                    let confirm = a.confirm.unwrap_or(0.0);
                    if !(confirm.is_finite() && (0.0..=60.0).contains(&confirm)) {
                        return Err(ctx.invalid(
                            &needle,
                            format!("{key}.confirm"),
                            "seconds in [0, 60]",
                        ));
                    }
                    ActionSpec::Say {
                        kind,
                        text,
                        request: a.request,
                        until,
                        confirm,
                    }
                }
                (None, None) => {
                    return Err(TaskError::ActionWithoutDispatch {
                        file: ctx.at(&needle),
                        action: raw.clone(),
                    });
                }
                (Some(_), Some(_)) => {
                    return Err(ctx.invalid(
                        &needle,
                        key,
                        "either motion = [...] or say = ..., not both",
                    ));
                }
            };
            if actions.insert(name.clone(), spec).is_some() {
                return Err(ctx.invalid(&needle, key, "a second entry for the same action"));
            }
        }
        for s in &schemas {
            if !actions.contains_key(s) {
                return Err(TaskError::ActionWithoutDispatch {
                    file: ctx.at("[actions"),
                    action: s.clone(),
                });
            }
        }

        // Monitors.
        let m = &f.monitors;
        want("monitors.near", "near = ", &m.near, "part")?;
        for (k, v, lo, hi) in [
            ("near_radius", m.near_radius, 0.0, 5.0),
            ("speed_bound", m.speed_bound, 0.0, 5.0),
            ("force_bound", m.force_bound, 0.0, 1000.0),
            ("lost_after", m.lost_after, 0.0, 60.0),
            ("part_fast", m.part_fast, 0.0, 10.0),
            ("slip_dist", m.slip_dist, 0.0, 1.0),
            ("trip_fraction", m.trip_fraction, 0.0, 1.0),
            ("force_trip_fraction", m.force_trip_fraction, 0.0, 1.0),
        ] {
            if !(v.is_finite() && v > lo && v <= hi) {
                return Err(ctx.invalid(
                    &format!("{k} = "),
                    format!("monitors.{k}"),
                    format!("a number in ({lo}, {hi}], not {v}"),
                ));
            }
        }
        let monitors = MonitorConfig {
            lost_after: m.lost_after,
            part_fast: m.part_fast,
            slip_dist: m.slip_dist,
            near_radius: m.near_radius,
            ee_speed_bound: m.speed_bound,
            force_bound: m.force_bound,
            trip_fraction: m.trip_fraction,
            force_trip_fraction: m.force_trip_fraction,
        };
        if f.name.is_empty()
            || f.name.len() > 64
            || !f
                .name
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
        {
            return Err(ctx.invalid(
                "name = ",
                "name",
                "a name of 1 to 64 letters, digits, `_` or `-` (it names the primitives cache, out/primitives-NAME.json)",
            ));
        }
        // Every fluent of the domain is observed or kept: one the executive never sets would
        // stay false whatever happens, and the planner would plan on a world that never changes.
        let covered: Vec<String> = predicates
            .iter()
            .map(|p| p.fact.as_str())
            .chain([
                memory.informed.as_str(),
                memory.failed.as_str(),
                memory.repeated_failure.as_str(),
            ])
            .map(|f| format!("({})", f.to_ascii_lowercase()))
            .collect();
        if let Some(fl) = tasks
            .iter()
            .flat_map(|t| t.facts.iter())
            .find(|x| !covered.contains(x))
        {
            return Err(ctx.invalid(
                "[[predicates]]",
                "predicates",
                format!(
                    "the fluent {fl} of {} is neither observed ([[predicates]]) nor kept ([memory]): the executive would never set it",
                    f.domain.file
                ),
            ));
        }
        let world = match &f.world {
            None => None,
            Some(w) => {
                let mut config = WorldConfig::default();
                if let Some(wf) = &w.file {
                    let wpath = format!("{}/{wf}", origin.trim_end_matches('/'));
                    let wtext = read(wf).map_err(|what| {
                        ctx.invalid(
                            &format!("\"{wf}\""),
                            "world.file",
                            format!("{wpath}: {what}"),
                        )
                    })?;
                    config = toml::from_str(&wtext).map_err(|e| {
                        let line = e.span().map(|sp| wtext[..sp.start].lines().count().max(1));
                        TaskError::Invalid {
                            file: match line {
                                Some(l) => format!("{wpath}:{l}"),
                                None => wpath.clone(),
                            },
                            key: "world".into(),
                            what: e.message().to_string(),
                        }
                    })?;
                    config.validate().map_err(|e| TaskError::Invalid {
                        file: wpath.clone(),
                        key: "world".into(),
                        what: e.to_string(),
                    })?;
                    // Episodes and the teacher draw their scenes from [ranges]: a scene outside
                    // them would be what `task check` shows but never what runs.
                    if let Some(k) = config.ranges.contains(&config.scene) {
                        return Err(TaskError::Invalid {
                            file: wpath.clone(),
                            key: k.into(),
                            what: "outside the [ranges] boxes that random scenes (the experiments', the teacher's) are drawn from: widen [ranges] or move it".into(),
                        });
                    }
                    if config.plant.model_error != WorldConfig::default().plant.model_error {
                        return Err(TaskError::Invalid {
                            file: wpath.clone(),
                            key: "plant.model_error".into(),
                            what: "set by the command (--model-error), not by the world file"
                                .into(),
                        });
                    }
                }
                Some(SimWorld {
                    body_part: w.body_part.clone(),
                    object: w.object.clone(),
                    file: w.file.clone(),
                    config,
                })
            }
        };
        primitives.sort_by_key(|&(_, r)| r);
        Ok(TaskPackage {
            name: f.name,
            description: f.description,
            origin: origin.to_string(),
            domain_file: f.domain.file,
            domain,
            problems,
            frames,
            signals,
            predicates,
            memory,
            actions,
            speech: SpeedWords {
                slow: f.speech.slow,
                medium: f.speech.medium,
                quick: f.speech.quick,
            },
            monitors,
            near: m.near.clone(),
            file,
            success: f.success,
            primitives,
            world,
            texts: LogTexts {
                goal: f
                    .log
                    .goal
                    .unwrap_or_else(|| "the goal holds after the settle time".into()),
                goal_lost: f
                    .log
                    .goal_lost
                    .unwrap_or_else(|| "the goal no longer holds".into()),
                plan_exhausted: f
                    .log
                    .plan_exhausted
                    .unwrap_or_else(|| "the fixed plan has no action once the goal is lost".into()),
                world_disagrees: f
                    .log
                    .world_disagrees
                    .unwrap_or_else(|| "but the world says the goal does not hold".into()),
            },
        })
    }

    /// The problem (file, text) of user model `m`.
    pub fn problem(&self, m: UserModel) -> (&str, &str) {
        self.problems
            .get(&profile_key(m))
            .map(|(f, t)| (f.as_str(), t.as_str()))
            .unwrap_or(("", ""))
    }

    /// The action spec of a ground action name, if the package maps its schema.
    pub fn action_of(&self, ground_name: &str) -> Option<&ActionSpec> {
        self.actions.get(&schema_of(ground_name))
    }

    /// The index of an observed predicate by fact name.
    pub fn predicate(&self, fact: &str) -> Option<usize> {
        self.predicates.iter().position(|p| p.fact == fact)
    }

    /// The text of the ask that makes `request` (the first such action's).
    pub fn ask_text(&self, request: Request) -> Option<&str> {
        self.actions.values().find_map(|a| match a {
            ActionSpec::Say {
                request: Some(r),
                text,
                ..
            } if *r == request => Some(text.as_str()),
            _ => None,
        })
    }

    /// What `inform` says before the motion `spec` at `speed` (or its own text).
    pub fn announce(&self, spec: Option<(&ActionSpec, Speed)>) -> String {
        match spec {
            Some((ActionSpec::Motion { announce, .. }, speed)) => {
                announce.replace("{how}", self.speech.of(speed))
            }
            _ => self
                .actions
                .values()
                .find_map(|a| match a {
                    ActionSpec::Say {
                        kind: SayKind::Inform,
                        text,
                        ..
                    } => Some(text.clone()),
                    _ => None,
                })
                .unwrap_or_default(),
        }
    }

    /// The speed-bound window of the body part's speed signal (seconds), if one is declared.
    pub fn speed_window(&self) -> Option<f64> {
        self.signals.iter().find_map(|(_, s)| match s {
            Signal::Speed { window, .. } => Some(*window),
            _ => None,
        })
    }

    /// The names of the simulated world's body part and garment (`[world]`), or the generic
    /// words `body part` and `garment` without one: what narration, summaries and tables say.
    pub fn entity_names(&self) -> (&str, &str) {
        self.world.as_ref().map_or(("body part", "garment"), |w| {
            (w.body_part.as_str(), w.object.as_str())
        })
    }

    /// The package's name of a role's primitive (the role's own name when `[primitives]` gives
    /// none).
    pub fn primitive_name(&self, role: Primitive) -> &str {
        name_of_role(&self.primitives, role)
    }

    /// Checks that the package's simulated world ([`TaskPackage::world`]) provides every
    /// perceived frame (its one body part and one garment).
    pub fn check_sim_frames(&self) -> Result<(), TaskError> {
        let Some(w) = &self.world else {
            return Err(TaskError::Invalid {
                file: self.file.clone(),
                key: "world".into(),
                what: "the package has no [world] (body_part, object, optional file): tandem runs a package in its simulated world; `tandem ros` runs the embedded default package".into(),
            });
        };
        let (parts, objects): (&[&str], &[&str]) = (&[w.body_part.as_str()], &[w.object.as_str()]);
        for fr in &self.frames {
            let (kind, entity, have) = match &fr.source {
                FrameSource::BodyPart { entity, .. } => ("body part", entity, parts),
                FrameSource::Object { entity, .. } => ("object", entity, objects),
                _ => continue,
            };
            if !have.contains(&entity.as_str()) {
                return Err(TaskError::UnprovidedFrame {
                    file: self.file.clone(),
                    key: format!("frames.{}", fr.name),
                    frame: fr.name.clone(),
                    what: format!(
                        "the simulated world has no {kind} `{entity}` (it has: {})",
                        have.join(", ")
                    ),
                });
            }
        }
        Ok(())
    }

    /// Binds the package to a grounded task of its domain: the per-action table.
    pub fn bind(&self, task: &Task) -> Result<BoundTask, TaskError> {
        let mut actions = Vec::with_capacity(task.actions.len());
        for a in &task.actions {
            let schema = schema_of(&a.name);
            let spec =
                self.actions
                    .get(&schema)
                    .ok_or_else(|| TaskError::ActionWithoutDispatch {
                        file: self.file.clone(),
                        action: schema.clone(),
                    })?;
            let speed = a.args.iter().find_map(|x| Speed::from_name(x));
            if spec.is_motion() && speed.is_none() {
                return Err(TaskError::Invalid {
                    file: self.file.clone(),
                    key: format!("actions.{schema}"),
                    what: format!("the ground action `{}` has no speed argument", a.name),
                });
            }
            actions.push(BoundAction {
                schema,
                speed: if spec.is_motion() { speed } else { None },
                spec: spec.clone(),
            });
        }
        let facts = crate::symbolic::FactMap::new(task, self).map_err(|e| {
            TaskError::UndeclaredPredicate {
                file: self.file.clone(),
                key: "predicates".into(),
                fact: e.0.clone(),
                domain: self.domain_file.clone(),
            }
        })?;
        Ok(BoundTask { actions, facts })
    }
}

/// One ground action, resolved.
#[derive(Clone, Debug, PartialEq)]
pub struct BoundAction {
    /// Its schema name.
    pub schema: String,
    /// The speed argument of a motion.
    pub speed: Option<Speed>,
    /// What it does.
    pub spec: ActionSpec,
}

/// A package bound to a grounded task: the table of every ground action and the fact map.
#[derive(Clone, Debug)]
pub struct BoundTask {
    /// Per ground action (index as in `task.actions`).
    pub actions: Vec<BoundAction>,
    /// The observable and memory facts' indices.
    pub facts: crate::symbolic::FactMap,
}

impl TaskPackage {
    /// A human-readable account of what the package resolved to (`tandem task check`).
    pub fn describe(&self) -> String {
        use std::fmt::Write as _;
        let mut s = String::new();
        let _ = writeln!(
            s,
            "task {} ({}): {}",
            self.name, self.origin, self.description
        );
        let _ = writeln!(
            s,
            "success: {}",
            match self.success {
                Success::World => "the simulated world's evaluator",
                Success::Perceived => "the goal as the robot perceives it",
            }
        );
        let _ = writeln!(
            s,
            "domain {} with {} problems ({})",
            self.domain_file,
            self.problems.len(),
            self.problems.keys().cloned().collect::<Vec<_>>().join(", ")
        );
        match &self.world {
            Some(w) => {
                let _ = writeln!(
                    s,
                    "world: the simulation's body part `{}` and garment `{}`, {}",
                    w.body_part,
                    w.object,
                    match &w.file {
                        Some(f) => format!("configured by {f}"),
                        None => "its default configuration".to_string(),
                    }
                );
            }
            None => {
                let _ = writeln!(s, "world: none (runs on a robot only)");
            }
        }
        let _ = writeln!(
            s,
            "primitives: {}",
            Primitive::ALL
                .iter()
                .map(|&r| format!("{} ({})", self.primitive_name(r), r.name()))
                .collect::<Vec<_>>()
                .join(", ")
        );
        let _ = writeln!(s, "frames:");
        for fr in &self.frames {
            let what = match &fr.source {
                FrameSource::RobotBase => "the robot's base".to_string(),
                FrameSource::EndEffector => "the robot's end effector (joint states)".to_string(),
                FrameSource::BodyPart { entity, topic } => format!(
                    "body part, simulated `{entity}`{}",
                    topic
                        .as_ref()
                        .map(|t| format!(", topic {t}"))
                        .unwrap_or_default()
                ),
                FrameSource::Object {
                    entity,
                    topic,
                    held_by,
                } => format!(
                    "object, simulated `{entity}`{}{}",
                    topic
                        .as_ref()
                        .map(|t| format!(", topic {t}"))
                        .unwrap_or_default(),
                    held_by
                        .as_ref()
                        .map(|h| format!(", from {h} while held"))
                        .unwrap_or_default()
                ),
            };
            let _ = writeln!(s, "  {:<8} {what}", fr.name);
        }
        let _ = writeln!(s, "signals:");
        for (n, sig) in &self.signals {
            let _ = writeln!(s, "  {n:<16} {}", sig.describe());
        }
        let _ = writeln!(s, "predicates (in order):");
        for p in &self.predicates {
            let mut line = self.terms_text(&p.when);
            if !p.or_when.is_empty() {
                line = format!("({line}) or ({})", self.terms_text(&p.or_when));
            }
            if p.confirm > 0.0 {
                line.push_str(&format!(", for {} s", p.confirm));
            }
            let _ = writeln!(s, "  ({}) <- {line}", p.fact);
        }
        let _ = writeln!(
            s,
            "memory: ({}) ({}) ({})",
            self.memory.informed, self.memory.failed, self.memory.repeated_failure
        );
        let _ = writeln!(s, "actions:");
        for (n, a) in &self.actions {
            let what = match a {
                ActionSpec::Motion {
                    steps,
                    achieves,
                    near_user,
                    ..
                } => {
                    let seq: Vec<String> = steps
                        .iter()
                        .map(|st| {
                            let mut v: Vec<String> =
                                st.before.iter().map(|g| g.name().to_string()).collect();
                            v.push(format!("primitive {} ({})", st.name, st.primitive.name()));
                            v.extend(st.after.iter().map(|g| g.name().to_string()));
                            v.join(", ")
                        })
                        .collect();
                    format!(
                        "motion at ?speed: {}; achieves {}{}",
                        seq.join("; "),
                        achieves
                            .iter()
                            .map(|&i| format!("({})", self.predicates[i].fact))
                            .collect::<Vec<_>>()
                            .join(" "),
                        if *near_user { "; near the person" } else { "" }
                    )
                }
                ActionSpec::Say {
                    kind,
                    text,
                    request,
                    until,
                    confirm,
                } => {
                    let mut w = format!(
                        "{} {text:?}",
                        match kind {
                            SayKind::Inform => "inform (announces the next motion), else",
                            SayKind::Ask => "ask",
                        }
                    );
                    if let Some(r) = request {
                        w.push_str(&format!(
                            " (requests {})",
                            match r {
                                Request::BringBack => "bring_back",
                                Request::HoldStill => "hold_still",
                            }
                        ));
                    }
                    if let Some((i, v)) = until {
                        w.push_str(&format!(
                            "; waits for {}({}) {confirm} s",
                            if *v { "" } else { "not " },
                            self.predicates[*i].fact
                        ));
                    }
                    w
                }
            };
            let _ = writeln!(s, "  {n:<15} {what}");
        }
        let m = &self.monitors;
        let _ = writeln!(
            s,
            "monitors: speed <= {} m/s within {} m of {} (trips at {}), force <= {} N (trips at {}), {} unseen > {} s or faster than {} m/s, slip > {} m",
            m.ee_speed_bound,
            m.near_radius,
            self.near,
            m.trip_fraction,
            m.force_bound,
            m.force_trip_fraction,
            self.near,
            m.lost_after,
            m.part_fast,
            m.slip_dist
        );
        s
    }

    fn terms_text(&self, terms: &[Term]) -> String {
        terms
            .iter()
            .map(|t| match t {
                Term::Signal { signal, negate } => format!(
                    "{}{}",
                    if *negate { "not " } else { "" },
                    self.signals[*signal].0
                ),
                Term::Predicate { predicate, negate } => format!(
                    "{}({})",
                    if *negate { "not " } else { "" },
                    self.predicates[*predicate].fact
                ),
                Term::Threshold {
                    signal,
                    sense,
                    on,
                    off,
                    hold_while_unseen,
                } => {
                    let n = &self.signals[*signal].0;
                    let mut x = match sense {
                        SchmittSense::Above if on == off => format!("{n} > {on}"),
                        SchmittSense::Below if on == off => format!("{n} < {on}"),
                        SchmittSense::Above => format!("{n} > {on} (until < {off})"),
                        SchmittSense::Below => format!("{n} < {on} (until > {off})"),
                    };
                    if let Some(u) = hold_while_unseen {
                        x.push_str(&format!(" held while {} > 0", self.signals[*u].0));
                    }
                    x
                }
            })
            .collect::<Vec<_>>()
            .join(" and ")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An error points at the key's line, not at a comment above it that names the key.
    #[test]
    fn the_line_of_a_key_skips_comments() {
        let text = "# speed_bound is in m/s\n[monitors]\nspeed_bound = 0.4 # near the foot\n";
        assert_eq!(line_of(text, "speed_bound"), Some(3));
        assert_eq!(line_of(text, "near the foot"), None);
        assert_eq!(line_of(text, "[monitors]"), Some(2));
    }
}
