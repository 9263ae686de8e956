//! Reading demonstrations (NumPy `.npy`, CSV) and writing files atomically.
//!
//! - `.npy`: float64 (or float32, integer) arrays, C or Fortran order; a 3-D array
//!   `(demos, T, dims)` gives several demos, a 2-D array `(T, dims)` one demo.
//! - CSV: one demo per file, one sample per line, comma (or semicolon/tab) separated; a first line
//!   that does not parse as numbers is taken as a header; `#` starts a comment line.

use crate::demo::Demo;
use crate::error::{MotionError, Result};
use std::path::Path;

fn io_err(path: &Path, source: std::io::Error) -> MotionError {
    MotionError::Io {
        path: path.to_path_buf(),
        err: source,
    }
}

fn parse_err(path: &Path, line: usize, msg: impl Into<String>) -> MotionError {
    MotionError::Parse {
        path: path.to_path_buf(),
        line,
        msg: msg.into(),
    }
}

/// Reads demos from a `.npy` file (3-D: several demos; 2-D: one demo).
pub fn read_npy(path: &Path) -> Result<Vec<Demo>> {
    let bytes = std::fs::read(path).map_err(|e| io_err(path, e))?;
    let npy = npyz::NpyFile::new(&bytes[..])
        .map_err(|e| parse_err(path, 0, format!("not a valid .npy file: {e}")))?;
    let shape: Vec<usize> = npy.shape().iter().map(|&s| s as usize).collect();
    let order = npy.order();
    let dtype = npy.dtype();
    let data: Vec<f64> = match &dtype {
        npyz::DType::Plain(ts) => match (ts.type_char(), ts.size_field()) {
            (npyz::TypeChar::Float, 8) => npy.into_vec::<f64>(),
            (npyz::TypeChar::Float, 4) => npy
                .into_vec::<f32>()
                .map(|v| v.into_iter().map(f64::from).collect()),
            (npyz::TypeChar::Int, 8) => npy
                .into_vec::<i64>()
                .map(|v| v.into_iter().map(|x| x as f64).collect()),
            (npyz::TypeChar::Int, 4) => npy
                .into_vec::<i32>()
                .map(|v| v.into_iter().map(f64::from).collect()),
            _ => return Err(parse_err(path, 0, format!("unsupported .npy dtype {}", ts))),
        },
        other => {
            return Err(parse_err(
                path,
                0,
                format!("unsupported .npy dtype {other:?}"),
            ));
        }
    }
    .map_err(|e| parse_err(path, 0, format!("reading .npy data: {e}")))?;
    let (n, t, d) = match shape.as_slice() {
        [t, d] => (1, *t, *d),
        [n, t, d] => (*n, *t, *d),
        s => {
            return Err(parse_err(
                path,
                0,
                format!(
                    "expected a 2-D (T, dims) or 3-D (demos, T, dims) array, found shape {s:?}"
                ),
            ));
        }
    };
    if n * t * d != data.len() || d == 0 || t == 0 || n == 0 {
        return Err(parse_err(
            path,
            0,
            format!("empty array or size mismatch for shape {shape:?}"),
        ));
    }
    let get = |i: usize, s: usize, c: usize| -> f64 {
        match order {
            npyz::Order::C => data[(i * t + s) * d + c],
            npyz::Order::Fortran => data[i + n * (s + t * c)],
        }
    };
    (0..n)
        .map(|i| {
            let flat: Vec<f64> = (0..t)
                .flat_map(|s| (0..d).map(move |c| (s, c)))
                .map(|(s, c)| get(i, s, c))
                .collect();
            Demo::from_flat(d, flat)
        })
        .collect()
}

