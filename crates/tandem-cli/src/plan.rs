//! `tandem plan`: solve a PPDDL problem and report the policy (figures, JSON, DOT).
//!
//! Exit codes (README "Limits and exit codes", the CLI's one scheme in `files.rs`): 0 solved,
//! every figure computed to its tolerance; 2 bad input (unreadable or invalid PPDDL, a bad flag, a
//! task the solver refuses, an output that would replace a file without `--force`) or an output
//! file that could not be written; 3 a limit
//! stopped the solve before its tolerance (the message names the limit, the flag that raises it
//! and the residual); 4 no finite answer (the iteration diverges: the criterion is unbounded).
//! `--solver brtdp` (anytime, with bounds) exits 0 when its bounds met (solved to optimality within
//! the tolerance) and 3 when a limit stopped it: it then still prints its report, labelled "not
//! solved to optimality", with the lower and upper bound reached.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use clap::builder::TypedValueParser as _;
use serde::Serialize;
use tandem_mdp::{
    Criterion, DeadEnds, HeuristicKind, Limits, MdpError, PlanConfig, Policy, SolverKind, export,
};

// Exit codes: the CLI's one scheme (crate::files): a write error is bad output like bad input,
// a limit that stops a solve is a result short of its tolerance.
use crate::files::{EXIT_DIVERGED, EXIT_INPUT, EXIT_NOT_CONVERGED as EXIT_LIMIT};
const EXIT_WRITE: u8 = EXIT_INPUT;

