//! What both backends share: the network's sizes ([`Config`]), its weights ([`Model`]), its
//! layers as data ([`Architecture`], walked by the CPU and GPU forwards, backwards and
//! trainers), the denoise options and statistics, and the training stages and losses.

pub mod arch;
pub mod auto_passes;
pub mod auto_relax;
pub mod auto_slivers;
pub mod config;
pub mod options;
pub mod stage;
pub mod weights;

pub use arch::{
    Act, Architecture, Chain, Dense, GcStack, GraphConv, LayerId, LayerKind, Module, Param,
};
pub use auto_passes::*;
pub use auto_relax::*;
pub use auto_slivers::*;
pub use config::*;
pub use options::*;
pub use stage::*;
pub use weights::*;
