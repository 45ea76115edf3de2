//! Training (spec §6): Adam, training data, the trainer (three stages, resume), its checkpoints and log
//! and the loss plot. The gradients come from `cpu::training` or `gpu::trainer`.

pub mod adam;
pub mod checkpoint;
pub mod data;
#[cfg(feature = "cli")]
pub mod plot;
pub mod trainer;