/// Flags of `tandem plan`.
#[derive(clap::Args)]
pub struct PlanArgs {
    /// PPDDL domain file (may also hold the problem, as the IPPC files do).
    pub domain: PathBuf,
    /// PPDDL problem file (optional when the domain file holds the problem).
    pub problem: Option<PathBuf>,
    /// Solver: value iteration (exact reference), LRTDP (heuristic search), or the all-outcomes
    /// determinisation replanner (FF-Replan baseline).
    #[arg(long, value_enum, default_value = "lrtdp")]
    pub solver: SolverArg,
    /// LRTDP's admissible heuristic: `pdb` (the default: h_max on the all-outcomes
    /// determinisation, then, once 2048 states are expanded, the max of h_max and a probabilistic
    /// pattern database, which keeps the outcome probabilities), h_max alone, LM-cut (Helmert &
    /// Domshlak 2009; max(LM-cut, h_max) where conditional effects or disjunctive conditions had
    /// to be relaxed; fewer expansions, more time per state), or zero. Only for `--solver lrtdp`
    /// and `--solver brtdp` (its lower bound).
    #[arg(long, value_enum, default_value = "pdb")]
    pub heuristic: HeuristicArg,
    /// Criterion: optimise the expected reward (goal reward included) in the direction of the
    /// problem's `(:metric maximize|minimize (reward))` (maximise without one), or minimise the
    /// expected cost to the goal (unit action costs, or the action rewards as costs when the domain
    /// has them). Ties go to higher goal probability, then fewer expected steps.
    #[arg(long, value_enum, default_value = "reward")]
    pub criterion: CriterionArg,
    /// Treat dead ends with this fixed penalty (giving up costs P) instead of the default
    /// lexicographic "maximise goal probability first".
    #[arg(long, value_name = "P", allow_negative_numbers = true)]
    pub dead_end_penalty: Option<f64>,
    /// Maximise the expected total reward discounted by GAMMA in (0, 1) (for tasks whose
    /// undiscounted reward is unbounded, e.g. IPPC 2008 sysAdmin-SLP): value iteration over the
    /// reachable states, whatever --solver says; the report gives the discounted value and the
    /// chosen policy's undiscounted goal probability, expected reward and steps. Needs
    /// `--criterion reward`; not with --dead-end-penalty, --simulate, --dot or --policy.
    #[arg(long, value_name = "GAMMA")]
    pub discount: Option<f64>,
    /// Also simulate N episodes (Monte Carlo) of the closed loop.
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..))]
    pub simulate: Option<u64>,
    /// Seed of the simulation and of LRTDP's trials.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Cap on the actions of one simulated episode.
    #[arg(long, default_value_t = 10_000)]
    pub max_steps: usize,
    /// Print the report as JSON.
    #[arg(long)]
    pub json: bool,
    /// Write the policy graph (states reachable under the policy) as Graphviz DOT.
    #[arg(long, value_name = "FILE")]
    pub dot: Option<PathBuf>,
    /// Write the policy (state -> action, value, goal probability) as JSON.
    #[arg(long, value_name = "FILE")]
    pub policy: Option<PathBuf>,
    /// Replace an existing --dot/--policy file (never an input file; a device is written in
    /// place, a symbolic link keeps pointing at its rewritten target).
    #[arg(long)]
    pub force: bool,
    /// Limit: states interned by the solver.
    #[arg(long, value_name = "N", default_value_t = Limits::default().max_states,
          value_parser = clap::value_parser!(u64).range(1..=u32::MAX as u64 - 1).map(|v| v as usize))]
    pub max_states: usize,
    /// Limit: estimated memory of the state store and solver tables, in MiB.
    #[arg(long, value_name = "MIB", default_value_t = (Limits::default().max_memory_bytes >> 20) as u64,
          value_parser = clap::value_parser!(u64).range(1..=1 << 30))]
    pub max_memory_mb: u64,
    /// Limit: wall-clock seconds of the solve (and, separately, of the evaluation).
    #[arg(long, value_name = "S", default_value_t = Limits::default().max_seconds,
          value_parser = positive_seconds, allow_negative_numbers = true)]
    pub max_seconds: f64,
    /// Limit: LRTDP trials.
    #[arg(long, value_name = "N", default_value_t = Limits::default().max_trials,
          value_parser = clap::value_parser!(u64).range(1..=u32::MAX as u64).map(|v| v as usize))]
    pub max_trials: usize,
    /// Limit: sweeps of each Gauss-Seidel iteration (value iteration, goal probabilities,
    /// evaluation).
    #[arg(long, value_name = "N", default_value_t = Limits::default().max_sweeps,
          value_parser = clap::value_parser!(u64).range(1..=u32::MAX as u64).map(|v| v as usize))]
    pub max_sweeps: usize,
    /// Limit: size of each PPDDL input file, in MiB.
    #[arg(long, value_name = "MIB", default_value_t = tandem_ppddl::MAX_FILE_BYTES >> 20,
          value_parser = clap::value_parser!(u64).range(1..=1 << 20))]
    pub max_file_mb: u64,
    /// Limit: candidate parameter bindings of one action schema during grounding.
    #[arg(long, value_name = "N", default_value_t = tandem_ppddl::MAX_BINDINGS,
          value_parser = clap::value_parser!(u64).range(1..=u32::MAX as u64).map(|v| v as usize))]
    pub max_bindings: usize,
    /// Limit: outcomes of one ground action.
    #[arg(long, value_name = "N", default_value_t = tandem_ppddl::MAX_OUTCOMES,
          value_parser = clap::value_parser!(u64).range(1..=u32::MAX as u64).map(|v| v as usize))]
    pub max_outcomes: usize,
    /// Limit: condition and effect nodes of the grounded task.
    #[arg(long, value_name = "N", default_value_t = tandem_ppddl::MAX_GROUND_SIZE,
          value_parser = clap::value_parser!(u64).range(1..=u32::MAX as u64).map(|v| v as usize))]
    pub max_ground_size: usize,
}

impl PlanArgs {
    /// The solver limits of the flags.
    fn limits(&self) -> Limits {
        Limits {
            max_states: self.max_states,
            max_memory_bytes: usize::try_from(self.max_memory_mb << 20).unwrap_or(usize::MAX),
            max_seconds: self.max_seconds,
            max_trials: self.max_trials,
            max_sweeps: self.max_sweeps,
        }
    }

    /// `--criterion` and `--dead-end-penalty`.
    fn objective(&self) -> (Criterion, DeadEnds) {
        let criterion = match self.criterion {
            CriterionArg::Reward => Criterion::Reward,
            CriterionArg::Cost => Criterion::Cost,
        };
        let dead_ends = match self.dead_end_penalty {
            Some(p) => DeadEnds::Penalty(p),
            None => DeadEnds::Lexicographic,
        };
        (criterion, dead_ends)
    }

    /// `--heuristic`.
    fn heuristic_kind(&self) -> HeuristicKind {
        match self.heuristic {
            HeuristicArg::Lmcut => HeuristicKind::LmCut,
            HeuristicArg::Hmax => HeuristicKind::HMax,
            HeuristicArg::Zero => HeuristicKind::Zero,
            HeuristicArg::Pdb => HeuristicKind::Pdb,
        }
    }
}

