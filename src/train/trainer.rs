//! The three-stage trainer (spec §6), its steps on the CPU or the GPU ([`Engine`]): epochs of
//! category-balanced batches, Adam with step decay, a checkpoint after every epoch (written
//! atomically), validation E_a on held-out meshes, one CSV row per epoch, and exact resumption.

use super::adam::{step_decay, warmup, AdamConfig, AdamState};
use super::data::{epoch_samples, make_batch, EpochData};
use crate::cpu;
use crate::cpu::grad_ops::Grads;
use crate::cpu::training::{losses_and_grads, zero_grads};
use crate::metrics;
use crate::net::DenoiseOptions;
use crate::net::{Config, Model, Module};
use crate::net::{Losses, Stage, Targets};
use crate::patch::PatchBatch;
use crate::{Error, Mesh, Result, Topology};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// How to train.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrainConfig {
    /// Epochs of stage 1 (M_n), 2 (classifier), 3 (joint).
    pub epochs: [usize; 3],
    /// Patches per batch.
    pub batch: usize,
    /// Base learning rate.
    pub lr: f32,
    /// Epochs (counted within each stage) at which the rate halves.
    pub halve_at: Vec<usize>,
    /// Centre faces sampled per noisy mesh per epoch (S).
    pub samples_per_mesh: usize,
    /// Seed of everything random (noise, sampling, initialisation).
    pub seed: u64,
    /// Steps of linear learning-rate warm-up at the start of each stage (0 in checkpoints
    /// written before it existed).
    #[serde(default)]
    pub warmup: usize,
    /// The noise of the training copies, as spec strings (one noisy copy of each mesh per
    /// entry), so a resume trains on the same data; empty in checkpoints written before it
    /// was recorded.
    #[serde(default)]
    pub levels: Vec<String>,
    /// Sub-networks kept as they are: no step changes them (fine-tuning M_g beside a given
    /// noise estimator and classifier); empty in checkpoints written before it existed.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub freeze: Vec<Module>,
    /// Noisy copies built per epoch from the (mesh, level) grid ([`super::data::Streamed`]);
    /// `None`: every copy, kept for the run.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub per_epoch: Option<usize>,
    /// A cascade's first model (`builtin` or a model file): every training and validation
    /// copy is first denoised by one plain pass of it, so this run learns what the later
    /// passes see (issue 42's item 4); `None`: the noisy copies themselves.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cascade: Option<String>,
}

impl Default for TrainConfig {
    fn default() -> Self {
        Self {
            epochs: [4, 4, 8],
            batch: 64,
            lr: 0.01,
            halve_at: vec![3, 6],
            samples_per_mesh: 256,
            seed: 0,
            warmup: DEFAULT_WARMUP,
            levels: Vec::new(),
            freeze: Vec::new(),
            per_epoch: None,
            cascade: None,
        }
    }
}

impl TrainConfig {
    /// Refuses a run in which a stage given epochs has nothing left to train (every module
    /// it trains frozen).
    fn check(&self) -> Result<()> {
        for (i, stage) in STAGES.iter().enumerate() {
            let free = Module::ALL
                .into_iter()
                .any(|m| stage.updates(m, &self.freeze));
            if self.epochs[i] > 0 && !free {
                return Err(Error::Usage(format!(
                    "stage {} trains only what is frozen: give it 0 epochs (e.g. --epochs {})",
                    i + 1,
                    (0..3)
                        .map(|s| if s == i { 0 } else { self.epochs[s] }.to_string())
                        .collect::<Vec<_>>()
                        .join(",")
                )));
            }
        }
        Ok(())
    }
}

/// Default warm-up steps per stage: without a warm-up, Adam's first full-rate steps can push
/// M_n's sigmoid output into f32 saturation, where its gradient is zero (docs/training.md).
pub const DEFAULT_WARMUP: usize = 200;

/// Where training stands: what a checkpoint holds.
#[derive(Clone, Debug, PartialEq)]
pub struct TrainState {
    /// The model.
    pub model: Model,
    /// Adam's moments for the current stage.
    pub adam: AdamState,
    /// Stage index 0..3 of the next epoch.
    pub stage: usize,
    /// Epoch within that stage of the next epoch.
    pub epoch: usize,
    /// The run's settings.
    pub train: TrainConfig,
}

impl TrainState {
    /// Whether every epoch of every stage has run.
    pub fn finished(&self) -> bool {
        (self.stage..3).all(|s| {
            let done = if s == self.stage { self.epoch } else { 0 };
            self.train.epochs[s] <= done
        })
    }
}

