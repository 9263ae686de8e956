//! Conformance of the LQT solvers with the pbdlib-python reference on letter C
//! ($TANDEM_SHARED/golden/letter-C-hsmm5.json, conventions in its README).

mod common;

use nalgebra::{DMatrix, DVector, SMatrix, SVector};
use tandem_control::{LinearSystem, Riccati, lqt_batch, lqt_recursive};

struct Golden {
    sys: LinearSystem,
    mu: Vec<DVector<f64>>,
    q: Vec<DMatrix<f64>>,
    x0: DVector<f64>,
    xi_batch: Vec<Vec<f64>>,
    xi_recursive: Vec<Vec<f64>>,
}

fn load(test_name: &str) -> Option<Golden> {
    let dir = common::shared_dir(test_name)?;
    let text =
        std::fs::read_to_string(dir.join("golden/letter-C-hsmm5.json")).expect("golden json");
    let v: serde_json::Value = serde_json::from_str(&text).expect("valid json");
    let mu_k = common::rows(&v, "mu");
    let sigma_k: Vec<DMatrix<f64>> = v["sigma"]
        .as_array()
        .expect("sigma")
        .iter()
        .map(|s| {
            let r: Vec<f64> = s
                .as_array()
                .expect("rows")
                .iter()
                .flat_map(|row| {
                    row.as_array()
                        .expect("row")
                        .iter()
                        .map(|x| x.as_f64().expect("num"))
                })
                .collect();
            DMatrix::from_row_slice(4, 4, &r)
        })
        .collect();
    let seq: Vec<usize> = v["state_seq"]
        .as_array()
        .expect("seq")
        .iter()
        .map(|x| x.as_u64().expect("int") as usize)
        .collect();
    let a = common::rows(&v, "A");
    let b = common::rows(&v, "B");
    let a = DMatrix::from_row_slice(4, 4, &a.concat());
    let b = DMatrix::from_row_slice(4, 2, &b.concat());
    let sys = LinearSystem::new(a, b).expect("system");
    // The reference's system is the exact double integrator with dt = 0.01.
    let di = LinearSystem::double_integrator(2, 0.01).expect("integrator");
    assert!((&sys.a - &di.a).amax() < 1e-15 && (&sys.b - &di.b).amax() < 1e-15);
    let lambda: Vec<DMatrix<f64>> = sigma_k
        .iter()
        .map(|s| s.clone().try_inverse().expect("invertible sigma"))
        .collect();
    let q: Vec<DMatrix<f64>> = seq
        .iter()
        .map(|&s| {
            let l = &lambda[s];
            (l + l.transpose()) * 0.5
        })
        .collect();
    let mu: Vec<DVector<f64>> = seq
        .iter()
        .map(|&s| DVector::from_vec(mu_k[s].clone()))
        .collect();
    // x0 = first sample of demo 0 of letters/C.npy (columns 0..4: position and velocity).
    let bytes = std::fs::read(dir.join("data/letters/C.npy")).expect("C.npy");
    let npy = npyz::NpyFile::new(&bytes[..]).expect("npy header");
    let shape = npy.shape().to_vec();
    assert_eq!(shape, vec![14, 200, 6]);
    let data: Vec<f64> = npy.into_vec().expect("f64 data");
    let x0 = DVector::from_vec(data[0..4].to_vec());
    Some(Golden {
        sys,
        mu,
        q,
        x0,
        xi_batch: common::rows(&v, "xi_batch"),
        xi_recursive: common::rows(&v, "xi_recursive"),
    })
}

#[test]
fn batch_lqt_matches_reference_batch() {
    let Some(g) = load("batch_lqt_matches_reference_batch") else {
        return;
    };
    let r = DMatrix::identity(2, 2) * 1e-4;
    let sol = lqt_batch(&g.sys, &g.mu, &g.q, &r, &g.x0).expect("batch LQT");
    assert_eq!(sol.x.len(), 200);
    let mut err: f64 = 0.0;
    for (x, xr) in sol.x.iter().zip(&g.xi_batch) {
        for i in 0..4 {
            err = err.max((x[i] - xr[i]).abs());
        }
    }
    eprintln!("batch LQT vs reference xi_batch: max abs difference {err:.3e}");
    assert!(err < 1e-6, "batch differs from the reference by {err}");
}

#[test]
fn recursive_lqt_matches_batch() {
    let Some(g) = load("recursive_lqt_matches_batch") else {
        return;
    };
    let r = DMatrix::identity(2, 2) * 1e-4;
    let batch = lqt_batch(&g.sys, &g.mu, &g.q, &r, &g.x0).expect("batch LQT");
    // Dynamic-size recursive solver.
    let rec = lqt_recursive(&g.sys, &g.mu, &g.q, &r, &g.x0).expect("recursive LQT");
    let mut err: f64 = 0.0;
    for (x, xb) in rec.x.iter().zip(&batch.x) {
        err = err.max((x - xb).amax());
    }
    eprintln!("dynamic recursive vs batch: {err:.3e}");
    assert!(err < 1e-9, "{err}");
    // Fixed-size solver (the one used online).
    let fsys = g.sys.to_fixed::<4, 2>().expect("4x2");
    let mut ric = Riccati::new(fsys, SMatrix::<f64, 2, 2>::identity() * 1e-4).expect("solver");
    let q: Vec<SMatrix<f64, 4, 4>> =
        g.q.iter()
            .map(|m| SMatrix::from_fn(|i, j| m[(i, j)]))
            .collect();
    let mu: Vec<SVector<f64, 4>> = g.mu.iter().map(|m| SVector::from_fn(|i, _| m[i])).collect();
    ric.solve_gains(&q).expect("gains");
    ric.solve_feedforward(&mu).expect("feed-forward");
    let mut xs = vec![SVector::<f64, 4>::zeros(); 200];
    let mut us = vec![SVector::<f64, 2>::zeros(); 199];
    ric.rollout(&SVector::from_fn(|i, _| g.x0[i]), &mut xs, &mut us);
    let mut err: f64 = 0.0;
    for (x, xb) in xs.iter().zip(&batch.x) {
        for i in 0..4 {
            err = err.max((x[i] - xb[i]).abs());
        }
    }
    eprintln!("fixed-size recursive vs batch: {err:.3e}");
    assert!(err < 1e-9, "{err}");
    // And the reference's own recursive result differs by its first-step defect (~1e-2), which
    // a correct solver does not reproduce.
    let mut ref_err: f64 = 0.0;
    for (x, xr) in xs.iter().zip(&g.xi_recursive) {
        for i in 0..2 {
            ref_err = ref_err.max((x[i] - xr[i]).abs());
        }
    }
    eprintln!(
        "fixed-size recursive vs reference xi_recursive (defective first step): {ref_err:.3e}"
    );
    assert!(ref_err > 1e-4);
}
