//! `tandem ros`: the executive and the simulated world as two ROS 2 nodes.
//!
//! - `tandem ros exec`: the executive as a node: joint states, wrench, gripper state, foot and
//!   shoe poses and what the user said in; joint torques (1 kHz), gripper commands, speech and
//!   status out. Exit 0 when it saw the shoe fitted, 1 when not, 3 when the boundary halted the
//!   episode (the robot fell silent, the link failed, the executive overran its deadlines), 130 on SIGINT (the log is complete in every case).
//! - `tandem ros sim`: the simulated world as a robot node (drivers, camera, speaker, user); it
//!   prints its evaluator's verdict as one JSON line on stdout. Exit 0 when the shoe is on, 1
//!   when not, 130 on SIGINT.
//! - `tandem ros config`: the configuration's defaults (TOML), to edit.
//! - `tandem ros episodes`: both nodes as two processes for each of N seeds, with the
//!   in-process figure of the same seeds beside them.
//!
//! Everything stays on this machine: discovery is unicast to 127.0.0.1 (see `tandem_ros::dds`).

use anyhow::{Context, Result};
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};
use tandem_exec::log::EpisodeLog;
use tandem_exec::narrate::narrate;
use tandem_exec::system::Scenario;
use tandem_exec::user::UserModel;
use tandem_ros::config::RosConfig;
use tandem_ros::dds_link::{DdsExecLink, DdsRobotLink};
use tandem_ros::exec_node::{ExecNodeOptions, run_exec_node};
use tandem_ros::sim_node::{SimNodeOptions, SimOutcome, run_sim_node};

/// Flags of `tandem ros`.
#[derive(clap::Args)]
pub struct RosArgs {
    #[command(subcommand)]
    command: RosCommand,
}

#[derive(clap::Subcommand)]
enum RosCommand {
    /// The executive as a ROS 2 node.
    Exec(ExecArgs),
    /// The simulated world as a robot node.
    Sim(SimArgs),
    /// Print the configuration's defaults (TOML).
    Config,
    /// Both nodes as two processes per seed, with the in-process figure beside them.
    Episodes(EpisodesArgs),
}

/// What both nodes share.
#[derive(clap::Args, Clone)]
struct Common {
    /// Configuration file (TOML; `tandem ros config` prints the defaults).
    #[arg(long)]
    config: Option<PathBuf>,
    /// DDS domain (ROS_DOMAIN_ID), overriding the configuration's.
    #[arg(long)]
    domain: Option<u16>,
    /// Lockstep: the robot waits for the executive's command to every tick (runs as fast as both
    /// can exchange messages) instead of running in real time. The executive's watchdog limits
    /// are then at least 1 s: a tick's round trip includes both processes' scheduling, which on a
    /// loaded machine stalls for hundreds of milliseconds (a simulation has no deadline).
    #[arg(long)]
    lockstep: bool,
    /// The arm (panda, ur5, baxter-left or FILE.urdf:ROOT:TIP).
    #[arg(long, default_value = "panda")]
    robot: tandem_control::RobotSpec,
    /// Seed of the world and the user (the robot's; the executive only logs it).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Simulated-time budget, seconds.
    #[arg(long, default_value_t = 300.0)]
    max_time: f64,
    /// Run the node's threads (its DDS threads and control loop; not the learning before) under
    /// SCHED_FIFO at this priority, 1..=99, as ros2_control's and libfranka's control loops run:
    /// on a loaded machine the 1 kHz loop then keeps its period. Needs CAP_SYS_NICE or an
    /// `rtprio` limit (`/etc/security/limits.conf`); refused otherwise. Linux only.
    #[arg(long, value_parser = clap::value_parser!(i32).range(1..=99))]
    rt_priority: Option<i32>,
}

