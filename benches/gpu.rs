//! GPU benchmarks, printed beside the CPU reference's figures from the same run:
//! the GEMM kernel's GFLOP/s, and whole-denoise throughput (faces/s) with GPU time against
//! wall time (idle gaps and transfers show up as the difference).
//!
//! `cargo bench --bench gpu`. On a software adapter (lavapipe) the default sizes are reduced
//! (`small` on a ~6k-face mesh); `FCL_BENCH_FULL=1` runs `small` and `paper` on ~25k- and
//! ~100k-face meshes (training meshes from ../shared when present), which is what a real GPU gets.

#![allow(missing_docs)] // criterion's macros generate undocumented items

use fcl_gpu::cpu;
use fcl_gpu::gpu::kernels::Kernels;
use fcl_gpu::gpu::ops::gemm_flops;
use fcl_gpu::gpu::{report, GpuContext, GpuDenoiser};
use fcl_gpu::net::DenoiseOptions;
use fcl_gpu::net::{Config, Model};
use fcl_gpu::{io, noise, procedural, Mesh, Topology};
use rayon::prelude::*;
use std::path::PathBuf;
use std::time::Instant;

fn bench_gemm(ctx: &GpuContext, rows: usize, k: usize, out: usize) {
    // The GPU side is the report's measurement (checked against the CPU before timing).
    let kernels = Kernels::new(&ctx.device);
    let gpu_s = report::gemm_seconds(ctx, &kernels, rows, k, out).unwrap();
    let (x, w) = report::gemm_operands(rows, k, out);
    // CPU: the same product with the gemm crate, rows split over the cores.
    let mut yc = vec![0.0f32; rows * out];
    let t = Instant::now();
    let per = rows.div_ceil(rayon::current_num_threads() * 4);
    yc.par_chunks_mut(per * out)
        .enumerate()
        .for_each(|(i, ych)| {
            let r = ych.len() / out;
            cpu::gemm_xwt(ych, out, &x[i * per * k..], k, &w, k, r, k, out, false);
        });
    let cpu_s = t.elapsed().as_secs_f64();
    let f = gemm_flops(rows, k, out);
    println!(
        "| GEMM {rows}×{k}×{out} | {:.1} GFLOP/s ({:.0} ms) | {:.1} GFLOP/s ({:.0} ms) |",
        f / gpu_s / 1e9,
        gpu_s * 1e3,
        f / cpu_s / 1e9,
        cpu_s * 1e3
    );
}

fn mesh(name: &str, fallback: usize) -> (String, Mesh) {
    let shared = std::env::var_os("FCL_SHARED")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared"));
    let clean = match io::read(&shared.join(format!("data/train/{name}.obj"))) {
        Ok(l) => (name.to_string(), l.mesh),
        Err(_) => (
            format!("procedural cube({fallback})"),
            procedural::cube(fallback),
        ),
    };
    let noisy = noise::add_noise(
        &clean.1,
        &noise::NoiseSpec {
            gaussian: 0.2,
            seed: 1,
            ..Default::default()
        },
    );
    (clean.0, noisy)
}

fn bench_denoise(cfg: Config, name: &str, m: &Mesh) {
    let model = Model::init(cfg.clone(), 1).unwrap();
    let opts = DenoiseOptions::plain();
    let mut g = GpuDenoiser::with_own_device(&model).unwrap();
    let timed = g.set_profiling(true);
    let prepared = g.prepare_owned(m).unwrap();
    let t = Instant::now();
    g.denoise_prepared(m, &prepared, &opts).unwrap();
    let wall = t.elapsed().as_secs_f64();
    let gpu_s = g.last_gpu_seconds().filter(|_| timed);
    let topo = Topology::new(m);
    let t = Instant::now();
    let (_, st) = cpu::denoise(m, &topo, &model, &opts, &|_, _| {});
    let cpu_s = t.elapsed().as_secs_f64();
    let nf = m.num_faces() as f64;
    println!(
        "| denoise {} on {name} ({} faces, {} chunks) | {:.0} faces/s, {:.1} GFLOP/s; GPU time {} | {:.0} faces/s, {:.1} GFLOP/s network |",
        cfg.name,
        m.num_faces(),
        prepared.chunks(),
        nf / wall,
        prepared.flops_per_pass / wall / 1e9,
        gpu_s.map_or("n/a".into(), |s| format!("{:.2} s of {:.2} s wall ({:.2}×)", s, wall, wall / s)),
        nf / cpu_s,
        st.gflops()
    );
}

fn main() {
    let ctx = match GpuContext::new() {
        Ok(c) => c,
        Err(e) => {
            eprintln!("*** SKIPPED: {e} ***");
            return;
        }
    };
    let software = ctx.info.device_type == wgpu::DeviceType::Cpu;
    let full = std::env::var("FCL_BENCH_FULL").as_deref() == Ok("1") || !software;
    println!("GPU: {}", ctx.describe());
    println!("| what | GPU | CPU reference (2 cores) |");
    println!("|---|---|---|");
    bench_gemm(&ctx, 8192, 512, 1024);
    bench_gemm(&ctx, 16384, 128, 128);
    if full {
        let (n25, m25) = mesh("pyramid", 46);
        let (n100, m100) = mesh("pulley", 91);
        for cfg in [Config::small(), Config::paper()] {
            bench_denoise(cfg.clone(), &n25, &m25);
            bench_denoise(cfg, &n100, &m100);
        }
    } else {
        let m = noise::add_noise(
            &procedural::cube(22),
            &noise::NoiseSpec {
                gaussian: 0.2,
                seed: 1,
                ..Default::default()
            },
        );
        bench_denoise(Config::small(), "procedural cube(22)", &m);
    }
}
