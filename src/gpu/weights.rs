//! The model's weights in the GPU layout: every layer packed once from the model's tensors,
//! walked from `net::Architecture`.

use super::ops::pad4;
use super::storage;
use crate::net::arch::tensor_of;
use crate::net::{Config, LayerKind, Model, Param, Precision};
use crate::{Error, Result};
use std::collections::HashMap;

/// The model's weights on the GPU: GraphConv layers as `[W_self; W_nb]` (`[2·out, k]`, bias
/// zero on the W_nb half), inputs padded to a multiple of 4 with zero columns.
pub struct GpuWeights {
    layers: HashMap<String, (wgpu::Buffer, wgpu::Buffer, usize)>,
}

impl GpuWeights {
    /// Checks that the GPU kernels can run `config` (vec4 layout needs widths that are
    /// multiples of 4; packed adjacency needs N ≤ 255).
    pub fn check(config: &Config) -> Result<()> {
        let widths = config
            .mn_gc
            .iter()
            .chain(&config.cls_gc)
            .chain(&config.mg_gc)
            .chain(&config.mn_mlp)
            .chain(&config.cls_fc)
            .chain(&config.mg_mlp)
            .chain(&config.sim_fc);
        if widths.clone().any(|w| !w.is_multiple_of(4)) || !config.n.is_multiple_of(4) {
            return Err(Error::Unsupported(
                "the GPU backend needs every width and N to be multiples of 4 (use --backend cpu)"
                    .into(),
            ));
        }
        if config.n > 255 {
            return Err(Error::Unsupported(
                "the GPU backend packs in-patch adjacency in bytes: N must be ≤ 255".into(),
            ));
        }
        Ok(())
    }

    /// Uploads `model`, its numbers stored in `precision` (the kernels' `act` type).
    pub fn new(device: &wgpu::Device, model: &Model, precision: Precision) -> Result<Self> {
        Self::check(&model.config)?;
        let upload = |name: &str, v: &[f32]| match precision {
            Precision::F32 => storage(device, name, v),
            Precision::F16 => {
                // Whole vec4<f16>s (8 bytes), as the GEMM reads them.
                let mut h: Vec<half::f16> = v.iter().map(|&x| half::f16::from_f32(x)).collect();
                h.resize(h.len().div_ceil(4) * 4, half::f16::ZERO);
                storage(device, name, &h)
            }
        };
        let mut layers = HashMap::new();
        for l in PackedLayer::all(&model.config) {
            let (w, b) = l.pack(model.tensors());
            layers.insert(
                l.name.clone(),
                (upload(&l.name, &w), upload(&l.name, &b), l.kp),
            );
        }
        Ok(Self { layers })
    }

    pub(crate) fn get(&self, layer: &str) -> (&wgpu::Buffer, &wgpu::Buffer, usize) {
        let (w, b, k) = &self.layers[layer];
        (w, b, *k)
    }
}

/// One layer in the GPU layout: weights `[out, kp]` with the input padded to a multiple of 4
/// by zero columns; a GraphConv stacks `[W_self; W_nb]` into `[2·out, kp]` with bias `[b; 0]`.
#[derive(Clone, Debug)]
pub struct PackedLayer {
    /// Layer name (`mn.gc0`, `cls.fc1`, ...).
    pub name: String,
    /// Input width of the model tensor.
    pub k: usize,
    /// Padded input width.
    pub kp: usize,
    /// Outputs (per half, for a GraphConv).
    pub out: usize,
    /// Whether it is a GraphConv (stacked halves).
    pub graph: bool,
}

impl PackedLayer {
    /// Every layer of `config`, in tensor order (walking `net::Architecture`).
    pub fn all(config: &Config) -> Vec<Self> {
        config
            .arch()
            .layers()
            .iter()
            .map(|l| {
                let (k, out) = l.dims();
                Self {
                    name: l.id().name(),
                    k,
                    kp: pad4(k),
                    out,
                    graph: l.id().kind == LayerKind::GraphConv,
                }
            })
            .collect()
    }

    /// Rows of the packed weight matrix (and length of the packed bias).
    pub fn rows(&self) -> usize {
        if self.graph {
            2 * self.out
        } else {
            self.out
        }
    }

    /// The weight tensors of this layer in the model's naming.
    pub fn weight_names(&self) -> Vec<String> {
        let params: &[Param] = if self.graph {
            &[Param::WSelf, Param::WNb]
        } else {
            &[Param::W]
        };
        params.iter().map(|&p| tensor_of(&self.name, p)).collect()
    }

    /// Packs this layer's tensors (weights, or any tensor-shaped state such as Adam moments).
    pub fn pack(&self, t: &std::collections::BTreeMap<String, Vec<f32>>) -> (Vec<f32>, Vec<f32>) {
        let (out, k, kp) = (self.out, self.k, self.kp);
        let mut w = vec![0.0f32; self.rows() * kp];
        for (h, name) in self.weight_names().iter().enumerate() {
            let src = &t[name];
            for o in 0..out {
                let r = h * out + o;
                w[r * kp..r * kp + k].copy_from_slice(&src[o * k..(o + 1) * k]);
            }
        }
        let mut b = t[&tensor_of(&self.name, Param::B)].clone();
        b.resize(self.rows(), 0.0);
        (w, b)
    }

    /// The inverse of [`Self::pack`]: writes this layer's tensors into `t`.
    pub fn unpack(
        &self,
        w: &[f32],
        b: &[f32],
        t: &mut std::collections::BTreeMap<String, Vec<f32>>,
    ) {
        let (out, k, kp) = (self.out, self.k, self.kp);
        for (h, name) in self.weight_names().iter().enumerate() {
            let mut v = vec![0.0f32; out * k];
            for o in 0..out {
                let r = h * out + o;
                v[o * k..(o + 1) * k].copy_from_slice(&w[r * kp..r * kp + k]);
            }
            t.insert(name.clone(), v);
        }
        t.insert(tensor_of(&self.name, Param::B), b[..out].to_vec());
    }
}
