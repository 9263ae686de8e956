//! `tandem calibrate LOG... [-o FILE] [--force]`: the shoe domain's outcome probabilities
//! estimated from episode logs (`tandem_exec::calibrate`), written as a readable, diffable JSON
//! file; a summary table per ground action on stdout (the hand-set model's probability of the
//! expected outcome, the observed frequency, the calibrated probability). `tandem experiment
//! calibrate` (in `experiment.rs`) measures how much closer the calibrated model is.
//!
//! Exit codes as every command (`files.rs`): 0 written; 2 a bad log (the error names the file and
//! line), an existing output without `--force`, a write error.

use crate::files::{self, DEFAULT_MAX_INPUT_BYTES};
use anyhow::{Context, Result};
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::process::ExitCode;
use tandem_exec::calibrate::{Calibration, Calibrator, DEFAULT_PRIOR_STRENGTH};

/// Flags of `tandem calibrate`.
#[derive(clap::Args)]
pub struct CalibrateArgs {
    /// Episode logs (JSON Lines, as `tandem run` writes them).
    #[arg(required = true)]
    logs: Vec<PathBuf>,
    /// The file to write (default out/calibration.json; with --reactions, out/reactions.json).
    #[arg(short, long)]
    output: Option<PathBuf>,
    /// Overwrite the output if it exists.
    #[arg(long)]
    force: bool,
    /// Prior strength κ: the hand-set model counts as this many observations of each action in
    /// each state (Dirichlet prior κ·P_model; default 2); with --reactions, the pooled
    /// distribution counts as this many observations of each profile (default 4).
    #[arg(long)]
    prior_strength: Option<f64>,
    /// Largest log file read, in bytes.
    #[arg(long, default_value_t = DEFAULT_MAX_INPUT_BYTES)]
    max_input_bytes: u64,
    /// Fit the reaction table of the adaptive robot's belief instead (`tandem_exec::reactions`):
    /// per motion, announced or not, and the person's profile (the logs' `user_true`, a labelled
    /// study such as `scripts/reaction-study.sh`), the distribution of what was observed after it.
    /// The output defaults to out/reactions.json; --prior-strength defaults to 4.
    #[arg(long)]
    reactions: bool,
}

/// Per ground action over all profiles and states: observations, and the count-weighted means of
/// the hand-set and the calibrated probability of the model's expected successor, and the
/// observed frequency of that successor.
pub fn summary(cal: &Calibration) -> String {
    // action -> (n, sum n·p_model, sum n·freq, sum n·p_cal)
    let mut rows: BTreeMap<&str, (u64, f64, f64, f64)> = BTreeMap::new();
    for e in cal.profiles.iter().flat_map(|p| &p.entries) {
        // The model's expected successor: the most probable prior (first on ties, as the planner).
        let Some(best) = e
            .successors
            .iter()
            .filter(|x| x.prior > 0.0)
            .reduce(|a, b| if b.prior > a.prior { b } else { a })
        else {
            continue;
        };
        let n = e.n as f64;
        let r = rows.entry(e.action.as_str()).or_default();
        r.0 += e.n;
        r.1 += n * best.prior;
        r.2 += best.count as f64;
        r.3 += n * best.posterior;
    }
    let mut s = format!(
        "{} episodes, prior strength {}\n{:<22} {:>6} {:>10} {:>10} {:>11}\n",
        cal.episodes, cal.prior_strength, "action", "n", "predicted", "observed", "calibrated"
    );
    for (a, (n, p, f, c)) in &rows {
        let k = (*n).max(1) as f64;
        s += &format!(
            "{a:<22} {n:>6} {:>10.3} {:>10.3} {:>11.3}\n",
            p / k,
            f / k,
            c / k
        );
    }
    if !cal.primitives.is_empty() {
        s += &format!(
            "\n{:<14} {:<7} {:>5} {:>8} {:>12} {:>12} {:>6}\n",
            "primitive", "speed", "runs", "success", "loglik ok", "loglik fail", "AUC"
        );
        let opt = |x: Option<f64>, p: usize| x.map_or("-".to_string(), |v| format!("{v:.p$}"));
        for p in &cal.primitives {
            s += &format!(
                "{:<14} {:<7} {:>5} {:>7.1}% {:>12} {:>12} {:>6}\n",
                p.primitive,
                p.speed,
                p.runs,
                100.0 * p.success_rate,
                opt(p.mean_loglik_success, 2),
                opt(p.mean_loglik_failure, 2),
                opt(p.auc_failure, 3)
            );
        }
    }
    s
}

