//! The one error type of `peregrine-kernels`.
//!
//! Every public function validates its input and returns one of these variants instead of panicking. Each variant
//! carries the values that were wrong, so the message alone tells the caller what to fix.

use std::path::PathBuf;

/// Result alias used throughout the crate.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// What went wrong, with the offending values.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// An image with zero width or height was given where pixels are needed.
    #[error("{what}: image is {width}×{height}, it must have at least one pixel")]
    EmptyImage {
        /// The operation that refused the image.
        what: &'static str,
        /// Width seen.
        width: usize,
        /// Height seen.
        height: usize,
    },
    /// A row stride smaller than the row width.
    #[error("stride {stride} is smaller than the width {width}")]
    StrideTooSmall {
        /// Stride seen (elements).
        stride: usize,
        /// Width seen (elements).
        width: usize,
    },
    /// A buffer too short for the declared geometry.
    #[error("buffer holds {len} elements but a {width}×{height} image with stride {stride} needs {needed}")]
    BufferTooSmall {
        /// Elements in the buffer.
        len: usize,
        /// Declared width.
        width: usize,
        /// Declared height.
        height: usize,
        /// Declared stride.
        stride: usize,
        /// Elements needed.
        needed: usize,
    },
    /// Two images (or an image and a mask, or an output) whose sizes must agree but do not.
    #[error("{what}: expected {}×{}, got {}×{}", expected.0, expected.1, got.0, got.1)]
    SizeMismatch {
        /// What was being compared.
        what: &'static str,
        /// Size required (width, height).
        expected: (usize, usize),
        /// Size given (width, height).
        got: (usize, usize),
    },
    /// A kernel (aperture) size the operation cannot use.
    #[error("{what}: kernel size {ksize} is invalid: {reason}")]
    InvalidKernelSize {
        /// The operation.
        what: &'static str,
        /// The size given.
        ksize: i64,
        /// Why it is refused.
        reason: &'static str,
    },
    /// A parameter outside its valid range.
    #[error("{what}: parameter {name} = {value} is invalid: {reason}")]
    InvalidParameter {
        /// The operation.
        what: &'static str,
        /// Parameter name, as in the Rust API (OpenCV's name where they differ is in the doc).
        name: &'static str,
        /// The value given, formatted.
        value: String,
        /// Why it is refused.
        reason: &'static str,
    },
    /// A NaN or infinite parameter or coordinate.
    #[error("{what}: {name} is not finite ({value})")]
    NonFinite {
        /// The operation.
        what: &'static str,
        /// What held the value.
        name: String,
        /// The value.
        value: f64,
    },
    /// An image too small for the operation's window.
    #[error("{what}: image is {width}×{height} but needs at least {min_width}×{min_height}")]
    ImageTooSmall {
        /// The operation.
        what: &'static str,
        /// Width seen.
        width: usize,
        /// Height seen.
        height: usize,
        /// Minimum width.
        min_width: usize,
        /// Minimum height.
        min_height: usize,
    },
    /// A point outside the image.
    #[error("{what}: point {index} at ({x}, {y}) lies outside the {width}×{height} image")]
    PointOutside {
        /// The operation.
        what: &'static str,
        /// Index of the point in the input list.
        index: usize,
        /// x coordinate.
        x: f64,
        /// y coordinate.
        y: f64,
        /// Image width.
        width: usize,
        /// Image height.
        height: usize,
    },
    /// A file could not be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// A file was read but its content could not be used.
    #[error("{}: {reason}", path.display())]
    Decode {
        /// The file.
        path: PathBuf,
        /// What was wrong with it.
        reason: String,
    },
}

impl Error {
    /// Shorthand for [`Error::InvalidParameter`].
    pub fn invalid(
        what: &'static str,
        name: &'static str,
        value: impl std::fmt::Display,
        reason: &'static str,
    ) -> Self {
        Error::InvalidParameter { what, name, value: value.to_string(), reason }
    }
}

/// Returns [`Error::NonFinite`] unless `value` is finite.
pub fn check_finite(what: &'static str, name: &str, value: f64) -> Result<()> {
    if value.is_finite() { Ok(()) } else { Err(Error::NonFinite { what, name: name.to_string(), value }) }
}
