//! A model: a [`Config`] and its weights, safetensors files in f32 or f16, seeded
//! initialisation and the built-in default model.

use super::arch::Module;
use super::config::Config;
use crate::rng::Rng;
use crate::{Error, Result};
use std::collections::BTreeMap;
use std::path::Path;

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

    /// This model with the layers of `module` taken from `base`, which must have the same
    /// tensors (names and shapes). Taking M_n also takes `base`'s noise calibration: the
    /// noise estimate is then `base`'s, and so is the scale `--passes auto` and
    /// `--relax auto` read it on. What that is for: a fine-tune that keeps the built-in
    /// model's noise estimator keeps the scale those rules were tuned on.
    pub fn graft(&self, base: &Model, module: Module) -> Result<Self> {
        if self.config.tensor_specs() != base.config.tensor_specs() {
            return Err(Error::Invalid(format!(
                "the two models differ in size ('{}' and '{}'): a sub-network can only come \
                 from a model of the same size",
                self.config.name, base.config.name
            )));
        }
        let mut out = self.clone();
        for (name, data) in &base.tensors {
            if Module::of_name(name) == Some(module) {
                out.tensors.insert(name.clone(), data.clone());
            }
        }
        if module == Module::Mn {
            out.config.noise_calibration = base.config.noise_calibration;
        }
        Ok(out)
    }
}

/// The default model shipped in the binary (`assets/models/fcl-small.safetensors`, f16; how it
/// was trained is in docs/training.md).
pub const BUILTIN: &[u8] = include_bytes!("../../assets/models/fcl-small.safetensors");

/// The built-in model for meshes made largely of long thin triangles
/// (`assets/models/fcl-small-slivers.safetensors`, f16): the same size as [`BUILTIN`],
/// trained on 169 shapes among which such CAD exports, with [`BUILTIN`]'s noise estimator kept
/// so the auto rules read it alike (docs/training.md). It wrecks those parts far less than
/// [`BUILTIN`] and is worse on ordinary meshes, so a mesh gets it only when
/// [`wants_slivers_model`](super::wants_slivers_model) says so.
pub const BUILTIN_SLIVERS: &[u8] =
    include_bytes!("../../assets/models/fcl-small-slivers.safetensors");

impl Model {
    /// The built-in default model.
    pub fn builtin() -> Self {
        Self::from_safetensors(BUILTIN).expect("the built-in model is valid (tested)")
    }

    /// The built-in model for meshes made largely of long thin triangles
    /// ([`BUILTIN_SLIVERS`]).
    pub fn builtin_slivers() -> Self {
        Self::from_safetensors(BUILTIN_SLIVERS).expect("the built-in model is valid (tested)")
    }

