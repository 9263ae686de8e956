//! Task-parameterized demonstrations with **named frames**: the CSV format with named columns,
//! and the builder shared by every reader of poses over time ([`PoseTrack`], used for CSV here
//! and for rosbag2 `/tf` in `tandem-ros`).
//!
//! **CSV with named columns** (one demonstration per file; [`parse_tp_csv`]): the header names
//! the columns, in any order:
//!
//! | column | meaning |
//! |---|---|
//! | `t` | time, seconds, strictly increasing, uniformly sampled (within ±50 % of the median step) |
//! | `x`, `y`, `z` | the end-effector position (`x,y` for a 2-D task), world frame |
//! | `vx`, `vy`, `vz` | its velocity (optional: else central differences over `t`) |
//! | `qw`, `qx`, `qy`, `qz` | its orientation, unit quaternion (optional, 3-D only) |
//! | `NAME.x`, `NAME.y`, `NAME.z` | origin of task frame NAME in the world frame, at this sample |
//! | `NAME.qw`, `NAME.qx`, `NAME.qy`, `NAME.qz` | its orientation (optional: identity axes) |
//! | `NAME.angle` | 2-D only: its rotation, radians (optional) |
//!
//! Frames come in the order of their first column. Without any frame column the demonstration
//! has one frame, `world` (identity). Any other column is an error naming it. A CSV file is read
//! this way when its header has a `t` column or a frame column (a `.` in a name); otherwise it is
//! a plain demonstration ([`crate::io::parse_csv`]). Errors name the file, the line and the
//! column (`demo.csv:12: column 3 (z): ...`).
//!
//! The samples are `[x; v]` (features [`Features::position_velocity`]) or `[x; v; q]`
//! ([`Features::position_velocity_orientation`]); a quaternion is normalised (more than 1 % off
//! unit norm is an error) and its sign made continuous along the demonstration (`q` and `-q` are
//! the same rotation).

use crate::demo::Demo;
use crate::error::{MotionError, Result};
use crate::tp::{Features, Frame, TpDemo};
use nalgebra::{DMatrix, DVector, Quaternion, UnitQuaternion};
use std::path::Path;

/// Task-parameterized demonstrations with their frames' names and sample period.
#[derive(Clone, Debug)]
pub struct TpDemoSet {
    /// The demonstrations.
    pub demos: Vec<TpDemo>,
    /// Their features (the same for all).
    pub features: Features,
    /// The frames' names, in the demos' frame order (empty: unnamed).
    pub frame_names: Vec<String>,
    /// Sample period, seconds (`None`: not given by the data).
    pub dt: Option<f64>,
}

impl TpDemoSet {
    /// Appends `other`'s demos; the features and frame names must match (`what` names `other` in
    /// the error), sample periods within 1 %.
    pub fn extend(&mut self, other: TpDemoSet, what: &str) -> Result<()> {
        if other.features != self.features {
            return Err(MotionError::InvalidArgument(format!(
                "{what}: its features ({}) differ from the first demo's ({})",
                describe(&other.features),
                describe(&self.features)
            )));
        }
        if other.frame_names != self.frame_names {
            return Err(MotionError::InvalidArgument(format!(
                "{what}: frames {:?} differ from the first demo's {:?}",
                other.frame_names, self.frame_names
            )));
        }
        match (self.dt, other.dt) {
            (Some(a), Some(b)) if (a - b).abs() > 0.01 * a => {
                return Err(MotionError::InvalidArgument(format!(
                    "{what}: sample period {b} s differs from the first demo's {a} s"
                )));
            }
            (None, Some(b)) => self.dt = Some(b),
            _ => {}
        }
        self.demos.extend(other.demos);
        Ok(())
    }
}

/// A short description of features: `p,v (3-D)` or `p,v,q (3-D)`.
pub fn describe(f: &Features) -> String {
    let q = f.blocks.contains(&crate::tp::Feature::Orientation);
    format!("p,v{} ({}-D)", if q { ",q" } else { "" }, f.pos_dim)
}

