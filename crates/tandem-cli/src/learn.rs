//! `tandem learn` (learn an HSMM or TP-HSMM motion primitive from demonstrations into a model
//! file, a set of named primitives) and `tandem reproduce` (reproduce one for new frames and a
//! speed: its state sequence and Gaussians, and with `--trajectory` the LQT-tracked path at the
//! control rate). Thin: the algorithms live in `tandem-motion` (EM, the model file
//! [`tandem_motion::ModelSet`], the demonstration readers [`tandem_motion::io`],
//! [`tandem_motion::named`]), `tandem-ros` (demonstrations from a bag's `/tf`,
//! [`tandem_ros::tf_demo`]) and `tandem-control` (the tracked path,
//! [`tandem_control::trajectory`]).

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context as _, bail};
use tandem_motion::{
    Demo, DurationKind, FitOptions, FrameCoupling, Hsmm, HsmmOptions, Init, Layout, Model,
    ModelSet, NamedModel, Provenance, Speed, TpDemoSet, TpHsmm, TransUpdate, io,
};

use crate::files::{
    self, DEFAULT_MAX_INPUT_BYTES, hint_limit, out, refuse_existing, refuse_overwrite,
};

/// Default of `reproduce --max-horizon` (10^5 steps: 1000 s at 100 samples per second).
pub const DEFAULT_MAX_HORIZON: usize = 100_000;

/// Flags of `tandem learn`.
#[derive(clap::Args)]
pub struct LearnArgs {
    /// Demonstration files: `.npy` (3-D (demos, T, dims) or 2-D (T, dims)) or `.csv` without a
    /// `t` or frame column (plain demos, a plain HSMM); `.csv` with named columns (t,x,y,z,
    /// qw,qx,qy,qz, FRAME.x, ...; one demo per file), `.json` task-parameterized demos (x, dx, A,
    /// b per demo, optional "frames" names and "dt") or `.mcap` rosbag2 bags (one demo per bag,
    /// the --tip link in the --frames from /tf), which give a TP-HSMM. See the README, "Your own
    /// demonstrations".
    #[arg(required = true)]
    pub data: Vec<PathBuf>,
    /// The primitive's name in the model file (default: the output file's name without
    /// extension).
    #[arg(long)]
    pub name: Option<String>,
    /// Add the primitive to the output model file if it exists (a set of primitives in one
    /// file); a primitive of the same name is replaced only with --force.
    #[arg(long)]
    pub add: bool,
    /// Task frames: for .mcap bags the tf frames to see the tip in, in order (NAME or NAME@start,
    /// the frame's pose at the first sample held); for CSV/JSON demos their frames' names
    /// (checked against the data's).
    #[arg(long, value_delimiter = ',')]
    pub frames: Vec<String>,
    /// The end-effector link of .mcap demos.
    #[arg(long)]
    pub tip: Option<String>,
    /// The tf topic of .mcap demos.
    #[arg(long, default_value = "/tf")]
    pub tf_topic: String,
    /// Sample period, seconds: for data without times (.npy, plain CSV, JSON without "dt"); for
    /// .mcap the resampling period (default: the median step of the tip's stamps).
    #[arg(long)]
    pub dt: Option<f64>,
    /// Samples of rest at the end pose appended to every TP demo (the last state then encodes
    /// the end point; the executive's teacher models use 50).
    #[arg(long, default_value_t = 0)]
    pub end_dwell: usize,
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
    /// Covariance regularisation of the initialisation (default: --reg).
    #[arg(long)]
    pub init_reg: Option<f64>,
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
    /// Output model file (versioned JSON, a set of named primitives).
    #[arg(long, short = 'o', default_value = "model.json")]
    pub output: PathBuf,
    /// Overwrite the output file if it already exists (with --add: replace a primitive of the
    /// same name).
    #[arg(long)]
    pub force: bool,
    /// Largest input file read, in bytes (a larger file or a device is refused; bags: each).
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
    /// Product over frames, and within a frame independent position, velocity and orientation
    /// blocks (fewer parameters for few demos; the executive's teacher models).
    IndependentFeatures,
    /// Joint covariance over the frames.
    Joint,
}

