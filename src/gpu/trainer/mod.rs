//! One training step on the GPU: the training forward of spec §3 (keeping what the backward
//! needs), the losses of spec §6, the hand-derived backward and Adam, all recorded into one
//! command buffer per step from the kernels of `gpu::backward` and `gpu::network`. The CPU
//! reference is `cpu::training::losses_and_grads` plus `train::adam::AdamState::update`.
//!
//! Parameters, gradients and Adam moments live on the GPU in the packed layout of
//! [`PackedLayer`]; they are converted to the model's tensors only to save a checkpoint.
//!
//! The first per-row MLP layer on `[F_j, z_patch]` runs as one GEMM over an explicit per-row
//! input `X = [F, broadcast z]` (F is written straight into X by the GraphConvs), so its backward
//! is a plain Linear backward followed by per-patch sums of the z columns. That costs `rows ×
//! z_width` more multiply-adds than the inference form but computes the same function.

use super::grad_ops::{adam, LinearBackwardScratch};
use super::kernels::{params4, Kernel, Kernels, Program, LOSS_EXTRA};
use super::layout::{pack_rows, reverse_adjacency};
use super::weights::{GpuWeights, PackedLayer};
use super::{read_back, read_back_many, scratch, GpuContext};
use crate::cpu::grad_ops::Grads;
use crate::net::{
    Architecture, Config, GcStack, Losses, Model, Stage, Targets, CATEGORIES, GEO_IN, MN_IN,
};
use crate::patch::{PatchBatch, FEAT};
use crate::train::adam::{AdamConfig, AdamState};
use crate::{Error, Result};
use std::collections::{BTreeMap, HashMap};
use std::sync::Arc;

mod step;
use step::Step;

/// A layer's parameters, gradients and Adam moments on the GPU (packed layout).
struct Layer {
    spec: PackedLayer,
    w: wgpu::Buffer,
    b: wgpu::Buffer,
    gw: wgpu::Buffer,
    gb: wgpu::Buffer,
    mw: wgpu::Buffer,
    vw: wgpu::Buffer,
    mb: wgpu::Buffer,
    vb: wgpu::Buffer,
}

/// The buffers of one module's GraphConv stack and per-row input X = [F, z].
struct Module {
    stack: GcStack,
    /// Row width of X (F plus the broadcast z).
    xw: usize,
    x: wgpu::Buffer,
    dx: wgpu::Buffer,
    pre: [wgpu::Buffer; 3],
    arg: [wgpu::Buffer; 3],
    /// Pooled `[B, 2·w3]` and its arg-max rows (M_n and the classifier).
    pool: wgpu::Buffer,
    parg: wgpu::Buffer,
    dpool: wgpu::Buffer,
    /// Outputs of the module's dense layers, in order.
    ys: Vec<wgpu::Buffer>,
}

impl Module {
    fn offsets(&self) -> [usize; 3] {
        self.stack.offsets()
    }
    fn fw(&self) -> usize {
        self.stack.face_width()
    }
    fn widths(&self) -> [usize; 3] {
        self.stack.widths()
    }
}

/// Row widths of the per-row inputs X of M_n (F and the pooled features), the classifier (F
/// only) and M_g (F and q).
fn x_widths(a: &Architecture) -> [usize; 3] {
    [a.mn_mlp.input(), a.cls_gc.face_width(), a.mg_mlp.input()]
}

/// Per-step buffers, sized for `cap_rows` rows and `cap_patches` patches.
struct Buffers {
    x8: wgpu::Buffer,
    x8g: wgpu::Buffer,
    row_patch: wgpu::Buffer,
    row_adj: wgpu::Buffer,
    row_off: wgpu::Buffer,
    rev_off: wgpu::Buffer,
    rev: wgpu::Buffer,
    row_targets: wgpu::Buffer,
    patch_targets: wgpu::Buffer,
    sn: wgpu::Buffer,
    tmp: wgpu::Buffer,
    mn: Module,
    cls: Module,
    mg: Module,
    logits: wgpu::Buffer,
    sim: wgpu::Buffer,
    wg: wgpu::Buffer,
    dwn: wgpu::Buffer,
    patch_out: wgpu::Buffer,
    /// Running [L_n, L_cls, L_normal, patches] since the last `take_losses`.
    loss_acc: wgpu::Buffer,
    dwg: wgpu::Buffer,
    dlogits: wgpu::Buffer,
    dq: wgpu::Buffer,
    dr: [wgpu::Buffer; 2],
    dp: [wgpu::Buffer; 2],
    lin: LinearBackwardScratch,
    dummy: wgpu::Buffer,
}