/// A frame's pose at one sample: origin and orientation (3-D), or origin and angle (2-D).
#[derive(Clone, Debug, PartialEq)]
pub enum FramePose {
    /// 3-D: origin and orientation.
    Spatial([f64; 3], UnitQuaternion<f64>),
    /// 2-D: origin and rotation angle (radians).
    Planar([f64; 2], f64),
}

/// Poses over time: the end-effector's position (and orientation) and each frame's pose, at
/// times `t` (seconds); [`PoseTrack::to_tp_demo`] makes the demonstration.
#[derive(Clone, Debug, Default)]
pub struct PoseTrack {
    /// Sample times, seconds.
    pub t: Vec<f64>,
    /// Positions (all of dimension 2 or 3).
    pub pos: Vec<Vec<f64>>,
    /// Velocities, if measured (else central differences over `t`).
    pub vel: Option<Vec<Vec<f64>>>,
    /// Orientations (3-D), if any.
    pub quat: Option<Vec<UnitQuaternion<f64>>>,
    /// Per sample, the frames' poses.
    pub frames: Vec<Vec<FramePose>>,
}

/// The median of the positive steps of `t` (to the nanosecond) and a check that every step is
/// within 50 % of it.
/// `t` must be strictly increasing; the error gives the sample index.
pub fn uniform_step(t: &[f64]) -> std::result::Result<f64, (usize, String)> {
    if t.len() < 2 {
        return Err((0, "fewer than 2 samples: no sample period".into()));
    }
    for i in 1..t.len() {
        if !(t[i] > t[i - 1]) {
            return Err((
                i,
                format!("t = {} does not increase (previous {})", t[i], t[i - 1]),
            ));
        }
    }
    let mut d: Vec<f64> = t.windows(2).map(|w| w[1] - w[0]).collect();
    d.sort_by(f64::total_cmp);
    let med = d[d.len() / 2];
    for i in 1..t.len() {
        let s = t[i] - t[i - 1];
        if (s - med).abs() > 0.5 * med {
            return Err((
                i,
                format!(
                    "step {s} s from the previous sample, the median step is {med} s: the samples must be uniform in time (resample them)"
                ),
            ));
        }
    }
    // Steps computed from decimal times carry rounding noise (0.04 - 0.02 = 0.020000000000000018):
    // the period is kept to the nanosecond.
    Ok((med * 1e9).round() / 1e9)
}