fn positive_seconds(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(v),
        _ => Err(format!("`{s}` is not a positive number of seconds")),
    }
}

/// Prints `e` (with what was being done) and returns its exit code.
fn fail(what: &str, e: &MdpError) -> ExitCode {
    eprintln!("error: {what}: {e}");
    ExitCode::from(match e {
        MdpError::Limit { .. } => EXIT_LIMIT,
        MdpError::NoConvergence { .. } => EXIT_DIVERGED,
        MdpError::Io { .. } => EXIT_WRITE,
        MdpError::StateSize { .. }
        | MdpError::NegativeCost { .. }
        | MdpError::Invalid(_)
        | MdpError::RewardRange { .. } => EXIT_INPUT,
    })
}

/// Whether two output paths name the same file: the same path once made absolute and rid of `.`
/// components and of symbolic links in its directory (`a.dot` and `./a.dot`).
fn same_path(a: &Path, b: &Path) -> bool {
    let norm = |p: &Path| -> Option<std::path::PathBuf> {
        let abs = std::path::absolute(p).ok()?;
        let dir = abs.parent()?;
        let dir = std::fs::canonicalize(dir).unwrap_or_else(|_| dir.to_path_buf());
        Some(dir.join(abs.file_name()?))
    };
    a == b || matches!((norm(a), norm(b)), (Some(x), Some(y)) if x == y)
}

/// Refuses an output path that would replace an input file (always), anything that exists without
/// `--force` (as every output of the CLI: with it a regular file is replaced, a device written in
/// place), or a directory.
fn check_output(flag: &str, out: &Path, inputs: &[&Path], force: bool) -> Result<(), String> {
    let Ok(meta) = std::fs::metadata(out) else {
        if std::fs::symlink_metadata(out).is_ok() {
            return Err(format!(
                "{flag} {}: a dangling symbolic link; not followed",
                out.display()
            ));
        }
        return Ok(());
    };
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        for i in inputs {
            if let Ok(m) = std::fs::metadata(i)
                && m.dev() == meta.dev()
                && m.ino() == meta.ino()
            {
                return Err(format!(
                    "{flag} {} is the input file {}; refusing to overwrite it (even with --force)",
                    out.display(),
                    i.display()
                ));
            }
        }
    }
    #[cfg(not(unix))]
    let _ = inputs;
    if meta.is_dir() {
        return Err(format!("{flag} {} is a directory", out.display()));
    }
    if !force {
        return Err(format!(
            "{flag} {} already exists; pass --force to write it, or choose another file",
            out.display()
        ));
    }
    Ok(())
}

/// `--solver` values.
#[derive(Clone, Copy, clap::ValueEnum)]
pub enum SolverArg {
    /// Value iteration over the reachable states.
    Vi,
    /// Labeled RTDP with an admissible heuristic (`--heuristic`).
    Lrtdp,
    /// Determinisation replanner.
    Replan,
    /// Bounded RTDP (McMahan, Likhachev & Gordon, ICML 2005): anytime, with a lower and an
    /// upper bound on the optimal value at the start (lower from `--heuristic`, upper from the
    /// dead-end penalty or, lexicographically, from closed policies); when a limit stops it, the
    /// bounds, the gap and the policy greedy on the upper bound are reported (exit 3).
    Brtdp,
}

/// `--heuristic` values.
#[derive(Clone, Copy, clap::ValueEnum)]
pub enum HeuristicArg {
    /// LM-cut.
    Lmcut,
    /// h_max.
    Hmax,
    /// h = 0.
    Zero,
    /// h_max, then max(h_max, a probabilistic pattern database: the exact expected cost of a
    /// projection onto the goal's facts and their causal ancestors, within 32768 abstract
    /// states) once 2048 states are expanded (the default).
    Pdb,
}

/// `--criterion` values.
#[derive(Clone, Copy, clap::ValueEnum)]
pub enum CriterionArg {
    /// Maximise expected total reward.
    Reward,
    /// Minimise expected cost to the goal.
    Cost,
}

