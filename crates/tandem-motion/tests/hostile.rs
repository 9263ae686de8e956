//! Hostile input (issue 13), one regression test per class: each reproduces what used to panic,
//! abort, allocate gigabytes, run for minutes or give a silent wrong answer, and checks that it is
//! now a clear error (or the right answer).

use std::path::{Path, PathBuf};
use tandem_motion::duration::MAX_DURATION_STEPS;
use tandem_motion::{Demo, Hsmm, HsmmOptions, Layout, Model, MotionError, io, model_file};

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!(
        "tandem-motion-hostile-{}-{name}",
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A NumPy v1 header with this shape and `data` float64 values.
fn npy(shape: &str, n: usize) -> Vec<u8> {
    let mut h = format!("{{'descr': '<f8', 'fortran_order': False, 'shape': {shape}, }}");
    while (10 + h.len() + 1) % 64 != 0 {
        h.push(' ');
    }
    h.push('\n');
    let mut out = b"\x93NUMPY\x01\x00".to_vec();
    out.extend_from_slice(&(h.len() as u16).to_le_bytes());
    out.extend_from_slice(h.as_bytes());
    out.extend(std::iter::repeat_n(0u8, 8 * n));
    out
}

fn model() -> Hsmm {
    let rows: Vec<Vec<f64>> = (0..60)
        .map(|t| vec![t as f64 * 0.1, (t as f64 * 0.2).sin()])
        .collect();
    let mut o = HsmmOptions::default();
    o.em.n_states = 3;
    Hsmm::fit(
        &[Demo::from_rows(&rows).unwrap()],
        &Layout::euclidean(2).unwrap(),
        &o,
    )
    .unwrap()
    .0
}

fn model_json(h: &Hsmm) -> serde_json::Value {
    static N: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    let d = tmp(&format!(
        "json{}",
        N.fetch_add(1, std::sync::atomic::Ordering::Relaxed)
    ));
    let p = d.join("m.json");
    model_file::save_model(&p, &Model::Hsmm(h.clone())).unwrap();
    let v = serde_json::from_str(&std::fs::read_to_string(&p).unwrap()).unwrap();
    std::fs::remove_dir_all(&d).ok();
    v
}

fn load(v: &serde_json::Value) -> Result<Model, MotionError> {
    model_file::model_from_json(&v.to_string(), Path::new("m.json"))
}

#[test]
fn npy_shape_overflow_and_oversized_shapes_are_errors() {
    let p = Path::new("x.npy");
    for shape in [
        "(4294967296, 4294967296, 16)",
        "(18446744073709551615, 2)",
        "(1000000, 1000000)",
    ] {
        let e = io::parse_npy(&npy(shape, 4), p).unwrap_err().to_string();
        assert!(e.contains("x.npy") && e.contains("shape"), "{shape}: {e}");
    }
    let e = io::parse_npy(&npy("(-1, 2)", 4), p)
        .unwrap_err()
        .to_string();
    assert!(e.contains("shape"), "{e}");
    assert_eq!(io::parse_npy(&npy("(2, 2)", 4), p).unwrap()[0].len(), 2);
}

#[test]
fn csv_bom_and_line_ends_keep_every_sample() {
    let p = Path::new("a.csv");
    let d = io::parse_csv("\u{feff}1,2\r\n3,4\r\n5,6\r7,8\n", p).unwrap();
    assert_eq!(
        d.len(),
        4,
        "the first sample after a BOM is data, CR ends a line"
    );
    assert_eq!(d.sample(0), &[1.0, 2.0]);
    assert_eq!(d.sample(3), &[7.0, 8.0]);
    let d = io::parse_csv("\u{feff}x,y\r\n1,2\r\n", p).unwrap();
    assert_eq!(d.len(), 1);
    // Through the file reader too.
    let dir = tmp("bom");
    let f = dir.join("a.csv");
    std::fs::write(&f, b"\xef\xbb\xbf1,2\r\n3,4\r\n").unwrap();
    assert_eq!(io::read_csv(&f).unwrap().sample(0), &[1.0, 2.0]);
    std::fs::write(&f, b"\xff\xfe1\x002\x00").unwrap();
    assert!(io::read_csv(&f).unwrap_err().to_string().contains("UTF-16"));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn csv_typo_in_the_first_row_is_not_a_header() {
    let p = Path::new("a.csv");
    let e = io::parse_csv("1.0,2.O\n3,4\n", p).unwrap_err().to_string();
    assert!(
        e.contains("a.csv:1:") && e.contains("2.O") && e.contains("header"),
        "{e}"
    );
    let e = io::parse_csv("x,y,z\n1,2\n", p).unwrap_err().to_string();
    assert!(e.contains(":2:") && e.contains("header has 3"), "{e}");
    let e = io::parse_csv("1,2,\n", p).unwrap_err().to_string();
    assert!(e.contains("field 3"), "{e}");
}

#[test]
fn readers_stop_at_their_size_limit() {
    let e = io::read_npy_limited(Path::new("/dev/zero"), 1 << 20).unwrap_err();
    assert!(
        matches!(e, MotionError::InputTooLarge { limit, .. } if limit == 1 << 20),
        "{e}"
    );
    assert!(model_file::load_model_limited(Path::new("/dev/zero"), 1000).is_err());
    let dir = tmp("limit");
    let f = dir.join("a.csv");
    std::fs::write(&f, "1,2\n".repeat(100)).unwrap();
    assert!(io::read_csv_limited(&f, 399).is_err());
    assert_eq!(io::read_csv_limited(&f, 400).unwrap().len(), 100);
    assert!(
        io::read_csv_limited(&dir, 400)
            .unwrap_err()
            .to_string()
            .contains("directory")
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn absurd_durations_are_refused_on_load() {
    let v = model_json(&model());
    assert!(load(&v).is_ok());
    for (field, value) in [
        ("mu_d", 1e12),
        ("mu_d", 1e300),
        ("mu_d", -3.0),
        ("mu_d", 0.0),
        ("sigma_d", 1e300),
        ("sigma_d", 0.0),
    ] {
        let mut w = v.clone();
        w["primitives"][0]["model"]["durations"][field][1] = serde_json::json!(value);
        let e = load(&w).unwrap_err().to_string();
        assert!(
            e.contains("state 1") && e.contains("MAX_DURATION_STEPS"),
            "{field} {value}: {e}"
        );
    }
    let mut w = v.clone();
    w["primitives"][0]["model"]["durations"]["mu_d"][0] = serde_json::json!(MAX_DURATION_STEPS);
    let m = load(&w).unwrap();
    // The largest accepted duration reproduces in bounded memory and time.
    assert_eq!(m.hsmm().state_sequence(2000, 1.5).unwrap().len(), 2000);
}

#[test]
fn asymmetric_covariance_and_bad_probabilities_are_errors() {
    let v = model_json(&model());
    let mut w = v.clone();
    let s = w["primitives"][0]["model"]["hmm"]["sigma"][0][0][1]
        .as_f64()
        .unwrap();
    w["primitives"][0]["model"]["hmm"]["sigma"][0][0][1] = serde_json::json!(s + 1e-3);
    let e = load(&w).unwrap_err().to_string();
    assert!(e.contains("not symmetric"), "{e}");
    let mut w = v.clone();
    w["primitives"][0]["model"]["hmm"]["init_priors"][0] = serde_json::json!(0.9);
    w["primitives"][0]["model"]["hmm"]["init_priors"][1] = serde_json::json!(0.9);
    assert!(
        load(&w)
            .unwrap_err()
            .to_string()
            .contains("init_priors sum")
    );
    let mut w = v.clone();
    w["primitives"][0]["model"]["trans_d"][0][1] = serde_json::json!(7.0);
    assert!(load(&w).unwrap_err().to_string().contains("trans_d row 0"));
    let mut w = v.clone();
    w["primitives"][0]["model"]["hmm"]["trans"][2][0] = serde_json::json!(0.5);
    assert!(load(&w).unwrap_err().to_string().contains("trans row 2"));
}

#[test]
fn huge_horizons_are_refused_before_allocating() {
    let h = model();
    for t in [usize::MAX, usize::MAX / 2, 1_000_000_000] {
        let e = h.state_sequence(t, 1.0).unwrap_err().to_string();
        assert!(e.contains("MAX_HORIZON"), "{e}");
        assert!(h.forward_variable(t, 1.0).is_err());
    }
}

#[test]
fn state_sequence_is_linear_in_the_horizon_and_matches_the_full_support() {
    let h = model();
    // The ring holds min(support, horizon) slots: a short horizon gives the same answer as the
    // full support (the lumped tail cannot leave within the horizon).
    let d = h.max_duration(0, 1.0);
    for t in [1, 5, 17, d, d + 3, 300] {
        let mut full = tandem_motion::ForwardVariable::new(&h, d, 1.0).unwrap();
        let a = full.run(t, None).unwrap();
        let b = h.forward_variable(t, 1.0).unwrap();
        assert!((a - b).abs().max() < 1e-12, "horizon {t}");
    }
    // 10^6 steps: O(T K D) work and O(K D) memory besides the output (used to be quadratic).
    let t0 = std::time::Instant::now();
    let seq = h.state_sequence(1_000_000, 1.0).unwrap();
    assert_eq!(seq.len(), 1_000_000);
    assert!(t0.elapsed().as_secs() < 30, "{:?}", t0.elapsed());
}

#[test]
fn em_reports_convergence_and_its_tolerance() {
    let rows: Vec<Vec<f64>> = (0..60)
        .map(|t| vec![t as f64 * 0.1, (t as f64 * 0.2).sin()])
        .collect();
    let demos = [Demo::from_rows(&rows).unwrap()];
    let mut o = HsmmOptions::default();
    o.em.n_states = 3;
    o.em.max_iter = 2;
    o.em.min_iter = 1;
    o.em.tol = 1e-300;
    let (_, r) = Hsmm::fit(&demos, &Layout::euclidean(2).unwrap(), &o).unwrap();
    assert!(!r.converged);
    assert_eq!(r.tol, 1e-300);
    assert!(r.last_gain.is_some());
    assert!(r.describe().contains("NOT converged"), "{}", r.describe());
    o.em.max_iter = 200;
    o.em.tol = 1e-4;
    let (_, r) = Hsmm::fit(&demos, &Layout::euclidean(2).unwrap(), &o).unwrap();
    assert!(r.converged && r.last_gain.unwrap() < 1e-4, "{r:?}");
}

#[cfg(unix)]
#[test]
fn writes_never_replace_devices_links_or_existing_files() {
    use std::os::unix::fs::FileTypeExt;
    let dir = tmp("write");
    let f = dir.join("out.txt");
    io::write_file(&f, b"one", false).unwrap();
    let e = io::write_file(&f, b"two", false).unwrap_err();
    assert!(matches!(e, MotionError::OutputExists { .. }), "{e}");
    assert_eq!(std::fs::read(&f).unwrap(), b"one");
    io::write_file(&f, b"two", true).unwrap();
    assert_eq!(std::fs::read(&f).unwrap(), b"two");
    // Through a link: the target is written, the link stays a link.
    let l = dir.join("link.txt");
    std::os::unix::fs::symlink(&f, &l).unwrap();
    io::write_file(&l, b"three", true).unwrap();
    assert!(
        std::fs::symlink_metadata(&l)
            .unwrap()
            .file_type()
            .is_symlink()
    );
    assert_eq!(std::fs::read(&f).unwrap(), b"three");
    let dangling = dir.join("dangling");
    std::os::unix::fs::symlink(dir.join("nowhere"), &dangling).unwrap();
    assert!(io::write_file(&dangling, b"x", true).is_err());
    // /dev/null stays a character device; /dev/full reports the failed write.
    io::write_file(Path::new("/dev/null"), b"x", true).unwrap();
    assert!(
        std::fs::symlink_metadata("/dev/null")
            .unwrap()
            .file_type()
            .is_char_device()
    );
    assert!(io::write_file(Path::new("/dev/full"), b"x", true).is_err());
    assert!(io::write_file(&dir, b"x", true).is_err());
    // No temporary file is left behind.
    let left: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().contains(".tmp"))
        .collect();
    assert!(left.is_empty());
    std::fs::remove_dir_all(&dir).ok();
}
