//! The network's sizes (spec §8): the presets `paper`, `medium`, `small`, `tiny`, config files and
//! their validation.

use super::arch::Architecture;
use crate::{Error, Result};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Format version written into `fcl_config`.
pub const FORMAT_VERSION: u32 = 1;

/// Every width and size of the network (spec §8). The last layer of each head is implied:
/// M_n ends in a Linear to 1, the classifier in a Linear to 4, the similarity FCs in a Linear to N.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Config {
    /// Name of the preset it came from (`paper`, `small`, `tiny`, or anything).
    pub name: String,
    /// File format version.
    pub version: u32,
    /// Patch slots N.
    pub n: usize,
    /// Patch rings r.
    pub r: usize,
    /// Mean-filter iterations I (spec §2).
    pub mean_iters: usize,
    /// Leaky-ReLU slope.
    pub slope: f32,
    /// GraphConv widths of M_n.
    pub mn_gc: [usize; 3],
    /// Per-row MLP widths of M_n (before the final Linear → 1).
    pub mn_mlp: Vec<usize>,
    /// GraphConv widths of the classifier.
    pub cls_gc: [usize; 3],
    /// FC widths of the classifier; the last is the category feature q.
    pub cls_fc: Vec<usize>,
    /// GraphConv widths of M_g.
    pub mg_gc: [usize; 3],
    /// Per-row MLP widths of M_g; the last is d_G.
    pub mg_mlp: Vec<usize>,
    /// Similarity FC widths (before the final Linear → N).
    pub sim_fc: Vec<usize>,
    /// How this model's noise estimate maps onto the scale `--passes auto` and `--relax auto`
    /// were fitted on (the built-in model's); absent: as it is. Written by
    /// `studies/src/noise_calibration.rs`, read wherever a pass's predicted noise is formed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub noise_calibration: Option<NoiseCalibration>,
}

/// A linear map of a model's predicted mean noise angle onto the built-in model's scale:
/// `scale × raw + offset`, degrees (fitted by least squares on the training meshes, never on
/// the validation meshes: `studies/src/noise_calibration.rs`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct NoiseCalibration {
    /// Multiplies the raw estimate.
    pub scale: f64,
    /// Added after scaling, degrees.
    pub offset: f64,
}

/// Largest patch size N a config may ask for.
pub const MAX_N: usize = 1024;
/// Most patch rings r.
pub const MAX_RINGS: usize = 8;
/// Most mean-filter iterations I.
pub const MAX_MEAN_ITERS: usize = 1000;
/// Widest layer.
pub const MAX_WIDTH: usize = 4096;
/// Most widths in one layer list.
pub const MAX_LAYERS: usize = 16;

/// Input features of M_n per face: n^p (3), c^p (3), a^M/π (1).
pub const MN_IN: usize = 7;
/// Input features of the classifier and M_g: n^p, c^p.
pub const GEO_IN: usize = 6;
/// Number of categories.
pub const CATEGORIES: usize = 4;

impl Config {
    /// A pass's predicted mean noise angle in degrees (`raw`, from
    /// [`predicted_noise_deg`](super::predicted_noise_deg)) on the scale the `auto` rules
    /// read: through [`Self::noise_calibration`] when the model has one.
    pub fn rule_noise_deg(&self, raw: f64) -> f64 {
        self.noise_calibration
            .map_or(raw, |c| c.scale * raw + c.offset)
    }

    /// The paper's widths.
    pub fn paper() -> Self {
        Self {
            name: "paper".into(),
            version: FORMAT_VERSION,
            n: 128,
            r: 3,
            mean_iters: 20,
            slope: 0.2,
            mn_gc: [128, 128, 256],
            mn_mlp: vec![512, 512, 128],
            cls_gc: [128, 128, 256],
            cls_fc: vec![256, 256],
            mg_gc: [128, 128, 256],
            mg_mlp: vec![512, 512],
            sim_fc: vec![128, 128],
            noise_calibration: None,
        }
    }

    /// Every width ÷ 4 except N, r, I and the similarity FCs (spec §8).
    pub fn small() -> Self {
        Self {
            name: "small".into(),
            mn_gc: [32, 32, 64],
            mn_mlp: vec![128, 128, 32],
            cls_gc: [32, 32, 64],
            cls_fc: vec![64, 64],
            mg_gc: [32, 32, 64],
            mg_mlp: vec![128, 128],
            sim_fc: vec![128, 128],
            ..Self::paper()
        }
    }

    /// Every width ÷ 2 except N, r, I and the similarity FCs: between `small` and `paper`
    /// (about a quarter of the paper's multiply-adds, four times `small`'s).
    pub fn medium() -> Self {
        Self {
            name: "medium".into(),
            mn_gc: [64, 64, 128],
            mn_mlp: vec![256, 256, 64],
            cls_gc: [64, 64, 128],
            cls_fc: vec![128, 128],
            mg_gc: [64, 64, 128],
            mg_mlp: vec![256, 256],
            sim_fc: vec![128, 128],
            ..Self::paper()
        }
    }