    /// The built-in model `mesh` gets when none is named: [`Model::builtin_slivers`] when
    /// [`wants_slivers_model`](super::wants_slivers_model), else [`Model::builtin`].
    pub fn builtin_for(mesh: &crate::Mesh) -> Self {
        if super::wants_slivers_model(mesh) {
            Self::builtin_slivers()
        } else {
            Self::builtin()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::net::NoiseCalibration;

    #[test]
    fn builtin_model_loads() {
        let m = Model::builtin();
        assert_eq!(m.config.name, "small");
        assert!(BUILTIN.len() < 5 << 20, "shipped model under 5 MB");
    }

    #[test]
    fn the_slivers_model_keeps_the_builtin_noise_estimator() {
        // The auto rules read its noise as they read the default model's: the same M_n
        // weights, no calibration; the rest differs.
        let (a, b) = (Model::builtin(), Model::builtin_slivers());
        assert_eq!(b.config, a.config);
        assert_eq!(b.config.noise_calibration, None);
        let (ta, tb) = (a.tensors(), b.tensors());
        assert_eq!(ta.len(), tb.len());
        let (mut same_mn, mut other_differ) = (0, false);
        for ((na, xa), (nb, xb)) in ta.iter().zip(tb.iter()) {
            assert_eq!(na, nb);
            if na.starts_with("mn.") {
                assert_eq!(xa, xb, "{na}");
                same_mn += 1;
            } else if xa != xb {
                other_differ = true;
            }
        }
        assert!(same_mn > 0 && other_differ);
    }

    #[test]
    fn a_mesh_of_long_thin_triangles_gets_the_slivers_model() {
        let fine = crate::procedural::sphere(2);
        assert!(!crate::net::wants_slivers_model(&fine));
        assert_eq!(
            Model::builtin_for(&fine).tensors(),
            Model::builtin().tensors()
        );
        // A box stretched 60 times along x: its four long sides are slivers.
        let mut thin = crate::procedural::cube(6);
        for p in &mut thin.positions {
            p.x *= 60.0;
        }
        assert!(
            crate::net::wants_slivers_model(&thin),
            "{}",
            thin.sliver_share()
        );
        assert_eq!(
            Model::builtin_for(&thin).tensors(),
            Model::builtin_slivers().tensors()
        );
    }

    #[test]
    fn a_noise_calibration_travels_with_the_model_and_maps_the_rules_noise() {
        // The built-in model has none: its estimate is the rules' scale.
        assert_eq!(Model::builtin().config.noise_calibration, None);
        assert_eq!(Model::builtin().config.rule_noise_deg(57.5), 57.5);
        let mut m = Model::init(Config::tiny(), 3).unwrap();
        let plain = m.to_safetensors(Precision::F32).unwrap();
        m.config.noise_calibration = Some(NoiseCalibration {
            scale: 1.25,
            offset: -4.0,
        });
        let bytes = m.to_safetensors(Precision::F32).unwrap();
        assert_ne!(bytes, plain);
        let back = Model::from_safetensors(&bytes).unwrap();
        assert_eq!(back.config.noise_calibration, m.config.noise_calibration);
        assert_eq!(back.config.rule_noise_deg(40.0), 46.0);
        // Files without one (every model written before it existed) read as before.
        let old = Model::from_safetensors(&plain).unwrap();
        assert_eq!(old.config.noise_calibration, None);
        for bad in [0.0, -1.0, f64::NAN] {
            m.config.noise_calibration = Some(NoiseCalibration {
                scale: bad,
                offset: 0.0,
            });
            assert!(m.config.validate().is_err(), "scale {bad}");
        }
    }

    #[test]
    fn a_graft_takes_one_sub_network_and_its_calibration() {
        let mut base = Model::init(Config::tiny(), 1).unwrap();
        base.config.noise_calibration = Some(NoiseCalibration {
            scale: 0.5,
            offset: 2.0,
        });
        let mut tuned = Model::init(Config::tiny(), 2).unwrap();
        tuned.config.noise_calibration = Some(NoiseCalibration {
            scale: 2.0,
            offset: -1.0,
        });
        let g = tuned.graft(&base, Module::Mn).unwrap();
        let mut taken = 0;
        for (name, data) in g.tensors() {
            let from = if Module::of_name(name) == Some(Module::Mn) {
                taken += 1;
                &base
            } else {
                &tuned
            };
            assert_eq!(data, from.get(name), "{name}");
        }
        assert!(taken > 0);
        assert_eq!(g.config.noise_calibration, base.config.noise_calibration);
        // Another sub-network keeps the tuned model's calibration (its M_n stays).
        let c = tuned.graft(&base, Module::Mg).unwrap();
        assert_eq!(c.config.noise_calibration, tuned.config.noise_calibration);
        assert_eq!(c.get("mn.gc0.b"), tuned.get("mn.gc0.b"));
        assert_ne!(c.get("mg.gc0.w_self"), tuned.get("mg.gc0.w_self"));
        // Models of another size are refused, not mixed.
        let small = Model::init(Config::small(), 1).unwrap();
        assert!(matches!(
            tuned.graft(&small, Module::Mn),
            Err(Error::Invalid(_))
        ));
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
