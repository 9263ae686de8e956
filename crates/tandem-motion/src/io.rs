//! Reading demonstrations (NumPy `.npy`, CSV, JSON) with a size limit, and writing files safely.
//!
//! - `.npy`: float64 (or float32, integer) arrays, C or Fortran order; a 3-D array
//!   `(demos, T, dims)` gives several demos, a 2-D array `(T, dims)` one demo. The shape is checked
//!   (no overflow, no more elements than the file holds) before any data is allocated.
//! - CSV: one demo per file, one sample per line, comma (or semicolon/tab) separated; `#` starts a
//!   comment line; lines end in LF, CRLF or CR; a UTF-8 byte-order mark is skipped. The first
//!   non-comment line is a header when *none* of its fields is a number, data when *all* are; a
//!   line with both (a typo in the first data row, or a header naming a column `1`) is an error
//!   that says so, never silently taken as a header.
//! - JSON (task-parameterized demos, frames, model files): a UTF-8 byte-order mark is skipped.
//!
//! Every reader reads at most a limit of bytes ([`DEFAULT_MAX_INPUT_BYTES`] for the functions
//! without one; the `*_limited` variants take it), so that a device such as `/dev/zero` or a huge
//! file is refused instead of filling memory.
//!
//! Writing: [`write_file`] never replaces an existing file unless asked (the new file is linked
//! into place, so two writers cannot both create it), replaces a regular file atomically
//! (temporary file in the same directory, flushed, renamed), writes through a symbolic link to its
//! target, writes a character device or FIFO in place (`/dev/null` stays a device), and refuses
//! directories, block devices and sockets.

use crate::demo::Demo;
use crate::error::{MotionError, Result};
use std::path::{Path, PathBuf};

/// The default input size limit of the readers (32 MiB: the largest shipped input, the
/// primitives cache, is under 1 MiB).
pub const DEFAULT_MAX_INPUT_BYTES: u64 = 32 << 20;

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

/// Reads at most `limit` bytes of `path`: a file (or device) with more is refused with
/// [`MotionError::InputTooLarge`] without reading past `limit + 1` bytes; a directory is refused.
pub fn read_bytes_limited(path: &Path, limit: u64) -> Result<Vec<u8>> {
    use std::io::Read;
    let f = std::fs::File::open(path).map_err(|e| io_err(path, e))?;
    let meta = f.metadata().map_err(|e| io_err(path, e))?;
    if meta.is_dir() {
        return Err(MotionError::Refused {
            path: path.to_path_buf(),
            msg: "is a directory, not a file".into(),
        });
    }
    if meta.is_file() && meta.len() > limit {
        return Err(MotionError::InputTooLarge {
            path: path.to_path_buf(),
            limit,
        });
    }
    let mut out = Vec::new();
    f.take(limit.saturating_add(1))
        .read_to_end(&mut out)
        .map_err(|e| io_err(path, e))?;
    if out.len() as u64 > limit {
        return Err(MotionError::InputTooLarge {
            path: path.to_path_buf(),
            limit,
        });
    }
    Ok(out)
}

/// Bytes as UTF-8 text without a leading byte-order mark; UTF-16 (recognised by its BOM) and
/// invalid UTF-8 are errors naming the line.
pub fn text_from_bytes(bytes: Vec<u8>, path: &Path) -> Result<String> {
    if bytes.starts_with(&[0xFF, 0xFE]) || bytes.starts_with(&[0xFE, 0xFF]) {
        return Err(parse_err(
            path,
            1,
            "the file is UTF-16 (byte-order mark); save it as UTF-8",
        ));
    }
    let mut text = String::from_utf8(bytes).map_err(|e| {
        let at = e.utf8_error().valid_up_to();
        let line = 1 + e.as_bytes()[..at].iter().filter(|&&b| b == b'\n').count();
        parse_err(path, line, format!("not UTF-8 text (byte {at})"))
    })?;
    if text.starts_with('\u{feff}') {
        text.drain(..'\u{feff}'.len_utf8());
    }
    Ok(text)
}

/// Reads a UTF-8 text file of at most `limit` bytes (see [`read_bytes_limited`],
/// [`text_from_bytes`]).
pub fn read_text_limited(path: &Path, limit: u64) -> Result<String> {
    text_from_bytes(read_bytes_limited(path, limit)?, path)
}