/// What reads one log's bytes (a calibrator's or a reaction study's `add_log_bytes`).
type AddLog<'a> =
    dyn FnMut(&[u8], &str) -> Result<(), tandem_exec::calibrate::CalibrationError> + 'a;

/// Reads every log of `args` (each at most --max-input-bytes; none may be the `output`) into
/// `add` (bytes, the file's name).
fn read_logs(args: &CalibrateArgs, output: &std::path::Path, add: &mut AddLog<'_>) -> Result<()> {
    for p in &args.logs {
        if p == output {
            anyhow::bail!("-o {} is one of the logs", p.display());
        }
        let bytes = tandem_motion::io::read_bytes_limited(p, args.max_input_bytes)
            .map_err(files::hint_limit)
            .with_context(|| p.display().to_string())?;
        add(&bytes, &p.display().to_string())?;
    }
    Ok(())
}

/// `tandem calibrate --reactions`: the table, and per motion near the foot the probability of a
/// "too fast!" and a "go faster" by profile.
fn reactions_main(args: CalibrateArgs) -> Result<ExitCode> {
    let output = args
        .output
        .clone()
        .unwrap_or_else(|| PathBuf::from("out/reactions.json"));
    files::refuse_overwrite(&output, args.force)?;
    let strength = args
        .prior_strength
        .unwrap_or(tandem_exec::reactions::DEFAULT_REACTION_STRENGTH);
    let mut st =
        tandem_exec::reactions::ReactionStudy::new(strength).context("--prior-strength")?;
    read_logs(&args, &output, &mut |b, f| st.add_log_bytes(b, f))?;
    for w in st.warnings() {
        eprintln!("warning: {w}");
    }
    let t = st.finish();
    if t.cells.is_empty() {
        anyhow::bail!(
            "{} log(s), {} episode(s): no motion with its outcome; nothing to fit a reaction table on (nothing written)",
            args.logs.len(),
            t.episodes
        );
    }
    files::write_output(&output, t.to_json().as_bytes(), args.force)?;
    files::out(&reactions_summary(&t))?;
    files::out(&format!(
        "reaction table of {} episode(s) in {} log(s) written to {}\n",
        t.episodes,
        args.logs.len(),
        output.display()
    ))?;
    Ok(ExitCode::SUCCESS)
}

/// Per motion and profile: motions seen, and the share with "too fast!" and with "go faster".
pub fn reactions_summary(t: &tandem_exec::reactions::ReactionTable) -> String {
    // (action, profile) -> (n, too fast, go faster), announced or not pooled.
    let mut rows: BTreeMap<(&str, &str), (u64, u64, u64)> = BTreeMap::new();
    for c in &t.cells {
        let r = rows.entry((&c.action, &c.profile)).or_default();
        r.0 += c.n;
        for (o, e) in &c.observations {
            let heard = o.split_once(" | ").map_or("", |x| x.1);
            r.1 += if heard.contains("too_fast") {
                e.count
            } else {
                0
            };
            r.2 += if heard.contains("go_faster") {
                e.count
            } else {
                0
            };
        }
    }
    let mut s = format!(
        "{} episodes, prior strength {}\n{:<22} {:<24} {:>5} {:>9} {:>10}\n",
        t.episodes, t.prior_strength, "motion", "profile", "n", "too fast", "go faster"
    );
    for ((a, p), (n, tf, gf)) in rows {
        let share = |k: u64| {
            if n == 0 {
                "-".to_string()
            } else {
                format!("{:.2}", k as f64 / n as f64)
            }
        };
        s += &format!(
            "{a:<22} {p:<24} {n:>5} {:>9} {:>10}\n",
            share(tf),
            share(gf)
        );
    }
    s
}

/// Entry point of `tandem calibrate`.
pub fn main(args: CalibrateArgs) -> Result<ExitCode> {
    if args.reactions {
        return reactions_main(args);
    }
    let output = args
        .output
        .clone()
        .unwrap_or_else(|| PathBuf::from("out/calibration.json"));
    files::refuse_overwrite(&output, args.force)?;
    let mut cal = Calibrator::new(args.prior_strength.unwrap_or(DEFAULT_PRIOR_STRENGTH))
        .context("--prior-strength")?;
    read_logs(&args, &output, &mut |b, f| cal.add_log_bytes(b, f))?;
    for w in cal.warnings() {
        eprintln!("warning: {w}");
    }
    let c = cal.finish()?;
    files::write_output(&output, c.to_json().as_bytes(), args.force)?;
    files::out(&summary(&c))?;
    files::out(&format!(
        "calibration of {} log(s) written to {}\n",
        args.logs.len(),
        output.display()
    ))?;
    Ok(ExitCode::SUCCESS)
}