/// One epoch's record (a CSV row).
#[derive(Clone, Debug, PartialEq)]
pub struct EpochLog {
    /// Stage 1..=3.
    pub stage: usize,
    /// Epoch within the stage, from 1.
    pub epoch: usize,
    /// Learning rate used.
    pub lr: f32,
    /// Mean losses over the epoch's batches.
    pub losses: Losses,
    /// Validation E_a in degrees (NaN without validation meshes).
    pub val_e_a: f64,
    /// Samples per second.
    pub samples_per_s: f64,
}

const STAGES: [Stage; 3] = [Stage::Mn, Stage::Cls, Stage::Joint];

/// Patches per parallel sub-batch of a gradient computation.
const SUB: usize = 16;

/// Batch-mean losses and gradients, sub-batches in parallel, reduced in a fixed order.
pub fn batch_grads(
    model: &Model,
    batch: &PatchBatch,
    t: &Targets,
    stage: Stage,
) -> (Losses, Grads) {
    let b = batch.len();
    let parts: Vec<(usize, Losses, Grads)> = (0..b.div_ceil(SUB))
        .into_par_iter()
        .map(|i| {
            let (lo, hi) = (i * SUB, ((i + 1) * SUB).min(b));
            let sb = batch.slice(lo, hi);
            let n = batch.n;
            let st = Targets {
                wn: t.wn[lo * n..hi * n].to_vec(),
                labels: t.labels[lo..hi].to_vec(),
                clean: t.clean[lo..hi].to_vec(),
                normals: t.normals[lo * n..hi * n].to_vec(),
            };
            let (l, g) = losses_and_grads(model, &sb, &st, stage, true);
            (hi - lo, l, g.unwrap())
        })
        .collect();
    let mut total = Losses::default();
    let mut grads = zero_grads(model);
    for (count, l, g) in parts {
        let w = count as f64 / b as f64;
        total.mn += l.mn * w;
        total.cls += l.cls * w;
        total.normal += l.normal * w;
        total.total += l.total * w;
        for (k, v) in g {
            let acc = grads.get_mut(&k).unwrap();
            for (a, x) in acc.iter_mut().zip(v) {
                *a += x * w as f32;
            }
        }
    }
    (total, grads)
}

/// Keeps only the gradients of what `stage` trains and `frozen` leaves free.
fn stage_grads(mut g: Grads, stage: Stage, frozen: &[Module]) -> Grads {
    g.retain(|k, _| stage.updates_name(k, frozen));
    g
}

/// Where training steps run. The GPU engine keeps weights and Adam moments on the device and
/// hands them back to the [`TrainState`] after every epoch (for validation and checkpoints).
pub enum Engine {
    /// The CPU reference ([`batch_grads`] and [`AdamState::update`]).
    Cpu,
    /// The GPU ([`crate::gpu::trainer::GpuTrainer`]).
    Gpu(Box<crate::gpu::trainer::GpuTrainer>),
}

impl Engine {
    /// A GPU engine for `state` on `ctx`.
    pub fn gpu(ctx: crate::gpu::GpuContext, state: &TrainState) -> Result<Self> {
        let mut t = crate::gpu::trainer::GpuTrainer::new(
            ctx,
            &state.model,
            &state.adam,
            adam_config(&state.train),
            state.train.batch.max(1),
        )?;
        t.freeze(&state.train.freeze);
        Ok(Self::Gpu(Box::new(t)))
    }

    fn load(&mut self, state: &TrainState) -> Result<()> {
        match self {
            Self::Cpu => Ok(()),
            Self::Gpu(t) => t.load(&state.model, &state.adam),
        }
    }

    fn store(&mut self, state: &mut TrainState) -> Result<()> {
        match self {
            Self::Cpu => Ok(()),
            Self::Gpu(t) => t.store(&mut state.model, &mut state.adam),
        }
    }

    /// Validation E_a of `model`: on the GPU engine's device when it is real hardware
    /// ([`validate_on_gpu`]), else on the CPU (lavapipe is slower than the CPU reference).
    pub fn validate(&self, model: &Model, val: &[(Mesh, Mesh)]) -> Result<f64> {
        match self {
            Self::Gpu(t) if t.context().info.device_type != wgpu::DeviceType::Cpu => {
                validate_on_gpu(t.context(), model, val)
            }
            _ => Ok(validate(model, val)),
        }
    }

    /// Adam steps taken in the current stage.
    fn steps(&self, state: &TrainState) -> u64 {
        match self {
            Self::Cpu => state.adam.step,
            Self::Gpu(t) => t.steps(),
        }
    }

