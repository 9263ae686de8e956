//! Parse + ground benchmarks (release): triangle-tireworld p03 must be well under 10 ms (the whole
//! solve under 50 ms). Reads the IPPC files from `$TANDEM_SHARED/planning/ppddl` (relative values
//! against the workspace root), else `../../shared` relative to this crate; skips with a message
//! when absent. Run: `cargo bench -p tandem-ppddl`.

use std::path::PathBuf;

fn main() {
    divan::main();
}

fn shared_file(name: &str) -> Option<String> {
    let shared = tandem_testkit::shared_path()
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared"));
    let path = shared.join("planning/ppddl").join(name);
    match std::fs::read_to_string(&path) {
        Ok(t) => Some(t),
        Err(e) => {
            eprintln!("SKIPPED ({}: {e}): bench {name}", path.display());
            None
        }
    }
}

fn bench_file(bencher: divan::Bencher, name: &str) {
    let Some(text) = shared_file(name) else {
        bencher.bench(|| ());
        return;
    };
    // Check once that it loads; the loop then measures parse + ground.
    if let Err(e) = tandem_ppddl::load_str(&text, name, None) {
        eprintln!("{e}");
        return;
    }
    bencher.bench(|| tandem_ppddl::load_str(divan::black_box(&text), name, None));
}

#[divan::bench]
fn triangle_tireworld_p03(bencher: divan::Bencher) {
    bench_file(bencher, "triangle-tireworld-p03.pddl");
}

#[divan::bench]
fn elevators_p01(bencher: divan::Bencher) {
    bench_file(bencher, "elevators-p01.pddl");
}

#[divan::bench]
fn ex_blocksworld_p01(bencher: divan::Bencher) {
    bench_file(bencher, "ex-blocksworld-p01.pddl");
}

/// The shoe-fitting domain with one user profile (the executive re-grounds it per user model).
#[divan::bench]
fn shoe_fitting_slow_informative(bencher: divan::Bencher) {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../tasks/shoe");
    let (Ok(d), Ok(p)) = (
        std::fs::read_to_string(root.join("domain.ppddl")),
        std::fs::read_to_string(root.join("problems/slow-informative.ppddl")),
    ) else {
        eprintln!("SKIPPED (tasks/shoe not found): bench shoe_fitting_slow_informative");
        bencher.bench(|| ());
        return;
    };
    bencher.bench(|| {
        tandem_ppddl::load_str(
            divan::black_box(&d),
            "domain.ppddl",
            Some((divan::black_box(&p), "p.ppddl")),
        )
    });
}
