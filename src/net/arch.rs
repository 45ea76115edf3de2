//! The network's architecture (spec §3) as data: every layer with its name, widths,
//! activation and where its input comes from, derived once from a [`Config`]. The CPU forward
//! and backward, the GPU inference and the GPU trainer all walk this description; tensor names
//! are made here and nowhere else.

use super::config::{Config, CATEGORIES, GEO_IN, MN_IN};
use super::stage::Stage;
use std::fmt;

/// The three sub-networks of spec §3 (in files by their tensor-name prefixes).
#[derive(
    Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "lowercase")]
pub enum Module {
    /// M_n: noise-aware weights W^n per face.
    Mn,
    /// The classifier: category feature q and logits per patch.
    Cls,
    /// M_g: geometry-aware weights W^g from feature similarity.
    Mg,
}

/// Nominal FLOPs of `l` on a patch with `valid` faces (see [`Architecture::flops_per_patch`]).
fn layer_flops(l: &AnyLayer, valid: usize) -> f64 {
    let (input, out) = l.dims();
    let rows = if l.per_patch() { 1 } else { valid };
    let products = l.id().weight_params().len();
    2.0 * (rows * products * input * out) as f64
}

impl Module {
    /// Every sub-network, in the order the stages train them.
    pub const ALL: [Module; 3] = [Module::Mn, Module::Cls, Module::Mg];

    /// The prefix of the module's tensor names.
    pub fn prefix(self) -> &'static str {
        match self {
            Module::Mn => "mn",
            Module::Cls => "cls",
            Module::Mg => "mg",
        }
    }

    /// The module a tensor or layer name belongs to.
    pub fn of_name(name: &str) -> Option<Self> {
        Module::ALL.into_iter().find(|m| {
            name.strip_prefix(m.prefix())
                .is_some_and(|r| r.starts_with('.'))
        })
    }
}

/// What kind of layer, which fixes its tensors and its name's middle part.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum LayerKind {
    /// GraphConv: `w_self`, `w_nb`, `b`.
    GraphConv,
    /// A per-row (per-face) Linear layer: `w`, `b`.
    Mlp,
    /// A per-patch Linear layer: `w`, `b`.
    Fc,
}

/// One tensor of a layer.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Param {
    /// A Linear layer's weights `[out, in]`.
    W,
    /// A GraphConv's self weights `[out, in]`.
    WSelf,
    /// A GraphConv's neighbour weights `[out, in]`.
    WNb,
    /// The bias `[out]`.
    B,
}

impl Param {
    fn suffix(self) -> &'static str {
        match self {
            Param::W => "w",
            Param::WSelf => "w_self",
            Param::WNb => "w_nb",
            Param::B => "b",
        }
    }
}

/// The name of tensor `p` of the layer named `layer` (`mn.gc0` → `mn.gc0.w_self`): the one
/// place tensor names are composed, for code that holds a layer by name.
pub fn tensor_of(layer: &str, p: Param) -> String {
    format!("{layer}.{}", p.suffix())
}

/// A layer's identity: module, kind and index within the module's list of that kind.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct LayerId {
    /// Its module.
    pub module: Module,
    /// Its kind.
    pub kind: LayerKind,
    /// Position in the module's list of layers of this kind.
    pub index: usize,
}

impl fmt::Display for LayerId {
    fn fmt(&self, f: &mut fmt::Formatter) -> fmt::Result {
        let kind = match self.kind {
            LayerKind::GraphConv => "gc",
            LayerKind::Mlp => "mlp",
            LayerKind::Fc => "fc",
        };
        write!(f, "{}.{kind}{}", self.module.prefix(), self.index)
    }
}

impl LayerId {
    /// The layer's name (`mn.gc0`, `cls.fc1`, ...).
    pub fn name(&self) -> String {
        self.to_string()
    }

    /// The name of one of its tensors (`mn.gc0.w_self`, ...).
    pub fn tensor(&self, p: Param) -> String {
        tensor_of(&self.name(), p)
    }

    /// Its weight tensors: `[w_self, w_nb]` for a GraphConv, `[w]` otherwise.
    pub fn weight_params(&self) -> &'static [Param] {
        match self.kind {
            LayerKind::GraphConv => &[Param::WSelf, Param::WNb],
            _ => &[Param::W],
        }
    }
}

