//! `tandem plan`: solve a PPDDL problem and report the policy (figures, JSON, DOT).

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use anyhow::Context as _;
use serde::Serialize;
use tandem_mdp::{Criterion, DeadEnds, PlanConfig, Policy, SolverKind, export};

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
    /// Criterion: maximise expected reward (goal reward included) or minimise expected cost to the
    /// goal (unit action costs, or minus the action rewards when the domain has them).
    #[arg(long, value_enum, default_value = "reward")]
    pub criterion: CriterionArg,
    /// Treat dead ends with this fixed penalty (giving up costs P) instead of the default
    /// lexicographic "maximise goal probability first".
    #[arg(long, value_name = "P", allow_negative_numbers = true)]
    pub dead_end_penalty: Option<f64>,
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
}

/// `--solver` values.
#[derive(Clone, Copy, clap::ValueEnum)]
pub enum SolverArg {
    /// Value iteration over the reachable states.
    Vi,
    /// Labeled RTDP with h_max.
    Lrtdp,
    /// Determinisation replanner.
    Replan,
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
    criterion: &'static str,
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

/// Entry point of `tandem plan`.
pub fn main(args: PlanArgs) -> anyhow::Result<ExitCode> {
    let task = match tandem_ppddl::load_files(&args.domain, args.problem.as_deref()) {
        Ok(t) => t,
        Err(tandem_ppddl::LoadError::Diagnostic(d)) => {
            let text = d.to_string();
            eprint!("{text}");
            if !text.ends_with('\n') {
                eprintln!();
            }
            return Ok(ExitCode::from(2));
        }
        Err(e) => {
            eprintln!("error: {e}");
            return Ok(ExitCode::from(2));
        }
    };
    let solver = match args.solver {
        SolverArg::Vi => SolverKind::Vi,
        SolverArg::Lrtdp => SolverKind::Lrtdp,
        SolverArg::Replan => SolverKind::Replan,
    };
    let criterion = match args.criterion {
        CriterionArg::Reward => Criterion::Reward,
        CriterionArg::Cost => Criterion::Cost,
    };
    let dead_ends = match args.dead_end_penalty {
        Some(p) => DeadEnds::Penalty(p),
        None => DeadEnds::Lexicographic,
    };
    let config = PlanConfig {
        solver,
        criterion,
        dead_ends,
        seed: args.seed,
        ..PlanConfig::default()
    };
    let t0 = Instant::now();
    let mut policy = Policy::solve(task, config).context("planning failed")?;
    let seconds = t0.elapsed().as_secs_f64();
    let states_expanded = policy.stats.states_expanded;
    let init = policy.task().init.clone();
    let first_action = policy.best_action_name(&init).map(str::to_string);
    let eval = policy.evaluate().context("policy evaluation failed")?;
    let policy_states = policy.policy_states().context("policy graph")?.len();
    let sim = match args.simulate {
        Some(n) => Some(
            policy
                .simulate(n as usize, args.seed, args.max_steps)
                .context("simulation failed")?,
        ),
        None => None,
    };
    if let Some(path) = &args.dot {
        let dot = export::policy_dot(&mut policy)?;
        export::write_atomic(path, &dot)?;
    }
    if let Some(path) = &args.policy {
        let pj = export::policy_json(&mut policy)?;
        export::write_atomic(path, &serde_json::to_string_pretty(&pj)?)?;
    }
    let report = Report {
        domain: policy.task().domain.clone(),
        problem: policy.task().problem.clone(),
        solver: solver.name(),
        criterion: criterion.name(),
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
        println!(
            "{} / {}: {} ({}, dead ends {})",
            report.domain, report.problem, report.solver, report.criterion, report.dead_ends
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
