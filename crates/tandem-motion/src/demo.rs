//! Demonstrations: a sequence of samples (rows) of fixed dimension, stored row-major.

use crate::error::{MotionError, Result};
use crate::layout::Layout;

/// One demonstration: `len()` samples (time steps) of `dim()` numbers each, row-major.
/// Units are those of the data (e.g. metres and metres per second); one step is one sample.
#[derive(Clone, Debug, PartialEq)]
pub struct Demo {
    dim: usize,
    data: Vec<f64>,
}

impl Demo {
    /// Builds a demo from a row-major buffer of `len * dim` numbers.
    pub fn from_flat(dim: usize, data: Vec<f64>) -> Result<Self> {
        if dim == 0 {
            return Err(MotionError::InvalidArgument("demo of dimension 0".into()));
        }
        if !data.len().is_multiple_of(dim) {
            return Err(MotionError::InvalidArgument(format!(
                "demo buffer of {} numbers is not a multiple of the dimension {dim}",
                data.len()
            )));
        }
        Ok(Demo { dim, data })
    }

    /// Builds a demo from rows; all rows must have the same length.
    pub fn from_rows(rows: &[Vec<f64>]) -> Result<Self> {
        let dim = rows.first().map(|r| r.len()).unwrap_or(0);
        let mut data = Vec::with_capacity(rows.len() * dim);
        for (t, r) in rows.iter().enumerate() {
            if r.len() != dim {
                return Err(MotionError::DimensionMismatch {
                    what: format!("demo row {t}"),
                    expected: dim,
                    found: r.len(),
                });
            }
            data.extend_from_slice(r);
        }
        Self::from_flat(dim.max(1), data).and_then(|d| {
            if dim == 0 && !rows.is_empty() {
                Err(MotionError::InvalidArgument(
                    "demo rows of dimension 0".into(),
                ))
            } else {
                Ok(d)
            }
        })
    }

    /// Number of samples (time steps).
    pub fn len(&self) -> usize {
        self.data.len() / self.dim
    }

    /// True when the demo has no sample.
    pub fn is_empty(&self) -> bool {
        self.data.is_empty()
    }

    /// Number of numbers per sample.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// Sample `t` (panics if `t >= len()`, like slice indexing).
    pub fn sample(&self, t: usize) -> &[f64] {
        &self.data[t * self.dim..(t + 1) * self.dim]
    }

    /// The row-major buffer.
    pub fn as_slice(&self) -> &[f64] {
        &self.data
    }

    /// A new demo keeping only the given columns, in that order.
    pub fn select_columns(&self, cols: &[usize]) -> Result<Demo> {
        if let Some(&c) = cols.iter().find(|&&c| c >= self.dim) {
            return Err(MotionError::InvalidArgument(format!(
                "column {c} out of range: the data has {} columns",
                self.dim
            )));
        }
        let mut data = Vec::with_capacity(self.len() * cols.len());
        for t in 0..self.len() {
            let s = self.sample(t);
            data.extend(cols.iter().map(|&c| s[c]));
        }
        Demo::from_flat(cols.len(), data)
    }
}

/// Demonstrations checked against a layout and packed into one buffer (quaternions normalised),
/// with per-demo offsets. Built once and reused by every EM iteration.
#[derive(Clone, Debug)]
pub struct PackedDemos {
    pub(crate) layout: Layout,
    pub(crate) data: Vec<f64>,
    /// Start sample index of each demo, plus the total at the end.
    pub(crate) offsets: Vec<usize>,
}

impl PackedDemos {
    /// Validates `demos` against `layout` (dimension, finiteness, non-empty, unit quaternions) and
    /// packs them. Errors name the demo, sample and column at fault.
    pub fn new(demos: &[Demo], layout: &Layout) -> Result<Self> {
        if demos.is_empty() {
            return Err(MotionError::NoData("no demonstrations given".into()));
        }
        let da = layout.ambient_dim();
        let mut data = Vec::with_capacity(demos.iter().map(|d| d.as_slice().len()).sum());
        let mut offsets = vec![0];
        for (n, d) in demos.iter().enumerate() {
            if d.dim() != da {
                return Err(MotionError::DimensionMismatch {
                    what: format!("demo {n} columns vs model features"),
                    expected: da,
                    found: d.dim(),
                });
            }
            if d.is_empty() {
                return Err(MotionError::NoData(format!("demo {n} has no samples")));
            }
            for t in 0..d.len() {
                let s = d.sample(t);
                if let Some((c, &v)) = s.iter().enumerate().find(|(_, v)| !v.is_finite()) {
                    return Err(MotionError::NonFinite {
                        demo: n,
                        sample: t,
                        column: c,
                        value: v,
                    });
                }
                let start = data.len();
                data.extend_from_slice(s);
                layout.normalize(&mut data[start..]).map_err(|_| {
                    MotionError::InvalidArgument(format!("demo {n}, sample {t}: zero quaternion"))
                })?;
            }
            offsets.push(offsets[n] + d.len());
        }
        Ok(PackedDemos {
            layout: layout.clone(),
            data,
            offsets,
        })
    }

    /// Number of demos.
    pub fn n_demos(&self) -> usize {
        self.offsets.len() - 1
    }

    /// Total number of samples.
    pub fn n_samples(&self) -> usize {
        *self.offsets.last().unwrap_or(&0)
    }

    /// Length of demo `n`.
    pub fn demo_len(&self, n: usize) -> usize {
        self.offsets[n + 1] - self.offsets[n]
    }

    /// Sample `i` of the packed buffer (global index).
    #[inline]
    pub(crate) fn sample(&self, i: usize) -> &[f64] {
        let da = self.layout.ambient_dim();
        &self.data[i * da..(i + 1) * da]
    }

    /// The layout the demos were checked against.
    pub fn layout(&self) -> &Layout {
        &self.layout
    }
}
