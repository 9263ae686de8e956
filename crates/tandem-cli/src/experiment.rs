//! `tandem experiment recovery|ask|speed|all`: the paper's three experiments in the simulated world.
//!
//! Prints a table per experiment (episodes, success rate, actions, replans, asks, informs, scares,
//! mean duration, plus the experiment's own columns) and its checks; `--json` prints the same figures
//! as JSON on stdout (the tables then go to stderr). The exit code is 0 when every check holds and no
//! safety bound was crossed, 1 otherwise.

use anyhow::{Context, Result};
use std::io::Write;
use std::process::ExitCode;
use tandem_exec::experiments::{ExperimentKind, ExperimentOptions, run_experiments_with};
use tandem_exec::stats::{ExperimentTable, Row};
use tandem_exec::system::{LibraryOptions, PrimitiveLibrary};

/// Which experiment.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Which {
    /// Experiment 1: recovery after the user pulls the shoe off (replanning vs a fixed plan).
    Recovery,
    /// Experiment 2: asking and informing when needed.
    Ask,
    /// Experiment 3: speed modulation per user profile, matched vs mismatched model.
    Speed,
    /// All three.
    All,
    /// Learning the user: an adaptive robot from the uniform prior against the told and a wrong
    /// model, every profile, several visits per person (issue 12).
    Adapt,
    /// Calibration: the planner's probabilities against the observed outcomes before and after
    /// calibrating from --episodes (default 200) episodes, on as many held-out ones.
    Calibrate,
}

/// Flags of `tandem experiment`.
#[derive(clap::Args)]
pub struct ExperimentArgs {
    /// Which experiment to run.
    #[arg(value_enum)]
    which: Which,
    /// Episodes per condition (default: 200 for recovery, 20 for ask, 12 for speed; adapt:
    /// visits per person, 20).
    #[arg(long)]
    episodes: Option<usize>,
    /// adapt: simulated people per profile (default 10; one person served off their speed for a
    /// visit of average length is about 1/N of the profile's motions).
    #[arg(long, value_name = "N")]
    users: Option<usize>,
    /// adapt: how the adaptive robot acts on its belief: qmdp (the expected Q under the belief),
    /// kg or kg:W (QMDP plus W times the knowledge gradient: motions whose reactions tell the
    /// profiles apart are worth more while the belief is uncertain), thompson (posterior
    /// sampling), top or top:H (the most probable profile, switching at H times likelier).
    #[arg(long, default_value = "qmdp", value_parser = parse_choice)]
    choice: tandem_exec::belief::Choice,
    /// What the adaptive robot reads people's reactions with: `none` (the hand-set domain model
    /// and remark rates), `embedded` (the shoe package's reaction table, learned from a labelled
    /// population study) or a FILE of `tandem calibrate --reactions`.
    #[arg(long, default_value = "none")]
    reactions: String,
    /// adapt: the adaptive robot never asks people about their preferences (by default it asks
    /// when the answer is worth more than the bother; `tandem run --no-ask`).
    #[arg(long)]
    no_ask: bool,
    /// adapt: the visits to come with each person that the asking robot counts a question's
    /// value for, besides this one (the belief is kept between visits; default 19, the visits
    /// over which the memory keeps an answer's worth: Σ_j 0.95^j).
    #[arg(long, value_name = "N", allow_negative_numbers = true)]
    visits_to_come: Option<f64>,
    /// adapt: the probability that a simulated person's answer to a preference question states
    /// their true preference (default 0.9; otherwise a neighbouring one).
    #[arg(long)]
    answer_true: Option<f64>,
    /// adapt: between visits the adaptive robot calibrates its outcome models by the person's
    /// own observed transitions (`tandem run --learn-outcomes`).
    #[arg(long)]
    learn_outcomes: bool,
    /// adapt: the probability that a simulated person answers a preference question vaguely
    /// ("as you like"; default 0.1).
    #[arg(long)]
    answer_vague: Option<f64>,
    /// Base seed; episode i uses seed + i.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Print the figures as JSON on stdout (tables go to stderr).
    #[arg(long)]
    json: bool,
    /// Worker threads (default: the number of cores). Episodes are seeded, so the figures do not
    /// depend on it.
    #[arg(long)]
    threads: Option<usize>,
    /// Model file of the learned primitives (learned and written there when missing or stale).
    #[arg(long)]
    models: Option<std::path::PathBuf>,
    /// Spread X of the simulated arm's parameters around the controller's model: masses and
    /// inertias ±X, centres of mass, payload, friction, sensor bias, latency (0 = exact model).
    #[arg(long, default_value_t = tandem_sim::DEFAULT_MODEL_ERROR)]
    model_error: f64,
    /// The arm: panda, ur5, baxter-left (Baxter's left arm) or FILE.urdf:ROOT:TIP (a chain of a
    /// URDF file, its base at the world origin, tool at the tip link, home mid-range). The
    /// learned primitives are in the world frame; the shipped arms are placed to reach the scene.
    #[arg(long, default_value = "panda")]
    robot: tandem_control::RobotSpec,
    /// Largest --models file read, in bytes (a larger file or a device is refused).
    #[arg(long, default_value_t = crate::files::DEFAULT_MAX_INPUT_BYTES)]
    max_input_bytes: u64,
    /// Most episodes per condition accepted by --episodes.
    #[arg(long, default_value_t = crate::files::DEFAULT_MAX_EPISODES)]
    max_episodes: usize,
    /// Plan every condition with the outcome probabilities of this calibration file.
    #[arg(long)]
    calibration: Option<std::path::PathBuf>,
    /// Prior strength of `experiment calibrate`'s calibration (pseudo-counts of the model).
    #[arg(long, default_value_t = tandem_exec::calibrate::DEFAULT_PRIOR_STRENGTH)]
    prior_strength: f64,
    /// Run the experiments on this task package (a folder, or an embedded package by name:
    /// `shoe`, the default, or `hat`); recovery, ask and speed only.
    #[arg(long, value_name = "DIR|NAME")]
    task: Option<std::path::PathBuf>,
}

