//! The one error type of `peregrine-localize`.

use std::path::PathBuf;

/// Result alias for this crate.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// What went wrong while localizing.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// An error from the kernels crate.
    #[error(transparent)]
    Kernels(#[from] peregrine_kernels::Error),
    /// An error from the stereo crate.
    #[error(transparent)]
    Stereo(#[from] peregrine_stereo::Error),
    /// A ToF frame whose shape is not the camera's `height × width × 3`.
    #[error("frame {what} has shape {got:?}, expected {expected:?}")]
    FrameShape {
        /// Which frame (file name or index).
        what: String,
        /// Shape seen.
        got: Vec<usize>,
        /// Shape expected.
        expected: Vec<usize>,
    },
    /// Every pixel of a frame is invalid (no depth anywhere).
    #[error("frame {what}: all {pixels} pixels have invalid depth")]
    AllInvalidDepth {
        /// Which frame.
        what: String,
        /// Number of pixels.
        pixels: usize,
    },
    /// The map has no relations, so nothing can be identified.
    #[error("the map is empty (0 relations): build it with a mapping run first")]
    EmptyMap,
    /// A parameter is out of its domain.
    #[error("parameter {name} = {value} is invalid: {reason}")]
    InvalidParameter {
        /// Parameter name.
        name: &'static str,
        /// Value seen, as text.
        value: String,
        /// Why it is refused.
        reason: &'static str,
    },
    /// A scene file that does not parse, or that describes nothing.
    #[error("scene {path}: {reason}")]
    Scene {
        /// File (or `<inline>`).
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// A trajectory file that does not parse.
    #[error("trajectory {path}, line {line}: {reason}")]
    Trajectory {
        /// File.
        path: PathBuf,
        /// 1-based line number (0 when the file as a whole is wrong).
        line: usize,
        /// What is wrong.
        reason: String,
    },
    /// A map file refused on load; nothing of it was kept.
    #[error("map file {path}: {reason}")]
    MapFile {
        /// File.
        path: PathBuf,
        /// Why (truncated, bad checksum, future version...).
        reason: MapFileError,
    },
    /// A sequence folder that lacks a file or has a malformed one.
    #[error("sequence {path}: {reason}")]
    Sequence {
        /// File or folder.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// An I/O error on a file.
    #[error("{path}: {source}")]
    Io {
        /// File.
        path: PathBuf,
        /// Cause.
        source: std::io::Error,
    },
}

/// Why a map file was refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum MapFileError {
    /// Not a Peregrine ToF map (wrong magic bytes).
    #[error("not a Peregrine ToF map (bad magic)")]
    BadMagic,
    /// Written by a newer format version than this build reads.
    #[error("format version {found} is newer than the supported version {supported}")]
    FutureVersion {
        /// Version in the file.
        found: u32,
        /// Newest version this build reads.
        supported: u32,
    },
    /// Fewer bytes than the header announces.
    #[error("truncated: {len} bytes, header announces {expected}")]
    Truncated {
        /// Bytes present.
        len: u64,
        /// Bytes expected.
        expected: u64,
    },
    /// The payload checksum does not match.
    #[error("corrupted: checksum {found:#018x} != stored {stored:#018x}")]
    Checksum {
        /// Checksum computed.
        found: u64,
        /// Checksum stored in the header.
        stored: u64,
    },
    /// The payload is inconsistent (a relation names a corner that does not exist, a non-finite value...).
    #[error("inconsistent payload: {0}")]
    Inconsistent(String),
}

impl Error {
    /// An [`Error::Io`] for `path`.
    pub fn io(path: impl Into<PathBuf>) -> impl FnOnce(std::io::Error) -> Error {
        let path = path.into();
        move |source| Error::Io { path, source }
    }

    /// An [`Error::InvalidParameter`].
    pub fn param(name: &'static str, value: impl std::fmt::Display, reason: &'static str) -> Error {
        Error::InvalidParameter { name, value: value.to_string(), reason }
    }
}
