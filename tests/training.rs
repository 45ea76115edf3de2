//! Training on the CPU and on the GPU (lavapipe in CI): each stage lowers its loss, and an
//! interrupted run resumed from its checkpoint ends with exactly the weights of an
//! uninterrupted one.

mod common;

use fcl_gpu::net::{Config, Module};
use fcl_gpu::noise::NoiseSpec;
use fcl_gpu::procedural;
use fcl_gpu::train::checkpoint;
use fcl_gpu::train::data::{instances, Instance};
use fcl_gpu::train::trainer::{self, Engine, EpochLog, TrainConfig, TrainState};

fn data(cfg: &Config) -> Vec<Instance> {
    let levels = [NoiseSpec {
        gaussian: 0.3,
        ..Default::default()
    }];
    let mut d = instances("cube", 0, &procedural::cube(4), &levels, 7, cfg);
    d.extend(instances(
        "sphere",
        1,
        &procedural::sphere(2),
        &levels,
        7,
        cfg,
    ));
    d
}

/// Makes the engine a run trains on (`None`: skipped, no GPU).
type MakeEngine = dyn Fn(&TrainState) -> Option<Engine>;

fn cpu(_: &TrainState) -> Option<Engine> {
    Some(Engine::Cpu)
}

fn gpu(s: &TrainState) -> Option<Engine> {
    common::gpu_ctx().map(|c| Engine::gpu(c, s).unwrap())
}

/// Trains `tiny` for 20 epochs per stage; returns the epoch logs (empty when skipped).
fn every_stage_lowers_its_loss(make: &MakeEngine) -> Vec<EpochLog> {
    let cfg = Config::tiny();
    let d = data(&cfg);
    let tc = TrainConfig {
        epochs: [20, 20, 20],
        batch: 16,
        lr: 0.005,
        halve_at: vec![15],
        samples_per_mesh: 64,
        seed: 3,
        warmup: 0,
        ..Default::default()
    };
    let state = trainer::start(cfg, tc).unwrap();
    let Some(mut engine) = make(&state) else {
        return Vec::new();
    };
    let mut logs: Vec<EpochLog> = Vec::new();
    trainer::train(
        &mut engine,
        state,
        &d,
        &[],
        None,
        trainer::Stop::NEVER,
        &|_, _, _, _| {},
        &mut |l| logs.push(l.clone()),
    )
    .unwrap();
    assert_eq!(logs.len(), 60);
    for stage in 1..=3 {
        let s: Vec<&EpochLog> = logs.iter().filter(|l| l.stage == stage).collect();
        let first = s[0].losses.total;
        let last = s.last().unwrap().losses.total;
        eprintln!("stage {stage}: loss {first:.5} -> {last:.5}");
        assert!(last < 0.9 * first, "stage {stage}: {first} -> {last}");
    }
    logs
}

/// Data and a fresh 5-epoch `tiny` run for the resumption tests.
fn resume_setup() -> (Vec<Instance>, TrainState) {
    let cfg = Config::tiny();
    let d = data(&cfg);
    let tc = TrainConfig {
        epochs: [2, 1, 2],
        batch: 16,
        lr: 0.01,
        halve_at: vec![1],
        samples_per_mesh: 32,
        seed: 5,
        warmup: 20,
        ..Default::default()
    };
    (d, trainer::start(cfg, tc).unwrap())
}

/// Trains `s` on `engine` until done or `stop` epochs, checkpointing to `ckpt`.
fn run(
    engine: &mut Engine,
    d: &[Instance],
    s: TrainState,
    ckpt: Option<&std::path::Path>,
    stop: Option<usize>,
) -> TrainState {
    let stop = trainer::Stop::after(stop);
    trainer::train(engine, s, d, &[], ckpt, stop, &|_, _, _, _| {}, &mut |_| {}).unwrap()
}

fn resumed_run_equals_uninterrupted_run(make: &MakeEngine) {
    let (d, start) = resume_setup();
    let Some(mut engine) = make(&start) else {
        return;
    };
    let full = run(&mut engine, &d, start.clone(), None, None);

    let dir = common::tempdir();
    let ckpt = dir.path().join("run.ckpt.safetensors");
    let part = run(&mut engine, &d, start, Some(&ckpt), Some(1));
    assert_eq!((part.stage, part.epoch), (0, 1), "stopped after one epoch");
    let loaded = checkpoint::load_checkpoint(&ckpt).unwrap();
    assert_eq!(loaded, part, "checkpoint round trip is exact");
    // A fresh engine, as after a restart.
    let mut engine = make(&loaded).unwrap();
    let resumed = run(&mut engine, &d, loaded, Some(&ckpt), None);
    assert_eq!(
        resumed.model, full.model,
        "bit-exact weights after resuming"
    );
    assert_eq!(resumed.adam, full.adam);
}