    /// One step; its losses (the mean over the steps since the last losses returned, and
    /// how many) when `read` or on the CPU, which has them anyway. The GPU engine reads
    /// losses back only when asked, so steps queue up without waiting for the device.
    fn step(
        &mut self,
        state: &mut TrainState,
        batch: &PatchBatch,
        t: &Targets,
        stage: Stage,
        lr: f32,
        read: bool,
    ) -> Result<Option<(Losses, usize)>> {
        match self {
            Self::Cpu => {
                let (l, g) = batch_grads(&state.model, batch, t, stage);
                let cfg = adam_config(&state.train);
                state.adam.update(
                    &mut state.model,
                    &stage_grads(g, stage, &state.train.freeze),
                    &cfg,
                    lr,
                );
                Ok(Some((l, 1)))
            }
            Self::Gpu(g) => {
                g.queue_step(batch, t, stage, lr)?;
                if read {
                    g.take_losses()
                } else {
                    Ok(None)
                }
            }
        }
    }

    /// Losses of steps not yet returned by [`Self::step`].
    fn drain(&mut self) -> Result<Option<(Losses, usize)>> {
        match self {
            Self::Cpu => Ok(None),
            Self::Gpu(g) => g.take_losses(),
        }
    }
}

/// How often the GPU engine reads its losses back (in steps).
const READ_LOSSES_EVERY: usize = 16;

fn adam_config(t: &TrainConfig) -> AdamConfig {
    AdamConfig {
        lr: t.lr,
        ..Default::default()
    }
}

/// Mean E_a (degrees) of FCL-denoised noisy validation meshes against their clean versions.
pub fn validate(model: &Model, val: &[(Mesh, Mesh)]) -> f64 {
    if val.is_empty() {
        return f64::NAN;
    }
    let mut s = 0.0;
    for (clean, noisy) in val {
        let topo = Topology::new(noisy);
        let (out, _) = cpu::denoise(noisy, &topo, model, &DenoiseOptions::plain(), &|_, _| {});
        s += metrics::angle_error(&out, clean).0;
    }
    s / val.len() as f64
}

/// [`validate`] with the GPU denoiser on `ctx`'s device (same options, same numbers to f32
/// precision).
pub fn validate_on_gpu(
    ctx: &crate::gpu::GpuContext,
    model: &Model,
    val: &[(Mesh, Mesh)],
) -> Result<f64> {
    if val.is_empty() {
        return Ok(f64::NAN);
    }
    let mut d = crate::gpu::GpuDenoiser::new(&ctx.device, &ctx.queue, model)?;
    let mut s = 0.0;
    for (clean, noisy) in val {
        let out = d.denoise(noisy, &DenoiseOptions::plain())?;
        s += metrics::angle_error(&out, clean).0;
    }
    Ok(s / val.len() as f64)
}

/// When a call of [`train`] may stop before every stage is done; the checkpoint it wrote
/// after its last epoch resumes the run.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Stop {
    /// After this many epochs in this call (tests of resumption).
    pub epochs: Option<usize>,
    /// Before an epoch that would end after this instant, judged by the last epoch's wall
    /// time (scaled by [`next_epoch_estimate`] at a stage change; before the call's first
    /// epoch: once the instant has passed): a budget for a machine lent for minutes.
    pub deadline: Option<std::time::Instant>,
}

impl Stop {
    /// Never stop early.
    pub const NEVER: Stop = Stop {
        epochs: None,
        deadline: None,
    };

    /// Stop after `epochs` epochs in this call, if given.
    pub fn after(epochs: Option<usize>) -> Self {
        Stop {
            epochs,
            deadline: None,
        }
    }

    /// Whether to stop before the next epoch: `ran` epochs in this call, the last taking
    /// `last` of wall time.
    fn now(&self, ran: usize, last: Option<std::time::Duration>) -> bool {
        if self.epochs.is_some_and(|k| ran >= k) {
            return true;
        }
        match (self.deadline, last) {
            (Some(d), Some(l)) => std::time::Instant::now() + l > d,
            (Some(d), None) => std::time::Instant::now() >= d,
            (None, _) => false,
        }
    }
}

/// How long an epoch of `next` should take when the last one, of `last`, took `took`: scaled
/// by the two stages' nominal training FLOPs per sample (epochs of one run have equal samples).
pub fn next_epoch_estimate(
    cfg: &Config,
    took: std::time::Duration,
    last: Stage,
    next: Stage,
) -> std::time::Duration {
    if last == next {
        return took;
    }
    let arch = cfg.arch();
    let cost = |s| arch.training_flops_per_patch(s, cfg.n);
    took.mul_f64(cost(next) / cost(last))
}

