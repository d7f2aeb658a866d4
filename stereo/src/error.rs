//! The one error type of `peregrine-stereo`.

/// Result alias for this crate.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// What went wrong in a stereo operation.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// An error from the kernels crate.
    #[error(transparent)]
    Kernels(#[from] peregrine_kernels::Error),
    /// A parameter outside its valid range.
    #[error("{what}: parameter {name} = {value} is invalid: {reason}")]
    InvalidParameter {
        /// The operation.
        what: &'static str,
        /// Parameter name.
        name: &'static str,
        /// The value given.
        value: String,
        /// Why it is refused.
        reason: &'static str,
    },
}