    /// A toy network for tests: fast on lavapipe and in debug builds.
    pub fn tiny() -> Self {
        Self {
            name: "tiny".into(),
            n: 32,
            r: 2,
            mean_iters: 5,
            mn_gc: [8, 8, 16],
            mn_mlp: vec![16, 16, 8],
            cls_gc: [8, 8, 16],
            cls_fc: vec![16, 16],
            mg_gc: [8, 8, 16],
            mg_mlp: vec![16, 16],
            sim_fc: vec![16, 16],
            ..Self::paper()
        }
    }

    /// A preset by name, or a JSON config file.
    pub fn from_name_or_file(s: &str) -> Result<Self> {
        match s {
            "paper" => Ok(Self::paper()),
            "small" => Ok(Self::small()),
            "medium" => Ok(Self::medium()),
            "tiny" => Ok(Self::tiny()),
            path => {
                let text = crate::io::read_text_file(Path::new(path))?;
                let c: Self = serde_json::from_str(&text)
                    .map_err(|e| Error::Format(format!("{path}: bad model config: {e}")))?;
                c.validate()?;
                Ok(c)
            }
        }
    }

    /// Checks that every size is usable.
    pub fn validate(&self) -> Result<()> {
        let bad = |m: &str| Err(Error::Invalid(format!("model config: {m}")));
        if let Some(c) = self.noise_calibration {
            if !(c.scale.is_finite() && c.scale > 0.0 && c.offset.is_finite()) {
                return bad("noise_calibration needs a finite positive scale and a finite offset");
            }
        }
        // Ranges generous next to every preset (paper: N 128, r 3, I 20, widths ≤ 512) yet
        // tight enough that a crafted file cannot make a denoise run for days.
        if !(2..=MAX_N).contains(&self.n) {
            return bad(&format!("n must be within 2..={MAX_N}"));
        }
        if !(1..=MAX_RINGS).contains(&self.r) {
            return bad(&format!("r must be within 1..={MAX_RINGS}"));
        }
        if self.mean_iters > MAX_MEAN_ITERS {
            return bad(&format!("mean_iters must be at most {MAX_MEAN_ITERS}"));
        }
        if self.mn_mlp.is_empty() || self.cls_fc.is_empty() || self.mg_mlp.is_empty() {
            return bad("mn_mlp, cls_fc and mg_mlp need at least one width");
        }
        if [&self.mn_mlp, &self.cls_fc, &self.mg_mlp, &self.sim_fc]
            .iter()
            .any(|l| l.len() > MAX_LAYERS)
        {
            return bad(&format!(
                "a layer list may hold at most {MAX_LAYERS} widths"
            ));
        }
        let all = self
            .mn_gc
            .iter()
            .chain(&self.cls_gc)
            .chain(&self.mg_gc)
            .chain(&self.mn_mlp)
            .chain(&self.cls_fc)
            .chain(&self.mg_mlp)
            .chain(&self.sim_fc);
        if all.clone().any(|&w| w == 0 || w > MAX_WIDTH) {
            return bad(&format!("every width must be within 1..={MAX_WIDTH}"));
        }
        if self.version == 0 {
            return bad("format version 0 does not exist");
        }
        if !(self.slope.is_finite() && self.slope >= 0.0 && self.slope < 1.0) {
            return bad("slope must be within [0, 1)");
        }
        if self.version > FORMAT_VERSION {
            return bad(&format!(
                "format version {} is newer than this build ({FORMAT_VERSION})",
                self.version
            ));
        }
        Ok(())
    }

    /// Width of the face-wise feature F_j of a module with GraphConv widths `gc`.
    pub fn face_width(gc: &[usize; 3]) -> usize {
        gc.iter().sum()
    }

    /// The widest GraphConv output of the three modules.
    pub fn widest_gc(&self) -> usize {
        self.mn_gc
            .iter()
            .chain(&self.cls_gc)
            .chain(&self.mg_gc)
            .copied()
            .max()
            .unwrap()
    }

    /// Width of G (the similarity divisor d_G).
    pub fn d_g(&self) -> usize {
        *self.mg_mlp.last().unwrap()
    }

    /// Width of the category feature q.
    pub fn q_width(&self) -> usize {
        *self.cls_fc.last().unwrap()
    }

    /// The network this config describes.
    pub fn arch(&self) -> Architecture {
        Architecture::new(self)
    }

    /// Every tensor of the model: (name, shape), in a fixed order.
    pub fn tensor_specs(&self) -> Vec<(String, Vec<usize>)> {
        self.arch().tensors()
    }

    /// Nominal FLOPs per patch with `valid` faces (spec §8): 2 × Σ rows × in × out, GraphConv
    /// counting both products; per-patch layers count one row.
    pub fn flops_per_patch(&self, valid: usize) -> f64 {
        self.arch().flops_per_patch(valid)
    }

    /// Number of parameters.
    pub fn parameter_count(&self) -> usize {
        self.tensor_specs()
            .iter()
            .map(|(_, s)| s.iter().product::<usize>())
            .sum()
    }
}
