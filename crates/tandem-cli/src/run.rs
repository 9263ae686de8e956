//! `tandem run`: episodes of a task package in the simulated world, narrated.
//!
//! Everything is embedded: the shoe task package (`tasks/shoe/`: its domain and problems, or
//! another package with `--task DIR`), the teacher that demonstrates the primitives (learned once
//! and cached in `out/primitives.json`, or `--models FILE`), the world and the default user. Exit
//! code 0 iff every episode ended with the goal reached (the shoe fitted), 1 otherwise.

use crate::files::{self, DEFAULT_MAX_EPISODES, DEFAULT_MAX_INPUT_BYTES};
use anyhow::{Context, Result};
use std::io::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;
use tandem_exec::belief::{UserBelief, UserFile};
use tandem_exec::log::{EpisodeLog, LogError, fresh_default_path};
use tandem_exec::narrate::narrate;
use tandem_exec::system::{
    LibraryOptions, PrimitiveLibrary, RunExtras, Scenario, run_scenario_with,
};
use tandem_exec::user::UserModel;

/// Flags of `tandem run`.
#[derive(clap::Args)]
pub struct RunArgs {
    /// The user's preferences, SPEED,VERBOSITY (slow|medium|quick, informative|non-informative).
    /// Both the planner's model and the simulated user (see --true-user).
    #[arg(long, default_value = "medium,informative")]
    user: String,
    /// The simulated user's true preferences when they differ from the planner's model.
    #[arg(long)]
    true_user: Option<String>,
    /// Seed of the world and the user (episode i uses seed + i).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Number of episodes.
    #[arg(long, default_value_t = 1)]
    episodes: usize,
    /// Speak the robot's utterances with espeak-ng (if installed).
    #[arg(long)]
    speak: bool,
    /// Episode log (JSON Lines). Default: a fresh out/episode-<seed>.jsonl.
    #[arg(long)]
    log: Option<PathBuf>,
    /// Overwrite the --log file and the --report files if they exist.
    #[arg(long)]
    force: bool,
    /// Write SVG plots and the DOT graph of the actions into this directory.
    #[arg(long)]
    report: Option<PathBuf>,
    /// Execute the nominal plan open-loop (no replanning), for comparison.
    #[arg(long)]
    fixed_plan: bool,
    /// Spread X of the simulated arm's parameters around the controller's model: masses and
    /// inertias ±X, centres of mass, payload, friction, sensor bias, latency (0 = exact model).
    #[arg(long, default_value_t = tandem_sim::DEFAULT_MODEL_ERROR)]
    model_error: f64,
    /// Model file of the learned primitives (learned and written there when missing or stale).
    #[arg(long)]
    models: Option<PathBuf>,
    /// Only print the summary (and, with --adapt, the belief after each episode), not the
    /// narration.
    #[arg(long)]
    quiet: bool,
    /// The arm: panda, ur5, baxter-left (Baxter's left arm) or FILE.urdf:ROOT:TIP (a chain of a
    /// URDF file, its base at the world origin, tool at the tip link, home mid-range). The
    /// learned primitives are in the world frame; the shipped arms are placed to reach the scene.
    #[arg(long, default_value = "panda")]
    robot: tandem_control::RobotSpec,
    /// Largest --models file read, in bytes (a larger file or a device is refused).
    #[arg(long, default_value_t = DEFAULT_MAX_INPUT_BYTES)]
    max_input_bytes: u64,
    /// Most episodes accepted by --episodes.
    #[arg(long, default_value_t = DEFAULT_MAX_EPISODES)]
    max_episodes: usize,
    #[command(flatten)]
    adapt: crate::adapt::AdaptArgs,
    /// Plan with the outcome probabilities of this calibration file (`tandem calibrate`).
    #[arg(long)]
    calibration: Option<PathBuf>,
    /// Record the episode as a rosbag2 MCAP bag (joint states, wrench, commands, /tf, perceived
    /// foot and shoe, speech, status, the HSMM Gaussians and LQT references; what the robot
    /// sensed and sent, never the simulation's ground truth). Refused if it exists, unless
    /// --force.
    #[arg(long, value_name = "FILE.mcap")]
    bag: Option<PathBuf>,
    /// Run the task package in this folder (task.toml, domain, problems; `tandem task check
    /// DIR`), or an embedded package by name (`shoe`, the default; `hat`).
    #[arg(long, value_name = "DIR|NAME")]
    task: Option<PathBuf>,
}