/// Flags of `tandem ros exec`. The adaptive planner's are `tandem run`'s; three of their help
/// texts say what they mean for the one episode of a node.
#[derive(clap::Args)]
#[command(
    mut_arg("adapt", |a| a.help(
        "Learn the person instead of being told (--user is then unused): a belief over the six \
         profiles from what the robot perceives through the topics, and preference questions on \
         the say topic when an answer is worth the bother (as `tandem run --adapt`)"
    )),
    mut_arg("learn_outcomes", |a| a.help(
        "Plan for this person with outcome probabilities calibrated by the transitions the \
         --user-file recorded on their earlier visits (as `tandem run --learn-outcomes`; the file \
         records this episode's either way)"
    )),
    mut_arg("user_file", |a| a.value_name("FILE").help(
        "The robot's memory of this person (implies --adapt): read at the start if it exists, \
         rewritten atomically after the episode (as `tandem run --user-file`)"
    )),
)]
struct ExecArgs {
    #[command(flatten)]
    common: Common,
    /// The planner's model of the user, SPEED,VERBOSITY.
    #[arg(long, default_value = "medium,informative")]
    user: String,
    /// Model file of the learned primitives.
    #[arg(long)]
    models: Option<PathBuf>,
    /// Episode log (JSON Lines); default a fresh out/episode-<seed>.jsonl.
    #[arg(long)]
    log: Option<PathBuf>,
    /// Overwrite the --log file.
    #[arg(long)]
    force: bool,
    /// Only print the summary, not the narration.
    #[arg(long)]
    quiet: bool,
    /// Print the summary as one JSON line (`{"summary": ..., "control_loop": ...}`) instead of
    /// text, and no narration: nothing else on stdout.
    #[arg(long)]
    json: bool,
    /// Record the episode as a rosbag2 MCAP bag (what the executive sensed and sent; complete
    /// on a halt or SIGINT too). Refused if it exists, unless --force.
    #[arg(long, value_name = "FILE.mcap")]
    bag: Option<PathBuf>,
    #[command(flatten)]
    adapt: crate::adapt::AdaptArgs,
    /// Largest --models, --config, --user-file or --reactions file read, in bytes.
    #[arg(long, default_value_t = crate::files::DEFAULT_MAX_INPUT_BYTES)]
    max_input_bytes: u64,
}

/// Flags of `tandem ros sim`.
#[derive(clap::Args)]
struct SimArgs {
    #[command(flatten)]
    common: Common,
    /// The simulated user's preferences, SPEED,VERBOSITY.
    #[arg(long, default_value = "medium,informative")]
    user: String,
    /// Spread of the simulated arm's parameters around the controller's model.
    #[arg(long, default_value_t = tandem_sim::DEFAULT_MODEL_ERROR)]
    model_error: f64,
    /// The evaluator's log (ground truth: safety, the user's reactions), JSON Lines.
    #[arg(long)]
    log: Option<PathBuf>,
    /// Overwrite the --log file.
    #[arg(long)]
    force: bool,
    /// Wait at most this long for the executive to subscribe before the episode starts, s.
    #[arg(long, default_value_t = 60.0)]
    wait: f64,
    /// Largest --config file read, in bytes.
    #[arg(long, default_value_t = crate::files::DEFAULT_MAX_INPUT_BYTES)]
    max_input_bytes: u64,
}

/// Flags of `tandem ros episodes`.
#[derive(clap::Args)]
struct EpisodesArgs {
    /// Episodes (seeds seed..seed+N).
    #[arg(long, default_value_t = 20)]
    episodes: u64,
    /// First seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Run in real time instead of lockstep.
    #[arg(long)]
    real_time: bool,
    /// Directory for the logs of both nodes (`exec-<seed>.jsonl`, `sim-<seed>.jsonl`).
    #[arg(long, default_value = "out/ros")]
    out: PathBuf,
    /// Overwrite logs in --out.
    #[arg(long)]
    force: bool,
    /// Both nodes under SCHED_FIFO at this priority (see `tandem ros exec --rt-priority`).
    #[arg(long, value_parser = clap::value_parser!(i32).range(1..=99))]
    rt_priority: Option<i32>,
}

/// Puts the calling thread (and the threads it starts from now on) under SCHED_FIFO at
/// `priority` (`--rt-priority`).
#[cfg(target_os = "linux")]
fn realtime(priority: i32) -> Result<()> {
    let param = libc::sched_param {
        sched_priority: priority,
    };
    // SAFETY: sched_setscheduler reads the parameter struct only; pid 0 is the calling thread.
    let r = unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) };
    if r != 0 {
        let e = std::io::Error::last_os_error();
        anyhow::bail!(
            "--rt-priority {priority}: cannot run under SCHED_FIFO: {e} (needs CAP_SYS_NICE, or an \
             rtprio limit of at least {priority} in /etc/security/limits.conf)"
        );
    }
    Ok(())
}