/// Runs (or continues) training from `state` on `engine` until every stage is done. After
/// each epoch it calls `on_epoch` (logging) and writes `checkpoint` atomically; it returns
/// early where `stop` says so ([`TrainState::finished`] tells the two apart).
#[allow(clippy::too_many_arguments)]
pub fn train<D: EpochData + ?Sized>(
    engine: &mut Engine,
    mut state: TrainState,
    data: &D,
    val: &[(Mesh, Mesh)],
    checkpoint: Option<&Path>,
    stop: Stop,
    on_batch: &dyn Fn(usize, usize, usize, &Losses),
    on_epoch: &mut dyn FnMut(&EpochLog),
) -> Result<TrainState> {
    let cfg: Config = state.model.config.clone();
    engine.load(&state)?;
    let mut ran = 0;
    let mut last_epoch = None;
    while state.stage < 3 {
        let s = state.stage;
        if state.epoch >= state.train.epochs[s] {
            state.stage += 1;
            state.epoch = 0;
            state.adam = AdamState::new(&state.model); // a fresh optimiser per stage
            engine.load(&state)?;
            continue;
        }
        // The next epoch judged by the last, scaled by the two stages' work per sample (a
        // joint epoch costs several of stage 1's).
        let next = last_epoch.map(|(d, was)| next_epoch_estimate(&cfg, d, was, STAGES[s]));
        if stop.now(ran, next) {
            break;
        }
        let stage = STAGES[s];
        let lr = step_decay(state.train.lr, state.epoch, &state.train.halve_at);
        let t0 = std::time::Instant::now();
        let epoch_data = data.epoch(s, state.epoch);
        let data: &[super::data::Instance] = &epoch_data;
        let samples = epoch_samples(
            data,
            state.train.samples_per_mesh,
            state.train.seed,
            s,
            state.epoch,
        );
        let mut sum = Losses::default();
        let nb = samples.len().div_ceil(state.train.batch.max(1));
        // Batches are built on a second thread while this one trains (prefetch).
        let (tx, rx) = std::sync::mpsc::sync_channel::<(PatchBatch, Targets)>(2);
        std::thread::scope(|scope| -> Result<()> {
            // Owned here so an error drops it and unblocks the producer before the join.
            let rx = rx;
            let samples = &samples;
            let cfg = &cfg;
            let bsz = state.train.batch.max(1);
            scope.spawn(move || {
                for chunk in samples.chunks(bsz) {
                    if tx.send(make_batch(data, chunk, cfg)).is_err() {
                        break;
                    }
                }
            });
            let mut last = Losses::default();
            // (x · k) / nb: for the CPU's k = 1 exactly the x / nb it always was.
            let (k_nb, nbf) = (|l: f64, k: usize| l * k as f64, nb as f64);
            let mut add = |l: &Losses, k: usize| {
                sum.mn += k_nb(l.mn, k) / nbf;
                sum.cls += k_nb(l.cls, k) / nbf;
                sum.normal += k_nb(l.normal, k) / nbf;
                sum.total += k_nb(l.total, k) / nbf;
            };
            for (i, (batch, t)) in rx.iter().enumerate() {
                let lr = warmup(lr, engine.steps(&state), state.train.warmup);
                let read = (i + 1) % READ_LOSSES_EVERY == 0 || i + 1 == nb;
                if let Some((l, k)) = engine.step(&mut state, &batch, &t, stage, lr, read)? {
                    add(&l, k);
                    last = l;
                }
                on_batch(s, i + 1, nb, &last);
            }
            if let Some((l, k)) = engine.drain()? {
                add(&l, k);
            }
            Ok(())
        })?;
        engine.store(&mut state)?;
        let secs = t0.elapsed().as_secs_f64();
        state.epoch += 1;
        ran += 1;
        let log = EpochLog {
            stage: s + 1,
            epoch: state.epoch,
            lr,
            losses: sum,
            val_e_a: engine.validate(&state.model, val)?,
            samples_per_s: samples.len() as f64 / secs,
        };
        if let Some(p) = checkpoint {
            super::checkpoint::save_checkpoint(&state, p)?;
        }
        on_epoch(&log);
        // Validation and the checkpoint belong to the epoch's cost too.
        last_epoch = Some((t0.elapsed(), stage));
    }
    Ok(state)
}

/// A fresh run.
pub fn start(config: Config, train: TrainConfig) -> Result<TrainState> {
    start_from(Model::init(config, train.seed)?, train)
}

