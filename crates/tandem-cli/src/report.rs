//! `tandem run --report DIR`: SVG plots of an episode (plotters) and the DOT graph of its actions.
//! Every file is written with [`crate::files::write_output`]: no file is replaced without `--force`,
//! a regular file is replaced atomically, a device or FIFO written in place.

use anyhow::Result;
use plotters::prelude::*;
use std::path::Path;
use tandem_exec::dispatch::Primitive;
use tandem_exec::log::LogLine;
use tandem_exec::trace::{DemoPaths, Trace, actions_dot};

fn err<E: std::fmt::Debug>(e: E) -> anyhow::Error {
    anyhow::anyhow!("plotting failed: {e:?}")
}

const COLORS: [RGBColor; 5] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
];

fn prim_color(p: Primitive) -> RGBColor {
    COLORS[Primitive::ALL.iter().position(|&q| q == p).unwrap_or(0)]
}

fn range(vals: impl Iterator<Item = f64>, pad: f64) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in vals.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (-1.0, 1.0);
    }
    if hi - lo < 1e-6 {
        hi = lo + 1.0;
    }
    (lo - pad, hi + pad)
}

/// End-effector path in the foot frame (x along the foot, z up), one panel per primitive, with the
/// demonstrations (thin) and the foot (toe tip at the origin, heel at x = -0.25 m).
fn path_svg(trace: &Trace, demos: &DemoPaths, names: &Names) -> Result<String> {
    let mut s = String::new();
    {
        let root = SVGBackend::with_string(&mut s, (1500, 360)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let panels = root.split_evenly((1, Primitive::ALL.len()));
        for (area, &p) in panels.iter().zip(Primitive::ALL.iter()) {
            let exec: Vec<(f64, f64)> = trace
                .samples
                .iter()
                .filter(|x| x.primitive == Some(p))
                .map(|x| (x.ee_in_part[0], x.ee_in_part[2]))
                .collect();
            let dem: Vec<Vec<(f64, f64)>> = demos
                .in_part
                .get(&p)
                .map(|v| {
                    v.iter()
                        .map(|d| d.iter().map(|q| (q[0], q[2])).collect())
                        .collect()
                })
                .unwrap_or_default();
            let xs = exec
                .iter()
                .map(|q| q.0)
                .chain(dem.iter().flatten().map(|q| q.0))
                .chain([0.0, -0.25]);
            let zs = exec
                .iter()
                .map(|q| q.1)
                .chain(dem.iter().flatten().map(|q| q.1))
                .chain([0.0]);
            let (x0, x1) = range(xs, 0.03);
            let (z0, z1) = range(zs, 0.03);
            let mut chart = ChartBuilder::on(area)
                .caption(
                    format!("{} ({} frame)", names.0.name(p), names.1),
                    ("sans-serif", 16),
                )
                .margin(8)
                .x_label_area_size(30)
                .y_label_area_size(40)
                .build_cartesian_2d(x0..x1, z0..z1)
                .map_err(err)?;
            chart
                .configure_mesh()
                .x_desc("x [m]")
                .y_desc("z [m]")
                .draw()
                .map_err(err)?;
            for d in &dem {
                chart
                    .draw_series(LineSeries::new(
                        d.iter().copied(),
                        RGBColor(170, 170, 170).stroke_width(1),
                    ))
                    .map_err(err)?;
            }
            chart
                .draw_series(LineSeries::new(
                    [(-0.25, 0.0), (0.0, 0.0)],
                    BLACK.stroke_width(4),
                ))
                .map_err(err)?
                .label(names.1.as_str())
                .legend(|(x, y)| {
                    PathElement::new(vec![(x, y), (x + 15, y)], BLACK.stroke_width(3))
                });
            if !exec.is_empty() {
                chart
                    .draw_series(LineSeries::new(
                        exec.iter().copied(),
                        prim_color(p).stroke_width(2),
                    ))
                    .map_err(err)?
                    .label("executed")
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 15, y)], prim_color(p).stroke_width(2))
                    });
            }
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .draw()
                .map_err(err)?;
        }
        root.present().map_err(err)?;
    }
    Ok(s)
}