#[test]
fn cpu_training_lowers_every_stage_loss() {
    assert_eq!(every_stage_lowers_its_loss(&cpu).len(), 60);
}

#[test]
fn gpu_training_lowers_every_stage_loss_and_follows_the_cpu() {
    let g = every_stage_lowers_its_loss(&gpu);
    if g.is_empty() {
        return;
    }
    // Same data, seeds and step order: the epoch losses agree to f32 noise amplified by 60
    // epochs of Adam (measured: equal to 5 digits on lavapipe).
    let c = every_stage_lowers_its_loss(&cpu);
    for (a, b) in g.iter().zip(&c) {
        let (x, y) = (a.losses.total, b.losses.total);
        assert!(
            (x - y).abs() <= 1e-4 + 0.02 * y.abs(),
            "stage {} epoch {}: GPU loss {x} vs CPU {y}",
            a.stage,
            a.epoch
        );
    }
}

#[test]
fn cpu_resumed_run_equals_uninterrupted_run() {
    resumed_run_equals_uninterrupted_run(&cpu);
}

#[test]
fn gpu_resumed_run_equals_uninterrupted_run() {
    resumed_run_equals_uninterrupted_run(&gpu);
}

#[test]
fn a_cpu_checkpoint_resumes_on_the_gpu() {
    let (d, start) = resume_setup();
    // Skips (loudly) without a GPU; the engine that resumes is made from the checkpoint.
    if gpu(&start).is_none() {
        return;
    }
    let full = run(&mut Engine::Cpu, &d, start.clone(), None, None);
    let dir = common::tempdir();
    let ckpt = dir.path().join("run.ckpt.safetensors");
    run(&mut Engine::Cpu, &d, start, Some(&ckpt), Some(1));
    let loaded = checkpoint::load_checkpoint(&ckpt).unwrap();
    let resumed = run(&mut gpu(&loaded).unwrap(), &d, loaded, None, None);
    assert_eq!((resumed.stage, resumed.epoch), (full.stage, full.epoch));
    let diff = common::max_weight_diff(&full.model, &resumed.model);
    eprintln!("CPU run vs CPU-then-GPU run: largest weight difference {diff:e}");
    // Same data and steps; only f32 summation order differs (measured 2.7e-7 on lavapipe; the
    // bound leaves room for Adam's ±lr steps on rounding-noise gradients, see tests/cli.rs).
    assert!(diff < 1e-3, "{diff}");
}

/// A joint-stage run of `tiny` with M_n and the classifier frozen: those weights stay
/// bit-identical, M_g's move; the freeze survives a checkpoint.
fn frozen_run(make: &MakeEngine) -> Option<(TrainState, TrainState)> {
    let cfg = Config::tiny();
    let d = data(&cfg);
    let tc = TrainConfig {
        epochs: [0, 0, 2],
        batch: 16,
        lr: 0.01,
        halve_at: vec![],
        samples_per_mesh: 32,
        seed: 4,
        warmup: 0,
        freeze: vec![Module::Mn, Module::Cls],
        ..Default::default()
    };
    let start = trainer::start(cfg, tc).unwrap();
    let mut engine = make(&start)?;
    let dir = common::tempdir();
    let ckpt = dir.path().join("frozen.ckpt.safetensors");
    let end = run(&mut engine, &d, start.clone(), Some(&ckpt), None);
    let saved = checkpoint::load_checkpoint(&ckpt).unwrap();
    assert_eq!(
        saved.train.freeze,
        [Module::Mn, Module::Cls],
        "freeze kept in the checkpoint"
    );
    assert!(
        saved.model == end.model,
        "the checkpoint holds the last epoch's weights"
    );
    common::assert_only_mg_moved(&start.model, &end.model);
    Some((start, end))
}

#[test]
fn cpu_training_keeps_frozen_sub_networks() {
    assert!(frozen_run(&cpu).is_some());
}

#[test]
fn gpu_training_keeps_frozen_sub_networks_and_follows_the_cpu() {
    let Some((_, g)) = frozen_run(&gpu) else {
        return;
    };
    let (_, c) = frozen_run(&cpu).unwrap();
    let diff = common::max_weight_diff(&g.model, &c.model);
    // Same steps; f32 summation order differs (bound as in a_cpu_checkpoint_resumes_on_the_gpu).
    assert!(diff < 1e-3, "{diff}");
}