/// Resolves `--reactions`: `embedded` (the shoe package's table), `none` (the hand-set domain
/// model and remark rates) or a FILE written by `tandem calibrate --reactions` (the error names
/// the file, and the line when it is not JSON). A file named `embedded` or `none` is `./embedded`.
pub fn load_reactions(
    spec: &str,
    max_bytes: u64,
    choice: tandem_exec::belief::Choice,
) -> Result<Option<std::sync::Arc<tandem_exec::reactions::ReactionIndex>>> {
    if spec == "none" && matches!(choice, tandem_exec::belief::Choice::Knowledge { .. }) {
        anyhow::bail!(
            "--choice {}: the knowledge gradient predicts observations from a reaction table; add --reactions embedded (or a FILE of `tandem calibrate --reactions`)",
            choice.name()
        );
    }
    match spec {
        "embedded" => {
            // The embedded table's own error, if it does not load (a test rules it out).
            tandem_exec::reactions::embedded().context("--reactions embedded")?;
            Ok(tandem_exec::belief::embedded_reactions())
        }
        "none" => Ok(None),
        f => {
            let path = std::path::Path::new(f);
            files::check_input_file(path, max_bytes, "--reactions")?;
            let t = tandem_exec::reactions::ReactionTable::load(path, max_bytes)
                .with_context(|| format!("--reactions {f}"))?;
            Ok(Some(std::sync::Arc::new(
                tandem_exec::reactions::ReactionIndex::new(&t),
            )))
        }
    }
}

/// Reads a `--calibration FILE` (the error names the file, and the line when it is not JSON).
pub fn load(path: &std::path::Path, max_bytes: u64) -> Result<std::sync::Arc<Calibration>> {
    files::check_input_file(path, max_bytes, "--calibration")?;
    Ok(std::sync::Arc::new(
        Calibration::load(path, max_bytes)
            .with_context(|| format!("--calibration {}", path.display()))?,
    ))
}

/// The tables of `tandem experiment calibrate`: per ground action, the predicted probability of
/// the expected outcome against its observed frequency (gap, Brier) before and after; the
/// overall figures; the episodes' table (success, duration) and the checks.
pub fn experiment_table(r: &tandem_exec::calibrate::experiment::CalibrateReport) -> String {
    let mut s = format!(
        "== calibrate: the planner's P(expected outcome) vs the observed frequency, hand-set model (before) and calibrated from {} episodes (after), on {} held-out episodes ==\n",
        r.train.episodes, r.test_before.episodes
    );
    s += &format!(
        "{:<22} | {:>5} {:>6} {:>6} {:>6} {:>6} | {:>5} {:>6} {:>6} {:>6} {:>6}\n",
        "action", "n", "pred", "obs", "gap", "Brier", "n", "pred", "obs", "gap", "Brier"
    );
    let f = |x: &tandem_exec::calibrate::experiment::Fit| {
        format!(
            "{:>5} {:>6.3} {:>6.3} {:>6.3} {:>6.3}",
            x.n, x.predicted, x.observed, x.gap, x.brier
        )
    };
    for a in &r.actions {
        s += &format!("{:<22} | {} | {}\n", a.action, f(&a.before), f(&a.after));
    }
    for (label, o) in [
        ("before (hand-set)", &r.before),
        ("after (calibrated)", &r.after),
    ] {
        s += &format!(
            "{label:<19} mean absolute gap {:.4}, cell gap {:.4}, Brier {:.4} over {} predictions\n",
            o.gap, o.cell_gap, o.brier, o.n
        );
    }
    let table = tandem_exec::stats::ExperimentTable {
        name: "calibrate".into(),
        title:
            "episodes: training (hand-set), test (hand-set), test (calibrated), same test worlds"
                .into(),
        rows: vec![r.train.clone(), r.test_before.clone(), r.test_after.clone()],
        checks: r.checks.clone(),
    };
    let mut buf = Vec::new();
    // Writing to a Vec cannot fail.
    let _ = crate::experiment::print_table(&mut buf, &table);
    s += &String::from_utf8_lossy(&buf);
    s
}