impl PoseTrack {
    /// The demonstration: samples `[x; v]` or `[x; v; q]`, the frames per step (stored once when
    /// they do not move), and the sample period (the median step of `t`, if there is a `t`).
    pub fn to_tp_demo(&self) -> Result<(TpDemo, Features, Option<f64>)> {
        let n_t = self.pos.len();
        if n_t == 0 {
            return Err(MotionError::NoData("no samples".into()));
        }
        let n = self.pos[0].len();
        if !(n == 2 || n == 3) || self.pos.iter().any(|p| p.len() != n) {
            return Err(MotionError::InvalidArgument(format!(
                "positions must all be 2-D or 3-D (found {n}-D)"
            )));
        }
        let dt = if self.t.is_empty() {
            None
        } else {
            Some(
                uniform_step(&self.t)
                    .map_err(|(i, m)| MotionError::InvalidArgument(format!("sample {i}: {m}")))?,
            )
        };
        let vel: Vec<Vec<f64>> = match &self.vel {
            Some(v) => v.clone(),
            None => {
                if self.t.len() != n_t {
                    return Err(MotionError::InvalidArgument(
                        "no velocities and no times to derive them from".into(),
                    ));
                }
                (0..n_t)
                    .map(|i| {
                        let (a, b) = (i.saturating_sub(1), (i + 1).min(n_t - 1));
                        let dtab = self.t[b] - self.t[a];
                        (0..n)
                            .map(|k| (self.pos[b][k] - self.pos[a][k]) / dtab)
                            .collect()
                    })
                    .collect()
            }
        };
        let mut rows = Vec::with_capacity(n_t);
        let mut prev: Option<Quaternion<f64>> = None;
        for i in 0..n_t {
            let mut r = self.pos[i].clone();
            r.extend_from_slice(&vel[i]);
            if let Some(qs) = &self.quat {
                let mut q = *qs[i].quaternion();
                if let Some(p) = prev
                    && p.dot(&q) < 0.0
                {
                    q = -q;
                }
                prev = Some(q);
                r.extend_from_slice(&[q.w, q.i, q.j, q.k]);
            }
            rows.push(r);
        }
        let features = if self.quat.is_some() {
            if n != 3 {
                return Err(MotionError::InvalidArgument(
                    "orientations need 3-D positions".into(),
                ));
            }
            Features::position_velocity_orientation(3)
        } else {
            Features::position_velocity(n)
        };
        let demo = Demo::from_rows(&rows)?;
        let to_frame = |f: &FramePose| -> Result<Frame> {
            match f {
                FramePose::Spatial(b, q) => {
                    Frame::with_orientation(None, DVector::from_column_slice(b), *q)
                }
                FramePose::Planar(b, a) => {
                    let (s, c) = a.sin_cos();
                    Frame::new(
                        DMatrix::from_row_slice(2, 2, &[c, -s, s, c]),
                        DVector::from_column_slice(b),
                    )
                }
            }
        };
        let moving = self.frames.iter().any(|f| *f != self.frames[0]);
        let steps: Vec<&Vec<FramePose>> = if moving {
            self.frames.iter().collect()
        } else {
            vec![&self.frames[0]]
        };
        let frames = steps
            .into_iter()
            .map(|fs| fs.iter().map(to_frame).collect::<Result<Vec<_>>>())
            .collect::<Result<Vec<_>>>()?;
        if frames.len() != 1 && frames.len() != n_t {
            return Err(MotionError::DimensionMismatch {
                what: "frame steps".into(),
                expected: n_t,
                found: frames.len(),
            });
        }
        Ok((TpDemo { demo, frames }, features, dt))
    }
}

fn perr(path: &Path, line: usize, msg: impl Into<String>) -> MotionError {
    MotionError::Parse {
        path: path.to_path_buf(),
        line,
        msg: msg.into(),
    }
}

/// Whether the first line of a CSV file (its fields) is a header of named columns
/// ([`parse_tp_csv`]): no field is a number, and one is `t` or a frame column (`NAME.x`).
pub fn is_named_header(fields: &[&str]) -> bool {
    fields.iter().all(|f| f.parse::<f64>().is_err())
        && fields.iter().any(|f| *f == "t" || f.contains('.'))
}

/// The first non-comment line of a CSV text split into trimmed fields.
pub fn csv_header(text: &str) -> Option<Vec<&str>> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    crate::io::text_lines(text)
        .map(|(_, l)| l.trim())
        .find(|l| !l.is_empty() && !l.starts_with('#'))
        .map(|l| l.split([',', ';', '\t']).map(str::trim).collect())
}

/// Reads a CSV demonstration with named columns (see the module doc), at most `limit` bytes.
pub fn read_tp_csv_limited(path: &Path, limit: u64) -> Result<TpDemoSet> {
    parse_tp_csv(&crate::io::read_text_limited(path, limit)?, path)
}