/// The lines of `text` with their 1-based numbers; a line ends at LF, CRLF or a lone CR.
pub fn text_lines(text: &str) -> impl Iterator<Item = (usize, &str)> {
    let mut rest = Some(text);
    let mut n = 0;
    std::iter::from_fn(move || {
        let r = rest?;
        n += 1;
        match r.find(['\n', '\r']) {
            Some(i) => {
                let skip = if r[i..].starts_with("\r\n") { 2 } else { 1 };
                rest = Some(&r[i + skip..]).filter(|s| !s.is_empty());
                Some((n, &r[..i]))
            }
            None => {
                rest = None;
                Some((n, r))
            }
        }
    })
}

/// Reads demos from a `.npy` file (3-D: several demos; 2-D: one demo), at most
/// [`DEFAULT_MAX_INPUT_BYTES`].
pub fn read_npy(path: &Path) -> Result<Vec<Demo>> {
    read_npy_limited(path, DEFAULT_MAX_INPUT_BYTES)
}

/// As [`read_npy`] with an input size limit in bytes.
pub fn read_npy_limited(path: &Path, limit: u64) -> Result<Vec<Demo>> {
    parse_npy(&read_bytes_limited(path, limit)?, path)
}

/// The `shape` tuple of a `.npy` header, read before `npyz` sees it (which multiplies the
/// dimensions without an overflow check). `None` when the header is not readable here (left to
/// `npyz` to report).
fn npy_header_shape(bytes: &[u8]) -> Option<std::result::Result<Vec<u64>, String>> {
    if !bytes.starts_with(b"\x93NUMPY") || bytes.len() < 10 {
        return None;
    }
    let (len, start): (usize, usize) = match bytes[6] {
        1 => (u16::from_le_bytes([bytes[8], bytes[9]]) as usize, 10),
        2 | 3 if bytes.len() >= 12 => (
            u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize,
            12,
        ),
        _ => return None,
    };
    let header = bytes.get(start..start.checked_add(len)?)?;
    let header = std::str::from_utf8(header).ok()?;
    let at = header
        .find("'shape'")
        .or_else(|| header.find("\"shape\""))?;
    let rest = header[at + 7..]
        .trim_start()
        .strip_prefix(':')?
        .trim_start();
    let inner = rest.strip_prefix('(')?;
    let inner = &inner[..inner.find(')')?];
    Some(
        inner
            .split(',')
            .map(str::trim)
            .filter(|s| !s.is_empty())
            .map(|s| {
                s.parse::<u64>()
                    .map_err(|_| format!("shape entry {s:?} is not a non-negative integer"))
            })
            .collect(),
    )
}

