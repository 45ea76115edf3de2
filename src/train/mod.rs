//! Training (spec §6): hand-derived backward passes, losses, Adam, data and the trainer.
//! This is the CPU reference of training; GPU backward kernels are to follow it op by op.

pub mod adam;
pub mod backward;
pub mod data;
#[cfg(feature = "cli")]
pub mod plot;
pub mod trainer;
