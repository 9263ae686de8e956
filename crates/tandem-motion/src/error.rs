//! Error type of the crate.

use std::path::PathBuf;

/// Everything that can go wrong when building, fitting, reproducing, loading or saving a model.
///
/// Every variant says *where* (demo, sample, column, file, line) and *what*.
#[derive(Debug, thiserror::Error)]
pub enum MotionError {
    /// Two things that must have the same size do not.
    #[error("dimension mismatch in {what}: expected {expected}, found {found}")]
    DimensionMismatch {
        /// What was being checked.
        what: String,
        /// The expected size.
        expected: usize,
        /// The size found.
        found: usize,
    },
    /// A sample of a demonstration is NaN or infinite.
    #[error("demo {demo}, sample {sample}, column {column}: value {value} is not finite")]
    NonFinite {
        /// Demonstration index (0-based).
        demo: usize,
        /// Sample (time step) index (0-based).
        sample: usize,
        /// Column (feature) index (0-based).
        column: usize,
        /// The offending value.
        value: f64,
    },
    /// A parameter (mean, covariance, frame) contains NaN or infinity.
    #[error("{what} contains a non-finite value")]
    NonFiniteParameter {
        /// Which parameter.
        what: String,
    },
    /// A matrix that must be symmetric positive definite is not, even after regularisation.
    #[error("{what} is not symmetric positive definite")]
    NotSpd {
        /// Which matrix.
        what: String,
    },
    /// A frame's linear part `A` cannot be inverted.
    #[error("frame {frame} at step {step}: A is singular (not invertible)")]
    SingularFrame {
        /// Frame index.
        frame: usize,
        /// Time step.
        step: usize,
    },
    /// A demonstration has fewer samples than the model has states.
    #[error("demo {demo} has {len} samples, fewer than the {states} states of the model")]
    DemoTooShort {
        /// Demonstration index.
        demo: usize,
        /// Its number of samples.
        len: usize,
        /// Number of states requested.
        states: usize,
    },
    /// No demonstrations (or an empty one) were given.
    #[error("no data: {0}")]
    NoData(String),
    /// An argument is out of its valid range.
    #[error("invalid argument: {0}")]
    InvalidArgument(String),
    /// Reading or writing a file failed.
    #[error("{}: {err}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        err: std::io::Error,
    },
    /// A data file has a malformed line or header.
    #[error("{}:{line}: {msg}", path.display())]
    Parse {
        /// The file.
        path: PathBuf,
        /// 1-based line number (0 when not line-based, e.g. .npy headers).
        line: usize,
        /// What is wrong.
        msg: String,
    },
    /// A JSON model file does not parse or does not match the schema.
    #[error("{}: invalid model JSON: {msg}", path.display())]
    Json {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        msg: String,
    },
    /// An input file is larger than the caller's limit (read no further than the limit).
    #[error("{}: larger than the input size limit of {limit} bytes", path.display())]
    InputTooLarge {
        /// The file.
        path: PathBuf,
        /// The limit (bytes).
        limit: u64,
    },
    /// An output file exists and replacing it was not requested.
    #[error("{} already exists; pass --force to replace it, or choose another name", path.display())]
    OutputExists {
        /// The file.
        path: PathBuf,
    },
    /// A path cannot be read or written as asked (a directory, a block device, a socket, a
    /// dangling symbolic link, ...).
    #[error("{}: {msg}", path.display())]
    Refused {
        /// The path.
        path: PathBuf,
        /// Why.
        msg: String,
    },
    /// A model file (a set of named primitives) lacks a primitive that was asked for.
    #[error("{}: no primitive {name:?} (the file holds: {})", path.display(), if available.is_empty() { "none".to_string() } else { available.join(", ") })]
    MissingPrimitive {
        /// The file.
        path: PathBuf,
        /// The primitive asked for.
        name: String,
        /// The primitives the file holds.
        available: Vec<String>,
    },
    /// A model file has a format or version this build does not read.
    #[error("{}: unsupported model file: {msg}", path.display())]
    UnsupportedModel {
        /// The file.
        path: PathBuf,
        /// What was found and what is supported.
        msg: String,
    },
}

/// Shorthand for `Result<T, MotionError>`.
pub type Result<T> = std::result::Result<T, MotionError>;
