//! BNF throughput (face·iterations per second) on a 100k-face training mesh, noised.
//!
//! `cargo bench --bench bnf` — needs ../shared (or FCL_SHARED); falls back to a procedural
//! 97k-face cube, loudly, without it.

#![allow(missing_docs)] // criterion's macros generate undocumented items

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use fcl_gpu::filter::{bilateral_normals, bnf_with, BnfParams};
use fcl_gpu::{io, noise, procedural, Mesh, Topology};
use std::path::PathBuf;

fn mesh() -> (String, Mesh) {
    let shared = std::env::var_os("FCL_SHARED")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared"));
    let p = shared.join("data/train/pulley.obj");
    let clean = match io::read(&p) {
        Ok(l) => (String::from("pulley (100k faces)"), l.mesh),
        Err(e) => {
            eprintln!(
                "*** {}: {e}; using a procedural cube instead ***",
                p.display()
            );
            (
                String::from("procedural cube (97k faces)"),
                procedural::cube(90),
            )
        }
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

fn bench(c: &mut Criterion) {
    let (name, m) = mesh();
    let topo = Topology::new(&m);
    let params = BnfParams::default();
    let mut g = c.benchmark_group(format!("bnf/{name}"));
    g.sample_size(10);
    // Throughput unit: one face through one normal iteration.
    g.throughput(Throughput::Elements(
        (m.num_faces() * params.normal_iters) as u64,
    ));
    g.bench_function("normal filtering (20 iterations)", |b| {
        b.iter(|| bilateral_normals(&m, &topo, &params))
    });
    g.bench_function("full BNF (20 normal + 10 vertex iterations)", |b| {
        b.iter(|| bnf_with(&m, &topo, &params))
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