/// Parses the bytes of a `.npy` file (see [`read_npy`]; `path` is only used in messages).
pub fn parse_npy(bytes: &[u8], path: &Path) -> Result<Vec<Demo>> {
    if let Some(shape) = npy_header_shape(bytes) {
        let shape = shape.map_err(|m| parse_err(path, 0, format!("bad .npy header: {m}")))?;
        let n = shape.iter().try_fold(1u64, |a, &s| a.checked_mul(s));
        match n {
            None => {
                return Err(parse_err(
                    path,
                    0,
                    format!("bad .npy header: the shape {shape:?} has more elements than 2^64"),
                ));
            }
            Some(n) if n > bytes.len() as u64 => {
                return Err(parse_err(
                    path,
                    0,
                    format!(
                        "bad .npy header: the shape {shape:?} needs {n} elements, the file has {} bytes",
                        bytes.len()
                    ),
                ));
            }
            _ => {}
        }
    }
    let npy = npyz::NpyFile::new(bytes)
        .map_err(|e| parse_err(path, 0, format!("not a valid .npy file: {e}")))?;
    let shape: Vec<usize> = npy.shape().iter().map(|&s| s as usize).collect();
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
    if d == 0 || t == 0 || n == 0 {
        return Err(parse_err(
            path,
            0,
            format!("empty array of shape {shape:?}"),
        ));
    }
    let order = npy.order();
    let dtype = npy.dtype();
    let item = dtype.num_bytes().unwrap_or(usize::MAX) as u64;
    let total = (n as u64).saturating_mul(t as u64).saturating_mul(d as u64);
    if total.saturating_mul(item) > bytes.len() as u64 {
        return Err(parse_err(
            path,
            0,
            format!(
                "the shape {shape:?} needs {} bytes of data, the file has {}",
                total.saturating_mul(item),
                bytes.len()
            ),
        ));
    }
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
    if data.len() as u64 != total {
        return Err(parse_err(
            path,
            0,
            format!("size mismatch: shape {shape:?} but {} elements", data.len()),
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

/// Reads one demo from a CSV file (see the module doc for the accepted format), at most
/// [`DEFAULT_MAX_INPUT_BYTES`].
pub fn read_csv(path: &Path) -> Result<Demo> {
    read_csv_limited(path, DEFAULT_MAX_INPUT_BYTES)
}

/// As [`read_csv`] with an input size limit in bytes.
pub fn read_csv_limited(path: &Path, limit: u64) -> Result<Demo> {
    parse_csv(&read_text_limited(path, limit)?, path)
}

/// Parses CSV text (see the module doc; `path` is only used in messages).
pub fn parse_csv(text: &str, path: &Path) -> Result<Demo> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut rows: Vec<Vec<f64>> = Vec::new();
    let mut header: Option<usize> = None;
    let mut first = true;
    for (ln, line) in text_lines(text) {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let fields: Vec<&str> = line.split([',', ';', '\t']).map(str::trim).collect();
        let parsed: Vec<Option<f64>> = fields.iter().map(|f| f.parse::<f64>().ok()).collect();
        let n_num = parsed.iter().filter(|v| v.is_some()).count();
        if first {
            first = false;
            if n_num == 0 {
                if let Some(i) = fields.iter().position(|f| f.is_empty()) {
                    return Err(parse_err(
                        path,
                        ln,
                        format!("header field {} is empty", i + 1),
                    ));
                }
                header = Some(fields.len());
                continue;
            }
        }
        if let Some(i) = parsed.iter().position(Option::is_none) {
            let bad = fields[i];
            let msg = if rows.is_empty() && header.is_none() {
                format!(
                    "field {} ({bad:?}) is not a number but {n_num} of the {} fields are: \
                     the first line is a header only when none of its fields is a number, \
                     and data only when all are",
                    i + 1,
                    fields.len()
                )
            } else {
                format!("field {} is not a number: {bad:?}", i + 1)
            };
            return Err(parse_err(path, ln, msg));
        }
        let v: Vec<f64> = parsed.into_iter().flatten().collect();
        let expected = rows
            .first()
            .map(|r| (r.len(), "the first data row"))
            .or(header.map(|n| (n, "the header")));
        if let Some((n, what)) = expected
            && n != v.len()
        {
            return Err(parse_err(
                path,
                ln,
                format!("{} columns, but {what} has {n}", v.len()),
            ));
        }
        rows.push(v);
    }
    if rows.is_empty() {
        return Err(parse_err(path, 0, "no data rows"));
    }
    Demo::from_rows(&rows)
}

/// Reads demos from a list of files: `.npy` (one or several demos each) or CSV (one each),
/// told apart by extension; at most [`DEFAULT_MAX_INPUT_BYTES`] per file.
pub fn read_demos(paths: &[impl AsRef<Path>]) -> Result<Vec<Demo>> {
    read_demos_limited(paths, DEFAULT_MAX_INPUT_BYTES)
}

/// As [`read_demos`] with an input size limit in bytes per file.
pub fn read_demos_limited(paths: &[impl AsRef<Path>], limit: u64) -> Result<Vec<Demo>> {
    let mut out = Vec::new();
    for p in paths {
        let p = p.as_ref();
        let is_npy = p
            .extension()
            .and_then(|e| e.to_str())
            .is_some_and(|e| e.eq_ignore_ascii_case("npy"));
        if is_npy {
            out.extend(read_npy_limited(p, limit)?);
        } else {
            out.push(read_csv_limited(p, limit)?);
        }
    }
    if out.is_empty() {
        return Err(MotionError::NoData("no demonstration files given".into()));
    }
    Ok(out)
}

/// Writes `contents` to `path`, replacing a regular file atomically (temporary file in the same
/// directory, flushed, renamed), as [`write_file`] with `overwrite = true`.
pub fn write_atomic(path: &Path, contents: &[u8]) -> Result<()> {
    write_file(path, contents, true)
}

fn temp_path(path: &Path) -> PathBuf {
    use std::sync::atomic::{AtomicU64, Ordering};
    static N: AtomicU64 = AtomicU64::new(0);
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("out");
    dir.join(format!(
        ".{name}.tmp{}-{}",
        std::process::id(),
        N.fetch_add(1, Ordering::Relaxed)
    ))
}

fn write_temp(
    tmp: &Path,
    contents: &[u8],
    like: Option<&std::fs::Metadata>,
) -> std::io::Result<()> {
    use std::io::Write;
    let mut f = std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(tmp)?;
    f.write_all(contents)?;
    if let Some(m) = like {
        f.set_permissions(m.permissions())?;
    }
    f.sync_all()
}

/// Writes `contents` to `path`:
///
/// - `path` does not exist: a temporary file in the same directory is written, flushed and
///   hard-linked to `path`, so the file appears complete and an existing file (created meanwhile
///   by another process) is never replaced ([`MotionError::OutputExists`]). Where hard links are
///   not supported, it is renamed after a check.
/// - `path` exists: [`MotionError::OutputExists`] unless `overwrite`. With `overwrite`: a regular
///   file is replaced atomically (its permissions kept); a symbolic link is followed and its
///   target written the same way (the link stays a link); a character device or FIFO is written
///   in place (`/dev/null` stays `/dev/null`); a directory, block device, socket or dangling
///   link is refused ([`MotionError::Refused`]).
///
/// Every write error (a full disk, `/dev/full`) is returned.
pub fn write_file(path: &Path, contents: &[u8], overwrite: bool) -> Result<()> {
    let meta = match std::fs::symlink_metadata(path) {
        Ok(m) => Some(m),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => None,
        Err(e) => return Err(io_err(path, e)),
    };
    let Some(meta) = meta else {
        let tmp = temp_path(path);
        let res =
            write_temp(&tmp, contents, None).and_then(|()| match std::fs::hard_link(&tmp, path) {
                Ok(()) => Ok(()),
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => Err(e),
                Err(_) if !path.exists() => std::fs::rename(&tmp, path),
                Err(e) => Err(e),
            });
        let _ = std::fs::remove_file(&tmp);
        return match res {
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                Err(MotionError::OutputExists {
                    path: path.to_path_buf(),
                })
            }
            other => other.map_err(|e| io_err(path, e)),
        };
    };
    if !overwrite {
        return Err(MotionError::OutputExists {
            path: path.to_path_buf(),
        });
    }
    let refused = |msg: &str| MotionError::Refused {
        path: path.to_path_buf(),
        msg: msg.into(),
    };
    let ft = meta.file_type();
    if ft.is_symlink() {
        let target = std::fs::canonicalize(path)
            .map_err(|_| refused("is a symbolic link whose target does not exist; not written"))?;
        return match std::fs::metadata(&target) {
            Ok(m) if m.is_file() || is_in_place(&m.file_type()) => {
                write_file(&target, contents, true)
            }
            Ok(_) => Err(refused(&format!(
                "is a symbolic link to {}, which is not a regular file, character device or FIFO; not written",
                target.display()
            ))),
            Err(e) => Err(io_err(path, e)),
        };
    }
    if ft.is_file() {
        let tmp = temp_path(path);
        let res =
            write_temp(&tmp, contents, Some(&meta)).and_then(|()| std::fs::rename(&tmp, path));
        if res.is_err() {
            let _ = std::fs::remove_file(&tmp);
        }
        return res.map_err(|e| io_err(path, e));
    }
    if is_in_place(&ft) {
        use std::io::Write;
        let mut f = std::fs::OpenOptions::new()
            .write(true)
            .open(path)
            .map_err(|e| io_err(path, e))?;
        return f
            .write_all(contents)
            .and_then(|()| f.flush())
            .map_err(|e| io_err(path, e));
    }
    if ft.is_dir() {
        return Err(refused("is a directory; not replaced"));
    }
    Err(refused(
        "is not a regular file, character device or FIFO (a block device or socket); not written",
    ))
}

/// Character devices and FIFOs are written in place, never replaced.
#[cfg(unix)]
fn is_in_place(ft: &std::fs::FileType) -> bool {
    use std::os::unix::fs::FileTypeExt;
    ft.is_char_device() || ft.is_fifo()
}

#[cfg(not(unix))]
fn is_in_place(_: &std::fs::FileType) -> bool {
    false
}

/// Task-parameterized demonstrations from JSON, the format of `shared/data/reach-target`:
/// `{"demos": [{"x": T x n, "dx": T x n, "A": T x P x n x n, "b": T x P x n, "q"?: T x 4,
/// "Q"?: T x P x 4}, ...]}` (positions, velocities, frame linear parts with the frame's axes as
/// columns, frame origins; optional orientations `[w, x, y, z]` of the end-effector and of the
/// frames). Returns the demos and their [`Features`](crate::tp::Features).
pub fn read_tp_json(path: &Path) -> Result<(Vec<crate::tp::TpDemo>, crate::tp::Features)> {
    read_tp_json_limited(path, DEFAULT_MAX_INPUT_BYTES)
}

/// As [`read_tp_json`] with an input size limit in bytes.
pub fn read_tp_json_limited(
    path: &Path,
    limit: u64,
) -> Result<(Vec<crate::tp::TpDemo>, crate::tp::Features)> {
    parse_tp_json(&read_text_limited(path, limit)?, path)
}

/// Parses task-parameterized demos from JSON text (see [`read_tp_json`]; `path` is only used in
/// messages).
pub fn parse_tp_json(
    text: &str,
    path: &Path,
) -> Result<(Vec<crate::tp::TpDemo>, crate::tp::Features)> {
    use crate::tp::{Features, Frame, TpDemo};
    use nalgebra::DVector;
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let v: serde_json::Value = serde_json::from_str(text)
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

/// Task-parameterized demonstrations from JSON (the format of [`read_tp_json`]) with the optional
/// top-level keys `"frames": ["base", "foot", ...]` (the frames' names, in the demos' frame order)
/// and `"dt"` (the sample period, seconds).
pub fn read_tp_json_set_limited(path: &Path, limit: u64) -> Result<crate::named::TpDemoSet> {
    parse_tp_json_set(&read_text_limited(path, limit)?, path)
}

/// Parses the JSON of [`read_tp_json_set_limited`] (`path` only names the file in messages).
pub fn parse_tp_json_set(text: &str, path: &Path) -> Result<crate::named::TpDemoSet> {
    let (demos, features) = parse_tp_json(text, path)?;
    let bad = |msg: String| MotionError::Json {
        path: path.to_path_buf(),
        msg,
    };
    let v: serde_json::Value = serde_json::from_str(text.strip_prefix('\u{feff}').unwrap_or(text))
        .map_err(|e| parse_err(path, e.line(), format!("invalid JSON: {e}")))?;
    let n_frames = demos
        .first()
        .and_then(|d| d.frames.first())
        .map(Vec::len)
        .unwrap_or(0);
    let frame_names = match v.get("frames") {
        None => Vec::new(),
        Some(f) => {
            let names: Vec<String> = f
                .as_array()
                .and_then(|a| a.iter().map(|x| x.as_str().map(String::from)).collect())
                .ok_or_else(|| bad("\"frames\": expected an array of frame names".into()))?;
            if names.len() != n_frames {
                return Err(bad(format!(
                    "\"frames\" names {} frames, the demos have {n_frames}",
                    names.len()
                )));
            }
            names
        }
    };
    for (i, d) in demos.iter().enumerate() {
        if d.frames.iter().any(|f| f.len() != n_frames) {
            return Err(bad(format!(
                "demo {i}: {} frames, demo 0 has {n_frames}",
                d.frames.iter().map(Vec::len).max().unwrap_or(0)
            )));
        }
    }
    let dt = match v.get("dt") {
        None => None,
        Some(x) => match x.as_f64() {
            Some(d) if d.is_finite() && d > 0.0 => Some(d),
            _ => {
                return Err(bad(format!(
                    "\"dt\": {x} (expected a positive number of seconds)"
                )));
            }
        },
    };
    Ok(crate::named::TpDemoSet {
        demos,
        features,
        frame_names,
        dt,
    })
}

/// Frames for a reproduction from JSON: `{"frames": [{"A": n x n, "b": n, "q"?: [w, x, y, z]}, ...]}`
/// (or a bare array of such objects).
pub fn read_frames_json(path: &Path) -> Result<Vec<crate::tp::Frame>> {
    read_frames_json_limited(path, DEFAULT_MAX_INPUT_BYTES)
}

/// As [`read_frames_json`] with an input size limit in bytes.
pub fn read_frames_json_limited(path: &Path, limit: u64) -> Result<Vec<crate::tp::Frame>> {
    parse_frames_json(&read_text_limited(path, limit)?, path)
}

/// Parses frames from JSON text (see [`read_frames_json`]; `path` is only used in messages).
pub fn parse_frames_json(text: &str, path: &Path) -> Result<Vec<crate::tp::Frame>> {
    use crate::tp::Frame;
    use nalgebra::DVector;
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let v: serde_json::Value = serde_json::from_str(text)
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