/// Parses a CSV demonstration with named columns (see the module doc; `path` only names the file
/// in messages).
pub fn parse_tp_csv(text: &str, path: &Path) -> Result<TpDemoSet> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut lines = crate::io::text_lines(text)
        .map(|(n, l)| (n, l.trim()))
        .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'));
    let (hl, header) = lines.next().ok_or_else(|| perr(path, 0, "no header"))?;
    let names: Vec<&str> = header.split([',', ';', '\t']).map(str::trim).collect();
    let col = |name: &str| names.iter().position(|n| *n == name);
    for (i, n) in names.iter().enumerate() {
        if n.is_empty() {
            return Err(perr(path, hl, format!("column {}: empty name", i + 1)));
        }
        if names[..i].contains(n) {
            return Err(perr(path, hl, format!("column {} ({n}): repeated", i + 1)));
        }
    }
    // Position dimension: x, y and maybe z.
    let (xi, yi, zi) = (col("x"), col("y"), col("z"));
    let n = match (xi, yi, zi) {
        (Some(_), Some(_), Some(_)) => 3,
        (Some(_), Some(_), None) => 2,
        _ => {
            return Err(perr(
                path,
                hl,
                "the header needs the position columns x,y (2-D) or x,y,z (3-D)",
            ));
        }
    };
    let axes: &[&str] = if n == 3 {
        &["x", "y", "z"]
    } else {
        &["x", "y"]
    };
    let group = |prefix: &str, keys: &[&str]| -> Result<Option<Vec<usize>>> {
        let idx: Vec<Option<usize>> = keys.iter().map(|k| col(&format!("{prefix}{k}"))).collect();
        if idx.iter().all(Option::is_none) {
            return Ok(None);
        }
        if let Some(k) = idx.iter().position(Option::is_none) {
            return Err(perr(
                path,
                hl,
                format!(
                    "column {prefix}{} missing: give all of {} or none",
                    keys[k],
                    keys.iter()
                        .map(|k| format!("{prefix}{k}"))
                        .collect::<Vec<_>>()
                        .join(",")
                ),
            ));
        }
        Ok(Some(idx.into_iter().flatten().collect()))
    };
    let pos_cols: Vec<usize> = group("", axes)?.unwrap_or_default();
    let vel_keys: Vec<String> = axes.iter().map(|a| format!("v{a}")).collect();
    let vel_keys: Vec<&str> = vel_keys.iter().map(String::as_str).collect();
    let vel_cols = group("", &vel_keys)?;
    let q_cols = group("", &["qw", "qx", "qy", "qz"])?;
    if q_cols.is_some() && n != 3 {
        return Err(perr(path, hl, "orientation columns qw,qx,qy,qz need x,y,z"));
    }
    let t_col = col("t");
    // Frames, in the order of their first column.
    let mut frame_names: Vec<String> = Vec::new();
    for nm in &names {
        if let Some((f, _)) = nm.split_once('.')
            && !frame_names.iter().any(|g| g == f)
        {
            frame_names.push(f.to_string());
        }
    }
    struct FrameCols {
        origin: Vec<usize>,
        quat: Option<Vec<usize>>,
        angle: Option<usize>,
    }
    let mut frame_cols = Vec::new();
    for f in &frame_names {
        if f.is_empty() {
            return Err(perr(path, hl, "a frame column has an empty frame name"));
        }
        let origin = group(&format!("{f}."), axes)?.ok_or_else(|| {
            perr(
                path,
                hl,
                format!(
                    "frame {f}: its origin columns {f}.x,{f}.y{} are missing",
                    if n == 3 {
                        format!(",{f}.z")
                    } else {
                        String::new()
                    }
                ),
            )
        })?;
        let quat = if n == 3 {
            group(&format!("{f}."), &["qw", "qx", "qy", "qz"])?
        } else {
            None
        };
        let angle = if n == 2 {
            col(&format!("{f}.angle"))
        } else {
            None
        };
        frame_cols.push(FrameCols {
            origin,
            quat,
            angle,
        });
    }
    // Every column must be one of those.
    let mut known: Vec<usize> = pos_cols.clone();
    known.extend(vel_cols.iter().flatten());
    known.extend(q_cols.iter().flatten());
    known.extend(t_col);
    for fc in &frame_cols {
        known.extend(&fc.origin);
        known.extend(fc.quat.iter().flatten());
        known.extend(fc.angle);
    }
    if let Some(i) = (0..names.len()).find(|i| !known.contains(i)) {
        return Err(perr(
            path,
            hl,
            format!(
                "column {} ({}): unknown; expected t, {}, v{}, qw,qx,qy,qz or FRAME.{} (see the README, \"Your own demonstrations\")",
                i + 1,
                names[i],
                axes.join(","),
                axes.join(",v"),
                if n == 3 {
                    "x,y,z,qw,qx,qy,qz"
                } else {
                    "x,y,angle"
                }
            ),
        ));
    }
    if vel_cols.is_none() && t_col.is_none() {
        return Err(perr(
            path,
            hl,
            "no velocity columns (vx,vy,...) and no time column t to derive them from",
        ));
    }
    let mut track = PoseTrack::default();
    let mut vel = Vec::new();
    let mut quat = Vec::new();
    let mut lines_of = Vec::new();
    for (ln, line) in lines {
        let fields: Vec<&str> = line.split([',', ';', '\t']).map(str::trim).collect();
        if fields.len() != names.len() {
            return Err(perr(
                path,
                ln,
                format!(
                    "{} fields, but the header has {}",
                    fields.len(),
                    names.len()
                ),
            ));
        }
        let mut v = Vec::with_capacity(fields.len());
        for (i, f) in fields.iter().enumerate() {
            match f.parse::<f64>() {
                Ok(x) if x.is_finite() => v.push(x),
                _ => {
                    return Err(perr(
                        path,
                        ln,
                        format!(
                            "column {} ({}): {f:?} is not a finite number",
                            i + 1,
                            names[i]
                        ),
                    ));
                }
            }
        }
        let unit = |cols: &[usize], what: &str| -> Result<UnitQuaternion<f64>> {
            let q = Quaternion::new(v[cols[0]], v[cols[1]], v[cols[2]], v[cols[3]]);
            if (q.norm() - 1.0).abs() > 0.01 {
                return Err(perr(
                    path,
                    ln,
                    format!(
                        "columns {} ({what}): quaternion norm {:.4}, expected 1 (within 1 %)",
                        cols.iter()
                            .map(|c| (c + 1).to_string())
                            .collect::<Vec<_>>()
                            .join(","),
                        q.norm()
                    ),
                ));
            }
            Ok(UnitQuaternion::from_quaternion(q))
        };
        if let Some(c) = t_col {
            track.t.push(v[c]);
        }
        track.pos.push(pos_cols.iter().map(|&c| v[c]).collect());
        if let Some(vc) = &vel_cols {
            vel.push(vc.iter().map(|&c| v[c]).collect::<Vec<f64>>());
        }
        if let Some(qc) = &q_cols {
            quat.push(unit(qc, "qw,qx,qy,qz")?);
        }
        let mut fs = Vec::with_capacity(frame_cols.len());
        for (fc, name) in frame_cols.iter().zip(&frame_names) {
            if n == 3 {
                let q = match &fc.quat {
                    Some(qc) => unit(qc, &format!("{name}.qw..{name}.qz"))?,
                    None => UnitQuaternion::identity(),
                };
                fs.push(FramePose::Spatial(
                    [v[fc.origin[0]], v[fc.origin[1]], v[fc.origin[2]]],
                    q,
                ));
            } else {
                fs.push(FramePose::Planar(
                    [v[fc.origin[0]], v[fc.origin[1]]],
                    fc.angle.map(|c| v[c]).unwrap_or(0.0),
                ));
            }
        }
        if frame_cols.is_empty() {
            fs.push(if n == 3 {
                FramePose::Spatial([0.0; 3], UnitQuaternion::identity())
            } else {
                FramePose::Planar([0.0; 2], 0.0)
            });
        }
        track.frames.push(fs);
        lines_of.push(ln);
    }
    if track.pos.len() < 2 {
        return Err(perr(path, hl, "fewer than 2 data rows"));
    }
    if t_col.is_some()
        && let Err((i, m)) = uniform_step(&track.t)
    {
        return Err(perr(
            path,
            lines_of[i],
            format!("column {} (t): {m}", t_col.unwrap_or(0) + 1),
        ));
    }
    if vel_cols.is_some() {
        track.vel = Some(vel);
    }
    if q_cols.is_some() {
        track.quat = Some(quat);
    }
    let (demo, features, dt) = track
        .to_tp_demo()
        .map_err(|e| perr(path, 0, e.to_string()))?;
    Ok(TpDemoSet {
        demos: vec![demo],
        features,
        frame_names: if frame_names.is_empty() {
            vec!["world".into()]
        } else {
            frame_names
        },
        dt,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn csv(rows: usize) -> String {
        let mut s = String::from(
            "t,x,y,z,qw,qx,qy,qz,foot.x,foot.y,foot.z,foot.qw,foot.qx,foot.qy,foot.qz\n",
        );
        for i in 0..rows {
            let t = i as f64 * 0.01;
            let a = 0.1 * t;
            s += &format!(
                "{t},{},{},0.3,{},{},0,0,0.5,0.1,0.0,1,0,0,0\n",
                t,
                2.0 * t,
                (a / 2.0).cos(),
                (a / 2.0).sin()
            );
        }
        s
    }

    #[test]
    fn only_a_header_of_names_with_t_or_a_frame_is_named() {
        assert!(is_named_header(&["t", "x", "y"]));
        assert!(is_named_header(&["x", "y", "foot.x", "foot.y"]));
        assert!(!is_named_header(&["0.01", "0"]));
        assert!(!is_named_header(&["x", "y", "extra"]));
        assert!(!is_named_header(&["t", "1.5"]));
    }

    #[test]
    fn named_csv_gives_tp_demo_with_frames_velocity_and_dt() {
        let set = parse_tp_csv(&csv(20), Path::new("d.csv")).unwrap();
        assert_eq!(set.frame_names, vec!["foot"]);
        assert_eq!(set.features, Features::position_velocity_orientation(3));
        assert!((set.dt.unwrap() - 0.01).abs() < 1e-12);
        let d = &set.demos[0];
        assert_eq!((d.demo.len(), d.demo.dim(), d.frames.len()), (20, 10, 1));
        // Velocity by central differences: x = t, y = 2t.
        assert!((d.demo.sample(5)[3] - 1.0).abs() < 1e-9);
        assert!((d.demo.sample(5)[4] - 2.0).abs() < 1e-9);
        assert_eq!(d.frames[0][0].b.as_slice(), &[0.5, 0.1, 0.0]);
    }

    /// Mutated files: every error names the file and the line (and the column where there is
    /// one); none panics.
    #[test]
    fn mutated_csv_files_are_errors_with_line_and_column() {
        let good = csv(10);
        let p = Path::new("d.csv");
        let cases: Vec<(String, &str)> = vec![
            (good.replacen("0.3", "abc", 1), "d.csv:2: column 4 (z)"),
            (good.replacen("0.3", "NaN", 1), "d.csv:2: column 4 (z)"),
            (good.replacen(",0.5,", ",", 3), "d.csv:2: 14 fields"),
            (good.replacen("t,x", "t,w", 1), "x,y,z"),
            (good.replacen("foot.qz", "foot.qq", 1), "foot.qz missing"),
            (good.replacen(",qz,", ",zz,", 1), "qz missing"),
            (
                good.replacen("t,x,y,z,", "time,x,y,z,", 1),
                "column 1 (time): unknown",
            ),
            (
                good.replacen("\n0.01,", "\n0.5,", 1),
                "d.csv:4: column 1 (t): t = 0.02 does not increase",
            ),
            (
                good.replacen(",1,0,0,0\n", ",2,0,0,0\n", 1),
                "d.csv:2: columns 12,13,14,15",
            ),
            ("t,x,y,z\n0,1,2,3\n".into(), "fewer than 2"),
            (
                "x,y,z,a.x,a.y,a.z\n1,2,3,4,5,6\n".into(),
                "no velocity columns",
            ),
            (String::new(), "no header"),
        ];
        for (text, want) in cases {
            let e = parse_tp_csv(&text, p).unwrap_err().to_string();
            assert!(e.contains(want), "want {want:?} in {e:?}");
        }
        // Truncations at every byte: an error or a shorter demo, never a panic.
        for cut in 0..good.len() {
            let _ = parse_tp_csv(&good[..cut], p);
        }
    }
}