/// HSMM state index over time, colour per primitive.
fn hsmm_svg(trace: &Trace, names: &Names) -> Result<String> {
    let mut s = String::new();
    {
        let root = SVGBackend::with_string(&mut s, (1000, 320)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let t1 = trace.samples.last().map(|x| x.t).unwrap_or(1.0).max(1e-3);
        let kmax = trace
            .samples
            .iter()
            .filter_map(|x| x.hsmm_state)
            .max()
            .unwrap_or(1) as f64
            + 1.0;
        let mut chart = ChartBuilder::on(&root)
            .caption("HSMM state of the reference over time", ("sans-serif", 18))
            .margin(10)
            .x_label_area_size(35)
            .y_label_area_size(40)
            .build_cartesian_2d(0.0..t1, -0.5..kmax)
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc("simulated time [s]")
            .y_desc("state")
            .draw()
            .map_err(err)?;
        for &p in &Primitive::ALL {
            let pts: Vec<(f64, f64)> = trace
                .samples
                .iter()
                .filter(|x| x.primitive == Some(p))
                .filter_map(|x| x.hsmm_state.map(|k| (x.t, k as f64)))
                .collect();
            if pts.is_empty() {
                continue;
            }
            chart
                .draw_series(
                    pts.iter()
                        .map(|&q| Circle::new(q, 2, prim_color(p).filled())),
                )
                .map_err(err)?
                .label(names.0.name(p).to_string())
                .legend(move |(x, y)| Circle::new((x + 5, y), 4, prim_color(p).filled()));
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(err)?;
        root.present().map_err(err)?;
    }
    Ok(s)
}

/// End-effector speed over time with the bound in effect.
fn speed_svg(trace: &Trace) -> Result<String> {
    let mut s = String::new();
    {
        let root = SVGBackend::with_string(&mut s, (1000, 320)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let t1 = trace.samples.last().map(|x| x.t).unwrap_or(1.0).max(1e-3);
        let vmax = trace
            .samples
            .iter()
            .map(|x| x.ee_speed.max(x.speed_bound.min(1.0)))
            .fold(0.1, f64::max)
            * 1.1;
        let mut chart = ChartBuilder::on(&root)
            .caption("end-effector speed profile", ("sans-serif", 18))
            .margin(10)
            .x_label_area_size(35)
            .y_label_area_size(50)
            .build_cartesian_2d(0.0..t1, 0.0..vmax)
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc("simulated time [s]")
            .y_desc("speed [m/s]")
            .draw()
            .map_err(err)?;
        chart
            .draw_series(LineSeries::new(
                trace.samples.iter().map(|x| (x.t, x.speed_bound.min(vmax))),
                RED.stroke_width(1),
            ))
            .map_err(err)?
            .label("bound in effect")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 15, y)], RED));
        chart
            .draw_series(LineSeries::new(
                trace.samples.iter().map(|x| (x.t, x.ee_speed)),
                BLUE.stroke_width(2),
            ))
            .map_err(err)?
            .label("end-effector speed")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 15, y)], BLUE));
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(err)?;
        root.present().map_err(err)?;
    }
    Ok(s)
}

/// The files a report writes into its directory (each name after the episode prefix).
pub const REPORT_FILES: [&str; 4] = ["path.svg", "hsmm-state.svg", "speed.svg", "actions.dot"];

/// Checks, before an episode runs, that a report can be written to `dir`: it is a directory (or
/// does not exist yet) and, unless `force`, none of the files it would write (for every prefix)
/// exists already, so that no earlier report is replaced without asking.
pub fn check_report_dir(dir: &Path, prefixes: &[String], force: bool) -> Result<()> {
    if dir.exists() && !dir.is_dir() {
        anyhow::bail!(
            "--report {}: exists and is not a directory (the report is a directory of SVG and DOT files)",
            dir.display()
        );
    }
    if force {
        return Ok(());
    }
    for p in prefixes {
        for f in REPORT_FILES {
            let path = dir.join(format!("{p}{f}"));
            if path.exists() {
                anyhow::bail!(
                    "--report {}: {} exists; pass --force to replace it or choose another directory",
                    dir.display(),
                    path.display()
                );
            }
        }
    }
    Ok(())
}

/// The task's names in a report: its primitives' (by role) and its body part's.
pub type Names = (tandem_exec::skills::ModelNames, String);

/// Writes the report of one episode into `dir` (files prefixed by `prefix`). Returns the paths.
pub fn write_report(
    dir: &Path,
    prefix: &str,
    trace: &Trace,
    demos: &DemoPaths,
    names: &Names,
    log: &[LogLine],
    force: bool,
) -> Result<Vec<std::path::PathBuf>> {
    let [a, b, c, d] = REPORT_FILES;
    let files = [
        (format!("{prefix}{a}"), path_svg(trace, demos, names)?),
        (format!("{prefix}{b}"), hsmm_svg(trace, names)?),
        (format!("{prefix}{c}"), speed_svg(trace)?),
        (format!("{prefix}{d}"), actions_dot(log)),
    ];
    let mut out = Vec::new();
    for (name, text) in files {
        let p = dir.join(name);
        crate::files::write_output(&p, text.as_bytes(), force)?;
        out.push(p);
    }
    Ok(out)
}
