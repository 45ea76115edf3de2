//! FCL model configuration and weights (spec §3, §8): configs `paper`, `small`, `tiny`,
//! tensor naming, safetensors files in f32 or f16, validation and seeded initialisation.

use crate::rng::Rng;
use crate::{Error, Result};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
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
            "tiny" => Ok(Self::tiny()),
            path => {
                let text =
                    std::fs::read_to_string(path).map_err(|e| Error::io(Path::new(path), e))?;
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

    /// Every tensor of the model: (name, shape), in a fixed order.
    pub fn tensor_specs(&self) -> Vec<(String, Vec<usize>)> {
        let mut v = Vec::new();
        let gc =
            |module: &str, input: usize, widths: &[usize; 3], v: &mut Vec<(String, Vec<usize>)>| {
                let mut a = input;
                for (i, &b) in widths.iter().enumerate() {
                    v.push((format!("{module}.gc{i}.w_self"), vec![b, a]));
                    v.push((format!("{module}.gc{i}.w_nb"), vec![b, a]));
                    v.push((format!("{module}.gc{i}.b"), vec![b]));
                    a = b;
                }
            };
        let chain = |module: &str,
                     layer: &str,
                     input: usize,
                     widths: &[usize],
                     last: Option<usize>,
                     v: &mut Vec<(String, Vec<usize>)>| {
            let mut a = input;
            for (i, &b) in widths.iter().chain(last.iter()).enumerate() {
                v.push((format!("{module}.{layer}{i}.w"), vec![b, a]));
                v.push((format!("{module}.{layer}{i}.b"), vec![b]));
                a = b;
            }
        };
        gc("mn", MN_IN, &self.mn_gc, &mut v);
        let mn_f = Self::face_width(&self.mn_gc);
        chain(
            "mn",
            "mlp",
            mn_f + 2 * self.mn_gc[2],
            &self.mn_mlp,
            Some(1),
            &mut v,
        );
        gc("cls", GEO_IN, &self.cls_gc, &mut v);
        chain(
            "cls",
            "fc",
            2 * self.cls_gc[2],
            &self.cls_fc,
            Some(CATEGORIES),
            &mut v,
        );
        gc("mg", GEO_IN, &self.mg_gc, &mut v);
        let mg_f = Self::face_width(&self.mg_gc);
        chain(
            "mg",
            "mlp",
            mg_f + self.q_width(),
            &self.mg_mlp,
            None,
            &mut v,
        );
        chain("mg", "fc", self.n, &self.sim_fc, Some(self.n), &mut v);
        v
    }

    /// Nominal FLOPs per patch with `valid` faces (spec §8): 2 × Σ rows × in × out, GraphConv
    /// counting both products; per-patch layers count one row.
    pub fn flops_per_patch(&self, valid: usize) -> f64 {
        let mut total = 0.0;
        for (name, shape) in self.tensor_specs() {
            if shape.len() != 2 {
                continue;
            }
            let per_patch = name.starts_with("cls.fc") || name.starts_with("mg.fc");
            let rows = if per_patch { 1 } else { valid };
            total += 2.0 * rows as f64 * (shape[0] * shape[1]) as f64;
        }
        total
    }

    /// Number of parameters.
    pub fn parameter_count(&self) -> usize {
        self.tensor_specs()
            .iter()
            .map(|(_, s)| s.iter().product::<usize>())
            .sum()
    }
}

/// Storage precision of a model file.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Precision {
    /// 32-bit floats.
    F32,
    /// IEEE half floats (`half` crate).
    F16,
}

/// A config plus its weights, all f32 in memory.
#[derive(Clone, Debug, PartialEq)]
pub struct Model {
    /// The network's sizes.
    pub config: Config,
    tensors: BTreeMap<String, Vec<f32>>,
}

impl Model {
    /// Random initialisation: weights from a normal truncated at ±2σ with He scaling
    /// σ = √(2 / fan_in), biases zero. Reproducible from `seed`.
    pub fn init(config: Config, seed: u64) -> Result<Self> {
        config.validate()?;
        let mut rng = Rng::new(seed);
        let mut tensors = BTreeMap::new();
        for (name, shape) in config.tensor_specs() {
            let len: usize = shape.iter().product();
            let data = if shape.len() == 2 {
                let sigma = (2.0 / shape[1] as f64).sqrt();
                (0..len)
                    .map(|_| loop {
                        let z = rng.normal();
                        if z.abs() <= 2.0 {
                            break (z * sigma) as f32;
                        }
                    })
                    .collect()
            } else {
                vec![0.0; len]
            };
            tensors.insert(name, data);
        }
        Ok(Self { config, tensors })
    }