/// Activation after a layer (codes shared with `gemm.wgsl`, see [`Act::code`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Act {
    /// None.
    Linear = 0,
    /// Leaky ReLU with the model's slope.
    LRelu = 1,
    /// Logistic sigmoid.
    Sigmoid = 2,
}

impl Act {
    /// The code the WGSL kernels switch on (`ACT_*` in the generated prelude).
    pub const fn code(self) -> u32 {
        self as u32
    }

    /// Applies the activation to one value.
    pub fn apply(self, x: f32, slope: f32) -> f32 {
        match self {
            Act::Linear => x,
            Act::LRelu => {
                if x < 0.0 {
                    x * slope
                } else {
                    x
                }
            }
            Act::Sigmoid => 1.0 / (1.0 + (-x).exp()),
        }
    }
}

/// A Linear layer: `act(x Wᵀ + b)`, `W` of shape `[out, input]`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Dense {
    /// Its identity and tensor names.
    pub id: LayerId,
    /// Input width.
    pub input: usize,
    /// Output width.
    pub out: usize,
    /// Activation.
    pub act: Act,
}

/// A GraphConv layer (always followed by Leaky ReLU).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct GraphConv {
    /// Its identity and tensor names.
    pub id: LayerId,
    /// Input width.
    pub input: usize,
    /// Output width.
    pub out: usize,
}

/// A module's three GraphConvs on the patch features and the face-wise concatenation
/// F = [h1, h2, h3].
#[derive(Clone, Debug, PartialEq)]
pub struct GcStack {
    /// The module.
    pub module: Module,
    /// How many of the patch features (`n^p, c^p, a^M/π`) it reads.
    pub features: usize,
    /// The three layers.
    pub layers: [GraphConv; 3],
}

impl GcStack {
    fn new(module: Module, features: usize, widths: &[usize; 3]) -> Self {
        let mut input = features;
        let layers = std::array::from_fn(|i| {
            let l = GraphConv {
                id: LayerId {
                    module,
                    kind: LayerKind::GraphConv,
                    index: i,
                },
                input,
                out: widths[i],
            };
            input = widths[i];
            l
        });
        Self {
            module,
            features,
            layers,
        }
    }

    /// The output widths `[h1, h2, h3]`.
    pub fn widths(&self) -> [usize; 3] {
        self.layers.map(|l| l.out)
    }

    /// Width of F.
    pub fn face_width(&self) -> usize {
        self.layers.iter().map(|l| l.out).sum()
    }

    /// Column offsets of h1, h2, h3 within F.
    pub fn offsets(&self) -> [usize; 3] {
        let w = self.widths();
        [0, w[0], w[0] + w[1]]
    }

    /// Width of h3 (what pooling reads).
    pub fn last_width(&self) -> usize {
        self.layers[2].out
    }
}

/// A chain of Linear layers, each reading the previous one's output.
///
/// A per-row chain's first layer reads `[F_j, z_p]`: F from the module's GraphConvs per row,
/// z one vector per patch ([`Self::split`] is F's width); a per-patch chain reads one vector
/// per patch.
#[derive(Clone, Debug, PartialEq)]
pub struct Chain {
    /// Width of the per-row part of the first layer's input (0 for a per-patch chain).
    pub split: usize,
    /// The layers in order.
    pub layers: Vec<Dense>,
}

impl Chain {
    fn new(
        module: Module,
        kind: LayerKind,
        split: usize,
        input: usize,
        hidden: &[usize],
        last: Option<(usize, Act)>,
    ) -> Self {
        let mut widths: Vec<(usize, Act)> = hidden.iter().map(|&w| (w, Act::LRelu)).collect();
        widths.extend(last);
        let mut k = input;
        let layers = widths
            .into_iter()
            .enumerate()
            .map(|(index, (out, act))| {
                let d = Dense {
                    id: LayerId {
                        module,
                        kind,
                        index,
                    },
                    input: k,
                    out,
                    act,
                };
                k = out;
                d
            })
            .collect();
        Self { split, layers }
    }

    /// Input width of the first layer.
    pub fn input(&self) -> usize {
        self.layers[0].input
    }

