//! Experiments for issue 3 (leave-one-demo-out on shared/data/reach-target): variants of the
//! TP-HSMM + product of Gaussians + LQT pipeline, each scored by the median end-point error over
//! the 9 held-out demos (and in-sample). The conclusions are in tests/reach_target.rs.
//!
//! Run from the workspace root:
//! `cargo run --release -p tandem-control --example reach_target_loo -- [path] [which]`
//! with `which` = `all` (every variant), a variant name (per-fold details), a name prefix ending
//! in `*` (e.g. `'w:*'`), `data` (where each demo starts and ends, in its frames) or `diag` (the
//! last state's per-frame Gaussians and their product, in the target frame).
use nalgebra::{DMatrix, DVector};
use tandem_control::{LinearSystem, lqt_batch};
use tandem_motion::{FitOptions, FrameCoupling, Gaussian, Init, TpDemo, TpHsmm, io};

#[derive(Clone, Copy, Debug)]
enum Seq {
    /// argmax of the durations-only forward variable over the held-out horizon.
    Forward,
    /// Each state for its mean duration in order, last state held to the end.
    MeanDur,
    /// Mean durations rescaled so that they sum to the horizon.
    MeanDurFit,
    /// Forward variable with durations scaled so that their means sum to the horizon.
    ForwardFit,
    /// Diagnostic only (uses the held-out demo): its Viterbi path under the model.
    OracleViterbi,
}

#[derive(Clone, Copy, Debug)]
struct V {
    k: usize,
    init: Init,
    reg: f64,
    coupling: FrameCoupling,
    seq: Seq,
    /// Product over position dims only (velocity weight 0 in Q).
    pos_only: bool,
    /// Final-step weight multiplier on Q_T.
    qt: f64,
    /// x0 velocity = demo's (true) or zero.
    x0_vel: bool,
    /// Use only frame 1 (target) in the product.
    only_f1: bool,
    /// Terminal cost from the final samples of the training demos: 0 none, 1 pos+vel, 2 pos only.
    term: u8,
}

fn base() -> V {
    V {
        k: 4,
        init: Init::KBins,
        reg: 1e-6,
        coupling: FrameCoupling::Independent,
        seq: Seq::Forward,
        pos_only: false,
        qt: 1.0,
        x0_vel: true,
        only_f1: false,
        term: 0,
    }
}

fn to_f1(d: &TpDemo, p: &[f64]) -> [f64; 2] {
    let f = &d.frames[0][1];
    let inv = f.a.clone().try_inverse().expect("invertible");
    let v = inv * (DVector::from_column_slice(&p[..2]) - &f.b);
    [v[0], v[1]]
}

/// A frame's local Gaussian over [position; velocity] mapped to the world: blockdiag(A, A) and
/// [b; 0] (velocities rotate but do not translate), Σ ↦ M Σ Mᵀ.
fn to_world(mu: DVector<f64>, sigma: DMatrix<f64>, f: &tandem_motion::Frame) -> Gaussian {
    let mut m = DMatrix::zeros(4, 4);
    m.view_mut((0, 0), (2, 2)).copy_from(&f.a);
    m.view_mut((2, 2), (2, 2)).copy_from(&f.a);
    let mut b = DVector::zeros(4);
    b.rows_mut(0, 2).copy_from(&f.b);
    Gaussian::new(mu, sigma)
        .expect("SPD covariance")
        .transform(&m, &b)
        .expect("transform")
}

fn product(model: &TpHsmm, frames: &[tandem_motion::Frame], v: &V) -> Vec<Gaussian> {
    let hmm = &model.hsmm.hmm;
    (0..model.n_states())
        .map(|k| {
            let gs: Vec<Gaussian> = frames
                .iter()
                .enumerate()
                .filter(|(j, _)| !v.only_f1 || *j == 1)
                .map(|(j, f)| {
                    let mu = hmm.mu[k].rows(j * 4, 4).into_owned();
                    let sigma = hmm.sigma[k].view((j * 4, j * 4), (4, 4)).into_owned();
                    to_world(mu, sigma, f)
                })
                .collect();
            Gaussian::product(&gs).unwrap()
        })
        .collect()
}

/// The product (for `frames`) of the per-frame Gaussians of the training demos' final samples.
fn terminal(model: &TpHsmm, train: &[TpDemo], frames: &[tandem_motion::Frame], v: &V) -> Gaussian {
    let locals: Vec<Vec<f64>> = train
        .iter()
        .map(|d| {
            let l = model.local_demo(d).unwrap();
            l.sample(l.len() - 1).to_vec()
        })
        .collect();
    let n = locals.len() as f64;
    let gs: Vec<Gaussian> = frames
        .iter()
        .enumerate()
        .filter(|(j, _)| !v.only_f1 || *j == 1)
        .map(|(j, f)| {
            let mut mu = DVector::zeros(4);
            for l in &locals {
                mu += DVector::from_column_slice(&l[j * 4..j * 4 + 4]);
            }
            mu /= n;
            let mut sigma = DMatrix::identity(4, 4) * v.reg;
            for l in &locals {
                let e = DVector::from_column_slice(&l[j * 4..j * 4 + 4]) - &mu;
                sigma += &e * e.transpose() / n;
            }
            to_world(mu, sigma, f)
        })
        .collect();
    Gaussian::product(&gs).unwrap()
}

