//! Training stages (spec §6), the per-batch targets and the losses, shared by the CPU and GPU
//! trainers.

use super::arch::Module;
use glam::Vec3;

/// Which losses are trained (spec §6's three stages).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum Stage {
    /// Stage 1: M_n with L_Mn.
    Mn,
    /// Stage 2: the classifier with L_cls.
    Cls,
    /// Stage 3: everything with (1 − λ) L_normal + λ (L_Mn + L_cls).
    Joint,
}

impl Stage {
    /// Whether the stage runs M_n (its loss or the filtering needs W^n).
    pub fn runs_mn(self) -> bool {
        self != Stage::Cls
    }

    /// Whether the stage runs the classifier.
    pub fn runs_cls(self) -> bool {
        self != Stage::Mn
    }

    /// Whether the stage runs M_g (only the joint stage filters normals).
    pub fn runs_mg(self) -> bool {
        self == Stage::Joint
    }

    /// Weights of (L_Mn, L_cls, L_normal) in the stage's loss.
    pub fn loss_weights(self) -> (f32, f32, f32) {
        match self {
            Stage::Mn => (1.0, 0.0, 0.0),
            Stage::Cls => (0.0, 1.0, 0.0),
            Stage::Joint => (LAMBDA, LAMBDA, 1.0 - LAMBDA),
        }
    }

    /// Whether the stage runs `module` at all (forward, and backward where it [`Self::trains`]).
    pub fn runs(self, module: Module) -> bool {
        match module {
            Module::Mn => self.runs_mn(),
            Module::Cls => self.runs_cls(),
            Module::Mg => self.runs_mg(),
        }
    }

    /// Whether the stage updates the layers of `module` (stages 1 and 2 train only their own).
    pub fn trains(self, module: Module) -> bool {
        match self {
            Stage::Mn => module == Module::Mn,
            Stage::Cls => module == Module::Cls,
            Stage::Joint => true,
        }
    }

    /// Whether the stage updates tensor or layer `name` (see [`Self::trains`]).
    pub fn trains_name(self, name: &str) -> bool {
        Module::of_name(name).is_some_and(|m| self.trains(m))
    }

    /// Whether a step of this stage changes `module` when the modules in `frozen` are kept
    /// as they are (a fine-tune around a given noise estimator).
    pub fn updates(self, module: Module, frozen: &[Module]) -> bool {
        self.trains(module) && !frozen.contains(&module)
    }

    /// [`Self::updates`] for the module of tensor or layer `name`.
    pub fn updates_name(self, name: &str, frozen: &[Module]) -> bool {
        Module::of_name(name).is_some_and(|m| self.updates(m, frozen))
    }
}

/// The per-batch training inputs besides the patches.
#[derive(Clone, Debug, Default)]
pub struct Targets {
    /// ŵ^n per slot, N-strided (padding ignored).
    pub wn: Vec<f32>,
    /// Category label of each patch's centre.
    pub labels: Vec<u8>,
    /// Clean normal n̂_i of each patch's centre.
    pub clean: Vec<Vec3>,
    /// World-frame noisy normal per slot, N-strided (what filtering sums).
    pub normals: Vec<Vec3>,
}

/// Batch-mean losses.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Losses {
    /// L_Mn.
    pub mn: f64,
    /// L_cls.
    pub cls: f64,
    /// L_normal.
    pub normal: f64,
    /// What the stage minimises.
    pub total: f64,
}

/// λ of the joint stage.
pub const LAMBDA: f32 = 0.001;
