//! `tandem learn` (learn an HSMM or TP-HSMM motion primitive from demonstrations) and
//! `tandem reproduce` (reproduce it for new frames and a speed). Thin: the algorithms live in
//! `tandem-motion`.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context as _, bail};
use tandem_motion::{
    Demo, DurationKind, FitOptions, FrameCoupling, Hsmm, HsmmOptions, Init, Layout, Model, Speed,
    TpHsmm, TransUpdate, io, load_model_limited, save_model_to,
};

use crate::files::{self, DEFAULT_MAX_INPUT_BYTES, hint_limit, out, refuse_overwrite};

/// Default of `reproduce --max-horizon` (10^5 steps: 1000 s at 100 samples per second).
pub const DEFAULT_MAX_HORIZON: usize = 100_000;

/// Flags of `tandem learn`.
#[derive(clap::Args)]
pub struct LearnArgs {
    /// Demonstration files: `.npy` (3-D (demos, T, dims) or 2-D (T, dims)), `.csv` (one demo per
    /// file), or one `.json` file of task-parameterized demos (x, dx, A, b per demo, as in
    /// shared/data/reach-target) which gives a TP-HSMM.
    #[arg(required = true)]
    pub data: Vec<PathBuf>,
    /// Number of HSMM states K.
    #[arg(long, short = 'k')]
    pub states: usize,
    /// Columns to use from .npy/.csv data, as a range `a..b` (end exclusive) or a list `0,1,4`.
    #[arg(long)]
    pub columns: Option<String>,
    /// Initialisation: time bins or k-means++.
    #[arg(long, value_enum, default_value = "kbins")]
    pub init: InitArg,
    /// Seed of k-means++.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Maximum number of EM iterations.
    #[arg(long, default_value_t = 200)]
    pub max_iter: usize,
    /// Covariance regularisation added to the diagonal at each M-step (variance units).
    #[arg(long, default_value_t = 1e-4)]
    pub reg: f64,
    /// Convergence threshold on the mean per-demo log-likelihood gain (nats).
    #[arg(long, default_value_t = 1e-4)]
    pub tol: f64,
    /// Duration density family.
    #[arg(long, value_enum, default_value = "gaussian")]
    pub durations: DurationArg,
    /// Added to every duration standard deviation (steps).
    #[arg(long, default_value_t = 2.0)]
    pub dur_reg: f64,
    /// For TP data: independent per-frame Gaussians (product likelihood) or one joint covariance.
    #[arg(long, value_enum, default_value = "independent")]
    pub coupling: CouplingArg,
    /// Reproduce pbdlib-python's transition update (column-normalised) for comparisons.
    #[arg(long)]
    pub pbdlib_compat: bool,
    /// Output model file (versioned JSON).
    #[arg(long, short = 'o', default_value = "model.json")]
    pub output: PathBuf,
    /// Overwrite the output file if it already exists.
    #[arg(long)]
    pub force: bool,
    /// Largest input file read, in bytes (a larger file or a device is refused).
    #[arg(long, default_value_t = DEFAULT_MAX_INPUT_BYTES)]
    pub max_input_bytes: u64,
}

/// `--init` values.
#[derive(Clone, Copy, clap::ValueEnum)]
pub enum InitArg {
    /// Time bins.
    Kbins,
    /// k-means++.
    Kmeans,
}

/// `--durations` values.
#[derive(Clone, Copy, clap::ValueEnum)]
pub enum DurationArg {
    /// Gaussian in steps.
    Gaussian,
    /// Log-normal.
    Lognormal,
}

/// `--coupling` values.
#[derive(Clone, Copy, clap::ValueEnum)]
pub enum CouplingArg {
    /// Product over frames.
    Independent,
    /// Joint covariance over the frames.
    Joint,
}