/// A fresh training state that starts from `model`'s weights instead of a random
/// initialisation (fine-tuning a trained model on other data). The model's noise calibration
/// is dropped, since training moves the scale it was fitted on, unless `train` freezes M_n.
pub fn start_from(mut model: Model, train: TrainConfig) -> Result<TrainState> {
    train.check()?;
    if !train.freeze.contains(&Module::Mn) {
        model.config.noise_calibration = None;
    }
    Ok(TrainState {
        adam: AdamState::new(&model),
        model,
        stage: 0,
        epoch: 0,
        train,
    })
}

#[cfg(test)]
mod tests {
    use super::{start_from, Stop, TrainConfig};
    use crate::net::{Config, Model, Module, NoiseCalibration};
    use std::time::{Duration, Instant};

    #[test]
    fn a_fine_tune_starts_from_the_weights_at_stage_one_without_the_calibration_unless_mn_is_frozen(
    ) {
        let mut m = Model::init(Config::tiny(), 9).unwrap();
        m.config.noise_calibration = Some(NoiseCalibration {
            scale: 2.0,
            offset: 1.0,
        });
        let train = TrainConfig {
            epochs: [0, 0, 3],
            batch: 8,
            lr: 1e-4,
            halve_at: vec![],
            warmup: 0,
            samples_per_mesh: 4,
            seed: 1,
            levels: vec![],
            freeze: vec![],
            per_epoch: None,
            cascade: None,
        };
        let s = start_from(m.clone(), train.clone()).unwrap();
        assert_eq!(s.model.config.noise_calibration, None);
        // With M_n frozen the scale it was fitted on stays, and so does the calibration.
        let frozen = TrainConfig {
            freeze: vec![Module::Mn],
            ..train.clone()
        };
        let kept = start_from(m.clone(), frozen).unwrap();
        assert_eq!(
            kept.model.config.noise_calibration,
            m.config.noise_calibration
        );
        // A stage left with nothing to train is refused, not run as a no-op.
        let idle = TrainConfig {
            epochs: [2, 0, 3],
            freeze: vec![Module::Mn],
            ..train
        };
        let err = start_from(m.clone(), idle).unwrap_err().to_string();
        assert!(
            err.contains("stage 1 trains only what is frozen") && err.contains("0,0,3"),
            "{err}"
        );
        m.config.noise_calibration = None;
        assert_eq!(s.model, m, "the weights as given");
        // Another seed's random start differs, so equality above is not by chance.
        assert_ne!(s.model, Model::init(m.config.clone(), 1).unwrap());
        assert_eq!((s.stage, s.epoch), (0, 0));
        assert!(!s.finished());
    }

    #[test]
    fn a_joint_epoch_is_judged_costlier_than_the_stage_before() {
        use super::next_epoch_estimate;
        use crate::net::Stage;
        let cfg = Config::small();
        let s = Duration::from_secs(10);
        assert_eq!(next_epoch_estimate(&cfg, s, Stage::Joint, Stage::Joint), s);
        let from_mn = next_epoch_estimate(&cfg, s, Stage::Mn, Stage::Joint);
        let from_cls = next_epoch_estimate(&cfg, s, Stage::Cls, Stage::Joint);
        // The joint stage runs and trains every module: more than either stage alone, and
        // M_n (with its per-face layers) costs more than the classifier. (For `small` 1.91×
        // stage 1's; generation 3 measured 1 900–2 150 samples/s in stage 3 against
        // 3 455–4 055 in stage 1, docs/training.md.)
        assert!(
            from_mn > s.mul_f64(1.5) && from_cls > from_mn,
            "{from_mn:?} {from_cls:?}"
        );
        // Back again: the inverse.
        let back = next_epoch_estimate(&cfg, from_mn, Stage::Joint, Stage::Mn);
        assert!((back.as_secs_f64() - 10.0).abs() < 1e-6);
    }

    #[test]
    fn stop_judges_the_next_epoch_by_the_last() {
        let hour = Duration::from_secs(3600);
        let soon = Stop {
            epochs: None,
            deadline: Some(Instant::now() + hour),
        };
        // An hour left: a one-second epoch fits, a two-hour one does not.
        assert!(!soon.now(3, Some(Duration::from_secs(1))));
        assert!(soon.now(3, Some(2 * hour)));
        // Before the call's first epoch: only a passed deadline stops.
        assert!(!soon.now(0, None));
        let passed = Stop {
            epochs: None,
            deadline: Some(Instant::now() - Duration::from_millis(1)),
        };
        assert!(passed.now(0, None));
        // The epoch count stops regardless of the clock; NEVER never does.
        assert!(Stop::after(Some(2)).now(2, None));
        assert!(!Stop::after(Some(2)).now(1, Some(hour)));
        assert!(!Stop::NEVER.now(1_000_000, Some(100 * hour)));
    }
}