#[cfg(not(target_os = "linux"))]
fn realtime(priority: i32) -> Result<()> {
    anyhow::bail!("--rt-priority {priority}: SCHED_FIFO is supported on Linux only")
}

/// Checks up front (before anything is learned or created) that `--rt-priority` can be had:
/// switches to it and back to the normal policy.
fn check_realtime(priority: Option<i32>) -> Result<()> {
    let Some(p) = priority else { return Ok(()) };
    realtime(p)?;
    #[cfg(target_os = "linux")]
    {
        let param = libc::sched_param { sched_priority: 0 };
        // SAFETY: as in `realtime`.
        if unsafe { libc::sched_setscheduler(0, libc::SCHED_OTHER, &param) } != 0 {
            anyhow::bail!(
                "--rt-priority {p}: cannot return to the normal policy: {}",
                std::io::Error::last_os_error()
            );
        }
    }
    Ok(())
}

static INTERRUPTED: AtomicBool = AtomicBool::new(false);

/// SIGINT sets [`INTERRUPTED`]: the nodes end their episode cleanly (log, bag, exit code 130).
#[cfg(unix)]
fn catch_sigint() {
    const SIGINT: i32 = 2;
    extern "C" fn on_sigint(_: i32) {
        INTERRUPTED.store(true, Ordering::Relaxed);
    }
    unsafe extern "C" {
        fn signal(signum: i32, handler: usize) -> usize;
    }
    // SAFETY: installs a handler that only stores to an atomic (async-signal-safe).
    unsafe {
        signal(SIGINT, on_sigint as *const () as usize);
    }
}

#[cfg(not(unix))]
fn catch_sigint() {}

fn config(c: &Common, limit: u64) -> Result<RosConfig> {
    let mut cfg = match &c.config {
        Some(p) => {
            crate::files::check_input_file(p, limit, "--config")?;
            RosConfig::read(p)?
        }
        None => RosConfig::default(),
    };
    if let Some(d) = c.domain {
        cfg.domain_id = d;
        cfg.check()
            .map_err(|(k, m)| anyhow::anyhow!("--domain: {k}: {m}"))?;
    }
    Ok(cfg)
}

fn create_log(path: Option<&Path>, seed: u64, force: bool) -> Result<EpisodeLog> {
    match path {
        Some(p) => Ok(EpisodeLog::create(p, force)?),
        None => {
            let p = tandem_exec::log::fresh_default_path(Path::new("out"), seed);
            Ok(EpisodeLog::create(&p, false)?)
        }
    }
}

/// Entry point of `tandem ros`.
pub fn main(args: RosArgs) -> Result<ExitCode> {
    match args.command {
        RosCommand::Config => {
            print!("{}", RosConfig::default_toml());
            Ok(ExitCode::SUCCESS)
        }
        RosCommand::Exec(a) => exec(a),
        RosCommand::Sim(a) => sim(a),
        RosCommand::Episodes(a) => episodes(a),
    }
}

/// The watchdog's floor in lockstep, ms.
const LOCKSTEP_WATCHDOG_MS: f64 = 1000.0;