/// Flags of `tandem reproduce`.
#[derive(clap::Args)]
pub struct ReproduceArgs {
    /// Model file written by `tandem learn`.
    pub model: PathBuf,
    /// Frames for a TP-HSMM: JSON `{"frames": [{"A": n x n, "b": n, "q"?: [w,x,y,z]}, ...]}`.
    #[arg(long)]
    pub frames: Option<PathBuf>,
    /// Speed: durations x 1.5 (slow), x 1.0 (medium), x 0.7 (quick).
    #[arg(long, default_value = "medium", value_parser = speed_parser())]
    pub speed: Speed,
    /// Horizon in steps (default: the sum of the mean state durations at that speed).
    #[arg(long)]
    pub horizon: Option<usize>,
    /// Output format.
    #[arg(long, value_enum, default_value = "json")]
    pub format: FormatArg,
    /// Output file (default: standard output).
    #[arg(long, short = 'o')]
    pub output: Option<PathBuf>,
    /// Overwrite the output file if it already exists.
    #[arg(long)]
    pub force: bool,
    /// Largest input file read, in bytes (a larger file or a device is refused).
    #[arg(long, default_value_t = DEFAULT_MAX_INPUT_BYTES)]
    pub max_input_bytes: u64,
    /// Longest horizon accepted, in steps (checked before anything is allocated; at most
    /// 10^7, the library's MAX_HORIZON).
    #[arg(long, default_value_t = DEFAULT_MAX_HORIZON)]
    pub max_horizon: usize,
}

/// `--speed` values: tandem-motion's [`Speed`] by its names (the help lists them).
fn speed_parser() -> impl clap::builder::TypedValueParser<Value = Speed> {
    use clap::builder::TypedValueParser;
    clap::builder::PossibleValuesParser::new(Speed::ALL.map(Speed::name))
        .try_map(|s| s.parse::<Speed>())
}

/// `--format` values.
#[derive(Clone, Copy, clap::ValueEnum)]
pub enum FormatArg {
    /// One line per step: t, state, mean, covariance (row-major).
    Csv,
    /// State sequence and per-state Gaussians.
    Json,
}

/// Parses `--columns` for data of `dim` columns: a range `a..b` (end exclusive) or a list; every
/// index is checked against `dim` before anything is allocated.
fn parse_columns(spec: &str, dim: usize) -> anyhow::Result<Vec<usize>> {
    let spec = spec.trim();
    let check = |c: usize| -> anyhow::Result<usize> {
        if c >= dim {
            bail!(
                "--columns {spec:?}: column {c} out of range: the data has {dim} columns (0..{dim})"
            );
        }
        Ok(c)
    };
    if let Some((a, b)) = spec.split_once("..") {
        let a: usize = a
            .trim()
            .parse()
            .with_context(|| format!("--columns {spec:?}: bad start"))?;
        let b: usize = b
            .trim()
            .parse()
            .with_context(|| format!("--columns {spec:?}: bad end"))?;
        if b <= a {
            bail!("--columns {spec:?}: empty range");
        }
        check(b - 1)?;
        return Ok((a..b).collect());
    }
    spec.split(',')
        .map(|c| {
            c.trim()
                .parse::<usize>()
                .with_context(|| format!("--columns {spec:?}: {c:?} is not a column index"))
                .and_then(check)
        })
        .collect()
}