/// Creates the `--bag` recording of an episode on `robot` (ROS topics and frames: the defaults of
/// `tandem ros config`).
pub fn open_bag(
    path: &std::path::Path,
    force: bool,
    robot: &tandem_control::RobotSpec,
) -> Result<tandem_ros::record::BagRecording> {
    let cfg = tandem_ros::config::RosConfig::default();
    let robot =
        tandem_control::Robot::from_spec(robot).with_context(|| format!("--robot {robot}"))?;
    let opts = tandem_ros::record::RecorderOptions::from_config(&cfg);
    let dt = tandem_sim::WorldConfig::default().dt;
    let rec = tandem_ros::record::EpisodeRecorder::create(path, force, &cfg, &robot, &opts)
        .with_context(|| format!("--bag {}", path.display()))?;
    Ok(tandem_ros::record::BagRecording::new(rec, dt))
}

/// Reads a user file (`None`: it does not exist yet, a new person).
pub(crate) fn read_user_file(path: &std::path::Path, limit: u64) -> Result<Option<UserFile>> {
    match std::fs::symlink_metadata(path) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => anyhow::bail!("--user-file {}: {e}", path.display()),
        Ok(_) => {}
    }
    files::check_input_file(path, limit, "--user-file")?;
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("--user-file {}: cannot read", path.display()))?;
    Ok(Some(UserFile::parse(&text, &path.display().to_string())?))
}

/// Rewrites the user file atomically (the person's memory is this command's own state): the
/// belief after `visits` visits and every transition seen with the person.
pub(crate) fn write_user_file(
    path: &std::path::Path,
    belief: &tandem_exec::belief::UserBelief,
    visits: u64,
    person: tandem_exec::calibrate::person::PersonOutcomes,
) -> Result<()> {
    let f = UserFile::new(belief, visits).with_outcomes(person);
    tandem_motion::io::write_file(path, f.to_json().as_bytes(), true)
        .with_context(|| format!("--user-file {}", path.display()))?;
    Ok(())
}

/// Creates the episode log: the --log file (no clobber without --force), or a fresh
/// out/episode-<seed>[-k].jsonl created with `create_new`, the next name tried when another
/// process took this one between the check and the creation.
fn create_log(explicit: Option<&std::path::Path>, seed: u64, force: bool) -> Result<EpisodeLog> {
    if let Some(p) = explicit {
        return Ok(EpisodeLog::create(p, force)?);
    }
    for _ in 0..1000 {
        let p = fresh_default_path(std::path::Path::new("out"), seed);
        match EpisodeLog::create(&p, false) {
            Err(LogError::Exists(_)) => continue,
            other => return Ok(other?),
        }
    }
    anyhow::bail!("no free log name out/episode-{seed}-*.jsonl after 1000 tries; give --log")
}

/// The learned primitives: the model file (`models`, or the default cache) if fresh, else
/// learned from the teacher and cached; warns about primitives whose EM did not converge.
pub fn load_library(
    models: Option<PathBuf>,
    max_input_bytes: u64,
    task: &tandem_exec::task::TaskPackage,
) -> Result<PrimitiveLibrary> {
    let t0 = std::time::Instant::now();
    let lib_opts = LibraryOptions {
        path: models,
        ..LibraryOptions::default()
    }
    .for_task(task);
    files::prepare_cache(lib_opts.resolved_path().as_deref(), max_input_bytes)?;
    let (lib, learned) = PrimitiveLibrary::load_or_learn(&lib_opts).context("motion primitives")?;
    if learned {
        eprintln!(
            "learned the motion primitives from {} teacher demonstrations each ({:.1} s){}",
            lib_opts.n_demos,
            t0.elapsed().as_secs_f64(),
            lib_opts
                .resolved_path()
                .map(|p| format!("; cached in {}", p.display()))
                .unwrap_or_default()
        );
    }
    crate::files::warn_unconverged(&lib);
    Ok(lib)
}

