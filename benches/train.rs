//! Training throughput on the CPU: samples/s and achieved GFLOP/s (forward + backward) of the
//! joint stage for `small`, on patches from two noisy training meshes (procedural fallback).
//!
//! `cargo bench --bench train`. FLOPs: the spec §8 nominal forward count × 3 (the backward
//! of every dense layer is two products of the forward's size: dX and dW).

use fcl_gpu::model::Config;
use fcl_gpu::noise::NoiseSpec;
use fcl_gpu::train::backward::Stage;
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
    let cfg = Config::small();
    let model = fcl_gpu::model::Model::init(cfg.clone(), 1).unwrap();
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
    println!("| stage | batch | samples/s | GFLOP/s (fwd+bwd, nominal ×3) |");
    println!("|---|---|---|---|");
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
        let _ = batch_grads(&model, &batches[0].0, &batches[0].1, stage);
        let t = Instant::now();
        for (b, tg) in &batches {
            std::hint::black_box(batch_grads(&model, b, tg, stage));
        }
        let s = t.elapsed().as_secs_f64();
        // Stage 1 runs only M_n: about 60% of the nominal network; report the full count only for stage 3.
        let g = if stage == Stage::Joint {
            format!("{:.1}", flops / s / 1e9)
        } else {
            "—".into()
        };
        println!("| {name} | 64 | {:.0} | {g} |", samples.len() as f64 / s);
    }
}
