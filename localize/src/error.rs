//! The one error type of `peregrine-localize`.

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
}