/// The report (`--json`). `value` is in criterion units: with lexicographic dead ends, conditioned
/// on reaching the goal; with a penalty, the unconditional figure charging P per failure.
/// `expected_steps` ends episodes at the goal or where the policy has no action.
/// `states_reachable` counts the states interned (for `vi`: every reachable state; for `lrtdp`
/// and `replan`: those touched), `states_expanded` those whose successors were generated.
#[derive(Serialize)]
struct Report {
    domain: String,
    problem: String,
    solver: &'static str,
    /// LRTDP's heuristic (`--heuristic`); absent for the other solvers.
    #[serde(skip_serializing_if = "Option::is_none")]
    heuristic: Option<&'static str>,
    /// With `--heuristic pdb`, once the search has built it: the pattern's facts and the
    /// projection's abstract states.
    #[serde(skip_serializing_if = "Option::is_none")]
    pattern_database: Option<tandem_mdp::solver::PdbStats>,
    criterion: &'static str,
    /// Direction of the reward criterion: the problem's `(:metric maximize|minimize (reward))`.
    metric: &'static str,
    dead_ends: String,
    value: Option<f64>,
    goal_probability: f64,
    expected_steps: Option<f64>,
    expected_steps_given_goal: Option<f64>,
    expected_reward: Option<f64>,
    states_reachable: usize,
    states_expanded: usize,
    policy_states: usize,
    first_action: Option<String>,
    seconds: f64,
    fallback: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    success_rate: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    mean_reward: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    mean_steps: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    runs: Option<usize>,
}

fn opt(x: Option<f64>) -> String {
    x.map_or_else(|| "infinite".to_string(), |v| format!("{v:.6}"))
}

/// The report of `--discount` (`--json`): `discounted_value` and its `error_bound` are of the
/// discounted criterion; `goal_probability`, `expected_reward` and `expected_steps` are the
/// chosen policy's, undiscounted (the last two only when it reaches the goal surely).
#[derive(Serialize)]
struct DiscountReport {
    domain: String,
    problem: String,
    solver: &'static str,
    criterion: &'static str,
    metric: &'static str,
    discount: f64,
    discounted_value: f64,
    error_bound: f64,
    goal_probability: f64,
    expected_reward: Option<f64>,
    expected_steps: Option<f64>,
    states_reachable: usize,
    policy_states: usize,
    sweeps: usize,
    first_action: Option<String>,
    seconds: f64,
}

/// `tandem plan --discount GAMMA`: [`tandem_mdp::solve_discounted`] from the initial state.
fn discounted(args: &PlanArgs, task: tandem_ppddl::Task, gamma: f64) -> anyhow::Result<ExitCode> {
    let refuse = |why: &str| {
        eprintln!("error: --discount {why}");
        Ok(ExitCode::from(EXIT_INPUT))
    };
    if matches!(args.criterion, CriterionArg::Cost) {
        return refuse("is a reward criterion: use it with --criterion reward");
    }
    if args.dead_end_penalty.is_some() {
        return refuse("has no dead-end penalty (a state without actions is worth 0)");
    }
    if args.simulate.is_some() || args.dot.is_some() || args.policy.is_some() {
        return refuse("reports figures only: drop --simulate, --dot and --policy");
    }
    if matches!(args.solver, SolverArg::Brtdp) {
        return refuse("is solved by value iteration: drop --solver brtdp");
    }
    let limits = args.limits();
    let t0 = Instant::now();
    let mut store = tandem_mdp::StateStore::with_limits(&task, limits);
    let init = match store.intern(&task, &task.init) {
        Ok(i) => i,
        Err(e) => return Ok(fail("planning failed", &e)),
    };
    let cfg = tandem_mdp::DiscountConfig {
        gamma,
        epsilon: 1e-9,
        max_sweeps: args.max_sweeps,
    };
    let sol = match tandem_mdp::solve_discounted(&task, &mut store, init, cfg) {
        Ok(s) => s,
        Err(e) => return Ok(fail("planning failed", &e)),
    };
    let seconds = t0.elapsed().as_secs_f64();
    let metric = if task.metric == tandem_ppddl::Metric::MinimizeReward {
        "minimize"
    } else {
        "maximize"
    };
    let report = DiscountReport {
        domain: task.domain.clone(),
        problem: task.problem.clone(),
        solver: "vi",
        criterion: "reward",
        metric,
        discount: gamma,
        discounted_value: sol.discounted_value,
        error_bound: sol.error_bound,
        goal_probability: sol.goal_probability,
        expected_reward: sol.expected_reward,
        expected_steps: sol.expected_steps,
        states_reachable: sol.states,
        policy_states: sol.policy_states,
        sweeps: sol.sweeps,
        first_action: sol.policy[init as usize].map(|a| task.actions[a as usize].name.clone()),
        seconds,
    };
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        println!(
            "{} / {}: vi (reward, {}, discount {})",
            report.domain, report.problem, report.metric, gamma
        );
        println!(
            "  discounted value  {:.6} (within {:.1e})",
            report.discounted_value, report.error_bound
        );
        println!(
            "  goal probability  {:.6} (undiscounted, of this policy)",
            report.goal_probability
        );
        let unsure = "not evaluated (the goal is not reached surely)".to_string();
        let fig = |x: Option<f64>| x.map_or_else(|| unsure.clone(), |v| format!("{v:.6}"));
        println!(
            "  expected reward   {} (undiscounted)",
            fig(report.expected_reward)
        );
        println!("  expected steps    {}", fig(report.expected_steps));
        println!(
            "  first action      {}",
            report.first_action.as_deref().unwrap_or("(none)")
        );
        println!(
            "  states            {} reachable, {} under the policy, {} sweeps",
            report.states_reachable, report.policy_states, report.sweeps
        );
        println!("  solve time        {:.4} s", report.seconds);
    }
    Ok(ExitCode::SUCCESS)
}

