//! GPU training against the CPU reference (lavapipe in CI): whole-network gradients in every
//! stage, and the GPU trainer's runs.
//! Gradient tolerance per tensor: 1e-5 + 1e-3 × the tensor's largest CPU gradient (f32 sums
//! in a different order; the arg-max choices are identical because the forwards agree to ~1e-6).

mod common;

use fcl_gpu::cpu::training::losses_and_grads;
use fcl_gpu::gpu::trainer::GpuTrainer;
use fcl_gpu::net::Stage;
use fcl_gpu::net::{Config, Model};
use fcl_gpu::train::adam::{AdamConfig, AdamState};

/// GPU against CPU losses and gradients of every tensor, in all three stages.
fn gradients_match(cfg: Config) {
    let Some(c) = common::gpu_ctx() else { return };
    let model = Model::init(cfg.clone(), 3).unwrap();
    let (batch, t) = common::tiny_train_batch(&cfg);
    let mut tr = GpuTrainer::new(
        c,
        &model,
        &AdamState::new(&model),
        AdamConfig::default(),
        batch.len(),
    )
    .unwrap();
    for stage in [Stage::Mn, Stage::Cls, Stage::Joint] {
        let (lc, gc) = losses_and_grads(&model, &batch, &t, stage, true);
        let gc = gc.unwrap();
        let (lg, gg) = tr.gradients(&batch, &t, stage).unwrap();
        // No float atomics anywhere: a second run gives the same bits.
        let (lg2, gg2) = tr.gradients(&batch, &t, stage).unwrap();
        assert_eq!(
            (lg, &gg),
            (lg2, &gg2),
            "{stage:?}: GPU gradients are deterministic"
        );
        for (what, a, b) in [
            ("L_Mn", lg.mn, lc.mn),
            ("L_cls", lg.cls, lc.cls),
            ("L_normal", lg.normal, lc.normal),
            ("total", lg.total, lc.total),
        ] {
            assert!(
                (a - b).abs() <= 1e-5 + 1e-4 * b.abs(),
                "{stage:?} {what}: GPU {a} vs CPU {b}"
            );
        }
        assert_eq!(gg.len(), gc.len());
        let mut checked = 0;
        for (name, want) in &gc {
            let got = &gg[name];
            let scale = want.iter().fold(0.0f32, |m, x| m.max(x.abs()));
            let diff = common::max_abs(got, want);
            assert!(
                diff <= 1e-5 + 1e-3 * scale,
                "{stage:?} {name}: max |GPU − CPU| {diff:e} (largest CPU gradient {scale:e})"
            );
            if scale > 0.0 {
                checked += 1;
            }
        }
        eprintln!(
            "{} {stage:?}: {checked} non-zero gradient tensors agree",
            cfg.name
        );
        assert!(checked > 0);
    }
}

#[test]
fn whole_network_gpu_gradients_match_the_cpu_in_every_stage() {
    gradients_match(Config::tiny());
}

#[test]
fn whole_network_gpu_gradients_match_the_cpu_for_small() {
    gradients_match(Config::small());
}

#[test]
fn validation_on_the_gpu_matches_the_cpu() {
    use fcl_gpu::train::trainer::{validate, validate_on_gpu};
    use fcl_gpu::{noise, procedural};
    let Some(c) = common::gpu_ctx() else { return };
    let model = Model::init(Config::tiny(), 2).unwrap();
    let val: Vec<_> = [procedural::cube(4), procedural::sphere(2)]
        .into_iter()
        .map(|clean| {
            let noisy = noise::add_noise(
                &clean,
                &noise::NoiseSpec {
                    gaussian: 0.2,
                    seed: 4,
                    ..Default::default()
                },
            );
            (clean, noisy)
        })
        .collect();
    let cpu = validate(&model, &val);
    let gpu = validate_on_gpu(&c, &model, &val).unwrap();
    assert!(cpu.is_finite() && cpu > 0.0);
    assert!((cpu - gpu).abs() < 0.01, "E_a CPU {cpu}° vs GPU {gpu}°");
}

#[test]
fn a_batch_too_large_for_the_device_is_refused_with_a_hint() {
    let Some(c) = common::gpu_ctx() else { return };
    let cfg = Config::paper();
    let limit = c.device.limits().max_storage_buffer_binding_size as usize;
    // The smallest batch that cannot fit.
    let per = GpuTrainer::largest_buffer_words(&cfg, 1) * 4;
    let batch = limit / per + 1;
    let model = Model::init(cfg, 1).unwrap();
    let err = GpuTrainer::new(
        c,
        &model,
        &AdamState::new(&model),
        AdamConfig::default(),
        batch,
    )
    .err()
    .expect("refused");
    let msg = err.to_string();
    assert!(msg.contains("--batch"), "{msg}");
    eprintln!("{msg}");
}

/// Steps after the first of a stage reuse its program (new parameters and workgroup counts
/// only, whatever the batch size): no bind group is made; losses queued on the GPU over
/// several steps and read once equal the per-patch mean of the losses read after each step,
/// and both trainers end with the same weights.
#[test]
fn later_steps_create_nothing_and_queued_losses_match_per_step_ones() {
    use fcl_gpu::train::data::{epoch_samples, instances, make_batch};
    let Some(c) = common::gpu_ctx() else { return };
    let cfg = Config::tiny();
    let model = Model::init(cfg.clone(), 3).unwrap();
    let levels = ["normal:0.2".parse().unwrap()];
    let data = instances("cube", 0, &fcl_gpu::procedural::cube(4), &levels, 1, &cfg);
    let samples = epoch_samples(&data, 70, 1, 2, 0);
    // Batches of 16, 16, 16, 16 and 6 patches.
    let batches: Vec<_> = samples
        .chunks(16)
        .map(|s| make_batch(&data, s, &cfg))
        .collect();
    let new = || {
        GpuTrainer::new(
            c.clone(),
            &model,
            &AdamState::new(&model),
            AdamConfig::default(),
            16,
        )
        .unwrap()
    };
    let (mut a, mut b) = (new(), new());
    let (mut sum, mut patches) = (0.0, 0.0);
    for (i, (bt, t)) in batches.iter().enumerate() {
        let before = a.kernels().bind_groups_created();
        let l = a.step(bt, t, Stage::Joint, 1e-3).unwrap();
        if i > 0 {
            assert_eq!(
                a.kernels().bind_groups_created(),
                before,
                "step {i} made bind groups"
            );
        }
        sum += l.total * bt.len() as f64;
        patches += bt.len() as f64;
        b.queue_step(bt, t, Stage::Joint, 1e-3).unwrap();
    }
    assert!(b
        .queue_step(&batches[0].0, &batches[0].1, Stage::Mn, 1e-3)
        .is_err());
    let (queued, steps) = b.take_losses().unwrap().unwrap();
    assert_eq!(steps, batches.len());
    let want = sum / patches;
    assert!(
        (queued.total - want).abs() <= 1e-6 * want.abs(),
        "{} vs {want}",
        queued.total
    );
    let (mut ma, mut mb) = (model.clone(), model.clone());
    let (mut sa, mut sb) = (AdamState::new(&model), AdamState::new(&model));
    a.store(&mut ma, &mut sa).unwrap();
    b.store(&mut mb, &mut sb).unwrap();
    assert!(ma == mb, "the same steps give the same weights");
}