    /// Builds a model from named tensors, checking every name and shape against the config.
    pub fn from_tensors(
        config: Config,
        mut given: BTreeMap<String, (Vec<usize>, Vec<f32>)>,
    ) -> Result<Self> {
        config.validate()?;
        let mut tensors = BTreeMap::new();
        for (name, shape) in config.tensor_specs() {
            let (s, data) = given.remove(&name).ok_or_else(|| {
                Error::Invalid(format!(
                    "model file lacks tensor '{name}' (shape {shape:?})"
                ))
            })?;
            if s != shape {
                return Err(Error::Invalid(format!(
                    "tensor '{name}' has shape {s:?}, the config needs {shape:?}"
                )));
            }
            if let Some(i) = data.iter().position(|x| !x.is_finite()) {
                return Err(Error::Invalid(format!(
                    "tensor '{name}' holds a non-finite value at {i}"
                )));
            }
            tensors.insert(name, data);
        }
        if let Some(extra) = given.keys().next() {
            return Err(Error::Invalid(format!(
                "model file has unexpected tensor '{extra}'"
            )));
        }
        Ok(Self { config, tensors })
    }

    /// The tensor named `name` (panics on a name the config does not define: a programming error).
    pub fn get(&self, name: &str) -> &[f32] {
        self.tensors
            .get(name)
            .unwrap_or_else(|| panic!("no tensor '{name}' in the model"))
    }

    /// Mutable access to a tensor, for training.
    pub fn get_mut(&mut self, name: &str) -> &mut Vec<f32> {
        self.tensors
            .get_mut(name)
            .unwrap_or_else(|| panic!("no tensor '{name}' in the model"))
    }

    /// All tensors by name.
    pub fn tensors(&self) -> &BTreeMap<String, Vec<f32>> {
        &self.tensors
    }

    /// Serialises to safetensors bytes with `fcl_config` metadata.
    pub fn to_safetensors(&self, precision: Precision) -> Result<Vec<u8>> {
        use safetensors::{tensor::TensorView, Dtype};
        let shapes: BTreeMap<String, Vec<usize>> = self.config.tensor_specs().into_iter().collect();
        let bytes: Vec<(String, Vec<u8>)> = self
            .tensors
            .iter()
            .map(|(n, d)| {
                let b = match precision {
                    Precision::F32 => bytemuck::cast_slice(d).to_vec(),
                    Precision::F16 => d
                        .iter()
                        .flat_map(|&x| half::f16::from_f32(x).to_le_bytes())
                        .collect(),
                };
                (n.clone(), b)
            })
            .collect();
        let dtype = match precision {
            Precision::F32 => Dtype::F32,
            Precision::F16 => Dtype::F16,
        };
        let views = bytes
            .iter()
            .map(|(n, b)| {
                TensorView::new(dtype, shapes[n].clone(), b)
                    .map(|v| (n.clone(), v))
                    .map_err(|e| Error::Invalid(format!("tensor {n}: {e}")))
            })
            .collect::<Result<Vec<_>>>()?;
        let mut meta = std::collections::HashMap::new();
        meta.insert(
            "fcl_config".to_string(),
            serde_json::to_string(&self.config).expect("config serialises"),
        );
        safetensors::serialize(views, Some(meta))
            .map_err(|e| Error::Invalid(format!("safetensors: {e}")))
    }

    /// Parses safetensors bytes (f32 or f16 tensors) with `fcl_config` metadata.
    pub fn from_safetensors(bytes: &[u8]) -> Result<Self> {
        use safetensors::{Dtype, SafeTensors};
        let (_, meta) = SafeTensors::read_metadata(bytes)
            .map_err(|e| Error::Format(format!("not a safetensors model file: {e}")))?;
        let cfg = meta
            .metadata()
            .as_ref()
            .and_then(|m| m.get("fcl_config"))
            .ok_or_else(|| Error::Format("model file has no 'fcl_config' metadata".into()))?;
        let config: Config = serde_json::from_str(cfg)
            .map_err(|e| Error::Format(format!("bad 'fcl_config' metadata: {e}")))?;
        config.validate()?;
        let st = SafeTensors::deserialize(bytes)
            .map_err(|e| Error::Format(format!("not a safetensors model file: {e}")))?;
        let mut given = BTreeMap::new();
        for name in st.names() {
            // A training checkpoint is a model file plus Adam's moments: those are skipped here.
            if name.starts_with("adam.") {
                continue;
            }
            let t = st
                .tensor(name)
                .map_err(|e| Error::Format(format!("tensor {name}: {e}")))?;
            let data: Vec<f32> = match t.dtype() {
                Dtype::F32 => t
                    .data()
                    .chunks_exact(4)
                    .map(|c| f32::from_le_bytes(c.try_into().unwrap()))
                    .collect(),
                Dtype::F16 => t
                    .data()
                    .chunks_exact(2)
                    .map(|c| half::f16::from_le_bytes([c[0], c[1]]).to_f32())
                    .collect(),
                d => {
                    return Err(Error::Unsupported(format!(
                        "tensor '{name}' has dtype {d:?} (F32 or F16 are)"
                    )))
                }
            };
            given.insert(name.to_string(), (t.shape().to_vec(), data));
        }
        Self::from_tensors(config, given)
    }