    /// Output width of the last layer.
    pub fn out(&self) -> usize {
        self.layers.last().expect("a chain has layers").out
    }

    /// Width of the per-patch part z of the first layer's input (per-row chains).
    pub fn z_width(&self) -> usize {
        self.input() - self.split
    }
}

/// The whole network of spec §3.
#[derive(Clone, Debug, PartialEq)]
pub struct Architecture {
    /// Patch slots N.
    pub n: usize,
    /// Leaky-ReLU slope.
    pub slope: f32,
    /// M_n's GraphConvs (on all [`MN_IN`] features).
    pub mn_gc: GcStack,
    /// M_n's per-row MLP on `[F, max-pool h3, mean-pool h3]`, ending in a sigmoid to W^n.
    pub mn_mlp: Chain,
    /// The classifier's GraphConvs (on the [`GEO_IN`] geometric features).
    pub cls_gc: GcStack,
    /// The classifier's per-patch FCs on `[max-pool h3, mean-pool h3]`: hidden layers, the
    /// last hidden one the category feature q, then linear logits.
    pub cls_fc: Chain,
    /// M_g's GraphConvs.
    pub mg_gc: GcStack,
    /// M_g's per-row MLP on `[F, q]`, all Leaky ReLU; its output is G (width d_G).
    pub mg_mlp: Chain,
    /// The similarity FCs on σ (width N), ending in a sigmoid to W^g.
    pub sim_fc: Chain,
}

/// A layer of either kind, as [`Architecture::layers`] lists them.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum AnyLayer {
    /// A GraphConv.
    Graph(GraphConv),
    /// A Linear layer.
    Dense(Dense),
}

impl AnyLayer {
    /// Its identity.
    pub fn id(&self) -> LayerId {
        match self {
            AnyLayer::Graph(g) => g.id,
            AnyLayer::Dense(d) => d.id,
        }
    }

    /// (input width, output width).
    pub fn dims(&self) -> (usize, usize) {
        match self {
            AnyLayer::Graph(g) => (g.input, g.out),
            AnyLayer::Dense(d) => (d.input, d.out),
        }
    }

    /// Whether it runs once per patch rather than once per row.
    pub fn per_patch(&self) -> bool {
        self.id().kind == LayerKind::Fc
    }
}

impl Architecture {
    /// The architecture `c` describes.
    pub fn new(c: &Config) -> Self {
        let mn_gc = GcStack::new(Module::Mn, MN_IN, &c.mn_gc);
        let cls_gc = GcStack::new(Module::Cls, GEO_IN, &c.cls_gc);
        let mg_gc = GcStack::new(Module::Mg, GEO_IN, &c.mg_gc);
        let (mn_f, mn_pool) = (mn_gc.face_width(), 2 * mn_gc.last_width());
        let mn_mlp = Chain::new(
            Module::Mn,
            LayerKind::Mlp,
            mn_f,
            mn_f + mn_pool,
            &c.mn_mlp,
            Some((1, Act::Sigmoid)),
        );
        let cls_fc = Chain::new(
            Module::Cls,
            LayerKind::Fc,
            0,
            2 * cls_gc.last_width(),
            &c.cls_fc,
            Some((CATEGORIES, Act::Linear)),
        );
        let q = *c.cls_fc.last().expect("validated: cls_fc is not empty");
        let mg_f = mg_gc.face_width();
        let mg_mlp = Chain::new(Module::Mg, LayerKind::Mlp, mg_f, mg_f + q, &c.mg_mlp, None);
        let sim_fc = Chain::new(
            Module::Mg,
            LayerKind::Fc,
            0,
            c.n,
            &c.sim_fc,
            Some((c.n, Act::Sigmoid)),
        );
        Self {
            n: c.n,
            slope: c.slope,
            mn_gc,
            mn_mlp,
            cls_gc,
            cls_fc,
            mg_gc,
            mg_mlp,
            sim_fc,
        }
    }

    /// The three GraphConv stacks.
    pub fn gc_stacks(&self) -> [&GcStack; 3] {
        [&self.mn_gc, &self.cls_gc, &self.mg_gc]
    }

