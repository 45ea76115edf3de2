//! Training (spec §6): Adam, training data, the trainer (three stages, checkpoints, resume)
//! and the loss plot. The gradients come from `cpu::training` or `gpu::trainer`.

pub mod adam;
pub mod data;
#[cfg(feature = "cli")]
pub mod plot;
pub mod trainer;