/// Trains a model on the GPU, one batch per [`GpuTrainer::step`].
pub struct GpuTrainer {
    ctx: GpuContext,
    kernels: Arc<Kernels>,
    cfg: Config,
    arch: Architecture,
    layers: BTreeMap<String, Layer>,
    bufs: Buffers,
    cap_rows: usize,
    cap_patches: usize,
    adam_cfg: AdamConfig,
    step: u64,
    /// Sub-networks no step changes ([`Self::freeze`]).
    frozen: Vec<crate::net::Module>,
    /// Built step programs by (stage, with Adam): later steps only rewrite their parameters.
    programs: HashMap<(Stage, bool), Program>,
    /// Steps whose losses sit in `loss_acc`, and their stage.
    pending: Option<(Stage, usize)>,
}

/// Which of a step's parts to record.
#[derive(Clone, Copy, PartialEq)]
enum Update {
    /// Forward, losses and gradients only.
    GradsOnly,
    /// And an Adam update at this learning rate.
    Adam(f32),
}

impl GpuTrainer {
    /// Uploads `model` and `adam` (moments and step count) onto `ctx`'s device, with buffers
    /// for batches of up to `batch` patches.
    pub fn new(
        ctx: GpuContext,
        model: &Model,
        adam: &AdamState,
        adam_cfg: AdamConfig,
        batch: usize,
    ) -> Result<Self> {
        let cfg = model.config.clone();
        GpuWeights::check(&cfg)?;
        if cfg.slope <= 0.0 {
            // The LReLU backward reads the sign of the output, equal to the pre-activation's
            // only for a positive slope.
            return Err(Error::Unsupported(
                "GPU training needs a positive leaky-ReLU slope".into(),
            ));
        }
        let cap_patches = batch.max(1);
        let cap_rows = cap_patches * cfg.n;
        let limits = ctx.device.limits();
        let limit = limits
            .max_storage_buffer_binding_size
            .min(limits.max_buffer_size);
        let per_batch = Self::largest_buffer_words(&cfg, 1) as u64 * 4;
        if per_batch * cap_patches as u64 > limit {
            return Err(Error::Unsupported(format!(
                "a batch of {cap_patches} '{}' patches needs {:.1} MiB in one buffer; {} allows {:.1} MiB: use --batch {} or less",
                cfg.name,
                (per_batch * cap_patches as u64) as f64 / 1048576.0,
                ctx.info.name,
                limit as f64 / 1048576.0,
                (limit / per_batch).max(1)
            )));
        }
        let d = &ctx.device;
        let (layers, bufs, arch) = allocate(d, &cfg, cap_rows, cap_patches);
        let kernels = Kernels::shared(d);
        let mut t = Self {
            ctx,
            kernels,
            cfg,
            arch,
            layers,
            bufs,
            cap_rows,
            cap_patches,
            adam_cfg,
            step: 0,
            frozen: Vec::new(),
            programs: HashMap::new(),
            pending: None,
        };
        t.load(model, adam)?;
        Ok(t)
    }

    /// Floats in the largest buffer a batch of `patches` patches needs (per-row inputs X of
    /// each module and the Linear backward's transposed scratch).
    pub fn largest_buffer_words(cfg: &Config, patches: usize) -> usize {
        let r = patches * cfg.n;
        let rp = r.div_ceil(4) * 4;
        let wide = x_widths(&cfg.arch())
            .into_iter()
            .chain([2 * cfg.widest_gc()])
            .chain(cfg.mn_mlp.iter().copied())
            .chain(cfg.mg_mlp.iter().copied())
            .max()
            .unwrap();
        (r * wide).max(rp * (wide.div_ceil(4) * 4))
    }

    /// Keeps the modules in `frozen` as they are in every later step (as
    /// `TrainConfig::freeze` does on the CPU); their gradients are still computed.
    pub fn freeze(&mut self, frozen: &[crate::net::Module]) {
        if self.frozen != frozen {
            self.frozen = frozen.to_vec();
            self.programs.clear();
        }
    }

