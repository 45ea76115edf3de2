//! CPU forward of the FCL network: patches/s and achieved GFLOP/s (spec §8 nominal count) for
//! the `small` and `paper` configs on patches cut from a noisy training mesh.
//!
//! `cargo bench --bench forward` — needs ../shared (or FCL_SHARED); falls back to a procedural
//! cube, loudly, without it.

#![allow(missing_docs)] // criterion's macros generate undocumented items

use fcl_gpu::cpu::{self, PassFeatures};
use fcl_gpu::net::{Config, Model};
use fcl_gpu::patch;
use fcl_gpu::{io, noise, procedural, Topology};
use std::path::PathBuf;
use std::time::Instant;

/// fp32 peak of this machine: cores × SIMD lanes × FMA units × 2 FLOPs × clock.
fn peak_gflops() -> (f64, String) {
    let cores = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1) as f64;
    let info = std::fs::read_to_string("/proc/cpuinfo").unwrap_or_default();
    let mhz = info
        .lines()
        .find(|l| l.starts_with("cpu MHz"))
        .and_then(|l| l.split(':').nth(1)?.trim().parse::<f64>().ok())
        .unwrap_or(2000.0);
    let lanes = if info.contains("avx512f") {
        16.0
    } else if info.contains("avx2") {
        8.0
    } else {
        4.0
    };
    // Two FMA pipes per core (Zen 4/5, Intel server cores).
    let fma_units = 2.0;
    let peak = cores * lanes * fma_units * 2.0 * mhz / 1000.0;
    (
        peak,
        format!(
            "{cores} cores × {lanes} lanes × {fma_units} FMA units × 2 × {:.2} GHz",
            mhz / 1000.0
        ),
    )
}

fn main() {
    let shared = std::env::var_os("FCL_SHARED")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared"));
    let path = shared.join("data/train/pulley.obj");
    let (name, clean) = match io::read(&path) {
        Ok(l) => ("pulley".to_string(), l.mesh),
        Err(e) => {
            eprintln!(
                "*** {}: {e}; using a procedural cube instead ***",
                path.display()
            );
            ("procedural cube".to_string(), procedural::cube(64))
        }
    };
    let mesh = noise::add_noise(
        &clean,
        &noise::NoiseSpec {
            gaussian: 0.2,
            seed: 1,
            ..Default::default()
        },
    );
    let topo = Topology::new(&mesh);
    let pf = PassFeatures::new(&mesh, &topo, 20);
    let src = pf.source(&mesh, &topo);
    let (peak, how) = peak_gflops();
    println!("CPU forward on {name} patches (σ = 0.2 noise); fp32 peak {peak:.0} GFLOP/s = {how}");
    println!(
        "| config | patches | mean valid faces | patches/s | GFLOP/s (nominal) | share of peak |"
    );
    println!("|---|---|---|---|---|---|");
    for (cfg, count, reps) in [
        (Config::small(), 2048usize, 5usize),
        (Config::paper(), 512, 3),
    ] {
        let model = Model::init(cfg.clone(), 1).unwrap();
        let step = (mesh.num_faces() / count).max(1);
        let centers: Vec<u32> = (0..count)
            .map(|i| ((i * step) % mesh.num_faces()) as u32)
            .collect();
        let batch = patch::build(&src, &centers, cfg.r, cfg.n);
        let flops: f64 = batch
            .valid
            .iter()
            .map(|&v| cfg.flops_per_patch(v as usize))
            .sum();
        let _ = cpu::forward(&model, &batch); // warm-up
        let mut best = f64::MAX;
        for _ in 0..reps {
            let t = Instant::now();
            std::hint::black_box(cpu::forward(&model, &batch));
            best = best.min(t.elapsed().as_secs_f64());
        }
        let g = flops / best / 1e9;
        println!(
            "| {} | {} | {:.1} | {:.0} | {:.1} | {:.0}% |",
            cfg.name,
            count,
            batch.total_valid() as f64 / count as f64,
            count as f64 / best,
            g,
            100.0 * g / peak
        );
    }
}
