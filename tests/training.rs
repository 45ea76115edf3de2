//! Training on the CPU: each stage lowers its loss, and an interrupted run resumed from its
//! checkpoint ends with exactly the weights of an uninterrupted one.

mod common;

use fcl_gpu::model::Config;
use fcl_gpu::noise::NoiseSpec;
use fcl_gpu::procedural;
use fcl_gpu::train::data::{instances, Instance};
use fcl_gpu::train::trainer::{self, EpochLog, TrainConfig};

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

#[test]
fn every_stage_lowers_its_loss() {
    let cfg = Config::tiny();
    let d = data(&cfg);
    let tc = TrainConfig {
        epochs: [20, 20, 20],
        batch: 16,
        lr: 0.005,
        halve_at: vec![15],
        samples_per_mesh: 64,
        seed: 3,
    };
    let state = trainer::start(cfg, tc).unwrap();
    let mut logs: Vec<EpochLog> = Vec::new();
    trainer::train(state, &d, &[], None, None, &|_, _, _, _| {}, &mut |l| {
        logs.push(l.clone())
    })
    .unwrap();
    assert_eq!(logs.len(), 60);
    for stage in 1..=3 {
        let s: Vec<&EpochLog> = logs.iter().filter(|l| l.stage == stage).collect();
        let first = s[0].losses.total;
        let last = s.last().unwrap().losses.total;
        eprintln!("stage {stage}: loss {first:.5} -> {last:.5}");
        assert!(last < 0.9 * first, "stage {stage}: {first} -> {last}");
    }
}

#[test]
fn resumed_run_equals_uninterrupted_run() {
    let cfg = Config::tiny();
    let d = data(&cfg);
    let tc = TrainConfig {
        epochs: [2, 1, 2],
        batch: 16,
        lr: 0.01,
        halve_at: vec![1],
        samples_per_mesh: 32,
        seed: 5,
    };
    let full = trainer::train(
        trainer::start(cfg.clone(), tc.clone()).unwrap(),
        &d,
        &[],
        None,
        None,
        &|_, _, _, _| {},
        &mut |_| {},
    )
    .unwrap();

    let dir = common::tempdir();
    let ckpt = dir.path().join("run.ckpt.safetensors");
    let part = trainer::train(
        trainer::start(cfg, tc).unwrap(),
        &d,
        &[],
        Some(&ckpt),
        Some(1),
        &|_, _, _, _| {},
        &mut |_| {},
    )
    .unwrap();
    assert_eq!((part.stage, part.epoch), (0, 1), "stopped after one epoch");
    let loaded = trainer::load_checkpoint(&ckpt).unwrap();
    assert_eq!(loaded, part, "checkpoint round trip is exact");
    let resumed = trainer::train(
        loaded,
        &d,
        &[],
        Some(&ckpt),
        None,
        &|_, _, _, _| {},
        &mut |_| {},
    )
    .unwrap();
    assert_eq!(
        resumed.model, full.model,
        "bit-exact weights after resuming"
    );
    assert_eq!(resumed.adam, full.adam);
}