fn exec(a: ExecArgs) -> Result<ExitCode> {
    let user: UserModel = a.user.parse().context("--user")?;
    let adapt = a.adapt.enabled();
    // Checked first: --learn-outcomes alone needs a --user-file (which implies --adapt), not
    // only --adapt.
    if a.adapt.learn_outcomes && a.adapt.user_file.is_none() {
        anyhow::bail!(
            "--learn-outcomes calibrates from the transitions the --user-file recorded: add --user-file (ros exec runs one episode)"
        );
    }
    a.adapt.check()?;
    // The person's memory is read (and checked) before anything else is done.
    let user_file = match &a.adapt.user_file {
        Some(p) => crate::run::read_user_file(p, a.max_input_bytes)?,
        None => None,
    };
    // So is the --reactions table: the planner's settings, before any node or solve.
    let adapt_cfg = if adapt {
        Some(a.adapt.config(a.max_input_bytes)?)
    } else {
        None
    };
    let mut cfg = config(&a.common, a.max_input_bytes)?;
    check_realtime(a.common.rt_priority)?;
    if a.common.lockstep {
        let w = &mut cfg.watchdog;
        w.joint_states_ms = w.joint_states_ms.max(LOCKSTEP_WATCHDOG_MS);
        w.wrench_ms = w.wrench_ms.max(LOCKSTEP_WATCHDOG_MS);
    }
    tandem_control::Robot::from_spec(&a.common.robot)
        .with_context(|| format!("--robot {}", a.common.robot))?;
    // An existing --log or --bag is refused before anything is learned or created.
    for (flag, p) in [("--log", &a.log), ("--bag", &a.bag)] {
        if let Some(p) = p {
            crate::files::refuse_existing(p, a.force, flag)?;
        }
    }
    let lib = crate::run::load_library(
        a.models.clone(),
        a.max_input_bytes,
        &tandem_exec::task::TaskPackage::embedded(),
    )?;
    // The adaptive planner (its six profiles solved) once every flag and file is checked.
    // What the robot has seen this person do on earlier visits.
    let person = user_file
        .as_ref()
        .map(|f| f.outcomes.clone())
        .unwrap_or_default();
    let mut adaptive = if let Some(adapt_cfg) = adapt_cfg {
        let ad = a.adapt.planner(
            adapt_cfg,
            user_file.as_ref(),
            &person,
            &tandem_exec::belief::UserBelief::uniform(),
            a.common.seed,
        )?;
        if !a.quiet && !a.json {
            println!(
                "belief at the start ({}): {}",
                match &user_file {
                    Some(f) => format!("from {} visits", f.episodes),
                    None => "a new person, uniform prior".to_string(),
                },
                ad.belief().describe(3)
            );
        }
        Some(ad)
    } else {
        None
    };
    let mut log = create_log(a.log.as_deref(), a.common.seed, a.force)?;
    let log_path = log.path().map(Path::to_path_buf);
    if !a.quiet && !a.json {
        log = log.with_listener(|l| {
            if let Some(s) = narrate(l) {
                println!("{s}");
            }
        });
    }
    let bag = match &a.bag {
        Some(p) => {
            let b = crate::run::open_bag(p, a.force, &a.common.robot)?;
            log = log.with_listener(b.listener());
            Some((p.clone(), b))
        }
        None => None,
    };
    catch_sigint();
    if let Some(p) = a.common.rt_priority {
        realtime(p)?;
    }
    let link = DdsExecLink::new("tandem_exec", &cfg).context("ROS 2 node")?;
    eprintln!(
        "tandem_exec: domain {}, waiting for joint states on {}",
        cfg.domain_id, cfg.topics.joint_states
    );
    let opts = ExecNodeOptions {
        user_model: user,
        seed: a.common.seed,
        robot: a.common.robot.clone(),
        max_time: a.common.max_time,
        deadline: if a.common.lockstep {
            Duration::from_millis(100)
        } else {
            Duration::from_micros(900)
        },
        ..ExecNodeOptions::default()
    };
    let tap = bag
        .as_ref()
        .map(|(_, b)| -> Box<dyn tandem_exec::robot::Tap> { b.tap() });
    let out = run_exec_node(
        &lib,
        Box::new(link),
        &cfg,
        &opts,
        log,
        tap,
        &INTERRUPTED,
        adaptive.as_mut(),
    )?;
    let bag_note = match &bag {
        Some((p, b)) => {
            let sum = b
                .finish()
                .with_context(|| format!("--bag {}", p.display()))?;
            format!("; bag {} ({} messages)", p.display(), sum.message_count)
        }
        None => String::new(),
    };
    if let Some(ad) = &adaptive {
        if !a.quiet && !a.json {
            println!(
                "belief after the episode: {} (acts for {})",
                ad.belief().describe(3),
                ad.acting()
            );
        }
        // An episode cut short by SIGINT or by the robot link is not a visit to remember.
        let cut = INTERRUPTED.load(Ordering::Relaxed) || link_halt(&out.log).is_some();
        if cut && let Some(p) = &a.adapt.user_file {
            eprintln!(
                "warning: the episode was cut short; --user-file {} is left as it was",
                p.display()
            );
        } else if let Some(p) = &a.adapt.user_file {
            let mut person = person;
            person
                .add_episode(&out.log, &format!("the episode of seed {}", a.common.seed))
                .context("the person's outcome memory")?;
            let visits = user_file
                .as_ref()
                .map_or(0, |f| f.episodes)
                .saturating_add(1);
            crate::run::write_user_file(p, ad.belief(), visits, person)?;
        }
    }
    if let Some(e) = out.log_error {
        eprintln!("warning: the log could not be written completely: {e}");
    }
    let s = &out.summary;
    let st = &out.stats;
    if a.json {
        let line = ExecReport {
            summary: s.clone(),
            control_loop: *st,
        };
        println!("{}", serde_json::to_string(&line)?);
    } else {
        println!(
            "summary: seed {}: {} ({:?}) in {:.1} s; {} actions, {} replans; control loop: {} ticks, \
         {} commanded, {} held ({} refused commands), {} limited, {} braked by the speed guard \
         ({} times), {} refused messages, longest gap {:.1} ms{}{}",
            s.seed,
            if s.fitted { "FITTED" } else { "NOT FITTED" },
            s.reason,
            s.sim_time,
            s.actions,
            s.replans,
            st.ticks,
            st.commanded,
            st.held,
            st.refused,
            st.limited,
            st.guarded,
            st.guard_engaged,
            st.bad_messages,
            st.max_gap_ms,
            log_path
                .map(|p| format!("; log {}", p.display()))
                .unwrap_or_default(),
            bag_note
        );
    }
    let _ = std::io::stdout().flush();
    Ok(if INTERRUPTED.load(Ordering::Relaxed) {
        ExitCode::from(130)
    } else if link_halt(&out.log).is_some() {
        ExitCode::from(3)
    } else if s.fitted {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}

/// How the robot boundary ended the episode, if it did (robot silent, link failed, executive
/// overrun): the episode end's detail.
fn link_halt(log: &[tandem_exec::log::LogLine]) -> Option<String> {
    log.iter()
        .rev()
        .find_map(|l| match &l.record {
            tandem_exec::log::Record::EpisodeEnd { detail, .. } => Some(detail.clone()),
            _ => None,
        })
        .filter(|d| {
            d.contains("robot silent")
                || d.contains("robot link")
                || d.contains("executive overrun")
        })
}

fn sim(a: SimArgs) -> Result<ExitCode> {
    let user: UserModel = a.user.parse().context("--user")?;
    let cfg = config(&a.common, a.max_input_bytes)?;
    check_realtime(a.common.rt_priority)?;
    if !(a.wait.is_finite() && a.wait >= 0.0) {
        anyhow::bail!("--wait: a time in seconds ≥ 0, not {}", a.wait);
    }
    let sc = Scenario {
        user_model: user,
        user_true: user,
        model_error: a.model_error,
        robot: a.common.robot.clone(),
        camera_hz: Some(cfg.rates.camera),
        ..Scenario::default()
    };
    let world = tandem_exec::system::scenario_world(&sc, a.common.seed)?;
    let mut log = match &a.log {
        Some(p) => EpisodeLog::create(p, a.force)?,
        None => EpisodeLog::memory(),
    };
    catch_sigint();
    if let Some(p) = a.common.rt_priority {
        realtime(p)?;
    }
    let mut link = DdsRobotLink::new("tandem_sim", &cfg).context("ROS 2 node")?;
    // The clock starts when the executive listens (a user does not wait for a robot that is off).
    let t0 = Instant::now();
    while link
        .node()
        .remote_subscriptions::<tandem_ros::msg::JointState>(&cfg.topics.joint_states)
        == 0
    {
        if t0.elapsed().as_secs_f64() > a.wait || INTERRUPTED.load(Ordering::Relaxed) {
            anyhow::bail!(
                "no executive subscribed to {} within {} s (domain {}); start `tandem ros exec` \
                 on the same domain, or raise --wait",
                cfg.topics.joint_states,
                a.wait,
                cfg.domain_id
            );
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let opts = SimNodeOptions {
        lockstep: a.common.lockstep,
        max_time: a.common.max_time + 30.0,
        seed: a.common.seed,
        ..SimNodeOptions::default()
    };
    let out = run_sim_node(world, &mut link, &cfg, &opts, &mut log, &INTERRUPTED)?;
    if let Some(e) = log.take_error() {
        eprintln!("warning: the log could not be written completely: {e}");
    }
    println!("{}", serde_json::to_string(&out)?);
    Ok(if INTERRUPTED.load(Ordering::Relaxed) {
        ExitCode::from(130)
    } else if out.evaluation.fitted {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}

/// What `tandem ros exec --json` prints: the episode's summary and the control thread's figures.
#[derive(serde::Serialize, serde::Deserialize)]
struct ExecReport {
    summary: tandem_exec::stats::EpisodeSummary,
    control_loop: tandem_ros::exec_node::LoopStats,
}

/// After the executive node has exited, how long the robot node may take to end (its
/// `executive_timeout` is 3 s once the executive had commanded) before it is stopped.
const SIM_END_GRACE: Duration = Duration::from_secs(10);

/// A node's process, killed (and waited for) if it is still running when dropped: an early return
/// never leaves one behind.
struct Node(Option<std::process::Child>);

impl Node {
    fn child(&mut self) -> &mut std::process::Child {
        self.0.as_mut().expect("a node is taken only at the end")
    }

    /// Asks the node to end cleanly (SIGINT; elsewhere than Linux: kills it).
    fn interrupt(&mut self) {
        let c = self.child();
        #[cfg(target_os = "linux")]
        // SAFETY: sends a signal to our own child's pid.
        unsafe {
            libc::kill(c.id() as libc::pid_t, libc::SIGINT);
        }
        #[cfg(not(target_os = "linux"))]
        let _ = c.kill();
    }
}

impl Drop for Node {
    fn drop(&mut self) {
        if let Some(c) = &mut self.0
            && c.try_wait().ok().flatten().is_none()
        {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// One two-process episode: the robot node and the executive node on a domain of their own.
/// Each node's stderr goes to `<node>-<seed>.err` in `out`.
fn two_processes(
    exe: &Path,
    seed: u64,
    domain: u16,
    lockstep: bool,
    rt_priority: Option<i32>,
    out: &Path,
    force: bool,
) -> Result<(SimOutcome, bool, Option<ExecReport>)> {
    let mut common = vec![
        "--seed".to_string(),
        seed.to_string(),
        "--domain".into(),
        domain.to_string(),
    ];
    if lockstep {
        common.push("--lockstep".into());
    }
    if let Some(p) = rt_priority {
        common.push("--rt-priority".into());
        common.push(p.to_string());
    }
    let force_flag: &[&str] = if force { &["--force"] } else { &[] };
    let sim_log = out.join(format!("sim-{seed}.jsonl"));
    let exec_log = out.join(format!("exec-{seed}.jsonl"));
    let err_path = |node: &str| out.join(format!("{node}-{seed}.err"));
    let err_file = |node: &str| -> Result<std::fs::File> {
        let p = err_path(node);
        std::fs::File::create(&p).with_context(|| format!("{}", p.display()))
    };
    let (sim_err, exec_err) = (err_file("sim")?, err_file("exec")?);
    let mut sim = Node(Some(
        std::process::Command::new(exe)
            .args(["ros", "sim"])
            .args(&common)
            .arg("--log")
            .arg(&sim_log)
            .args(force_flag)
            .stdout(std::process::Stdio::piped())
            .stderr(sim_err)
            .spawn()
            .context("starting the robot node")?,
    ));
    let exec = std::process::Command::new(exe)
        .args(["ros", "exec", "--quiet", "--json"])
        .args(&common)
        .arg("--log")
        .arg(&exec_log)
        .args(force_flag)
        .stderr(exec_err)
        .output()
        .context("running the executive node")?;
    // The robot node ends by itself once the executive has gone (after its executive timeout);
    // one whose executive never commanded would wait for it to its time budget: it is
    // interrupted (SIGINT: it ends cleanly, with its log and verdict), and killed if that fails.
    let t0 = Instant::now();
    let mut interrupted = false;
    while sim.child().try_wait().context("the robot node")?.is_none() {
        if t0.elapsed() > SIM_END_GRACE && !interrupted {
            eprintln!(
                "seed {seed}: the robot node had not ended {} s after the executive exited ({}); \
                 interrupting it (see {})",
                SIM_END_GRACE.as_secs(),
                exec.status,
                err_path("exec").display()
            );
            sim.interrupt();
            interrupted = true;
        }
        if t0.elapsed() > SIM_END_GRACE + SIM_END_GRACE {
            anyhow::bail!(
                "seed {seed}: the robot node did not end after SIGINT either (killed); see {}",
                err_path("sim").display()
            );
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let sim = sim.0.take().context("the robot node")?;
    let sim = sim.wait_with_output().context("the robot node")?;
    let text = String::from_utf8_lossy(&sim.stdout);
    let line = text.lines().last().unwrap_or_default();
    let outcome: SimOutcome = serde_json::from_str(line).with_context(|| {
        format!(
            "seed {seed}: the robot node printed {line:?} (see {})",
            err_path("sim").display()
        )
    })?;
    let exec_text = String::from_utf8_lossy(&exec.stdout);
    let report = exec_text
        .lines()
        .last()
        .and_then(|l| serde_json::from_str::<ExecReport>(l).ok());
    Ok((outcome, exec.status.code() == Some(0), report))
}

fn episodes(a: EpisodesArgs) -> Result<ExitCode> {
    if a.episodes == 0 || a.episodes > 1000 {
        anyhow::bail!("--episodes: 1..=1000");
    }
    a.seed
        .checked_add(a.episodes)
        .context("--seed + --episodes overflows")?;
    std::fs::create_dir_all(&a.out).with_context(|| format!("--out {}", a.out.display()))?;
    check_realtime(a.rt_priority)?;
    let exe = std::env::current_exe().context("the tandem binary")?;
    // The in-process figure of the same seeds, with the same defaults as the nodes.
    let lib = crate::run::load_library(
        None,
        crate::files::DEFAULT_MAX_INPUT_BYTES,
        &tandem_exec::task::TaskPackage::embedded(),
    )?;
    // The robot node's camera runs at the configuration's rate (30 Hz by default); the
    // in-process run gets the same camera.
    let inproc_sc = Scenario {
        camera_hz: Some(RosConfig::default().rates.camera),
        ..Scenario::default()
    };
    println!(
        "seed  in-process           two processes        exec  violations  v near foot  guard ticks  held ticks  ended by"
    );
    let (mut in_fit, mut two_fit, mut viol) = (0, 0, 0);
    let (mut in_time, mut two_time, mut ran) = (Vec::new(), Vec::new(), 0u64);
    for i in 0..a.episodes {
        let seed = a.seed + i;
        let inproc = tandem_exec::system::run_scenario(&lib, &inproc_sc, seed, None)?;
        // Domains 200..232 (the tests' are 100..200), two per run, alternating per seed.
        let domain = 200 + (std::process::id() as u16 % 16) * 2 + (i % 2) as u16;
        let (o, exec_ok, report) = two_processes(
            &exe,
            seed,
            domain,
            !a.real_time,
            a.rt_priority,
            &a.out,
            a.force,
        )?;
        in_fit += usize::from(inproc.summary.fitted);
        two_fit += usize::from(o.evaluation.fitted);
        viol += o.evaluation.violations;
        in_time.push(inproc.summary.sim_time);
        two_time.push(o.sim_time);
        ran += 1;
        let verdict = |fitted: bool, t: f64| {
            format!(
                "{} {t:>6.1} s",
                if fitted { "fitted    " } else { "not fitted" }
            )
        };
        println!(
            "{seed:>4}  {:<19}  {:<19}  {:<4}  {:>10}  {:>9.3} m/s  {:>11}  {:>10}  {}",
            verdict(inproc.summary.fitted, inproc.summary.sim_time),
            verdict(o.evaluation.fitted, o.sim_time),
            if exec_ok { "0" } else { "≠0" },
            o.evaluation.violations,
            o.evaluation.max_speed_near_part,
            report.map_or("?".to_string(), |r| r.control_loop.guarded.to_string()),
            o.driver_holds,
            o.ended_by
        );
        if INTERRUPTED.load(Ordering::Relaxed) {
            break;
        }
    }
    let n = ran.max(1) as f64;
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v.get(v.len() / 2).copied().unwrap_or(0.0)
    };
    println!(
        "fitted: in-process {in_fit}/{ran} ({:.0} %), two processes over ROS 2 {two_fit}/{ran} \
         ({:.0} %); safety violations (two processes): {viol}; median simulated time {:.1} s \
         in-process, {:.1} s over ROS 2",
        100.0 * in_fit as f64 / n,
        100.0 * two_fit as f64 / n,
        median(&mut in_time),
        median(&mut two_time)
    );
    Ok(if two_fit as f64 >= 0.9 * n && viol == 0 {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}
