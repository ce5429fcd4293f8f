//! The geometry crate's error type.

/// Errors raised by geometry constructors and codecs.
#[derive(Debug, thiserror::Error)]
pub enum GeometryError {
    /// Intrinsic parameters that cannot describe a camera (non-positive focal length, zero size, NaN).
    #[error("invalid intrinsics: {0}")]
    InvalidIntrinsics(String),
    /// A 4x4 matrix that is not a finite rigid transform.
    #[error("invalid pose: {0}")]
    InvalidPose(String),
    /// Image, mask or buffer dimensions that do not agree.
    #[error("size mismatch: {0}")]
    SizeMismatch(String),
    /// A parameter outside its valid range (voxel size <= 0, k = 0, ...).
    #[error("invalid parameter: {0}")]
    InvalidParameter(String),
    /// A PLY stream that could not be parsed.
    #[error("PLY: {0}")]
    Ply(String),
    /// An IO error while reading or writing a stream.
    #[error("io: {0}")]
    Io(#[from] std::io::Error),
}

/// Result alias for this crate.
pub type Result<T, E = GeometryError> = std::result::Result<T, E>;