/// Reads one demo from a CSV file (see the module doc for the accepted format).
pub fn read_csv(path: &Path) -> Result<Demo> {
    let text = std::fs::read_to_string(path).map_err(|e| io_err(path, e))?;
    let mut rows: Vec<Vec<f64>> = Vec::new();
    let mut seen_data = false;
    for (ln, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let fields: Vec<&str> = line.split([',', ';', '\t']).map(str::trim).collect();
        let parsed: std::result::Result<Vec<f64>, _> =
            fields.iter().map(|f| f.parse::<f64>()).collect();
        match parsed {
            Ok(v) => {
                if let Some(first) = rows.first()
                    && first.len() != v.len()
                {
                    return Err(parse_err(
                        path,
                        ln + 1,
                        format!("expected {} columns, found {}", first.len(), v.len()),
                    ));
                }
                rows.push(v);
                seen_data = true;
            }
            Err(_) if !seen_data && rows.is_empty() => {
                seen_data = true; // header line
            }
            Err(e) => {
                let bad = fields
                    .iter()
                    .find(|f| f.parse::<f64>().is_err())
                    .copied()
                    .unwrap_or("");
                return Err(parse_err(
                    path,
                    ln + 1,
                    format!("not a number: {bad:?} ({e})"),
                ));
            }
        }
    }
    if rows.is_empty() {
        return Err(parse_err(path, 0, "no data rows"));
    }
    Demo::from_rows(&rows)
}

/// Reads demos from a list of files: `.npy` (one or several demos each) or CSV (one each),
/// told apart by extension.
pub fn read_demos(paths: &[impl AsRef<Path>]) -> Result<Vec<Demo>> {
    let mut out = Vec::new();
    for p in paths {
        let p = p.as_ref();
        let is_npy = p
            .extension()
            .and_then(|e| e.to_str())
            .is_some_and(|e| e.eq_ignore_ascii_case("npy"));
        if is_npy {
            out.extend(read_npy(p)?);
        } else {
            out.push(read_csv(p)?);
        }
    }
    if out.is_empty() {
        return Err(MotionError::NoData("no demonstration files given".into()));
    }
    Ok(out)
}