    /// Reads a model file.
    pub fn load(path: &Path) -> Result<Self> {
        let bytes = crate::io::read_file(path)?;
        Self::from_safetensors(&bytes).map_err(|e| match e {
            Error::Format(m) => Error::Format(format!("{}: {m}", path.display())),
            Error::Invalid(m) => Error::Invalid(format!("{}: {m}", path.display())),
            other => other,
        })
    }

    /// Writes a model file atomically.
    pub fn save(&self, path: &Path, precision: Precision) -> Result<()> {
        crate::io::write_atomic(path, &self.to_safetensors(precision)?)
    }
}

/// The default model shipped in the binary (`assets/models/fcl-small.safetensors`, f16; how it
/// was trained is in docs/training.md).
pub const BUILTIN: &[u8] = include_bytes!("../assets/models/fcl-small.safetensors");

impl Model {
    /// The built-in default model.
    pub fn builtin() -> Self {
        Self::from_safetensors(BUILTIN).expect("the built-in model is valid (tested)")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn builtin_model_loads() {
        let m = Model::builtin();
        assert_eq!(m.config.name, "small");
        assert!(BUILTIN.len() < 5 << 20, "shipped model under 5 MB");
    }

    #[test]
    fn spec_flop_counts() {
        let p = Config::paper().flops_per_patch(70) / 1e6;
        let s = Config::small().flops_per_patch(70) / 1e6;
        assert!((p - 253.5).abs() < 0.5, "paper {p}");
        assert!((s - 16.1).abs() < 0.1, "small {s}");
    }

    #[test]
    fn safetensors_round_trip_f32_exact_and_f16_rounded() {
        let m = Model::init(Config::tiny(), 3).unwrap();
        let back = Model::from_safetensors(&m.to_safetensors(Precision::F32).unwrap()).unwrap();
        assert_eq!(back, m);
        let h = Model::from_safetensors(&m.to_safetensors(Precision::F16).unwrap()).unwrap();
        assert_eq!(h.config, m.config);
        for (name, a) in m.tensors() {
            for (x, y) in a.iter().zip(h.get(name)) {
                // Half precision: 11 significant bits → relative error ≤ 2^-11 (normal range).
                assert!(
                    (x - y).abs() <= x.abs() * 4.9e-4 + 6.0e-8,
                    "{name}: {x} vs {y}"
                );
            }
        }
    }

    #[test]
    fn missing_or_misshaped_tensors_are_named() {
        let m = Model::init(Config::tiny(), 1).unwrap();
        let mut t: BTreeMap<String, (Vec<usize>, Vec<f32>)> = m
            .tensors()
            .iter()
            .map(|(n, d)| {
                (
                    n.clone(),
                    (
                        m.config
                            .tensor_specs()
                            .into_iter()
                            .find(|s| &s.0 == n)
                            .unwrap()
                            .1,
                        d.clone(),
                    ),
                )
            })
            .collect();
        let mut missing = t.clone();
        missing.remove("mg.fc1.w");
        let e = Model::from_tensors(m.config.clone(), missing)
            .unwrap_err()
            .to_string();
        assert!(e.contains("mg.fc1.w"), "{e}");
        t.get_mut("mn.gc0.w_nb").unwrap().0 = vec![3, 3];
        let e = Model::from_tensors(m.config.clone(), t)
            .unwrap_err()
            .to_string();
        assert!(e.contains("mn.gc0.w_nb"), "{e}");
    }

    #[test]
    fn init_is_seeded_and_he_scaled() {
        let a = Model::init(Config::small(), 7).unwrap();
        assert_eq!(a, Model::init(Config::small(), 7).unwrap());
        assert_ne!(a, Model::init(Config::small(), 8).unwrap());
        let w = a.get("mn.mlp0.w");
        let fan_in = Config::small()
            .tensor_specs()
            .into_iter()
            .find(|s| s.0 == "mn.mlp0.w")
            .unwrap()
            .1[1];
        let std = (w.iter().map(|x| x * x).sum::<f32>() / w.len() as f32).sqrt();
        // A normal truncated at ±2σ has std ≈ 0.88σ.
        let sigma = (2.0 / fan_in as f32).sqrt();
        assert!((std / sigma - 0.88).abs() < 0.03, "{std} vs {sigma}");
        assert!(w.iter().all(|x| x.abs() <= 2.0 * sigma + 1e-6));
    }
}