fn seq_for(model: &TpHsmm, t_len: usize, seq: Seq, test: &TpDemo) -> Vec<usize> {
    let h = &model.hsmm;
    let k = h.n_states();
    let total: f64 = (0..k).map(|i| h.durations.mean_steps(i)).sum();
    match seq {
        Seq::Forward => h.state_sequence(t_len, 1.0).unwrap(),
        Seq::OracleViterbi => h.hmm.viterbi(&model.local_demo(test).unwrap()).unwrap(),
        Seq::ForwardFit => h.state_sequence(t_len, t_len as f64 / total).unwrap(),
        Seq::MeanDur | Seq::MeanDurFit => {
            let f = if matches!(seq, Seq::MeanDurFit) {
                t_len as f64 / total
            } else {
                1.0
            };
            let mut out = Vec::with_capacity(t_len);
            let mut acc = 0.0;
            for i in 0..k {
                acc += h.durations.mean_steps(i) * f;
                while (out.len() as f64) < acc.round() && out.len() < t_len {
                    out.push(i);
                }
            }
            while out.len() < t_len {
                out.push(k - 1);
            }
            out
        }
    }
}

/// End-point errors of all folds (sorted) and per-fold details.
fn run(
    demos: &[TpDemo],
    feats: &tandem_motion::Features,
    v: &V,
    in_sample: bool,
    verbose: bool,
) -> Vec<f64> {
    let dt = 0.05;
    let sys = LinearSystem::double_integrator(2, dt).unwrap();
    let r = DMatrix::identity(2, 2) * 1e-4;
    let mut errs = Vec::new();
    for held in 0..demos.len() {
        let train: Vec<TpDemo> = demos
            .iter()
            .enumerate()
            .filter(|(i, _)| in_sample || *i != held)
            .map(|(_, d)| d.clone())
            .collect();
        let mut opts = FitOptions::new(feats.clone(), v.k);
        opts.hsmm.em.init = v.init;
        opts.hsmm.em.reg = v.reg;
        opts.coupling = v.coupling;
        let model = match TpHsmm::fit(&train, &opts) {
            Ok(m) => m,
            Err(e) => {
                eprintln!("fit failed {v:?}: {e}");
                errs.push(f64::NAN);
                continue;
            }
        };
        let test = &demos[held];
        let t_len = test.demo.len();
        let frames = test.frames.last().unwrap();
        let gs = product(&model, frames, v);
        let seq = seq_for(&model, t_len, v.seq, test);
        let mut q: Vec<DMatrix<f64>> = seq
            .iter()
            .map(|&s| {
                let mut l = gs[s].lambda();
                l = (&l + l.transpose()) * 0.5;
                if v.pos_only {
                    // Precision of the position marginal, zero on velocities.
                    let pm = gs[s].marginal(&[0, 1]).unwrap().lambda();
                    let mut m = DMatrix::zeros(4, 4);
                    m.view_mut((0, 0), (2, 2))
                        .copy_from(&((&pm + pm.transpose()) * 0.5));
                    l = m;
                }
                l
            })
            .collect();
        let last = q.len() - 1;
        q[last] *= v.qt;
        let mut mu: Vec<DVector<f64>> = seq.iter().map(|&s| gs[s].mu().clone()).collect();
        if v.term > 0 {
            let g = terminal(&model, &train, frames, v);
            let mut l = g.lambda();
            l = (&l + l.transpose()) * 0.5;
            if v.term == 2 {
                let pm = g.marginal(&[0, 1]).unwrap().lambda();
                l = DMatrix::zeros(4, 4);
                l.view_mut((0, 0), (2, 2))
                    .copy_from(&((&pm + pm.transpose()) * 0.5));
            }
            q[last] = l * v.qt;
            mu[last] = g.mu().clone();
        }
        let mut x0 = DVector::from_column_slice(test.demo.sample(0));
        if !v.x0_vel {
            x0[2] = 0.0;
            x0[3] = 0.0;
        }
        let sol = lqt_batch(&sys, &mu, &q, &r, &x0).unwrap();
        let xe = &sol.x[t_len - 1];
        let end = test.demo.sample(t_len - 1);
        let err = ((xe[0] - end[0]).powi(2) + (xe[1] - end[1]).powi(2)).sqrt();
        errs.push(err);
        if verbose {
            let ks = model.n_states();
            let durs: Vec<String> = (0..ks)
                .map(|i| {
                    format!(
                        "{:.1}±{:.1}",
                        model.hsmm.durations.mu_d[i], model.hsmm.durations.sigma_d[i]
                    )
                })
                .collect();
            let runs: Vec<usize> = (0..ks)
                .map(|i| seq.iter().filter(|&&s| s == i).count())
                .collect();
            let lastmu = to_f1(test, gs[ks - 1].mu().as_slice());
            let lastf1 = model.hsmm.hmm.mu[ks - 1].rows(4, 4);
            println!(
                "  held {held} T={t_len} err={err:.2} rep_end_f1={:?} demo_end_f1={:?} last_state_world_f1=({:.2},{:.2}) last_state_f1mu=({:.2},{:.2},{:.2},{:.2}) runs={runs:?} durs={durs:?} prior={:.2?}",
                to_f1(test, xe.as_slice()).map(|x| (x * 100.0).round() / 100.0),
                to_f1(test, end).map(|x| (x * 100.0).round() / 100.0),
                lastmu[0],
                lastmu[1],
                lastf1[0],
                lastf1[1],
                lastf1[2],
                lastf1[3],
                model.hsmm.hmm.init_priors.as_slice()
            );
        }
    }
    errs.sort_by(f64::total_cmp);
    errs
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let path = args
        .next()
        .unwrap_or("../shared/data/reach-target/reach_target.json".into());
    let which = args.next().unwrap_or("all".into());
    let (demos, feats) = io::read_tp_json(std::path::Path::new(&path))?;
    if which == "data" {
        print_data(&demos);
        return Ok(());
    }
    let b = base();
    let mut variants: Vec<(String, V)> = vec![("base".into(), b)];
    {
        for seq in [Seq::MeanDur, Seq::MeanDurFit, Seq::ForwardFit] {
            variants.push((format!("seq={seq:?}"), V { seq, ..b }));
        }
        for k in [3, 5, 6, 8, 10] {
            variants.push((format!("k={k}"), V { k, ..b }));
        }
        variants.push((
            "kmeans".into(),
            V {
                init: Init::KMeans { seed: 1 },
                ..b
            },
        ));
        variants.push((
            "joint".into(),
            V {
                coupling: FrameCoupling::Joint,
                ..b
            },
        ));
        variants.push((
            "pos_only".into(),
            V {
                pos_only: true,
                ..b
            },
        ));
        variants.push(("qt=100".into(), V { qt: 100.0, ..b }));
        variants.push(("x0 vel 0".into(), V { x0_vel: false, ..b }));
        variants.push(("only f1".into(), V { only_f1: true, ..b }));
        for f1 in [false, true] {
            variants.push((
                format!("oracle_viterbi_f1{f1}"),
                V {
                    seq: Seq::OracleViterbi,
                    only_f1: f1,
                    ..b
                },
            ));
        }
        for qt in [1.0, 3.0, 10.0, 30.0, 100.0, 1e3, 1e4, 1e5, 1e6] {
            for term in [1, 2] {
                variants.push((format!("p:term{term}:qt{qt}"), V { term, qt, ..b }));
            }
        }
        for k in [3, 4, 5, 6, 8] {
            for init in [
                Init::KBins,
                Init::KMeans { seed: 1 },
                Init::KMeans { seed: 2 },
            ] {
                variants.push((
                    format!("k:{k}:{init:?}"),
                    V {
                        term: 1,
                        qt: 1e4,
                        k,
                        init,
                        ..b
                    },
                ));
            }
        }
        for reg in [1e-4, 1e-2, 1.0] {
            variants.push((
                format!("r:{reg}"),
                V {
                    term: 1,
                    qt: 1e4,
                    reg,
                    ..b
                },
            ));
        }
        variants.push((
            "joint_term".into(),
            V {
                term: 1,
                qt: 1e4,
                coupling: FrameCoupling::Joint,
                ..b
            },
        ));
        variants.push((
            "x0v0_term".into(),
            V {
                term: 1,
                qt: 1e4,
                x0_vel: false,
                ..b
            },
        ));
        for seq in [Seq::Forward, Seq::MeanDurFit, Seq::ForwardFit] {
            for qt in [10.0, 100.0, 1e4] {
                for term in [1, 2] {
                    for f1 in [false, true] {
                        variants.push((
                            format!("w:{seq:?}:term{term}:f1{f1}:qt{qt}"),
                            V {
                                seq,
                                term,
                                only_f1: f1,
                                qt,
                                ..b
                            },
                        ));
                    }
                }
            }
            for term in [1, 2] {
                for f1 in [false, true] {
                    variants.push((
                        format!("t:{seq:?}:term{term}:f1{f1}"),
                        V {
                            seq,
                            term,
                            only_f1: f1,
                            ..b
                        },
                    ));
                }
            }
        }
        for seq in [Seq::Forward, Seq::MeanDurFit, Seq::ForwardFit] {
            for k in [4, 6, 8] {
                for only_f1 in [false, true] {
                    for qt in [1.0, 100.0] {
                        variants.push((
                            format!("g:{seq:?}:k{k}:f1{only_f1}:qt{qt}"),
                            V {
                                seq,
                                k,
                                only_f1,
                                qt,
                                ..b
                            },
                        ));
                    }
                }
            }
        }
        for reg in [1e-4, 1e-2, 1.0] {
            variants.push((format!("reg={reg}"), V { reg, ..b }));
        }
    }
    if which == "diag" {
        diag_product(&demos, &feats);
        return Ok(());
    }
    let verbose = which != "all" && !which.ends_with('*');
    for (name, v) in variants.iter().filter(|(n, _)| {
        which == "all"
            || *n == which
            || (which.ends_with('*') && n.starts_with(&which[..which.len() - 1]))
    }) {
        let loo = run(&demos, &feats, v, false, verbose);
        let ins = run(&demos, &feats, v, true, verbose);
        println!(
            "{name:>14}: LOO median {:.2} {:.2?} | in-sample median {:.2}",
            loo[loo.len() / 2],
            loo,
            ins[ins.len() / 2]
        );
    }
    Ok(())
}