/// Writes `contents` to `path` atomically: a temporary file in the same directory, flushed, then
/// renamed over `path`.
pub fn write_atomic(path: &Path, contents: &[u8]) -> Result<()> {
    use std::io::Write;
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => std::path::PathBuf::from("."),
    };
    let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("out");
    let tmp = dir.join(format!(".{name}.tmp{}", std::process::id()));
    let res = (|| -> std::io::Result<()> {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(contents)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if let Err(e) = res {
        let _ = std::fs::remove_file(&tmp);
        return Err(io_err(path, e));
    }
    Ok(())
}

/// Task-parameterized demonstrations from JSON, the format of `shared/data/reach-target`:
/// `{"demos": [{"x": T x n, "dx": T x n, "A": T x P x n x n, "b": T x P x n, "q"?: T x 4,
/// "Q"?: T x P x 4}, ...]}` (positions, velocities, frame linear parts with the frame's axes as
/// columns, frame origins; optional orientations `[w, x, y, z]` of the end-effector and of the
/// frames). Returns the demos and their [`Features`](crate::tp::Features).
pub fn read_tp_json(path: &Path) -> Result<(Vec<crate::tp::TpDemo>, crate::tp::Features)> {
    use crate::tp::{Features, Frame, TpDemo};
    use nalgebra::DVector;
    let text = std::fs::read_to_string(path).map_err(|e| io_err(path, e))?;
    let v: serde_json::Value = serde_json::from_str(&text)
        .map_err(|e| parse_err(path, e.line(), format!("invalid JSON: {e}")))?;
    let bad = |msg: String| MotionError::Json {
        path: path.to_path_buf(),
        msg,
    };
    let demos = v
        .get("demos")
        .and_then(|d| d.as_array())
        .ok_or_else(|| bad("missing array \"demos\"".into()))?;
    let num = |x: &serde_json::Value, what: &str| -> Result<f64> {
        x.as_f64()
            .ok_or_else(|| bad(format!("{what}: expected a number")))
    };
    let arr = |x: &serde_json::Value, what: &str| -> Result<Vec<serde_json::Value>> {
        x.as_array()
            .cloned()
            .ok_or_else(|| bad(format!("{what}: expected an array")))
    };
    let mat2 = |x: &serde_json::Value, what: &str| -> Result<Vec<Vec<f64>>> {
        arr(x, what)?
            .iter()
            .map(|r| arr(r, what)?.iter().map(|e| num(e, what)).collect())
            .collect()
    };
    let mut out = Vec::new();
    let mut features: Option<Features> = None;
    for (i, d) in demos.iter().enumerate() {
        let field = |k: &str| {
            d.get(k)
                .ok_or_else(|| bad(format!("demo {i}: missing \"{k}\"")))
        };
        let x = mat2(field("x")?, &format!("demo {i} x"))?;
        let dx = mat2(field("dx")?, &format!("demo {i} dx"))?;
        let q = match d.get("q") {
            Some(q) => Some(mat2(q, &format!("demo {i} q"))?),
            None => None,
        };
        let t_len = x.len();
        let n = x.first().map(|r| r.len()).unwrap_or(0);
        if dx.len() != t_len || q.as_ref().is_some_and(|q| q.len() != t_len) {
            return Err(bad(format!(
                "demo {i}: x, dx (and q) must have the same number of rows"
            )));
        }
        let feats = if q.is_some() {
            Features::position_velocity_orientation(n)
        } else {
            Features::position_velocity(n)
        };
        if let Some(f) = &features
            && *f != feats
        {
            return Err(bad(format!("demo {i}: features differ from demo 0")));
        }
        features = Some(feats);
        let mut rows = Vec::with_capacity(t_len);
        for t in 0..t_len {
            let mut r = x[t].clone();
            r.extend_from_slice(&dx[t]);
            if let Some(q) = &q {
                r.extend_from_slice(&q[t]);
            }
            rows.push(r);
        }
        let demo = Demo::from_rows(&rows).map_err(|e| bad(format!("demo {i}: {e}")))?;
        let a_all = arr(field("A")?, &format!("demo {i} A"))?;
        let b_all = arr(field("b")?, &format!("demo {i} b"))?;
        let q_all = match d.get("Q") {
            Some(v) => Some(arr(v, &format!("demo {i} Q"))?),
            None => None,
        };
        if a_all.len() != b_all.len() || (a_all.len() != 1 && a_all.len() != t_len) {
            return Err(bad(format!("demo {i}: A and b need 1 or {t_len} steps")));
        }
        let mut frames = Vec::with_capacity(a_all.len());
        for t in 0..a_all.len() {
            let a_t = arr(&a_all[t], &format!("demo {i} A[{t}]"))?;
            let b_t = mat2(&b_all[t], &format!("demo {i} b[{t}]"))?;
            if a_t.len() != b_t.len() {
                return Err(bad(format!(
                    "demo {i}, step {t}: A and b list different numbers of frames"
                )));
            }
            let mut fs = Vec::with_capacity(a_t.len());
            for (j, (a, b)) in a_t.iter().zip(&b_t).enumerate() {
                let a = mat2(a, &format!("demo {i} A[{t}][{j}]"))?;
                let am = crate::gaussian::rows_to_matrix(
                    &a,
                    b.len(),
                    b.len(),
                    &format!("demo {i} A[{t}][{j}]"),
                )
                .map_err(|e| bad(e.to_string()))?;
                let mut f = Frame::new(am, DVector::from_column_slice(b))
                    .map_err(|e| bad(format!("demo {i}, step {t}, frame {j}: {e}")))?;
                if let Some(qa) = &q_all {
                    let qv = qa
                        .get(t)
                        .and_then(|s| s.get(j))
                        .ok_or_else(|| bad(format!("demo {i}: Q[{t}][{j}] missing")))?;
                    let qv: Vec<f64> = arr(qv, "Q")?
                        .iter()
                        .map(|e| num(e, "Q"))
                        .collect::<Result<_>>()?;
                    f.q = Some(
                        crate::quaternion::quat_from_wxyz(&qv)
                            .map_err(|e| bad(format!("demo {i} Q[{t}][{j}]: {e}")))?,
                    );
                }
                fs.push(f);
            }
            frames.push(fs);
        }
        out.push(TpDemo { demo, frames });
    }
    let features = features.ok_or_else(|| bad("no demos".into()))?;
    Ok((out, features))
}

/// Frames for a reproduction from JSON: `{"frames": [{"A": n x n, "b": n, "q"?: [w, x, y, z]}, ...]}`
/// (or a bare array of such objects).
pub fn read_frames_json(path: &Path) -> Result<Vec<crate::tp::Frame>> {
    use crate::tp::Frame;
    use nalgebra::DVector;
    let text = std::fs::read_to_string(path).map_err(|e| io_err(path, e))?;
    let v: serde_json::Value = serde_json::from_str(&text)
        .map_err(|e| parse_err(path, e.line(), format!("invalid JSON: {e}")))?;
    let bad = |msg: String| MotionError::Json {
        path: path.to_path_buf(),
        msg,
    };
    let list = v
        .get("frames")
        .unwrap_or(&v)
        .as_array()
        .ok_or_else(|| bad("expected an array of frames".into()))?;
    #[derive(serde::Deserialize)]
    #[serde(deny_unknown_fields)]
    struct F {
        #[serde(rename = "A")]
        a: Vec<Vec<f64>>,
        b: Vec<f64>,
        #[serde(default)]
        q: Option<Vec<f64>>,
    }
    list.iter()
        .enumerate()
        .map(|(j, f)| {
            let f: F =
                serde_json::from_value(f.clone()).map_err(|e| bad(format!("frame {j}: {e}")))?;
            let n = f.b.len();
            let a = crate::gaussian::rows_to_matrix(&f.a, n, n, &format!("frame {j} A"))
                .map_err(|e| bad(e.to_string()))?;
            let mut fr = Frame::new(a, DVector::from_vec(f.b))
                .map_err(|e| bad(format!("frame {j}: {e}")))?;
            if let Some(q) = f.q {
                fr.q = Some(
                    crate::quaternion::quat_from_wxyz(&q)
                        .map_err(|e| bad(format!("frame {j} q: {e}")))?,
                );
            }
            Ok(fr)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_with_header_and_errors() {
        let dir = std::env::temp_dir().join(format!("tandem-motion-csv-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("a.csv");
        std::fs::write(&p, "x,y\n1,2\n3,4\n").unwrap();
        let d = read_csv(&p).unwrap();
        assert_eq!((d.len(), d.dim()), (2, 2));
        std::fs::write(&p, "1,2\n3\n").unwrap();
        let e = read_csv(&p).unwrap_err().to_string();
        assert!(e.contains(":2:"), "{e}");
        std::fs::write(&p, "1,2\n3,abc\n").unwrap();
        assert!(read_csv(&p).unwrap_err().to_string().contains("abc"));
        write_atomic(&p, b"5,6\n").unwrap();
        assert_eq!(read_csv(&p).unwrap().sample(0), &[5.0, 6.0]);
        std::fs::remove_dir_all(&dir).ok();
    }

    /// A NumPy v1 .npy file of float64 values written by hand.
    fn npy_bytes(shape: &str, fortran: bool, data: &[f64]) -> Vec<u8> {
        let mut header = format!(
            "{{'descr': '<f8', 'fortran_order': {}, 'shape': {shape}, }}",
            if fortran { "True" } else { "False" }
        );
        while (10 + header.len() + 1) % 64 != 0 {
            header.push(' ');
        }
        header.push('\n');
        let mut out = b"\x93NUMPY\x01\x00".to_vec();
        out.extend_from_slice(&(header.len() as u16).to_le_bytes());
        out.extend_from_slice(header.as_bytes());
        for v in data {
            out.extend_from_slice(&v.to_le_bytes());
        }
        out
    }

    #[test]
    fn npy_two_and_three_dimensional_c_and_fortran() {
        let dir = std::env::temp_dir().join(format!("tandem-motion-npy-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("a.npy");
        std::fs::write(
            &p,
            npy_bytes("(2, 3)", false, &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0]),
        )
        .unwrap();
        let d = read_npy(&p).unwrap();
        assert_eq!(d.len(), 1);
        assert_eq!(d[0].sample(1), &[4.0, 5.0, 6.0]);
        // Fortran order: element (s, c) at s + 2 c.
        std::fs::write(
            &p,
            npy_bytes("(2, 3)", true, &[1.0, 4.0, 2.0, 5.0, 3.0, 6.0]),
        )
        .unwrap();
        assert_eq!(read_npy(&p).unwrap()[0].sample(1), &[4.0, 5.0, 6.0]);
        let v: Vec<f64> = (0..12).map(f64::from).collect();
        std::fs::write(&p, npy_bytes("(2, 3, 2)", false, &v)).unwrap();
        let d = read_npy(&p).unwrap();
        assert_eq!((d.len(), d[1].len(), d[1].dim()), (2, 3, 2));
        assert_eq!(d[1].sample(0), &[6.0, 7.0]);
        std::fs::write(&p, npy_bytes("(12,)", false, &v)).unwrap();
        assert!(read_npy(&p).unwrap_err().to_string().contains("shape"));
        std::fs::remove_dir_all(&dir).ok();
    }
}
