//! Training throughput on the CPU and the GPU: samples/s and achieved GFLOP/s (forward +
//! backward) per preset (`small` unless named), on patches from two noisy training meshes
//! (procedural fallback); CPU rows are the median of five rounds.
//! The GPU row times whole steps (forward, backward, Adam, loss read-back) on the adapter
//! `GpuContext::new` picks (lavapipe on a machine without a GPU).
//!
//! `cargo bench --bench train [-- small,medium,paper] [--cpu]` (`--cpu`: no GPU rows). FLOPs: the spec §8 nominal forward count × 3 (the backward
//! of every dense layer is two products of the forward's size: dX and dW); the GPU's explicit
//! per-row input of the split layer does more work than that count, which it does not credit.

#![allow(missing_docs)] // criterion's macros generate undocumented items

use fcl_gpu::gpu::trainer::GpuTrainer;
use fcl_gpu::gpu::GpuContext;
use fcl_gpu::net::Config;
use fcl_gpu::net::Stage;
use fcl_gpu::noise::NoiseSpec;
use fcl_gpu::train::adam::{AdamConfig, AdamState};
use fcl_gpu::train::data::{epoch_samples, instances, make_batch};
use fcl_gpu::train::trainer::batch_grads;
use fcl_gpu::{io, procedural, Mesh};
use std::path::PathBuf;
use std::time::Instant;

fn mesh(name: &str) -> Mesh {
    let shared = std::env::var_os("FCL_SHARED")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared"));
    match io::read(&shared.join(format!("data/train/{name}.obj"))) {
        Ok(l) => l.mesh,
        Err(e) => {
            eprintln!("*** {name}: {e}; using a procedural cube ***");
            procedural::cube(24)
        }
    }
}

fn main() {
    // `cargo bench --bench train -- [small,medium,paper] [--cpu]`: the presets to time (default
    // small) and whether to leave out the GPU rows.
    let args: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| a != "--bench")
        .collect();
    let presets = args
        .iter()
        .find(|a| !a.starts_with('-'))
        .map_or("small", |s| s.as_str());
    let cpu_only = args.iter().any(|a| a == "--cpu");
    println!("| preset | backend | stage | batch | samples/s | GFLOP/s (fwd+bwd, nominal ×3) |");
    println!("|---|---|---|---|---|---|");
    let gpu = if cpu_only {
        Err(fcl_gpu::Error::NoAdapter("left out (--cpu)".into()))
    } else {
        GpuContext::new()
    };
    for preset in presets.split(',') {
        let cfg = Config::from_name_or_file(preset).expect("a preset: small, medium or paper");
        bench(&cfg, gpu.as_ref().ok().map(|_| ()));
    }
    if let Err(e) = gpu {
        println!("*** GPU rows skipped: {e} ***");
    }
}

fn bench(cfg: &Config, gpu: Option<()>) {
    let cfg = cfg.clone();
    let model = fcl_gpu::net::Model::init(cfg.clone(), 1).unwrap();
    let levels = [NoiseSpec {
        gaussian: 0.2,
        ..Default::default()
    }];
    let mut data = instances("part-lp", 0, &mesh("part-lp"), &levels, 1, &cfg);
    data.extend(instances(
        "cheburashka",
        1,
        &mesh("cheburashka"),
        &levels,
        1,
        &cfg,
    ));
    let samples = epoch_samples(&data, 512, 1, 2, 0);
    for (stage, name) in [(Stage::Mn, "1 (M_n)"), (Stage::Joint, "3 (joint)")] {
        let batches: Vec<_> = samples
            .chunks(64)
            .map(|c| make_batch(&data, c, &cfg))
            .collect();
        let flops: f64 = batches
            .iter()
            .flat_map(|(b, _)| b.valid.iter().map(|&v| cfg.flops_per_patch(v as usize)))
            .sum::<f64>()
            * 3.0;
        // Stage 1 runs only M_n: about 60% of the nominal network; report the full count only for stage 3.
        let rate = |s: f64| {
            if stage == Stage::Joint {
                format!("{:.1}", flops / s / 1e9)
            } else {
                "—".into()
            }
        };
        let _ = batch_grads(&model, &batches[0].0, &batches[0].1, stage);
        // The median of five timed rounds over the same batches (one round is under a second
        // for `small`, too short to read once on a shared machine).
        let mut rounds: Vec<f64> = (0..5)
            .map(|_| {
                let t = Instant::now();
                for (b, tg) in &batches {
                    std::hint::black_box(batch_grads(&model, b, tg, stage));
                }
                t.elapsed().as_secs_f64()
            })
            .collect();
        rounds.sort_by(f64::total_cmp);
        let s = rounds[2];
        println!(
            "| {} | CPU | {name} | 64 | {:.0} | {} |",
            cfg.name,
            samples.len() as f64 / s,
            rate(s)
        );
        if gpu.is_none() {
            continue;
        }
        let ctx = GpuContext::new().unwrap();
        let label = ctx.info.name.clone();
        let mut tr = GpuTrainer::new(
            ctx,
            &model,
            &AdamState::new(&model),
            AdamConfig::default(),
            64,
        )
        .unwrap();
        tr.step(&batches[0].0, &batches[0].1, stage, 1e-4).unwrap();
        let t = Instant::now();
        for (b, tg) in &batches {
            std::hint::black_box(tr.step(b, tg, stage, 1e-4).unwrap());
        }
        let s = t.elapsed().as_secs_f64();
        println!(
            "| {} | GPU ({label}) | {name} | 64 | {:.0} | {} |",
            cfg.name,
            samples.len() as f64 / s,
            rate(s)
        );
    }
}