/// The report of `--solver brtdp` (`--json`). `value_lower` / `value_upper` bound the optimal
/// value at the start in criterion units (as `value` of the other solvers; `null`: unbounded on
/// that side), `gap` is their difference. `steps_lower` / `steps_upper` bound the expected steps
/// where the minimised cost is the step count (unit costs, e.g. the reward criterion on a task
/// without action rewards, whose value is the goal reward). `goal_probability_lower` /
/// `goal_probability_upper` bound P* in the lexicographic model. `policy_*` are the exact figures
/// of the policy greedy on the upper bound, when it is certified (its cost is at most the upper
/// bound) and its evaluation fits the limits.
#[derive(Serialize)]
struct BoundsReport {
    domain: String,
    problem: String,
    solver: &'static str,
    heuristic: &'static str,
    criterion: &'static str,
    metric: &'static str,
    dead_ends: String,
    /// Whether the bounds met (to the tolerance): solved to optimality.
    solved: bool,
    status: String,
    /// The limit that stopped the solve (`seconds`, `memory`, `states`, `trials`), if any.
    stopped_by: Option<tandem_mdp::Limit>,
    stop_message: Option<String>,
    value_lower: Option<f64>,
    value_upper: Option<f64>,
    gap: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    steps_lower: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    steps_upper: Option<Option<f64>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    goal_probability_lower: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    goal_probability_upper: Option<f64>,
    /// Whether the reported policy is the certified one (greedy on a finite upper bound); if not,
    /// `first_action` is greedy on the lower bound and the policy is not evaluated.
    policy_certified: bool,
    first_action: Option<String>,
    policy_value: Option<f64>,
    policy_goal_probability: Option<f64>,
    policy_expected_steps: Option<f64>,
    policy_states: Option<usize>,
    #[serde(skip_serializing_if = "Option::is_none")]
    policy_note: Option<String>,
    trials: usize,
    states_interned: usize,
    states_expanded: usize,
    /// The RFF closure's work, where it ran (`tandem_mdp::brtdp::ClosureReport`).
    #[serde(skip_serializing_if = "Option::is_none")]
    closure: Option<tandem_mdp::brtdp::ClosureReport>,
    seconds: f64,
}