/// Entry point of `tandem learn`.
pub fn main(args: LearnArgs) -> anyhow::Result<ExitCode> {
    refuse_overwrite(&args.output, args.force)?;
    if args.states == 0 {
        bail!("--states must be at least 1");
    }
    let mut hopts = HsmmOptions::default();
    hopts.em.n_states = args.states;
    hopts.em.init = match args.init {
        InitArg::Kbins => Init::KBins,
        InitArg::Kmeans => Init::KMeans { seed: args.seed },
    };
    hopts.em.max_iter = args.max_iter;
    hopts.em.reg = args.reg;
    hopts.em.tol = args.tol;
    hopts.duration_kind = match args.durations {
        DurationArg::Gaussian => DurationKind::Gaussian,
        DurationArg::Lognormal => DurationKind::LogNormal,
    };
    hopts.dur_reg = args.dur_reg;
    if args.pbdlib_compat {
        hopts.em.trans_update = TransUpdate::PbdlibCompat;
    }
    let bar = indicatif::ProgressBar::new(args.max_iter as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "EM {bar:30} {pos}/{len} iterations  log-lik/demo {msg}",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let mut progress = |it: usize, ll: f64| {
        bar.set_position(it as u64 + 1);
        bar.set_message(format!("{ll:.4}"));
    };
    let is_json = |p: &Path| {
        p.extension()
            .and_then(|e| e.to_str())
            .is_some_and(|e| e.eq_ignore_ascii_case("json"))
    };
    let (model, report, per_demo) = if args.data.len() == 1 && is_json(&args.data[0]) {
        if args.columns.is_some() {
            bail!("--columns applies to .npy/.csv data, not to TP JSON demos");
        }
        let (demos, features) =
            io::read_tp_json_limited(&args.data[0], args.max_input_bytes).map_err(hint_limit)?;
        let opts = FitOptions {
            features,
            hsmm: hopts,
            coupling: match args.coupling {
                CouplingArg::Independent => FrameCoupling::Independent,
                CouplingArg::Joint => FrameCoupling::Joint,
            },
        };
        let (m, report) = TpHsmm::fit_with_progress(&demos, &opts, &mut progress)?;
        let ll = m.loglik_per_demo(&demos)?;
        (Model::TpHsmm(m), report, ll)
    } else {
        if args.data.iter().any(|p| is_json(p)) {
            bail!("TP JSON demos must be given alone (one .json file)");
        }
        // One file at a time, so that a demo index in an error can be traced back to its file.
        let mut demos: Vec<Demo> = Vec::new();
        let mut sources: Vec<(PathBuf, usize)> = Vec::new();
        for p in &args.data {
            let d = io::read_demos_limited(std::slice::from_ref(p), args.max_input_bytes)
                .map_err(hint_limit)?;
            sources.extend((0..d.len()).map(|k| (p.clone(), k)));
            demos.extend(d);
        }
        let locate = |e: tandem_motion::MotionError| -> anyhow::Error {
            let demo = match &e {
                tandem_motion::MotionError::NonFinite { demo, .. } => Some(*demo),
                _ => None,
            };
            match demo.and_then(|i| sources.get(i)) {
                Some((file, k)) => {
                    anyhow::Error::new(e).context(format!("in {} (its demo {k})", file.display()))
                }
                None => anyhow::Error::new(e),
            }
        };
        if let Some(spec) = &args.columns {
            let dim = demos.iter().map(Demo::dim).min().unwrap_or(0);
            let cols = parse_columns(spec, dim)?;
            demos = demos
                .iter()
                .enumerate()
                .map(|(i, d)| d.select_columns(&cols).with_context(|| format!("demo {i}")))
                .collect::<anyhow::Result<_>>()?;
        }
        let dim = demos[0].dim();
        let (m, report) =
            Hsmm::fit_with_progress(&demos, &Layout::euclidean(dim)?, &hopts, &mut progress)
                .map_err(locate)?;
        let ll = m.hmm.loglik_per_demo(&demos)?;
        (Model::Hsmm(m), report, ll)
    };
    bar.finish_and_clear();
    let mut model = model;
    let mut text = format!("EM: {}\n", report.describe());
    for (i, ll) in per_demo.iter().enumerate() {
        text += &format!("demo {i:>3}: log-likelihood {ll:.4}\n");
    }
    text += &format!(
        "mean log-likelihood per demo: {:.4}\n",
        per_demo.iter().sum::<f64>() / per_demo.len() as f64
    );
    if args.pbdlib_compat {
        // pbdlib's update does not normalise the rows of the step transitions; a model file
        // holds stochastic rows (they only enter likelihoods, not the reproduction).
        let h = match &mut model {
            Model::Hsmm(h) => h,
            Model::TpHsmm(t) => &mut t.hsmm,
        };
        for i in 0..h.n_states() {
            let r: f64 = h.hmm.trans.row(i).sum();
            if r > 0.0 {
                h.hmm.trans.row_mut(i).iter_mut().for_each(|v| *v /= r);
            }
        }
        text += "note: --pbdlib-compat: the transition rows are normalised in the model file\n";
    }
    let h = model.hsmm();
    for k in 0..h.n_states() {
        text += &format!(
            "state {k}: mean duration {:.1} steps (mu_d {:.3}, sigma_d {:.3})\n",
            h.durations.mean_steps(k),
            h.durations.mu_d[k],
            h.durations.sigma_d[k]
        );
    }
    out(&text)?;
    save_model_to(&args.output, &model, args.force)?;
    out(&format!("model written to {}\n", args.output.display()))?;
    if !report.converged {
        eprintln!(
            "warning: EM did not converge: {}; raise --max-iter or --tol (exit code {})",
            report.describe(),
            files::EXIT_NOT_CONVERGED
        );
        return Ok(ExitCode::from(files::EXIT_NOT_CONVERGED));
    }
    Ok(ExitCode::SUCCESS)
}

/// Entry point of `tandem reproduce`.
pub fn reproduce(args: ReproduceArgs) -> anyhow::Result<ExitCode> {
    if let Some(p) = &args.output {
        refuse_overwrite(p, args.force)?;
    }
    if args.max_horizon > tandem_motion::hsmm::MAX_HORIZON {
        bail!(
            "--max-horizon {} is above the library's MAX_HORIZON of {} steps",
            args.max_horizon,
            tandem_motion::hsmm::MAX_HORIZON
        );
    }
    if let Some(t) = args.horizon
        && t > args.max_horizon
    {
        bail!(
            "--horizon {t} is above the limit of {} steps; raise it with --max-horizon N (at most {})",
            args.max_horizon,
            tandem_motion::hsmm::MAX_HORIZON
        );
    }
    let model = load_model_limited(&args.model, args.max_input_bytes).map_err(hint_limit)?;
    let speed = args.speed;
    let factor = speed.duration_factor();
    let h = model.hsmm();
    let horizon = match args.horizon {
        Some(0) => bail!("--horizon must be at least 1"),
        Some(t) => t,
        None => {
            let t = ((0..h.n_states())
                .map(|k| h.durations.mean_steps(k))
                .sum::<f64>()
                * factor)
                .round()
                .max(1.0);
            if t.is_nan() || t > args.max_horizon as f64 {
                bail!(
                    "the default horizon (the sum of the mean state durations at this speed) is {t} steps, above the limit of {}; give --horizon or raise --max-horizon",
                    args.max_horizon
                );
            }
            t as usize
        }
    };
    let mut orientation = None;
    let (gaussians, state_seq) = match &model {
        Model::TpHsmm(tp) => {
            let path = args
                .frames
                .as_ref()
                .context("a TP-HSMM needs --frames FILE")?;
            let frames =
                io::read_frames_json_limited(path, args.max_input_bytes).map_err(hint_limit)?;
            let rep = tp.reproduce_for(&frames, horizon, factor)?;
            if !tp.hsmm.hmm.layout.is_euclidean() {
                orientation = Some(rep.full);
            }
            (rep.gaussians, rep.state_seq)
        }
        Model::Hsmm(m) => {
            if args.frames.is_some() {
                bail!(
                    "--frames given, but {} is a plain HSMM (no task frames)",
                    args.model.display()
                );
            }
            if !m.hmm.layout.is_euclidean() {
                bail!(
                    "model has orientation features; reproduce supports Euclidean plain HSMMs only"
                );
            }
            let g = (0..m.n_states())
                .map(|k| tandem_motion::Gaussian::new(m.hmm.mu[k].clone(), m.hmm.sigma[k].clone()))
                .collect::<Result<Vec<_>, _>>()?;
            (g, m.state_sequence(horizon, factor)?)
        }
    };
    let text = match args.format {
        FormatArg::Json => {
            let mut v = serde_json::json!({
                "speed": format!("{speed:?}").to_lowercase(),
                "speed_factor": factor,
                "horizon": horizon,
                "state_seq": state_seq,
                "gaussians": gaussians,
            });
            // With orientation features: the full per-state Gaussians (mean quaternion [w, x, y, z],
            // covariance in the tangent space at the mean).
            if let Some(full) = &orientation {
                v["gaussians_with_orientation"] = serde_json::to_value(full)?;
            }
            serde_json::to_string_pretty(&v)? + "\n"
        }
        FormatArg::Csv => {
            if orientation.is_some() {
                eprintln!(
                    "note: CSV output holds the position/velocity blocks; use --format json for orientations"
                );
            }
            let d = gaussians.first().map(|g| g.dim()).unwrap_or(0);
            let mut s = String::from("t,state");
            for a in 0..d {
                s += &format!(",mu_{a}");
            }
            for a in 0..d {
                for b in 0..d {
                    s += &format!(",sigma_{a}_{b}");
                }
            }
            s.push('\n');
            for (t, &k) in state_seq.iter().enumerate() {
                let g = &gaussians[k];
                s += &format!("{t},{k}");
                for v in g.mu().iter() {
                    s += &format!(",{v}");
                }
                for a in 0..d {
                    for b in 0..d {
                        s += &format!(",{}", g.sigma()[(a, b)]);
                    }
                }
                s.push('\n');
            }
            s
        }
    };
    match &args.output {
        Some(p) => {
            files::write_output(p, text.as_bytes(), args.force)?;
            eprintln!(
                "reproduction ({horizon} steps, speed {factor}) written to {}",
                p.display()
            );
        }
        None => out(&text)?,
    }
    Ok(ExitCode::SUCCESS)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn learn_then_reproduce_csv_demos() {
        let dir = std::env::temp_dir().join(format!("tandem-learn-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let mut data = Vec::new();
        for n in 0..3 {
            let p = dir.join(format!("demo{n}.csv"));
            let mut text = String::from("x,y,extra\n");
            for t in 0..60 {
                let s = t as f64 / 59.0;
                text += &format!("{},{},{}\n", s + 0.01 * n as f64, (3.0 * s).sin(), 7.0);
            }
            std::fs::write(&p, text).unwrap();
            data.push(p);
        }
        let model = dir.join("m.json");
        let args = LearnArgs {
            data: data.clone(),
            states: 3,
            columns: Some("0..2".into()),
            init: InitArg::Kmeans,
            seed: 1,
            max_iter: 50,
            reg: 1e-4,
            tol: 1e-4,
            durations: DurationArg::Lognormal,
            dur_reg: 2.0,
            coupling: CouplingArg::Independent,
            pbdlib_compat: false,
            output: model.clone(),
            force: false,
            max_input_bytes: DEFAULT_MAX_INPUT_BYTES,
        };
        assert!(main(args).is_ok());
        let out = dir.join("rep.csv");
        let rargs = ReproduceArgs {
            model: model.clone(),
            frames: None,
            speed: Speed::Slow,
            horizon: Some(90),
            format: FormatArg::Csv,
            output: Some(out.clone()),
            force: false,
            max_input_bytes: DEFAULT_MAX_INPUT_BYTES,
            max_horizon: DEFAULT_MAX_HORIZON,
        };
        assert!(reproduce(rargs).is_ok());
        let text = std::fs::read_to_string(&out).unwrap();
        assert_eq!(text.lines().count(), 91);
        assert!(text.starts_with("t,state,mu_0,mu_1,sigma_0_0"));
        // A plain HSMM given frames is refused.
        let rargs = ReproduceArgs {
            model,
            frames: Some(dir.join("f.json")),
            speed: Speed::Medium,
            horizon: None,
            format: FormatArg::Json,
            output: None,
            force: false,
            max_input_bytes: DEFAULT_MAX_INPUT_BYTES,
            max_horizon: DEFAULT_MAX_HORIZON,
        };
        assert!(reproduce(rargs).is_err());
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn columns_spec() {
        use super::parse_columns;
        assert_eq!(parse_columns("0..4", 4).unwrap(), vec![0, 1, 2, 3]);
        assert_eq!(parse_columns("1, 3", 4).unwrap(), vec![1, 3]);
        assert!(parse_columns("4..4", 9).is_err());
        assert!(parse_columns("a", 9).is_err());
        // A huge end is out of range before anything is allocated.
        let e = parse_columns(&format!("0..{}", usize::MAX), 4).unwrap_err();
        assert!(e.to_string().contains("out of range"), "{e}");
        assert!(parse_columns("0..5", 4).is_err());
        assert!(parse_columns("3,4", 4).is_err());
    }
}