/// Flags of `tandem reproduce`.
#[derive(clap::Args)]
pub struct ReproduceArgs {
    /// Model file written by `tandem learn` (or the executive's cache).
    pub model: PathBuf,
    /// The primitive to reproduce (needed when the file holds several).
    #[arg(long)]
    pub primitive: Option<String>,
    /// Also write the LQT-tracked path at the control rate (time, position, velocity,
    /// orientation quaternion, state) to this file, CSV or JSON by its extension. Refused if
    /// it exists, unless --force.
    #[arg(long, value_name = "FILE.{csv,json}")]
    pub trajectory: Option<PathBuf>,
    /// The control rate of --trajectory, Hz (a whole multiple of the model's sample rate).
    #[arg(long, default_value_t = 1000.0)]
    pub control_rate: f64,
    /// Control cost r of the LQT (R = r I on accelerations).
    #[arg(long, default_value_t = 1e-3)]
    pub lqt_r: f64,
    /// The model's sample period, seconds, when the file does not give it (default 0.01).
    #[arg(long)]
    pub dt: Option<f64>,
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

/// The demonstrations of `tandem learn`: plain (a plain HSMM) or task-parameterized.
enum Demos {
    Plain(Vec<Demo>, Vec<(PathBuf, usize)>),
    Tp(TpDemoSet),
}

fn ext(p: &Path) -> String {
    p.extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase()
}

/// Reads the demonstration files by kind (see [`LearnArgs::data`]).
fn read_demos(args: &LearnArgs) -> anyhow::Result<Demos> {
    let limit = args.max_input_bytes;
    let mut tp: Option<TpDemoSet> = None;
    let mut plain: Vec<Demo> = Vec::new();
    let mut sources: Vec<(PathBuf, usize)> = Vec::new();
    let mut add_tp = |set: TpDemoSet, p: &Path| -> anyhow::Result<()> {
        match &mut tp {
            None => tp = Some(set),
            Some(all) => all.extend(set, &p.display().to_string())?,
        }
        Ok(())
    };
    for p in &args.data {
        match ext(p).as_str() {
            "mcap" => {
                let tip = args
                    .tip
                    .as_ref()
                    .context("MCAP demos need --tip LINK (the end-effector link on /tf)")?;
                if args.frames.is_empty() {
                    bail!("MCAP demos need --frames F1,F2,... (the tf frames to see the tip in)");
                }
                let mut o = tandem_ros::tf_demo::TfDemoOptions::new(args.frames.clone(), tip);
                o.topic = args.tf_topic.clone();
                o.dt = args.dt;
                let set = tandem_ros::tf_demo::read_bag_demo(
                    p,
                    &o,
                    // Bags are larger than other demos: their own default, unless the flag
                    // was given another value.
                    if limit == crate::files::DEFAULT_MAX_INPUT_BYTES {
                        tandem_ros::bag::DEFAULT_MAX_BAG_BYTES
                    } else {
                        limit
                    },
                )?;
                add_tp(set, p)?;
            }
            "json" => {
                let set = io::read_tp_json_set_limited(p, limit).map_err(hint_limit)?;
                add_tp(set, p)?;
            }
            "csv" => {
                let text = io::read_text_limited(p, limit).map_err(hint_limit)?;
                let named = tandem_motion::named::csv_header(&text)
                    .is_some_and(|h| tandem_motion::named::is_named_header(&h));
                if named {
                    add_tp(tandem_motion::named::parse_tp_csv(&text, p)?, p)?;
                } else {
                    sources.push((p.clone(), 0));
                    plain.push(io::parse_csv(&text, p)?);
                }
            }
            _ => {
                let d =
                    io::read_demos_limited(std::slice::from_ref(p), limit).map_err(hint_limit)?;
                sources.extend((0..d.len()).map(|k| (p.clone(), k)));
                plain.extend(d);
            }
        }
    }
    match tp {
        Some(_) if !plain.is_empty() => bail!(
            "the demonstrations mix task-parameterized files (.json, .mcap, CSV with t or frame columns) and plain ones (.npy, CSV without); give one kind"
        ),
        Some(mut set) => {
            if !args.frames.is_empty() {
                if set.frame_names.is_empty() {
                    let n = set.demos[0].frames[0].len();
                    if args.frames.len() != n {
                        bail!(
                            "--frames names {} frames, the demos have {n}",
                            args.frames.len()
                        );
                    }
                    set.frame_names = args.frames.clone();
                } else if set.frame_names != args.frames {
                    bail!(
                        "--frames {} but the demos' frames are {}",
                        args.frames.join(","),
                        set.frame_names.join(",")
                    );
                }
            }
            if args.end_dwell > 0 {
                set.demos = set
                    .demos
                    .iter()
                    .map(|d| d.with_end_dwell(&set.features, args.end_dwell))
                    .collect::<Result<_, _>>()?;
            }
            Ok(Demos::Tp(set))
        }
        None => {
            if !args.frames.is_empty() || args.tip.is_some() {
                bail!(
                    "--frames/--tip apply to task-parameterized demos (.mcap, .json, CSV with named columns)"
                );
            }
            Ok(Demos::Plain(plain, sources))
        }
    }
}

/// Entry point of `tandem learn`.
pub fn main(args: LearnArgs) -> anyhow::Result<ExitCode> {
    let name = match &args.name {
        Some(n) => n.clone(),
        None => args
            .output
            .file_stem()
            .and_then(|s| s.to_str())
            .unwrap_or("model")
            .to_string(),
    };
    tandem_motion::model_file::check_name(&name).context("--name")?;
    // The set the primitive goes into: a new one, or with --add the output file's.
    let mut set = if args.add && args.output.exists() {
        let set = ModelSet::load_limited(&args.output, args.max_input_bytes)
            .map_err(hint_limit)
            .with_context(|| format!("--add: reading {}", args.output.display()))?;
        if set.provenance.learner == tandem_motion::model_file::TEACHER_LEARNER {
            bail!(
                "--add: {} is the executive's teacher cache (re-learned when stale); add to a file of your own",
                args.output.display()
            );
        }
        if set.get(&name).is_some() && !args.force {
            bail!(
                "{} already holds a primitive {name:?}; pass --force to replace it",
                args.output.display()
            );
        }
        set
    } else {
        refuse_overwrite(&args.output, args.force)?;
        ModelSet {
            provenance: Provenance {
                learner: "tandem learn".into(),
                hash: None,
            },
            ..ModelSet::default()
        }
    };
    if args.states == 0 {
        bail!("--states must be at least 1");
    }
    if let Some(dt) = args.dt
        && !(dt.is_finite() && dt > 0.0)
    {
        bail!("--dt {dt}: expected a positive number of seconds");
    }
    let mut hopts = HsmmOptions::default();
    hopts.em.n_states = args.states;
    hopts.em.init = match args.init {
        InitArg::Kbins => Init::KBins,
        InitArg::Kmeans => Init::KMeans { seed: args.seed },
    };
    hopts.em.max_iter = args.max_iter;
    hopts.em.reg = args.reg;
    hopts.em.init_reg = args.init_reg.unwrap_or(args.reg);
    hopts.em.tol = args.tol;
    hopts.duration_kind = match args.durations {
        DurationArg::Gaussian => DurationKind::Gaussian,
        DurationArg::Lognormal => DurationKind::LogNormal,
    };
    hopts.dur_reg = args.dur_reg;
    if args.pbdlib_compat {
        hopts.em.trans_update = TransUpdate::PbdlibCompat;
    }
    let demos = read_demos(&args)?;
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
    let mut frame_names = Vec::new();
    let mut dt = args.dt;
    let (model, report, per_demo, nominal) = match demos {
        Demos::Tp(set) => {
            if args.columns.is_some() {
                bail!("--columns applies to plain .npy/.csv data, not to task-parameterized demos");
            }
            if let (Some(given), Some(data)) = (args.dt, set.dt)
                && (given - data).abs() > 0.01 * data
                && !args.data.iter().any(|p| ext(p) == "mcap")
            {
                bail!("--dt {given} but the demos' times give a sample period of {data} s");
            }
            dt = dt.or(set.dt);
            frame_names = set.frame_names.clone();
            let opts = FitOptions {
                features: set.features.clone(),
                hsmm: hopts,
                coupling: match args.coupling {
                    CouplingArg::Independent => FrameCoupling::Independent,
                    CouplingArg::IndependentFeatures => FrameCoupling::IndependentFeatures,
                    CouplingArg::Joint => FrameCoupling::Joint,
                },
            };
            let (m, report) = TpHsmm::fit_with_progress(&set.demos, &opts, &mut progress)?;
            let ll = m.loglik_per_demo(&set.demos)?;
            let nominal = set.demos.iter().map(|d| d.demo.len()).sum::<usize>() / set.demos.len();
            (Model::TpHsmm(m), report, ll, nominal)
        }
        Demos::Plain(mut demos, sources) => {
            let locate = |e: tandem_motion::MotionError| -> anyhow::Error {
                let demo = match &e {
                    tandem_motion::MotionError::NonFinite { demo, .. } => Some(*demo),
                    _ => None,
                };
                match demo.and_then(|i| sources.get(i)) {
                    Some((file, k)) => anyhow::Error::new(e)
                        .context(format!("in {} (its demo {k})", file.display())),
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
            let nominal = demos.iter().map(Demo::len).sum::<usize>() / demos.len();
            (Model::Hsmm(m), report, ll, nominal)
        }
    };
    bar.finish_and_clear();
    let mut model = model;
    let mut text = format!("EM: {}\n", report.describe());
    if !frame_names.is_empty() {
        text += &format!("frames: {}\n", frame_names.join(", "));
    }
    for (i, ll) in per_demo.iter().enumerate() {
        text += &format!("demo {i:>3}: log-likelihood {ll:.4}\n");
    }
    let mean_ll = per_demo.iter().sum::<f64>() / per_demo.len() as f64;
    text += &format!("mean log-likelihood per demo: {mean_ll:.4}\n");
    if args.pbdlib_compat {
        // pbdlib's update does not normalise the rows of the step transitions; a model file
        // holds stochastic rows (they only enter likelihoods, not the reproduction).
        let h = model.hsmm_mut();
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
    set.insert(NamedModel {
        name: name.clone(),
        frames: frame_names,
        dt,
        nominal_steps: Some(nominal),
        loglik: mean_ll.is_finite().then_some(mean_ll),
        em: report.describe(),
        converged: report.converged,
        model,
    });
    let overwrite = args.force || (args.add && args.output.exists());
    set.save(&args.output, overwrite)?;
    out(&format!(
        "primitive {name} (dt {}) written to {} (it holds: {})\n",
        dt.map(|d| format!("{d} s"))
            .unwrap_or_else(|| "unknown".into()),
        args.output.display(),
        set.names().join(", ")
    ))?;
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
    if let Some(p) = &args.trajectory {
        refuse_existing(p, args.force, "--trajectory")?;
        match ext(p).as_str() {
            "csv" | "json" => {}
            _ => bail!(
                "--trajectory {}: the extension must be .csv or .json",
                p.display()
            ),
        }
        if !(args.control_rate.is_finite() && args.control_rate > 0.0) {
            bail!(
                "--control-rate {}: expected a positive rate in Hz",
                args.control_rate
            );
        }
    }
    let set = ModelSet::load_limited(&args.model, args.max_input_bytes).map_err(hint_limit)?;
    if args.primitive.is_none() && set.primitives.len() > 1 {
        bail!(
            "{} holds {} primitives ({}); choose one with --primitive NAME",
            args.model.display(),
            set.primitives.len(),
            set.names().join(", ")
        );
    }
    let named = set.pick(args.primitive.as_deref(), &args.model)?;
    let model = named.model.clone();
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
    let mut targets: Option<Vec<tandem_control::PoseTarget>> = None;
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
                if args.trajectory.is_some() {
                    targets = Some(pose_targets(tp, &rep.full)?);
                }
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
    if let Some(path) = &args.trajectory {
        let dt = named.dt.or(args.dt).unwrap_or(0.01);
        let opts = tandem_control::TrackOptions {
            dt,
            tick_dt: 1.0 / args.control_rate,
            r: args.lqt_r,
        };
        let tracked = match (&targets, &model) {
            (Some(t), _) => tandem_control::track_pose(t, &state_seq, &opts),
            (None, m) => {
                let with_velocity = matches!(m, Model::TpHsmm(_));
                let mu: Vec<_> = state_seq
                    .iter()
                    .map(|&k| gaussians[k].mu().clone())
                    .collect();
                let sigma: Vec<_> = state_seq
                    .iter()
                    .map(|&k| gaussians[k].sigma().clone())
                    .collect();
                tandem_control::track_euclidean(&mu, &sigma, &state_seq, with_velocity, &opts)
            }
        }
        .context("--trajectory: tracking the reproduction")?;
        let body = trajectory_text(
            &tracked,
            &named.name,
            dt,
            args.control_rate,
            ext(path) == "json",
        )?;
        files::write_output(path, body.as_bytes(), args.force)?;
        eprintln!(
            "trajectory ({} samples at {} Hz, {:.3} s) written to {}",
            tracked.t.len(),
            args.control_rate,
            tracked.t.last().copied().unwrap_or(0.0),
            path.display()
        );
    }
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

/// The product Gaussians of a position-velocity-orientation TP-HSMM (3-D) as tracker targets.
fn pose_targets(
    tp: &TpHsmm,
    full: &[tandem_motion::ManifoldGaussian],
) -> anyhow::Result<Vec<tandem_control::PoseTarget>> {
    if tp.features != tandem_motion::Features::position_velocity_orientation(3) {
        bail!(
            "--trajectory: the model's features are {}; orientations are tracked for p,v,q (3-D) only",
            tandem_motion::named::describe(&tp.features)
        );
    }
    full.iter()
        .map(|g| {
            let mu = g.mu();
            let q = nalgebra::UnitQuaternion::new_normalize(nalgebra::Quaternion::new(
                mu[6], mu[7], mu[8], mu[9],
            ));
            Ok(tandem_control::PoseTarget::from_pve(
                nalgebra::Vector3::new(mu[0], mu[1], mu[2]),
                nalgebra::Vector3::new(mu[3], mu[4], mu[5]),
                q,
                &g.lambda(),
                0.0,
            )?)
        })
        .collect()
}

/// The tracked path as CSV (`t,state,x,y,z,vx,vy,vz[,qw,qx,qy,qz]`; `p0,..` and `v0,..` beyond 3
/// dimensions) or JSON (columns as arrays).
fn trajectory_text(
    p: &tandem_control::TrackedPath,
    primitive: &str,
    dt: f64,
    rate: f64,
    json: bool,
) -> anyhow::Result<String> {
    let n = p.pos.first().map(Vec::len).unwrap_or(0);
    let axis = |i: usize| match (n <= 3, i) {
        (true, 0) => "x".to_string(),
        (true, 1) => "y".to_string(),
        (true, 2) => "z".to_string(),
        _ => format!("p{i}"),
    };
    if json {
        let v = serde_json::json!({
            "primitive": primitive,
            "model_dt": dt,
            "control_rate_hz": rate,
            "axes": (0..n).map(axis).collect::<Vec<_>>(),
            "t": p.t,
            "state": p.state,
            "position": p.pos,
            "velocity": p.vel,
            "orientation_wxyz": p.quat.as_ref().map(|qs| qs.iter().map(|q| [q.w, q.i, q.j, q.k]).collect::<Vec<_>>()),
        });
        return Ok(serde_json::to_string(&v)? + "\n");
    }
    let mut s = String::from("t,state");
    for i in 0..n {
        s += &format!(",{}", axis(i));
    }
    for i in 0..n {
        s += &format!(",v{}", axis(i));
    }
    if p.quat.is_some() {
        s += ",qw,qx,qy,qz";
    }
    s.push('\n');
    for k in 0..p.t.len() {
        s += &format!("{:.6},{}", p.t[k], p.state[k]);
        for v in p.pos[k].iter().chain(&p.vel[k]) {
            s += &format!(",{v:.9}");
        }
        if let Some(q) = p.quat.as_ref().map(|q| q[k]) {
            s += &format!(",{:.9},{:.9},{:.9},{:.9}", q.w, q.i, q.j, q.k);
        }
        s.push('\n');
    }
    Ok(s)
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
            name: None,
            add: false,
            frames: Vec::new(),
            tip: None,
            tf_topic: "/tf".into(),
            dt: None,
            end_dwell: 0,
            init_reg: None,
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
            primitive: None,
            trajectory: None,
            control_rate: 1000.0,
            lqt_r: 1e-3,
            dt: None,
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
        // The tracked path as JSON: 90 steps of 10 ms at 1 kHz, positions and velocities of the
        // two dimensions, no orientation; then refused without --force.
        let traj = dir.join("path.json");
        let targs = |force: bool| ReproduceArgs {
            model: model.clone(),
            primitive: Some("m".into()),
            trajectory: Some(traj.clone()),
            control_rate: 1000.0,
            lqt_r: 1e-3,
            dt: Some(0.01),
            frames: None,
            speed: Speed::Slow,
            horizon: Some(90),
            format: FormatArg::Json,
            output: Some(dir.join("rep.json")),
            force,
            max_input_bytes: DEFAULT_MAX_INPUT_BYTES,
            max_horizon: DEFAULT_MAX_HORIZON,
        };
        assert!(reproduce(targs(false)).is_ok());
        let v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&traj).unwrap()).unwrap();
        assert_eq!(v["t"].as_array().unwrap().len(), 89 * 10 + 1);
        assert_eq!(v["position"][0].as_array().unwrap().len(), 2);
        assert_eq!(v["velocity"][0][0], 0.0);
        assert!(v["orientation_wxyz"].is_null());
        assert_eq!(v["axes"], serde_json::json!(["x", "y"]));
        let e = reproduce(targs(false)).unwrap_err().to_string();
        assert!(e.contains("already exists"), "{e}");
        // A wrong primitive name names what the file holds.
        let mut wrong = targs(true);
        wrong.primitive = Some("nope".into());
        let e = reproduce(wrong).unwrap_err().to_string();
        assert!(e.contains("\"nope\"") && e.contains("holds: m"), "{e}");
        // A plain HSMM given frames is refused.
        let rargs = ReproduceArgs {
            model,
            primitive: None,
            trajectory: None,
            control_rate: 1000.0,
            lqt_r: 1e-3,
            dt: None,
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