/// `tandem plan --solver brtdp`: [`tandem_mdp::solve_bounded`] from the initial state, then the
/// exact evaluation of its certified policy (with its own time budget, as for the other solvers).
fn bounded(args: &PlanArgs, task: tandem_ppddl::Task) -> anyhow::Result<ExitCode> {
    if args.simulate.is_some() || args.dot.is_some() || args.policy.is_some() {
        eprintln!(
            "error: --solver brtdp reports figures only: drop --simulate, --dot and --policy"
        );
        return Ok(ExitCode::from(EXIT_INPUT));
    }
    let (criterion, dead_ends) = args.objective();
    let heuristic = args.heuristic_kind();
    let obj = match tandem_mdp::Objective::new(&task, criterion, dead_ends) {
        Ok(o) => o,
        Err(e) => return Ok(fail("planning failed", &e)),
    };
    let limits = args.limits();
    let t0 = Instant::now();
    let mut store = tandem_mdp::StateStore::with_limits(&task, limits);
    let init = match store.intern(&task, &task.init) {
        Ok(i) => i,
        Err(e) => return Ok(fail("planning failed", &e)),
    };
    let cfg = tandem_mdp::BrtdpConfig {
        heuristic,
        seed: args.seed,
        max_trials: args.max_trials,
        ..tandem_mdp::BrtdpConfig::default()
    };
    let sol = match tandem_mdp::solve_bounded(&task, &mut store, init, &obj, cfg) {
        Ok(s) => s,
        Err(e) => return Ok(fail("planning failed", &e)),
    };
    let seconds = t0.elapsed().as_secs_f64();
    let (value_lower, value_upper) = sol.report_bounds(&obj);
    let gap = match (value_lower, value_upper) {
        (Some(l), Some(u)) => Some(u - l),
        _ => None,
    };
    let fin = |x: f64| x.is_finite().then_some(x);
    let (steps_lower, steps_upper) = if obj.unit_cost {
        (Some(sol.lower), Some(fin(sol.upper)))
    } else {
        (None, None)
    };
    let (goal_probability_lower, goal_probability_upper) = match dead_ends {
        DeadEnds::Lexicographic => (Some(if sol.certified { 1.0 } else { 0.0 }), Some(1.0)),
        DeadEnds::Penalty(_) => (None, None),
    };
    let mut policy_note = None;
    let eval = if sol.certified {
        store.restart_clock();
        match sol.evaluate_policy(&task, &mut store, &obj) {
            Some(Ok(e)) => Some(e),
            Some(Err(e)) => {
                policy_note = Some(format!("the policy was not evaluated: {e}"));
                None
            }
            None => None,
        }
    } else {
        policy_note = Some(
            "no certified policy yet (the upper bound at the start is infinite): the first \
             action is greedy on the lower bound"
                .to_string(),
        );
        None
    };
    let status = if sol.converged {
        "solved to optimality (the bounds met)".to_string()
    } else {
        format!(
            "not solved to optimality: stopped by the {} limit",
            sol.stopped_by.map_or("?", |l| l.name())
        )
    };
    let report = BoundsReport {
        domain: task.domain.clone(),
        problem: task.problem.clone(),
        solver: "brtdp",
        heuristic: heuristic.name(),
        criterion: criterion.name(),
        metric: obj.direction(),
        dead_ends: match dead_ends {
            DeadEnds::Lexicographic => "lexicographic".to_string(),
            DeadEnds::Penalty(p) => format!("penalty {p}"),
        },
        solved: sol.converged,
        status,
        stopped_by: sol.stopped_by,
        stop_message: sol.stop_message.clone(),
        value_lower,
        value_upper,
        gap,
        steps_lower,
        steps_upper,
        goal_probability_lower,
        goal_probability_upper,
        policy_certified: sol.certified,
        first_action: sol.first_action.map(|a| task.actions[a].name.clone()),
        policy_value: eval.as_ref().and_then(|e| e.value),
        policy_goal_probability: eval.as_ref().map(|e| e.goal_probability),
        policy_expected_steps: eval.as_ref().and_then(|e| e.expected_steps),
        policy_states: eval.as_ref().map(|e| e.chain_states),
        policy_note,
        trials: sol.trials,
        states_interned: store.len(),
        states_expanded: sol.states_expanded,
        closure: sol.closure,
        seconds,
    };
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        let crit = match criterion {
            Criterion::Reward => format!("reward, {}", report.metric),
            Criterion::Cost => "cost".to_string(),
        };
        println!(
            "{} / {}: brtdp with {} ({crit}, dead ends {})",
            report.domain, report.problem, report.heuristic, report.dead_ends
        );
        println!("  status            {}", report.status);
        let b =
            |x: Option<f64>, none: &str| x.map_or_else(|| none.to_string(), |v| format!("{v:.6}"));
        println!(
            "  optimal value     in [{}, {}], gap {}",
            b(report.value_lower, "-inf"),
            b(report.value_upper, "+inf"),
            b(report.gap, "infinite")
        );
        if let (Some(l), Some(u)) = (report.steps_lower, report.steps_upper) {
            println!("  expected steps    optimal in [{l:.6}, {}]", b(u, "+inf"));
        }
        if let (Some(l), Some(u)) = (report.goal_probability_lower, report.goal_probability_upper) {
            println!("  goal probability  optimal in [{l:.6}, {u:.6}]");
        }
        println!(
            "  first action      {}",
            report.first_action.as_deref().unwrap_or("(none)")
        );
        if let Some(e) = &eval {
            println!(
                "  policy            value {}, goal probability {:.6}, expected steps {} ({} states)",
                b(e.value, "infinite"),
                e.goal_probability,
                b(e.expected_steps, "infinite"),
                e.chain_states
            );
        }
        if let Some(n) = &report.policy_note {
            println!("  note              {n}");
        }
        println!(
            "  states            {} interned, {} expanded; {} trials",
            report.states_interned, report.states_expanded, report.trials
        );
        if let Some(c) = &report.closure {
            println!(
                "  RFF closure       {}: {} plans, {} searches ({} nodes), {} states proved \
                 unsure, {} covered{}",
                if c.completed {
                    format!("closed at {:.2} s", c.seconds)
                } else {
                    "not closed".to_string()
                },
                c.plans,
                c.searches,
                c.search_nodes,
                c.unsure,
                c.covered,
                if c.completed {
                    format!(", {} states reached from the start", c.closed_states)
                } else {
                    String::new()
                }
            );
        }
        println!("  solve time        {:.4} s", report.seconds);
    }
    if let Some(m) = &report.stop_message {
        eprintln!("note: not solved to optimality: {m}");
        return Ok(ExitCode::from(EXIT_LIMIT));
    }
    Ok(ExitCode::SUCCESS)
}