/// Copies drawn per epoch (`--per-epoch`): with every cell of the (mesh, level) grid drawn,
/// the run is the kept run exactly; with fewer, each epoch draws its own cells, the same
/// on a resume, and a resumed streamed run ends where an uninterrupted one does.
#[test]
fn streamed_copies_equal_kept_ones_and_resume_exactly() {
    use fcl_gpu::train::data::Streamed;
    let cfg = Config::tiny();
    let levels = [
        "normal:0.3".parse::<NoiseSpec>().unwrap(),
        "iso:0.2".parse::<NoiseSpec>().unwrap(),
    ];
    let meshes = || {
        vec![
            ("cube".to_string(), 0, procedural::cube(4)),
            ("sphere".to_string(), 1, procedural::sphere(2)),
        ]
    };
    let mut kept = instances("cube", 0, &procedural::cube(4), &levels, 7, &cfg);
    kept.extend(instances(
        "sphere",
        1,
        &procedural::sphere(2),
        &levels,
        7,
        &cfg,
    ));
    let tc = TrainConfig {
        epochs: [2, 1, 2],
        batch: 16,
        lr: 0.005,
        halve_at: vec![],
        samples_per_mesh: 16,
        seed: 7,
        warmup: 0,
        ..Default::default()
    };
    let all = Streamed::new(meshes(), &levels, 4, 7, &cfg);
    let a = run(
        &mut Engine::Cpu,
        &kept,
        trainer::start(cfg.clone(), tc.clone()).unwrap(),
        None,
        None,
    );
    let b = trainer::train(
        &mut Engine::Cpu,
        trainer::start(cfg.clone(), tc.clone()).unwrap(),
        &all,
        &[],
        None,
        trainer::Stop::NEVER,
        &|_, _, _, _| {},
        &mut |_| {},
    )
    .unwrap();
    assert_eq!(
        a.model.tensors(),
        b.model.tensors(),
        "all cells drawn = kept"
    );

    let some = Streamed::new(meshes(), &levels, 2, 7, &cfg);
    let draws: Vec<_> = (0..4).map(|e| some.draw(2, e)).collect();
    assert!(draws.iter().all(|d| d.len() == 2));
    assert!(
        draws.windows(2).any(|w| w[0] != w[1]),
        "epochs draw different cells"
    );
    assert_eq!(
        some.draw(2, 3),
        draws[3],
        "a draw is a pure function of stage and epoch"
    );
    let go = |s: TrainState, ckpt: Option<&std::path::Path>, stop: Option<usize>| {
        trainer::train(
            &mut Engine::Cpu,
            s,
            &some,
            &[],
            ckpt,
            trainer::Stop::after(stop),
            &|_, _, _, _| {},
            &mut |_| {},
        )
        .unwrap()
    };
    let whole = go(trainer::start(cfg.clone(), tc.clone()).unwrap(), None, None);
    let dir = common::tempdir();
    let ckpt = dir.path().join("s.ckpt.safetensors");
    let half = go(
        trainer::start(cfg.clone(), tc).unwrap(),
        Some(&ckpt),
        Some(3),
    );
    assert!(!half.finished());
    let resumed = go(checkpoint::load_checkpoint(&ckpt).unwrap(), None, None);
    assert_eq!(
        whole.model.tensors(),
        resumed.model.tensors(),
        "streamed resume"
    );
    assert_ne!(
        whole.model.tensors(),
        a.model.tensors(),
        "half the copies train otherwise"
    );
}

#[test]
fn a_cascade_learns_from_what_one_pass_of_the_first_model_leaves() {
    use fcl_gpu::net::{DenoiseOptions, Model};
    use fcl_gpu::train::data::{instances_after, validation_pair, validation_pair_after};
    let cfg = Config::tiny();
    let first = Model::builtin();
    let clean = procedural::cube(4);
    let levels = ["normal:0.3".parse::<NoiseSpec>().unwrap()];
    let plain = instances("cube", 0, &clean, &levels, 7, &cfg);
    let cascade = instances_after("cube", 0, &clean, &levels, 7, &cfg, Some(&first));
    let topo = fcl_gpu::Topology::new(&clean);
    let pass = |m: &fcl_gpu::Mesh| {
        fcl_gpu::cpu::denoise(m, &topo, &first, &DenoiseOptions::plain(), &|_, _| {}).0
    };
    // The same noisy copy (same seed), then one plain pass of the first model.
    assert_eq!(
        cascade[0].noisy().positions,
        pass(plain[0].noisy()).positions
    );
    assert_ne!(cascade[0].noisy().positions, plain[0].noisy().positions);
    assert_eq!(cascade[0].noisy().faces, clean.faces);
    let (_, noisy) = validation_pair(clean.clone(), 7);
    let (_, after) = validation_pair_after(clean.clone(), 7, Some(&first));
    assert_eq!(after.positions, pass(&noisy).positions);

    // The run records its first model, so a resume builds the same copies.
    let tc = TrainConfig {
        cascade: Some("builtin".into()),
        ..Default::default()
    };
    let state = trainer::start(cfg, tc).unwrap();
    let dir = common::tempdir();
    let ckpt = dir.path().join("c.ckpt.safetensors");
    checkpoint::save_checkpoint(&state, &ckpt).unwrap();
    let back = checkpoint::load_checkpoint(&ckpt).unwrap();
    assert_eq!(back.train.cascade.as_deref(), Some("builtin"));
}
