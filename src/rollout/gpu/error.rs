//! What went wrong on the GPU.

/// What went wrong on the GPU.
#[derive(Debug, Clone, thiserror::Error)]
pub enum GpuError {
    /// No wgpu adapter.
    #[error(
        "no GPU adapter found (on a machine without a GPU install Mesa's lavapipe: scripts/setup-system.sh)"
    )]
    NoAdapter,
    /// Device creation failed.
    #[error("could not open the GPU device: {0}")]
    Device(String),
    /// The device was lost or a command failed mid-batch.
    #[error("GPU device lost or failed mid-batch: {0}")]
    Lost(String),
    /// The batch does not fit the device's limits.
    #[error("batch too large for this GPU: {0}")]
    TooLarge(String),
    /// The kernel could not be built (a defect of the shader).
    #[error(transparent)]
    Shader(#[from] super::shader::ShaderError),
}