    /// Adam steps taken (since the last [`Self::load`]ed state's count).
    pub fn steps(&self) -> u64 {
        self.step
    }

    /// The kernels it records with.
    pub fn kernels(&self) -> &Kernels {
        &self.kernels
    }

    /// The device this trainer runs on.
    pub fn context(&self) -> &GpuContext {
        &self.ctx
    }

    /// Replaces the weights and the Adam state on the GPU.
    pub fn load(&mut self, model: &Model, adam: &AdamState) -> Result<()> {
        if model.config != self.cfg {
            return Err(Error::Invalid(
                "GPU trainer: model config differs from the one it was built for".into(),
            ));
        }
        let q = &self.ctx.queue;
        for l in self.layers.values() {
            for (src, wb, bb) in [
                (model.tensors(), &l.w, &l.b),
                (&adam.m, &l.mw, &l.mb),
                (&adam.v, &l.vw, &l.vb),
            ] {
                let (w, b) = l.spec.pack(src);
                q.write_buffer(wb, 0, bytemuck::cast_slice(&w));
                q.write_buffer(bb, 0, bytemuck::cast_slice(&b));
            }
        }
        self.step = adam.step;
        Ok(())
    }

    /// Downloads the weights and the Adam state into `model` and `adam`.
    pub fn store(&self, model: &mut Model, adam: &mut AdamState) -> Result<()> {
        let mut t = BTreeMap::new();
        let mut m = BTreeMap::new();
        let mut v = BTreeMap::new();
        // Everything in one read-back: weights, then first and second moments, per layer.
        let mut wanted = Vec::new();
        for l in self.layers.values() {
            let (nw, nb) = (l.spec.rows() * l.spec.kp, l.spec.rows());
            for (wb, bb) in [(&l.w, &l.b), (&l.mw, &l.mb), (&l.vw, &l.vb)] {
                wanted.extend([(wb, nw), (bb, nb)]);
            }
        }
        let got: Vec<Vec<f32>> = read_back_many(&self.ctx.device, &self.ctx.queue, &wanted)?;
        let mut got = got.chunks_exact(2);
        for l in self.layers.values() {
            for dst in [&mut t, &mut m, &mut v] {
                let wb = got.next().expect("two buffers per tensor pair");
                l.spec.unpack(&wb[0], &wb[1], dst);
            }
        }
        for (k, val) in t {
            *model.get_mut(&k) = val;
        }
        adam.m = m;
        adam.v = v;
        adam.step = self.step;
        Ok(())
    }

    fn read(&self, b: &wgpu::Buffer, n: usize) -> Result<Vec<f32>> {
        read_back(&self.ctx.device, &self.ctx.queue, b, n)
    }

    /// One training step on a batch: losses, gradients and an Adam update at rate `lr`
    /// (the GPU port of `trainer::batch_grads` followed by `AdamState::update`).
    pub fn step(
        &mut self,
        batch: &PatchBatch,
        t: &Targets,
        stage: Stage,
        lr: f32,
    ) -> Result<Losses> {
        self.queue_step(batch, t, stage, lr)?;
        Ok(self.take_losses()?.map_or_else(Losses::default, |(l, _)| l))
    }

    /// [`Self::step`] without reading anything back: the step's losses are added to a
    /// running total on the GPU, which [`Self::take_losses`] reads (the training loop does so
    /// every few steps). Steps of another stage than the pending ones are refused until then.
    pub fn queue_step(
        &mut self,
        batch: &PatchBatch,
        t: &Targets,
        stage: Stage,
        lr: f32,
    ) -> Result<()> {
        self.run(batch, t, stage, Update::Adam(lr))
    }

    /// Mean losses per patch over the steps queued since the last call, and how many steps
    /// that was (`None` when there were none); one small read-back.
    pub fn take_losses(&mut self) -> Result<Option<(Losses, usize)>> {
        let Some((stage, steps)) = self.pending.take() else {
            return Ok(None);
        };
        let acc = self.read(&self.bufs.loss_acc, 4)?;
        let mut enc = self.ctx.device.create_command_encoder(&Default::default());
        enc.clear_buffer(&self.bufs.loss_acc, 0, None);
        self.ctx.queue.submit([enc.finish()]);
        if let Some(e) = self.ctx.take_error() {
            return Err(Error::Gpu(format!("training step: {e}")));
        }
        let patches = (acc[3] as f64).max(1.0);
        let mut l = Losses::default();
        // Report only what the stage computes, as the CPU does.
        if stage.runs_mn() {
            l.mn = acc[0] as f64 / patches;
        }
        if stage.runs_cls() {
            l.cls = acc[1] as f64 / patches;
        }
        if stage.runs_mg() {
            l.normal = acc[2] as f64 / patches;
        }
        let (a, c, e) = stage.loss_weights();
        l.total = a as f64 * l.mn + c as f64 * l.cls + e as f64 * l.normal;
        Ok(Some((l, steps)))
    }