/// Diagnostics of the last state's product for every fold (positions and velocities in frame 1).
fn diag_product(demos: &[TpDemo], feats: &tandem_motion::Features) {
    for held in 0..demos.len() {
        let train: Vec<TpDemo> = demos
            .iter()
            .enumerate()
            .filter(|(i, _)| *i != held)
            .map(|(_, d)| d.clone())
            .collect();
        let mut opts = FitOptions::new(feats.clone(), 4);
        opts.hsmm.em.reg = 1e-6;
        let model = TpHsmm::fit(&train, &opts).unwrap();
        let test = &demos[held];
        let frames = test.frames.last().unwrap();
        let k = 3;
        let hmm = &model.hsmm.hmm;
        let f1 = &frames[1];
        let mut rot = DMatrix::zeros(4, 4);
        let ainv = f1.a.clone().try_inverse().unwrap();
        rot.view_mut((0, 0), (2, 2)).copy_from(&ainv);
        rot.view_mut((2, 2), (2, 2)).copy_from(&ainv);
        let mut shift = DVector::zeros(4);
        shift.rows_mut(0, 2).copy_from(&(-&ainv * &f1.b));
        let mut ws = Vec::new();
        for (j, f) in frames.iter().enumerate() {
            let mu = hmm.mu[k].rows(j * 4, 4).into_owned();
            let sigma = hmm.sigma[k].view((j * 4, j * 4), (4, 4)).into_owned();
            let w = to_world(mu, sigma, f);
            ws.push(w.clone());
            let inf1 = w.transform(&rot, &shift).unwrap();
            println!(
                "held {held} frame {j} in f1: mu {:.2?} std {:.2?}",
                inf1.mu().as_slice(),
                (0..4)
                    .map(|i| inf1.sigma()[(i, i)].sqrt())
                    .collect::<Vec<_>>()
            );
        }
        let p = Gaussian::product(&ws)
            .unwrap()
            .transform(&rot, &shift)
            .unwrap();
        println!(
            "held {held} product in f1: mu {:.2?} std {:.2?}",
            p.mu().as_slice(),
            (0..4).map(|i| p.sigma()[(i, i)].sqrt()).collect::<Vec<_>>()
        );
    }
}

/// Start, end and the last 15 positions of each demo in the target frame.
fn print_data(demos: &[TpDemo]) {
    for (i, d) in demos.iter().enumerate() {
        let t = d.demo.len();
        let (s, e) = (d.demo.sample(0), d.demo.sample(t - 1));
        let f1 = &d.frames[0][1];
        let ang1 = f1.a[(1, 0)].atan2(f1.a[(0, 0)]).to_degrees();
        let e1 = to_f1(d, e);
        println!(
            "demo {i}: T={t} start=({:.2},{:.2}) end=({:.2},{:.2}) v_end=({:.2},{:.2}) target=({:.2},{:.2}) angle={ang1:.1} deg end_in_target_frame=({:.2},{:.2})",
            s[0], s[1], e[0], e[1], e[2], e[3], f1.b[0], f1.b[1], e1[0], e1[1]
        );
        let tail: Vec<String> = (t.saturating_sub(15)..t)
            .map(|k| {
                let p = to_f1(d, d.demo.sample(k));
                format!("({:.1},{:.1})", p[0], p[1])
            })
            .collect();
        println!("   last 15 steps in the target frame: {}", tail.join(" "));
    }
}
