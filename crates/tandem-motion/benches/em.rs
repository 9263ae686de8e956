//! Benchmarks (release): one EM iteration on letter C (5 states, 14 demos x 200 samples, 4 dims;
//! target < 0.5 ms, pbdlib-python 35-67 ms) and the HSMM forward variable for T = 200 (target
//! < 50 µs, pbdlib-python 3.4-7.7 ms), and the state sequence for horizons up to 4 x 10^5 steps
//! (linear in the horizon). Reads shared/data/letters/C.npy through TANDEM_SHARED
//! (relative to the workspace root); without it, uses synthetic data of the same size.

use tandem_motion::{
    Demo, EmOptions, EmWorkspace, Hmm, Hsmm, Init, Layout, PackedDemos, TransUpdate, io,
};

fn letter_c() -> Vec<Demo> {
    if let Some(p) = tandem_testkit::shared_path()
        && let Ok(d) = io::read_npy(&p.join("data/letters/C.npy"))
    {
        eprintln!("bench data: letter C from {}", p.display());
        return d
            .iter()
            .map(|x| x.select_columns(&[0, 1, 2, 3]).expect("4 columns"))
            .collect();
    }
    eprintln!("bench data: TANDEM_SHARED not set, synthetic 14 x 200 x 4 demos");
    (0..14)
        .map(|n| {
            let rows: Vec<Vec<f64>> = (0..200)
                .map(|t| {
                    let s = t as f64 / 199.0 * 3.0 + 0.05 * n as f64;
                    vec![
                        10.0 * s.cos(),
                        10.0 * s.sin(),
                        -30.0 * s.sin(),
                        30.0 * s.cos(),
                    ]
                })
                .collect();
            Demo::from_rows(&rows).expect("rows")
        })
        .collect()
}

fn opts() -> EmOptions {
    EmOptions {
        n_states: 5,
        init: Init::KBins,
        trans_update: TransUpdate::PbdlibCompat,
        ..EmOptions::default()
    }
}

#[divan::bench]
fn em_iteration_letter_c(bencher: divan::Bencher) {
    let demos = letter_c();
    let packed = PackedDemos::new(&demos, &Layout::euclidean(4).expect("layout")).expect("demos");
    let init = Hmm::init_kbins(&packed, 5, 1e-8).expect("init");
    let o = opts();
    let mut ws = EmWorkspace::new(&packed, 5);
    bencher.bench_local(|| {
        let mut h = init.clone();
        h.em_iteration(&packed, &mut ws, &o).expect("em")
    });
}

#[divan::bench]
fn forward_variable_t200(bencher: divan::Bencher) {
    let demos = letter_c();
    let layout = Layout::euclidean(4).expect("layout");
    let (hmm, _) = Hmm::fit(&demos, &layout, &opts()).expect("fit");
    let hsmm =
        Hsmm::from_hmm(hmm, &demos, tandem_motion::DurationKind::Gaussian, 2.0).expect("hsmm");
    let d = hsmm.max_duration(200, 1.0);
    let mut fw = tandem_motion::ForwardVariable::new(&hsmm, d, 1.0).expect("fw");
    bencher.bench_local(|| fw.run(200, None).expect("run"));
}

#[divan::bench]
fn state_sequence_t200(bencher: divan::Bencher) {
    let demos = letter_c();
    let layout = Layout::euclidean(4).expect("layout");
    let (hmm, _) = Hmm::fit(&demos, &layout, &opts()).expect("fit");
    let hsmm =
        Hsmm::from_hmm(hmm, &demos, tandem_motion::DurationKind::Gaussian, 2.0).expect("hsmm");
    bencher.bench_local(|| hsmm.state_sequence(200, 1.0).expect("seq"));
}

/// The durations-only state sequence for long horizons: linear in the horizon (the duration
/// support is mean + 8 sd, not pbdlib's 4 T / K, which made 10^5 steps take 11 s).
#[divan::bench(args = [1_000, 10_000, 100_000, 400_000])]
fn state_sequence_long(bencher: divan::Bencher, horizon: usize) {
    let demos = letter_c();
    let layout = Layout::euclidean(4).expect("layout");
    let (hmm, _) = Hmm::fit(&demos, &layout, &opts()).expect("fit");
    let hsmm =
        Hsmm::from_hmm(hmm, &demos, tandem_motion::DurationKind::Gaussian, 2.0).expect("hsmm");
    bencher.bench_local(|| hsmm.state_sequence(horizon, 1.0).expect("seq"));
}

fn main() {
    divan::main();
}
