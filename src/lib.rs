//! fcl-gpu: triangle-mesh denoising with FCL filtering coefficients.
//!
//! The crate is organised by stage: [`mesh`] and [`topology`] hold the mesh and its adjacency,
//! [`io`] reads and writes mesh files without losing what else the file holds, [`noise`]
//! synthesises test data, [`metrics`] scores a result, [`filter`] has the classic filters (BNF,
//! Taubin) and the vertex update every method shares. The FCL method: [`features`] (mean
//! filter, a^M, labels, targets), [`patch`] (spec §1 patches), [`net`] (what both backends
//! share: configs, weights, the architecture as data, options, training stages), [`cpu`] (the
//! reference network, its backward and the pipeline), [`gpu`] (the same as WGSL kernels, with
//! [`gpu::GpuDenoiser`] for embedding in a renderer) and [`train`] (the three-stage trainer).
//! The method contract is docs/spec.md; deviations are docs/method.md.

pub mod batch;
#[cfg(feature = "cli")]
pub mod cli;
pub mod cpu;
pub mod eval;
pub mod features;
pub mod filter;
pub mod gpu;
pub mod io;
pub mod limits;
pub mod mesh;
pub mod metrics;
pub mod net;
pub mod noise;
pub mod patch;
pub mod procedural;
pub mod render;
pub mod rng;
pub mod topology;
pub mod train;

/// The vector types of the public API.
pub use glam;
pub use mesh::Mesh;
pub use topology::Topology;
/// The wgpu this crate is built against: a host renderer embedding [`gpu::GpuDenoiser`] uses
/// these types, so it can take them from here and never mismatch versions.
pub use wgpu;

/// Everything that can go wrong, phrased for the person who ran the command; a host matches
/// on the variant (new variants may be added).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// The command line or the options cannot be used as given (a value out of range, two
    /// inputs that would write one output): refused before any work starts.
    #[error("{0}")]
    Usage(String),
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: std::path::PathBuf,
        /// What the operating system said.
        source: std::io::Error,
    },
    /// An input could not even be looked at: missing, or behind a folder the user may not
    /// enter. Told apart from [`Error::Io`] so that it names the input, before any output
    /// is worked out.
    #[error("cannot read {}: {}", path.display(), io_reason(source))]
    Unreadable {
        /// The input as given.
        path: std::path::PathBuf,
        /// What the operating system said.
        source: std::io::Error,
    },
    /// A file is not a valid mesh of its format.
    #[error("{0}")]
    Format(String),
    /// The data is readable but unusable (bad coordinates, bad indices, no triangles).
    #[error("{0}")]
    Invalid(String),
    /// A valid file using something this crate does not handle.
    #[error("unsupported: {0}")]
    Unsupported(String),
    /// A mesh that would not fit in memory.
    #[error("too large: {0}")]
    TooLarge(String),
    /// No GPU adapter could be found or opened.
    #[error("GPU: {0}")]
    NoAdapter(String),
    /// The host's vertex buffer or layout does not fit the prepared mesh (wrong size, usage,
    /// alignment or vertex count).
    #[error("vertex buffer: {0}")]
    VertexBuffer(String),
    /// The GPU or its driver failed (validation error, lost device, failed read-back), or the
    /// device's limits are too small for the work.
    #[error("GPU: {0}")]
    Gpu(String),
}

/// Result with this crate's [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// What an I/O error says, in a user's words (the OS's own text for the rarer kinds).
fn io_reason(e: &std::io::Error) -> String {
    match e.kind() {
        std::io::ErrorKind::PermissionDenied => "permission denied".into(),
        std::io::ErrorKind::NotFound => "no such file or folder".into(),
        _ => e.to_string(),
    }
}

impl Error {
    /// [`Error::Unreadable`] unless `input` can be looked at (its metadata read): the first
    /// check of an input named on a command line.
    pub fn check_input(input: &std::path::Path) -> Result<()> {
        std::fs::metadata(input)
            .map(|_| ())
            .map_err(|source| Error::Unreadable {
                path: input.to_path_buf(),
                source,
            })
    }

    pub(crate) fn io(path: &std::path::Path, source: std::io::Error) -> Self {
        Error::Io {
            path: path.to_path_buf(),
            source,
        }
    }
}