/// Entry point of `tandem plan`.
pub fn main(args: PlanArgs) -> anyhow::Result<ExitCode> {
    // Outputs are checked before the (possibly long) solve.
    let mut inputs: Vec<&Path> = vec![&args.domain];
    inputs.extend(args.problem.as_deref());
    if let (Some(d), Some(p)) = (&args.dot, &args.policy)
        && same_path(d, p)
    {
        eprintln!(
            "error: --dot and --policy name the same file {}",
            d.display()
        );
        return Ok(ExitCode::from(EXIT_INPUT));
    }
    for (flag, out) in [("--dot", &args.dot), ("--policy", &args.policy)] {
        if let Some(out) = out
            && let Err(msg) = check_output(flag, out, &inputs, args.force)
        {
            eprintln!("error: {msg}");
            return Ok(ExitCode::from(EXIT_INPUT));
        }
    }
    let load_limits = tandem_ppddl::Limits {
        max_file_bytes: args.max_file_mb << 20,
        max_bindings: args.max_bindings,
        max_outcomes: args.max_outcomes,
        max_ground_size: args.max_ground_size,
    };
    let task = match tandem_ppddl::load_files_with(
        &args.domain,
        args.problem.as_deref(),
        None,
        &load_limits,
    ) {
        Ok(t) => t,
        Err(e) => {
            let code = match &e {
                tandem_ppddl::LoadError::Limit { flag, .. } => {
                    eprintln!("{e}");
                    eprintln!("note: raise the limit with {flag}");
                    EXIT_LIMIT
                }
                tandem_ppddl::LoadError::Diagnostic(d) => {
                    let text = d.to_string();
                    eprint!("{text}");
                    if !text.ends_with('\n') {
                        eprintln!();
                    }
                    EXIT_INPUT
                }
                tandem_ppddl::LoadError::Io { .. } => {
                    eprintln!("error: {e}");
                    EXIT_INPUT
                }
            };
            return Ok(ExitCode::from(code));
        }
    };
    if let Some(gamma) = args.discount {
        return discounted(&args, task, gamma);
    }
    let solver = match args.solver {
        SolverArg::Vi => SolverKind::Vi,
        SolverArg::Lrtdp => SolverKind::Lrtdp,
        SolverArg::Replan => SolverKind::Replan,
        SolverArg::Brtdp => return bounded(&args, task),
    };
    let (criterion, dead_ends) = args.objective();
    let config = PlanConfig {
        solver,
        criterion,
        dead_ends,
        seed: args.seed,
        heuristic: args.heuristic_kind(),
        limits: args.limits(),
    };
    let t0 = Instant::now();
    let mut policy = match Policy::solve(task, config) {
        Ok(p) => p,
        Err(e) => return Ok(fail("planning failed", &e)),
    };
    let seconds = t0.elapsed().as_secs_f64();
    let states_expanded = policy.stats.states_expanded;
    let init = policy.task().init.clone();
    let first_action = match policy.try_best_action(&init) {
        Ok(a) => a.map(|a| policy.task().actions[a].name.clone()),
        Err(e) => return Ok(fail("planning failed", &e)),
    };
    let eval = match policy.evaluate() {
        Ok(e) => e,
        Err(e) => return Ok(fail("policy evaluation failed", &e)),
    };
    let policy_states = match policy.policy_states() {
        Ok(s) => s.len(),
        Err(e) => return Ok(fail("policy graph", &e)),
    };
    let sim = match args.simulate {
        Some(n) => match policy.simulate(
            usize::try_from(n).unwrap_or(usize::MAX),
            args.seed,
            args.max_steps,
        ) {
            Ok(s) => Some(s),
            Err(e) => return Ok(fail("simulation failed", &e)),
        },
        None => None,
    };
    if let Some(path) = &args.dot {
        let dot = match export::policy_dot(&mut policy) {
            Ok(d) => d,
            Err(e) => return Ok(fail("--dot", &e)),
        };
        if let Err(e) = crate::files::write_output(path, dot.as_bytes(), args.force) {
            eprintln!("error: --dot: {e:#}");
            return Ok(ExitCode::from(EXIT_WRITE));
        }
    }
    if let Some(path) = &args.policy {
        let text = match export::policy_json(&mut policy) {
            Ok(pj) => serde_json::to_string_pretty(&pj).map_err(|e| MdpError::Io {
                path: path.display().to_string(),
                msg: e.to_string(),
            }),
            Err(e) => Err(e),
        };
        let text = match text {
            Ok(t) => t,
            Err(e) => return Ok(fail("--policy", &e)),
        };
        if let Err(e) = crate::files::write_output(path, text.as_bytes(), args.force) {
            eprintln!("error: --policy: {e:#}");
            return Ok(ExitCode::from(EXIT_WRITE));
        }
    }
    let metric = policy.objective().direction();
    let report = Report {
        domain: policy.task().domain.clone(),
        problem: policy.task().problem.clone(),
        solver: solver.name(),
        heuristic: (solver == SolverKind::Lrtdp).then(|| config.heuristic.name()),
        pattern_database: policy.stats.pattern_database,
        criterion: criterion.name(),
        metric,
        dead_ends: match dead_ends {
            DeadEnds::Lexicographic => "lexicographic".to_string(),
            DeadEnds::Penalty(p) => format!("penalty {p}"),
        },
        value: eval.value,
        goal_probability: eval.goal_probability,
        expected_steps: eval.expected_steps,
        expected_steps_given_goal: eval.expected_steps_given_goal,
        expected_reward: eval.expected_reward,
        states_reachable: policy.store().len(),
        states_expanded,
        policy_states,
        first_action,
        seconds,
        fallback: policy.stats.fallback.clone(),
        success_rate: sim.as_ref().map(|s| s.success_rate),
        mean_reward: sim.as_ref().map(|s| s.mean_reward),
        mean_steps: sim.as_ref().map(|s| s.mean_steps),
        runs: sim.as_ref().map(|s| s.runs),
    };
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        // The reward criterion's direction is the problem's metric; say which.
        let criterion = match criterion {
            Criterion::Reward => format!("reward, {}", report.metric),
            Criterion::Cost => "cost".to_string(),
        };
        let solver = match report.heuristic {
            Some(h) => format!("{} with {h}", report.solver),
            None => report.solver.to_string(),
        };
        println!(
            "{} / {}: {solver} ({criterion}, dead ends {})",
            report.domain, report.problem, report.dead_ends
        );
        let given = if args.dead_end_penalty.is_none() {
            " (given the goal is reached)"
        } else {
            " (dead ends charged the penalty)"
        };
        println!("  value             {}{given}", opt(report.value));
        println!("  goal probability  {:.6}", report.goal_probability);
        println!("  expected steps    {}", opt(report.expected_steps));
        println!(
            "  first action      {}",
            report.first_action.as_deref().unwrap_or("(none)")
        );
        println!(
            "  states            {} interned, {} expanded, {} under the policy",
            report.states_reachable, report.states_expanded, report.policy_states
        );
        println!("  solve time        {:.4} s", report.seconds);
        if let Some(p) = &report.pattern_database {
            println!(
                "  pattern database  {} facts, {} abstract states",
                p.facts, p.abstract_states
            );
        }
        if let Some(f) = &report.fallback {
            println!("  note              {f}");
        }
        if let Some(s) = &sim {
            println!(
                "  simulation        {} runs (seed {}): success rate {:.4}, mean reward {:.4}, mean steps {:.3}",
                s.runs, args.seed, s.success_rate, s.mean_reward, s.mean_steps
            );
        }
    }
    Ok(ExitCode::SUCCESS)
}