    /// Losses and gradients of a batch without updating (for gradient checks): gradients of
    /// the modules `stage` does not train are zero, as on the CPU.
    pub fn gradients(
        &mut self,
        batch: &PatchBatch,
        t: &Targets,
        stage: Stage,
    ) -> Result<(Losses, Grads)> {
        self.take_losses()?;
        self.run(batch, t, stage, Update::GradsOnly)?;
        let losses = self.take_losses()?.map_or_else(Losses::default, |(l, _)| l);
        // Modules the stage does not run keep zero gradients, as on the CPU.
        let trained: Vec<&Layer> = self
            .layers
            .values()
            .filter(|l| stage.trains_name(&l.spec.name))
            .collect();
        let wanted: Vec<(&wgpu::Buffer, usize)> = trained
            .iter()
            .flat_map(|l| [(&l.gw, l.spec.rows() * l.spec.kp), (&l.gb, l.spec.rows())])
            .collect();
        let got: Vec<Vec<f32>> = read_back_many(&self.ctx.device, &self.ctx.queue, &wanted)?;
        let mut g = BTreeMap::new();
        for l in self.layers.values() {
            let (nw, nb) = (l.spec.rows() * l.spec.kp, l.spec.rows());
            l.spec.unpack(&vec![0.0; nw], &vec![0.0; nb], &mut g);
        }
        for (l, wb) in trained.iter().zip(got.chunks_exact(2)) {
            l.spec.unpack(&wb[0], &wb[1], &mut g);
        }
        Ok((losses, g))
    }

    fn upload(&self, batch: &PatchBatch, t: &Targets) -> Result<(usize, usize)> {
        let b = batch.len();
        let n = batch.n;
        if b > self.cap_patches || n != self.cfg.n {
            return Err(Error::Invalid(format!(
                "GPU trainer: batch of {b} patches of {n} (built for {} of {})",
                self.cap_patches, self.cfg.n
            )));
        }
        let (row_patch, _, row_adj, row_off) = pack_rows(batch);
        let rows = row_patch.len();
        debug_assert!(rows <= self.cap_rows);
        let (rev_off, rev) = reverse_adjacency(&row_patch, &row_adj, &row_off);
        let mut x8 = Vec::with_capacity(rows * 8);
        let mut x8g = Vec::with_capacity(rows * 8);
        let mut row_targets = Vec::with_capacity(rows * 4);
        for p in 0..b {
            for j in 0..batch.valid[p] as usize {
                let i = p * n + j;
                let f = &batch.feat[i * FEAT..i * FEAT + MN_IN];
                x8.extend_from_slice(f);
                x8.push(0.0);
                // The geometric modules read the first GEO_IN features; the padding columns
                // are zero so their weight gradients stay zero.
                x8g.extend_from_slice(&f[..GEO_IN]);
                x8g.extend_from_slice(&[0.0, 0.0]);
                let nv = t.normals[i];
                row_targets.extend_from_slice(&[t.wn[i], nv.x, nv.y, nv.z]);
            }
        }
        let patch_targets: Vec<f32> = (0..b)
            .flat_map(|p| {
                let c = t.clean[p];
                [c.x, c.y, c.z, t.labels[p] as f32]
            })
            .collect();
        let bf = &self.bufs;
        let q = &self.ctx.queue;
        let wr = |buf: &wgpu::Buffer, bytes: &[u8]| {
            if !bytes.is_empty() {
                q.write_buffer(buf, 0, bytes);
            }
        };
        wr(&bf.x8, bytemuck::cast_slice(&x8));
        wr(&bf.x8g, bytemuck::cast_slice(&x8g));
        wr(&bf.row_patch, bytemuck::cast_slice(&row_patch));
        wr(&bf.row_adj, bytemuck::cast_slice(&row_adj));
        wr(&bf.row_off, bytemuck::cast_slice(&row_off));
        wr(&bf.rev_off, bytemuck::cast_slice(&rev_off));
        wr(&bf.rev, bytemuck::cast_slice(&rev));
        wr(&bf.row_targets, bytemuck::cast_slice(&row_targets));
        wr(&bf.patch_targets, bytemuck::cast_slice(&patch_targets));
        Ok((b, rows))
    }