/// --threads, or the number of cores.
fn threads(args: &ExperimentArgs) -> usize {
    args.threads
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
}

fn parse_choice(s: &str) -> Result<tandem_exec::belief::Choice, String> {
    tandem_exec::belief::Choice::parse(s)
}

fn fmt_row(r: &Row) -> String {
    format!(
        "{:<34} {:>5} {:>7.1}% {:>6.2} {:>6.2} {:>5.2} {:>6.2} {:>6.2} {:>7.1}",
        r.label,
        r.episodes,
        100.0 * r.success_rate,
        r.actions,
        r.replans,
        r.asks,
        r.informs,
        r.scares,
        r.mean_duration
    )
}

pub(crate) fn print_table(out: &mut dyn Write, t: &ExperimentTable) -> std::io::Result<()> {
    writeln!(out, "\n== Experiment {}: {} ==", t.name, t.title)?;
    writeln!(
        out,
        "{:<34} {:>5} {:>8} {:>6} {:>6} {:>5} {:>6} {:>6} {:>7}",
        "condition", "eps", "success", "acts", "replan", "asks", "inform", "scares", "dur[s]"
    )?;
    for r in &t.rows {
        writeln!(out, "{}", fmt_row(r))?;
    }
    writeln!(out, "per-episode means; details:")?;
    for r in &t.rows {
        writeln!(
            out,
            "  {:<32} ask-bring {:.2}  ask-still {:.2}  inform-after-rep-failure {:.2}  pull-offs {:.2}  re-grasps {:.2}  speeds s/m/q {:.0}%/{:.0}%/{:.0}%  max v near part {:.3} m/s  max F {:.1} N  violations {}  sim/wall {:.0}x  ends {:?}",
            r.label,
            r.asks_bring_part,
            r.asks_hold_still,
            r.informs_after_repeated_failure,
            r.pull_offs,
            r.regrasps,
            100.0 * r.speed_share[0],
            100.0 * r.speed_share[1],
            100.0 * r.speed_share[2],
            r.max_speed_near_part,
            r.max_force,
            r.violations,
            r.realtime_factor,
            r.reasons
        )?;
    }
    print_checks(out, &t.checks)
}

