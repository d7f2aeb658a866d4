//! Termination criteria for iterative kernels, as OpenCV's `TermCriteria`.

/// When an iterative refinement stops: after `max_count` iterations, when the step falls below `epsilon`, or both
/// (whichever comes first). `None` means the criterion is not set (OpenCV's flag absent).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TermCriteria {
    /// Maximum iterations (`TermCriteria::COUNT`).
    pub max_count: Option<u32>,
    /// Step size below which to stop (`TermCriteria::EPS`).
    pub epsilon: Option<f64>,
}

impl TermCriteria {
    /// Both criteria, as `(COUNT | EPS, max_count, epsilon)`.
    pub fn new(max_count: u32, epsilon: f64) -> Self {
        TermCriteria { max_count: Some(max_count), epsilon: Some(epsilon) }
    }
}
