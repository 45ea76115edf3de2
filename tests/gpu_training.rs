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