    /// Every layer, in tensor order (module by module: GraphConvs, then its chains).
    pub fn layers(&self) -> Vec<AnyLayer> {
        let gc = |s: &GcStack| {
            s.layers
                .iter()
                .map(|&g| AnyLayer::Graph(g))
                .collect::<Vec<_>>()
        };
        let dense = |c: &Chain| {
            c.layers
                .iter()
                .map(|&d| AnyLayer::Dense(d))
                .collect::<Vec<_>>()
        };
        [
            gc(&self.mn_gc),
            dense(&self.mn_mlp),
            gc(&self.cls_gc),
            dense(&self.cls_fc),
            gc(&self.mg_gc),
            dense(&self.mg_mlp),
            dense(&self.sim_fc),
        ]
        .concat()
    }

    /// Every tensor: (name, shape), in a fixed order.
    pub fn tensors(&self) -> Vec<(String, Vec<usize>)> {
        let mut v = Vec::new();
        for l in self.layers() {
            let id = l.id();
            let (input, out) = l.dims();
            for &p in id.weight_params() {
                v.push((id.tensor(p), vec![out, input]));
            }
            v.push((id.tensor(Param::B), vec![out]));
        }
        v
    }

    /// Nominal FLOPs per patch with `valid` faces (spec §8): 2 × Σ rows × in × out, GraphConv
    /// counting both products; per-patch layers count one row.
    pub fn flops_per_patch(&self, valid: usize) -> f64 {
        self.layers().iter().map(|l| layer_flops(l, valid)).sum()
    }

    /// Nominal FLOPs of one training sample of `stage` with `valid` faces: the forward of
    /// every module the stage runs, and twice that again (the two backward products) for
    /// the modules it trains. What an epoch of one stage costs against another's.
    pub fn training_flops_per_patch(&self, stage: Stage, valid: usize) -> f64 {
        self.layers()
            .iter()
            .map(|l| {
                let m = l.id().module;
                let passes = match (stage.runs(m), stage.trains(m)) {
                    (false, _) => 0.0,
                    (true, false) => 1.0,
                    (true, true) => 3.0,
                };
                passes * layer_flops(l, valid)
            })
            .sum()
    }

    /// Width of the category feature q (the classifier's last hidden layer).
    pub fn q_width(&self) -> usize {
        self.cls_fc.layers[self.cls_fc.layers.len() - 2].out
    }

    /// Width of G, the similarity's divisor d_G.
    pub fn d_g(&self) -> usize {
        self.mg_mlp.out()
    }

    /// The widest matrix the per-row layers hold, in floats per row: a module's F = [h1, h2,
    /// h3] or a row chain's layer output, whichever is wider.
    pub fn widest_row(&self) -> usize {
        let f = self.gc_stacks().map(|s| s.face_width());
        let chains = [&self.mn_mlp, &self.mg_mlp];
        let outs = chains.iter().flat_map(|c| c.layers.iter().map(|l| l.out));
        f.into_iter().chain(outs).max().expect("three stacks")
    }

    /// The widest GraphConv output.
    pub fn widest_gc(&self) -> usize {
        self.gc_stacks()
            .iter()
            .flat_map(|s| s.widths())
            .max()
            .expect("three stacks")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_and_modules_round_trip() {
        let a = Architecture::new(&Config::small());
        for (name, _) in a.tensors() {
            let m = Module::of_name(&name).expect("every tensor has a module");
            assert!(name.starts_with(m.prefix()));
        }
        assert_eq!(a.mn_mlp.layers[0].id.tensor(Param::W), "mn.mlp0.w");
        assert_eq!(a.sim_fc.layers[2].id.name(), "mg.fc2");
        assert_eq!(Module::of_name("mnx.gc0"), None);
    }

    #[test]
    fn adding_a_hidden_width_adds_one_layer_everywhere() {
        let mut c = Config::tiny();
        let before = Architecture::new(&c);
        c.mn_mlp.push(12);
        let after = Architecture::new(&c);
        assert_eq!(after.mn_mlp.layers.len(), before.mn_mlp.layers.len() + 1);
        assert_eq!(after.tensors().len(), before.tensors().len() + 2);
        let last = after.mn_mlp.layers.last().unwrap();
        assert_eq!((last.input, last.out, last.act), (12, 1, Act::Sigmoid));
    }
}
