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
        source,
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
}