/// The checks of an experiment, one `[ok]` or `[FAIL]` line each.
pub(crate) fn print_checks(
    out: &mut dyn Write,
    checks: &[tandem_exec::stats::Check],
) -> std::io::Result<()> {
    for c in checks {
        writeln!(
            out,
            "  [{}] {}",
            if c.passed { "ok" } else { "FAIL" },
            c.what
        )?;
    }
    Ok(())
}

/// Entry point of `tandem experiment`.
pub fn main(args: ExperimentArgs) -> Result<ExitCode> {
    if args.which != Which::Adapt && args.reactions != "none" {
        anyhow::bail!(
            "--reactions is read by the adaptive robot of `experiment adapt` only; the other experiments' robots are told the user"
        );
    }
    if (args.answer_true.is_some() || args.answer_vague.is_some())
        && (args.no_ask || args.which != Which::Adapt)
    {
        anyhow::bail!(
            "--answer-true and --answer-vague are how the simulated people answer the adaptive robot's questions: `experiment adapt` without --no-ask only"
        );
    }
    let d = tandem_sim::UserParams::default();
    let user_params = tandem_sim::UserParams {
        answer_true_prob: args.answer_true.unwrap_or(d.answer_true_prob),
        answer_vague_prob: args.answer_vague.unwrap_or(d.answer_vague_prob),
        ..d
    };
    user_params.validate().map_err(|e| {
        anyhow::anyhow!("--answer-true / --answer-vague: {e} (a probability in [0, 1])")
    })?;
    if args.which != Which::Adapt && args.learn_outcomes {
        anyhow::bail!("--learn-outcomes is the adaptive robot's, of `experiment adapt` only");
    }
    if let Some(v) = args.visits_to_come {
        if !(v.is_finite() && v >= 0.0) {
            anyhow::bail!("--visits-to-come {v}: not a number of visits (>= 0)");
        }
        if args.no_ask || args.which != Which::Adapt {
            anyhow::bail!(
                "--visits-to-come is the asking robot's, of `experiment adapt` without --no-ask"
            );
        }
    }
    if args.which != Which::Adapt && args.users.is_some() {
        anyhow::bail!(
            "--users (people per profile) is `experiment adapt`'s only; the other experiments run --episodes episodes per condition"
        );
    }
    let users = args
        .users
        .unwrap_or(tandem_exec::adapt::DEFAULT_USERS_PER_PROFILE);
    if args.which != Which::Adapt && args.no_ask {
        anyhow::bail!(
            "--no-ask is the adaptive robot's, of `experiment adapt` only; the other experiments' robots are told the user"
        );
    }
    let kinds: Vec<ExperimentKind> = match args.which {
        Which::Recovery => vec![ExperimentKind::Recovery],
        Which::Ask => vec![ExperimentKind::Ask],
        Which::Speed => vec![ExperimentKind::Speed],
        Which::All => vec![
            ExperimentKind::Recovery,
            ExperimentKind::Ask,
            ExperimentKind::Speed,
        ],
        Which::Adapt => Vec::new(),
        Which::Calibrate => return calibrate_main(args),
    };
    if args.which == Which::Adapt && args.task.is_some() {
        anyhow::bail!(
            "experiment adapt plans with the default package's profiles; leave out --task"
        );
    }
    if args.which == Which::Adapt {
        crate::files::check_episodes(args.seed, args.episodes.unwrap_or(20), args.max_episodes)?;
        if !(1..=1000).contains(&users) {
            anyhow::bail!("--users {users}: must be in 1..=1000");
        }
        // Person u of 6 * users starts at seed + u * max(visits, 1000).
        let visits = args.episodes.unwrap_or(20) as u64;
        let last = (6 * users as u64)
            .checked_mul(visits.max(1000))
            .and_then(|x| x.checked_add(visits))
            .and_then(|x| args.seed.checked_add(x));
        if last.is_none() {
            anyhow::bail!(
                "--seed {}: the people's seeds (seed + person * max(visits, 1000) + visit) overflow a 64-bit seed",
                args.seed
            );
        }
        if args.calibration.is_some() {
            anyhow::bail!(
                "experiment adapt plans with the hand-set profiles; --calibration is not supported with it (yet)"
            );
        }
    }
    for k in &kinds {
        crate::files::check_episodes(
            args.seed,
            args.episodes.unwrap_or(k.default_episodes()),
            args.max_episodes,
        )?;
    }
    if let Some(t) = args.threads
        && !(1..=1024).contains(&t)
    {
        anyhow::bail!("--threads {t}: must be in 1..=1024");
    }
    // A bad robot is reported before anything is learned or run.
    tandem_control::Robot::from_spec(&args.robot)
        .with_context(|| format!("--robot {}", args.robot))?;
    let calibration = match &args.calibration {
        Some(p) => Some(crate::calibrate::load(p, args.max_input_bytes)?),
        None => None,
    };
    let task = match &args.task {
        Some(t) => {
            let pkg = crate::task::resolve(t)?;
            let default = tandem_exec::task::TaskPackage::embedded();
            if calibration.is_some() && !std::sync::Arc::ptr_eq(&pkg, &default) {
                anyhow::bail!(
                    "--task {} with --calibration: a calibration is of the default package's ({}) domain",
                    t.display(),
                    default.name
                );
            }
            pkg
        }
        None => tandem_exec::task::TaskPackage::embedded(),
    };
    let t0 = std::time::Instant::now();
    let lib = load_library(&args, t0, &task)?;
    crate::task::check_models(&task, &lib)?;
    let opts = ExperimentOptions {
        episodes: args.episodes,
        seed: args.seed,
        threads: threads(&args),
        model_error: args.model_error,
        robot: args.robot.clone(),
        calibration,
        task,
    };
    let stdout = std::io::stdout();
    let stderr = std::io::stderr();
    // All episodes of all the experiments in one pool (no worker idles at an experiment's end),
    // with a progress bar on stderr (hidden when stderr is not a terminal).
    let bar = indicatif::ProgressBar::new(0);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{bar:40} {pos}/{len} episodes  {elapsed} elapsed, {eta} left",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let on_episode = |_, total: usize| {
        if bar.length() != Some(total as u64) {
            bar.set_length(total as u64);
        }
        bar.inc(1);
    };
    if args.which == Which::Adapt {
        let aopts = tandem_exec::adapt::AdaptOptions {
            users_per_profile: users,
            episodes: args.episodes.unwrap_or(20),
            seed: args.seed,
            threads: opts.threads,
            model_error: args.model_error,
            robot: args.robot.clone(),
            adapt: tandem_exec::belief::AdaptConfig {
                choice: args.choice,
                reactions: crate::calibrate::load_reactions(
                    &args.reactions,
                    args.max_input_bytes,
                    args.choice,
                )?,
                ask: (!args.no_ask).then(|| {
                    tandem_exec::belief::AskPolicy::default()
                        .with_visits_to_come(args.visits_to_come)
                }),
                ..Default::default()
            },
            user_params,
            learn_outcomes: args.learn_outcomes,
        };
        let rep = tandem_exec::adapt::run_adapt(&lib, &aopts, &on_episode);
        bar.finish_and_clear();
        return crate::adapt_report::finish(&rep?, args.json, t0);
    }
    let tables = run_experiments_with(&kinds, &opts, &lib, &on_episode);
    bar.finish_and_clear();
    let tables = tables?;
    for t in &tables {
        if args.json {
            print_table(&mut stderr.lock(), t)?;
        } else {
            print_table(&mut stdout.lock(), t)?;
        }
    }
    let violations: usize = tables.iter().map(|t| t.violations()).sum();
    let failed: Vec<&str> = tables
        .iter()
        .flat_map(|t| {
            t.checks
                .iter()
                .filter(|c| !c.passed)
                .map(|c| c.what.as_str())
        })
        .collect();
    let wall = t0.elapsed().as_secs_f64();
    if args.json {
        let v = serde_json::json!({
            "experiments": tables,
            "safety_violations": violations,
            "failed_checks": failed,
            "wall_seconds": wall,
        });
        writeln!(stdout.lock(), "{}", serde_json::to_string_pretty(&v)?)?;
    }
    let mut e = stderr.lock();
    writeln!(e, "\ntotal wall time {wall:.1} s")?;
    if violations > 0 {
        writeln!(
            e,
            "SAFETY: {violations} violation(s) of the speed/force bounds: the run FAILS"
        )?;
    } else {
        writeln!(
            e,
            "safety: no violation of the speed bound near the body part or of the force proxy"
        )?;
    }
    if !failed.is_empty() {
        writeln!(e, "{} check(s) failed", failed.len())?;
    }
    Ok(if violations == 0 && failed.is_empty() {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(crate::files::EXIT_VERDICT)
    })
}

