//! The whole system for one episode: planner (embedded domain, user model) + learned primitives +
//! simulated world and user, run by the executive.

use crate::body::{BodyError, RobotBody};
use crate::executive::{ExecConfig, Planner, run_episode_with};
use crate::log::{EpisodeLog, LogLine};
use crate::planner::PlannerError;
use crate::speech::Speaker;
use crate::stats::EpisodeSummary;
use crate::trace::Trace;
use crate::user::UserModel;
use tandem_control::{Robot, RobotSpec};
use tandem_sim::world::{Faults, World};
use tandem_sim::{UserParams, UserProfile};

pub use crate::skills::{LibraryOptions, PrimitiveLibrary, SkillError};

/// Errors of the system.
#[derive(Debug, thiserror::Error)]
pub enum SystemError {
    /// The planner could not be built.
    #[error(transparent)]
    Planner(#[from] PlannerError),
    /// The primitives could not be learned or loaded.
    #[error(transparent)]
    Skills(#[from] SkillError),
    /// The world rejected its configuration.
    #[error("world: {0}")]
    World(#[from] tandem_sim::SimError),
    /// The controller rejected its configuration.
    #[error(transparent)]
    Body(#[from] BodyError),
    /// The adaptive planner could not be built.
    #[error(transparent)]
    Belief(#[from] crate::belief::BeliefError),
    /// The calibrated model could not be planned with.
    #[error(transparent)]
    Calibration(#[from] crate::calibrate::CalibrationError),
    /// The robot could not be loaded.
    #[error("robot: {0}")]
    Robot(#[from] tandem_control::UrdfError),
    /// A scenario parameter out of range.
    #[error("scenario: {0}")]
    Config(String),
}

/// One experimental condition: who the planner thinks the user is, who the user is, how the user
/// reacts, whether the executive replans, and faults to inject.
#[derive(Clone, Debug)]
pub struct Scenario {
    /// Row label.
    pub label: String,
    /// The planner's belief of the user's preferences.
    pub user_model: UserModel,
    /// The simulated user's true preferences.
    pub user_true: UserModel,
    /// The simulated user's reaction parameters.
    pub user_params: UserParams,
    /// Replan (true) or execute the nominal plan open-loop (false).
    pub replanning: bool,
    /// Injected faults.
    pub faults: Faults,
    /// Simulated-time budget, seconds.
    pub max_time: f64,
    /// Action budget.
    pub max_actions: usize,
    /// Randomise the scene (foot, stand, hand poses) per seed.
    pub random_scene: bool,
    /// Spread of the simulated arm's parameters around the controller's model (0 = exact).
    pub model_error: f64,
    /// The arm (placed in the world so that it reaches the scene; the learned primitives are in
    /// the world frame and run on any of them).
    pub robot: RobotSpec,
    /// Outcome probabilities calibrated from experience ([`crate::calibrate`]); `None`: the
    /// hand-set domain model.
    pub calibration: Option<std::sync::Arc<crate::calibrate::Calibration>>,
    /// The camera's capture rate, Hz (`None`: the simulation's, 100 Hz); a capture is then
    /// reported until 5 ms after the next one is due, as at the default rate.
    pub camera_hz: Option<f64>,
    /// The task package (its domain, action table, predicates, monitors); default the embedded
    /// shoe package.
    pub task: std::sync::Arc<crate::task::TaskPackage>,
}

impl Default for Scenario {
    /// Medium/informative user correctly modelled, population reactions, replanning, no faults,
    /// 300 s and 200 actions, random scenes.
    fn default() -> Self {
        Scenario {
            label: "default".into(),
            user_model: UserModel::default(),
            user_true: UserModel::default(),
            user_params: UserParams::default(),
            replanning: true,
            faults: Faults::default(),
            max_time: 300.0,
            max_actions: 200,
            random_scene: true,
            model_error: tandem_sim::DEFAULT_MODEL_ERROR,
            robot: RobotSpec::Panda,
            calibration: None,
            camera_hz: None,
            task: crate::task::TaskPackage::embedded(),
        }
    }
}

impl Scenario {
    /// Checks the configuration (user parameters, the robot loads) once.
    pub fn validate(&self) -> Result<(), SystemError> {
        self.user_params.validate()?;
        tandem_sim::PlantConfig {
            model_error: self.model_error,
            ..tandem_sim::PlantConfig::default()
        }
        .validate()?;
        Robot::from_spec(&self.robot)?;
        Ok(())
    }
}

/// Extras of an interactive run.
#[derive(Default)]
pub struct RunExtras {
    /// Where the log goes (default: memory only).
    pub log: Option<EpisodeLog>,
    /// Record a trace for the report.
    pub trace: bool,
    /// Speak utterances with espeak-ng.
    pub speak: bool,
    /// A recorder of the control loop (`tandem run --bag`).
    pub tap: Option<Box<dyn crate::robot::Tap>>,
}

impl std::fmt::Debug for RunExtras {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RunExtras")
            .field("log", &self.log)
            .field("trace", &self.trace)
            .field("speak", &self.speak)
            .field("tap", &self.tap.is_some())
            .finish()
    }
}

/// What an episode produced.
#[derive(Debug)]
pub struct EpisodeOutput {
    /// The summary.
    pub summary: EpisodeSummary,
    /// The log lines (also streamed to the log file, if any).
    pub log: Vec<LogLine>,
    /// The trace, if requested.
    pub trace: Option<Trace>,
    /// A log-file write error, if one happened.
    pub log_error: Option<crate::log::LogError>,
}

/// The simulated user's profile of a user model.
pub fn profile(m: UserModel) -> UserProfile {
    UserProfile {
        speed: m.speed,
        informative: m.informative,
    }
}

/// Runs one seeded episode of `sc`.
pub fn run_scenario(
    lib: &PrimitiveLibrary,
    sc: &Scenario,
    seed: u64,
    extras: Option<RunExtras>,
) -> Result<EpisodeOutput, SystemError> {
    run_scenario_with(lib, sc, seed, extras, None)
}

/// The world of `sc`'s episode with `seed`: its scene (random per seed or the default), the
/// plant's model error, the arm, the simulated user, the faults.
pub fn scenario_world(sc: &Scenario, seed: u64) -> Result<World, SystemError> {
    sc.task
        .check_sim_frames()
        .map_err(|e| SystemError::Config(e.to_string()))?;
    let base = sc.task.world.as_ref().map(|w| w.config).unwrap_or_default();
    let mut cfg = if sc.random_scene {
        base.randomized(seed)
    } else {
        base
    };
    cfg.plant.model_error = sc.model_error;
    if let Some(hz) = sc.camera_hz {
        if !(hz.is_finite() && hz > 0.0 && hz * cfg.dt <= 1.0) {
            return Err(SystemError::Config(format!(
                "camera rate: a rate in (0, {:.0}] Hz, not {hz}",
                1.0 / cfg.dt
            )));
        }
        let p = &mut cfg.perception;
        p.period_ticks = (1.0 / (hz * cfg.dt)).round().max(1.0) as u32;
        p.hold_ticks = p.hold_ticks.max(p.period_ticks + 5);
    }
    // The URDF is parsed once per episode (about a millisecond), never in the loop.
    let robot = Robot::from_spec(&sc.robot)?;
    Ok(World::with_robot(
        robot,
        cfg,
        profile(sc.user_true),
        sc.user_params,
        sc.faults,
        seed,
    )?)
}

/// Runs one seeded episode of `sc` with the adaptive planner `adaptive` (its belief, carried from
/// earlier episodes with the same user, is updated during the episode; `sc.user_model` is only
/// logged), or with the told model's policy when `None`.
pub fn run_scenario_with(
    lib: &PrimitiveLibrary,
    sc: &Scenario,
    seed: u64,
    extras: Option<RunExtras>,
    adaptive: Option<&mut crate::belief::AdaptivePlanner>,
) -> Result<EpisodeOutput, SystemError> {
    let extras = extras.unwrap_or_default();
    let mut told_policy;
    let planner = match adaptive {
        Some(a) => Planner::Adaptive(a),
        None => {
            told_policy = match &sc.calibration {
                Some(c) => crate::calibrate::solve_with(sc.user_model, Some(c))?,
                None => crate::planner::solve_package(&sc.task, sc.user_model)?,
            };
            Planner::Told(&mut told_policy)
        }
    };
    let world = scenario_world(sc, seed)?;
    let speaker = Speaker::new(extras.speak);
    let mut body = RobotBody::new(world, lib, speaker, extras.trace, &sc.task)?;
    if let Some(tap) = extras.tap {
        body.set_tap(tap);
    }
    let mut log = extras.log.unwrap_or_default();
    let ec = ExecConfig {
        user_model: sc.user_model,
        user_true: Some(sc.user_true),
        seed,
        replanning: sc.replanning,
        max_actions: sc.max_actions,
        max_time: sc.max_time,
        task: sc.task.clone(),
        ..ExecConfig::default()
    };
    let summary = run_episode_with(planner, &mut body, &ec, &mut log);
    Ok(EpisodeOutput {
        summary,
        trace: body.take_trace(),
        log_error: log.take_error(),
        log: log.lines().to_vec(),
    })
}