/// Entry point of `tandem run`.
pub fn main(args: RunArgs) -> Result<ExitCode> {
    let user: UserModel = args.user.parse().context("--user")?;
    let user_true: UserModel = match &args.true_user {
        Some(t) => t.parse().context("--true-user")?,
        None => user,
    };
    files::check_episodes(args.seed, args.episodes, args.max_episodes)?;
    if args.episodes > 1 && args.bag.is_some() {
        anyhow::bail!("--bag names one file; it records one episode (--episodes 1)");
    }
    if args.episodes > 1 && args.log.is_some() {
        anyhow::bail!(
            "--log names one file; with --episodes > 1 leave it out (each episode gets a fresh out/episode-<seed>.jsonl)"
        );
    }
    let report_prefix = |seed: u64| {
        if args.episodes > 1 {
            format!("episode-{seed}-")
        } else {
            String::new()
        }
    };
    if let Some(dir) = &args.report {
        let prefixes: Vec<String> = (0..args.episodes as u64)
            .map(|i| report_prefix(args.seed + i))
            .collect();
        crate::report::check_report_dir(dir, &prefixes, args.force)?;
    }
    let adapt = args.adapt.enabled();
    // A corrupt or foreign user file is reported before anything runs.
    let user_file = match &args.adapt.user_file {
        Some(p) => read_user_file(p, args.max_input_bytes)?,
        None => None,
    };
    args.adapt.check()?;
    if adapt && args.calibration.is_some() {
        anyhow::bail!(
            "--adapt plans with the hand-set profiles; --calibration is not supported with it (yet)"
        );
    }
    let calibration = match &args.calibration {
        Some(p) => Some(crate::calibrate::load(p, args.max_input_bytes)?),
        None => None,
    };
    // A bad robot is reported before anything is learned or written.
    tandem_control::Robot::from_spec(&args.robot)
        .with_context(|| format!("--robot {}", args.robot))?;
    // So is an existing --log or --bag: neither is created when the other is refused.
    for (flag, p) in [("--log", &args.log), ("--bag", &args.bag)] {
        if let Some(p) = p {
            files::refuse_existing(p, args.force, flag)?;
        }
    }
    // A bad task package is reported before anything is learned or written.
    let task = match &args.task {
        Some(dir) => {
            let pkg = crate::task::resolve(dir)?;
            let default = tandem_exec::task::TaskPackage::embedded();
            if (adapt || args.calibration.is_some()) && !std::sync::Arc::ptr_eq(&pkg, &default) {
                anyhow::bail!(
                    "--task {}: --adapt and --calibration plan with the default package's ({}) profiles; not supported with another package (yet)",
                    dir.display(),
                    default.name
                );
            }
            pkg
        }
        None => tandem_exec::task::TaskPackage::embedded(),
    };
    let lib = load_library(args.models.clone(), args.max_input_bytes, &task)?;
    crate::task::check_models(&task, &lib)?;
    let sc = Scenario {
        task,
        label: "run".into(),
        user_model: user,
        user_true,
        replanning: !args.fixed_plan,
        model_error: args.model_error,
        robot: args.robot.clone(),
        calibration,
        ..Scenario::default()
    };
    let prior = UserBelief::uniform();
    let mut visits = user_file.as_ref().map_or(0, |f| f.episodes);
    // What the robot has seen this person do (the user file's, then this run's episodes).
    let mut person = user_file
        .as_ref()
        .map(|f| f.outcomes.clone())
        .unwrap_or_default();
    let mut adaptive = if adapt {
        let cfg = args.adapt.config(args.max_input_bytes)?;
        let a = args
            .adapt
            .planner(cfg, user_file.as_ref(), &person, &prior, args.seed)?;
        if !args.quiet {
            files::out(&format!(
                "belief at the start ({}): {}\n",
                if user_file.is_some() {
                    format!("from {} visits", visits)
                } else {
                    "a new person, uniform prior".to_string()
                },
                a.belief().describe(3)
            ))?;
        }
        Some(a)
    } else {
        None
    };
    let mut fitted_all = true;
    let mut log_failures = Vec::new();
    for i in 0..args.episodes {
        let seed = args.seed + i as u64;
        let mut log = create_log(args.log.as_deref(), seed, args.force)?;
        let path = log
            .path()
            .map(std::path::Path::to_path_buf)
            .unwrap_or_default();
        if !args.quiet {
            // A failed write here shows again at the summary line, which returns the error.
            log = log.with_listener(|l| {
                if let Some(s) = narrate(l) {
                    let _ = writeln!(std::io::stdout(), "{s}");
                }
            });
        }
        if let Some(a) = adaptive.as_mut()
            && i > 0
        {
            a.new_episode(&prior, seed);
            args.adapt.recalibrate_for_person(a, &person)?;
        }
        let bag = match &args.bag {
            Some(p) => {
                let b = open_bag(p, args.force, &args.robot)?;
                log = log.with_listener(b.listener());
                Some((p, b))
            }
            None => None,
        };
        let out = run_scenario_with(
            &lib,
            &sc,
            seed,
            Some(RunExtras {
                log: Some(log),
                trace: args.report.is_some(),
                speak: args.speak,
                tap: bag
                    .as_ref()
                    .map(|(_, b)| -> Box<dyn tandem_exec::robot::Tap> { b.tap() }),
            }),
            adaptive.as_mut(),
        )?;
        if let Some((p, b)) = &bag {
            let sum = b
                .finish()
                .with_context(|| format!("--bag {}", p.display()))?;
            files::out(&format!(
                "bag: {} ({} messages on {} topics, {:.1} s)\n",
                p.display(),
                sum.message_count,
                sum.topics.len(),
                sum.span_ns.map_or(0.0, |(a, b)| (b - a) as f64 * 1e-9)
            ))?;
        }
        if let Some(a) = &adaptive {
            visits = visits.saturating_add(1);
            person
                .add_episode(&out.log, &format!("the episode of seed {seed}"))
                .context("the person's outcome memory")?;
            files::out(&format!(
                "belief after seed {seed}: {} (acts for {})\n",
                a.belief().describe(3),
                a.acting()
            ))?;
            if let Some(p) = &args.adapt.user_file {
                write_user_file(p, a.belief(), visits, person.clone())?;
            }
        }
        if let Some(e) = &out.log_error {
            eprintln!(
                "error: the log {} could not be written completely: {e}",
                path.display()
            );
            log_failures.push(path.display().to_string());
        }
        let s = &out.summary;
        files::out(
            &(format!(
                "summary: seed {seed}: {} ({:?}) in {:.1} s simulated / {:.2} s wall ({:.0}x real time); {} actions ({} motions, speeds slow/medium/quick {}/{}/{}), {} replans, {} asks, {} informs, {}{} scares, {} pull-offs, {} monitor trips, {} safety violations (max speed near the {} {:.3} m/s, max force {:.1} N); log {}",
                if s.fitted { "FITTED" } else { "NOT fitted" },
                s.reason,
                s.sim_time,
                s.wall_time,
                if s.wall_time > 0.0 {
                    s.sim_time / s.wall_time
                } else {
                    0.0
                },
                s.actions,
                s.motions,
                s.speeds[0],
                s.speeds[1],
                s.speeds[2],
                s.replans,
                s.asks(),
                s.informs,
                if s.questions > 0 {
                    format!("{} preference questions, ", s.questions)
                } else {
                    String::new()
                },
                s.scares,
                s.pull_offs,
                s.trips,
                s.violations,
                sc.task.entity_names().0,
                s.max_speed_near_part,
                s.max_force,
                path.display()
            ) + "\n"),
        )?;
        if let (Some(dir), Some(trace)) = (&args.report, &out.trace) {
            let prefix = report_prefix(seed);
            let written = crate::report::write_report(
                dir,
                &prefix,
                trace,
                &lib.demos,
                &(lib.names.clone(), sc.task.entity_names().0.to_string()),
                &out.log,
                args.force,
            )?;
            let names: Vec<String> = written.iter().map(|p| p.display().to_string()).collect();
            files::out(&format!("report: {}\n", names.join(", ")))?;
        }
        fitted_all &= s.fitted;
    }
    if !log_failures.is_empty() {
        anyhow::bail!(
            "{} episode log(s) could not be written completely: {}",
            log_failures.len(),
            log_failures.join(", ")
        );
    }
    Ok(if fitted_all {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(crate::files::EXIT_VERDICT)
    })
}
