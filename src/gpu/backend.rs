//! Which device FCL runs on when a caller (the command line, the Python package) names a
//! backend: one rule for both, so `auto` picks alike everywhere.

use super::GpuDenoiser;
use crate::net::Model;
use crate::Result;

/// Where FCL runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Backend {
    /// A hardware GPU when there is one, else the CPU reference. A software adapter
    /// (lavapipe, llvmpipe, WARP) is several times slower than the CPU, so auto never takes it.
    Auto,
    /// The GPU (any adapter, software ones too); an error when none is usable.
    Gpu,
    /// The CPU reference.
    Cpu,
}

/// Opens `backend` for `model`: the GPU denoiser (`None`: the CPU reference) and, when auto
/// fell back to the CPU, why, in one line for the user.
pub fn open(model: &Model, backend: Backend) -> Result<(Option<GpuDenoiser>, Option<String>)> {
    Ok(match backend {
        Backend::Cpu => (None, None),
        Backend::Gpu => (Some(GpuDenoiser::with_own_device(model)?), None),
        Backend::Auto => match GpuDenoiser::with_own_device(model) {
            Ok(g) if g.is_software() => (
                None,
                Some(format!(
                    "note: only a software GPU ({}) is available, so the CPU runs it (faster here); to use that GPU anyway: --backend gpu (Python: backend=\"gpu\")",
                    g.adapter().unwrap_or_default()
                )),
            ),
            Ok(g) => (Some(g), None),
            Err(e) => (
                None,
                Some(format!("warning: {e}; falling back to the CPU reference")),
            ),
        },
    })
}
