//! Mesh loading throughput (faces per second) for OBJ, binary PLY and GLB of a 100k-face mesh.
//!
//! `cargo bench --bench load`.

#![allow(missing_docs)] // criterion's macros generate undocumented items

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use fcl_gpu::{io, procedural};

fn bench(c: &mut Criterion) {
    let m = procedural::cube(90);
    let dir = tempfile::tempdir().unwrap();
    let mut g = c.benchmark_group(format!("load/{} faces", m.num_faces()));
    g.sample_size(10);
    g.throughput(Throughput::Elements(m.num_faces() as u64));
    for ext in ["obj", "ply", "glb", "stl"] {
        let p = dir.path().join(format!("m.{ext}"));
        io::write_mesh(&m, &p).unwrap();
        g.bench_function(ext, |b| b.iter(|| io::read(&p).unwrap()));
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