    fn run(&mut self, batch: &PatchBatch, t: &Targets, stage: Stage, update: Update) -> Result<()> {
        if let Some((s, _)) = self.pending.filter(|(s, _)| *s != stage) {
            return Err(Error::Invalid(format!(
                "GPU trainer: take_losses after the {s:?} steps before a {stage:?} step"
            )));
        }
        let (b, rows) = self.upload(batch, t)?;
        if b == 0 {
            return Ok(());
        }
        if let Update::Adam(_) = update {
            self.step += 1;
        }
        // With a program built for this stage, the step's dispatches are only noted (nothing
        // created) and it takes their parameters; else one is built, once.
        let key = (stage, update != Update::GradsOnly);
        let spec = self.programs.contains_key(&key).then(|| {
            let mut spec = Program::spec();
            self.record(&mut spec, b, rows, stage, update);
            spec
        });
        let q = &self.ctx.queue;
        let reused =
            spec.is_some_and(|s| self.programs.get_mut(&key).is_some_and(|p| p.update(q, &s)));
        if !reused {
            let mut prog = Program::new();
            self.record(&mut prog, b, rows, stage, update);
            self.programs.insert(key, prog);
        }
        let d = &self.ctx.device;
        let mut enc = d.create_command_encoder(&Default::default());
        // The classifier's dF is only its pooling gradient: start from zero.
        enc.clear_buffer(&self.bufs.cls.dx, 0, None);
        {
            let mut cpass = enc.begin_compute_pass(&Default::default());
            self.kernels.run(&mut cpass, &self.programs[&key]);
        }
        self.ctx.queue.submit([enc.finish()]);
        let steps = self.pending.map_or(0, |(_, n)| n);
        self.pending = Some((stage, steps + 1));
        Ok(())
    }

    /// Records one step (forward, losses, backward, Adam when updating, the loss sum) of a
    /// batch of `b` patches and `rows` rows into `prog`.
    fn record(&self, prog: &mut Program, b: usize, rows: usize, stage: Stage, update: Update) {
        let d = &self.ctx.device;
        let s = Step {
            k: &self.kernels,
            d,
            cfg: &self.cfg,
            arch: &self.arch,
            layers: &self.layers,
            bf: &self.bufs,
            b,
            rows,
        };
        s.record(prog, stage);
        if let Update::Adam(lr) = update {
            for l in self.layers.values() {
                if !stage.updates_name(&l.spec.name, &self.frozen) {
                    continue;
                }
                let (nw, nb) = (l.spec.rows() * l.spec.kp, l.spec.rows());
                let k = &self.kernels;
                let c = &self.adam_cfg;
                adam(k, d, prog, &l.gw, &l.mw, &l.vw, &l.w, nw, c, lr, self.step);
                adam(k, d, prog, &l.gb, &l.mb, &l.vb, &l.b, nb, c, lr, self.step);
            }
        }
        let w = self.cfg.n + LOSS_EXTRA;
        let params = params4(b as u32, w as u32, self.cfg.n as u32, 0);
        let bufs = [&self.bufs.patch_out, &self.bufs.loss_acc];
        self.kernels
            .dispatch(d, prog, Kernel::LossSum, &params, &bufs, (1, 1, 1));
    }
}