/// The primitives, from the --models cache or learned (and cached), with a warning for each that
/// did not converge.
fn load_library(
    args: &ExperimentArgs,
    t0: std::time::Instant,
    task: &tandem_exec::task::TaskPackage,
) -> Result<PrimitiveLibrary> {
    let lib_opts = LibraryOptions {
        path: args.models.clone(),
        ..LibraryOptions::default()
    }
    .for_task(task);
    crate::files::prepare_cache(lib_opts.resolved_path().as_deref(), args.max_input_bytes)?;
    let (lib, learned) = PrimitiveLibrary::load_or_learn(&lib_opts)?;
    if learned {
        eprintln!(
            "learned the motion primitives ({:.1} s){}",
            t0.elapsed().as_secs_f64(),
            lib_opts
                .resolved_path()
                .map(|p| format!(", cached in {}", p.display()))
                .unwrap_or_default()
        );
    }
    crate::files::warn_unconverged(&lib);
    Ok(lib)
}

/// `tandem experiment calibrate` (`tandem_exec::calibrate::experiment`): 3 × --episodes
/// episodes; exits 1 when a check fails (the gap not halved, a safety violation).
fn calibrate_main(args: ExperimentArgs) -> Result<ExitCode> {
    use tandem_exec::calibrate::experiment::{CalibrateOptions, run};
    let episodes = args.episodes.unwrap_or(200);
    // Training seeds seed..seed+n, test seeds seed+n..seed+2n.
    crate::files::check_episodes(args.seed, 2 * episodes.max(1), 2 * args.max_episodes)?;
    if args.calibration.is_some() {
        anyhow::bail!("experiment calibrate learns its own calibration; leave out --calibration");
    }
    if let Some(t) = args.threads
        && !(1..=1024).contains(&t)
    {
        anyhow::bail!("--threads {t}: must be in 1..=1024");
    }
    tandem_control::Robot::from_spec(&args.robot)
        .with_context(|| format!("--robot {}", args.robot))?;
    if args.task.is_some() {
        anyhow::bail!("experiment calibrate runs the default package; leave out --task");
    }
    let t0 = std::time::Instant::now();
    let lib = load_library(&args, t0, &tandem_exec::task::TaskPackage::embedded())?;
    let opts = CalibrateOptions {
        episodes,
        seed: args.seed,
        threads: threads(&args),
        model_error: args.model_error,
        robot: args.robot.clone(),
        prior_strength: args.prior_strength,
    };
    let bar = indicatif::ProgressBar::new(3 * episodes as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{bar:40} {pos}/{len} episodes  {elapsed} elapsed, {eta} left",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let report = run(&lib, &opts, &|| bar.inc(1));
    bar.finish_and_clear();
    let report = report?;
    let text = crate::calibrate::experiment_table(&report);
    if args.json {
        eprint!("{text}");
        crate::files::out(&(serde_json::to_string_pretty(&report)? + "\n"))?;
    } else {
        crate::files::out(&text)?;
    }
    eprintln!("\ntotal wall time {:.1} s", t0.elapsed().as_secs_f64());
    Ok(if report.checks.iter().all(|c| c.passed) {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(crate::files::EXIT_VERDICT)
    })
}