/// Parameters, gradients and Adam moments of every layer, and the per-step buffers for
/// `cap_rows` rows and `cap_patches` patches.
fn allocate(
    d: &wgpu::Device,
    cfg: &Config,
    cap_rows: usize,
    cap_patches: usize,
) -> (BTreeMap<String, Layer>, Buffers, Architecture) {
    let z = |label: &str, n: usize| scratch(d, label, n);
    let layers = layer_buffers(d, cfg);
    let (r, p) = (cap_rows, cap_patches);
    let module = |stack: &GcStack, xw: usize, dense: Vec<usize>, per_row: usize| {
        let ys = dense
            .iter()
            .enumerate()
            .map(|(i, &w)| z("y", if i < per_row { r * w } else { p * w }))
            .collect();
        let widths = stack.widths();
        Module {
            stack: stack.clone(),
            xw,
            x: z("x", r * xw),
            dx: z("dx", r * xw),
            pre: widths.map(|w| z("pre", r * w)),
            arg: widths.map(|w| z("arg", r * w)),
            pool: z("pool", p * 2 * widths[2]),
            parg: z("parg", p * widths[2]),
            dpool: z("dpool", p * 2 * widths[2]),
            ys,
        }
    };
    // Dense layers: M_n's MLP (per row, the last one W^n), the classifier's FCs (per
    // patch, the last one the logits), M_g's MLP (per row) then the similarity FCs (per
    // patch, the last one W^g).
    let mut mn_dense = cfg.mn_mlp.clone();
    mn_dense.push(1);
    let mn_rows = mn_dense.len();
    let mut mg_dense = cfg.mg_mlp.clone();
    let mg_rows = mg_dense.len();
    mg_dense.extend(&cfg.sim_fc);
    let gcmax = cfg.widest_gc();
    let widest = |v: &[usize]| v.iter().copied().max().unwrap_or(0);
    let row_w = widest(&[widest(&cfg.mn_mlp), widest(&cfg.mg_mlp), 1]);
    let patch_w = widest(&[
        widest(&cfg.cls_fc),
        widest(&cfg.sim_fc),
        cfg.n,
        CATEGORIES,
        2 * cfg.cls_gc[2],
        cfg.q_width(),
    ]);
    let arch = cfg.arch();
    let [mn_xw, cls_xw, mg_xw] = x_widths(&arch);
    let mn = module(&arch.mn_gc, mn_xw, mn_dense, mn_rows);
    let cls = module(&arch.cls_gc, cls_xw, cfg.cls_fc.clone(), 0);
    let mg = module(&arch.mg_gc, mg_xw, mg_dense, mg_rows);
    let kmax = widest(&[mn.xw, cls.xw, mg.xw, row_w, patch_w, 8]);
    let outmax = widest(&[2 * gcmax, row_w, patch_w]);
    let bufs = Buffers {
        x8: z("x8", r * 8),
        x8g: z("x8g", r * 8),
        row_patch: z("row_patch", r),
        row_adj: z("row_adj", r),
        row_off: z("row_off", p + 1),
        rev_off: z("rev_off", r + 1),
        rev: z("rev", 4 * r),
        row_targets: z("row_targets", 4 * r),
        patch_targets: z("patch_targets", 4 * p),
        sn: z("sn", r * 2 * gcmax),
        tmp: z("tmp", r * gcmax),
        logits: z("logits", p * CATEGORIES),
        sim: z("sim", p * cfg.n),
        wg: z("wg", p * cfg.n),
        dwn: z("dwn", r),
        patch_out: z("patch_out", p * (cfg.n + LOSS_EXTRA)),
        loss_acc: z("loss_acc", 4),
        dwg: z("dwg", p * cfg.n),
        dlogits: z("dlogits", p * CATEGORIES),
        dq: z("dq", p * cfg.q_width()),
        dr: [z("dr0", r * row_w), z("dr1", r * row_w)],
        dp: [z("dp0", p * patch_w), z("dp1", p * patch_w)],
        lin: LinearBackwardScratch::new(d, r, kmax, outmax),
        dummy: z("dummy", 4),
        mn,
        cls,
        mg,
    };
    (layers, bufs, arch)
}

/// Parameters, gradients and Adam moments of every layer, in the packed layout.
fn layer_buffers(d: &wgpu::Device, cfg: &Config) -> BTreeMap<String, Layer> {
    let z = |label: &str, n: usize| scratch(d, label, n);
    let mut layers = BTreeMap::new();
    for spec in PackedLayer::all(cfg) {
        let nw = spec.rows() * spec.kp;
        let nb = spec.rows();
        let l = Layer {
            w: z(&spec.name, nw),
            b: z(&spec.name, nb),
            gw: z("gw", nw),
            gb: z("gb", nb),
            mw: z("mw", nw),
            vw: z("vw", nw),
            mb: z("mb", nb),
            vb: z("vb", nb),
            spec,
        };
        layers.insert(l.spec.name.clone(), l);
    }
    layers
}
