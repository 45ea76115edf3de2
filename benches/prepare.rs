//! Chunk planning on a 1-million-face mesh: `cargo bench --bench prepare`.
//!
//! Builds a procedural 1M-face cube, runs `GpuDenoiser::prepare` (patch layout on the CPU,
//! chunking by the device's storage-binding limit, all GPU buffers allocated) and prints the
//! chunk count, the largest per-row buffer against the binding limit, the time, and the
//! process's peak memory. It does not run the network: on lavapipe that takes most of an hour.

#![allow(missing_docs)] // criterion's macros generate undocumented items

use fcl_gpu::gpu::network::widest_row;
use fcl_gpu::gpu::GpuDenoiser;
use fcl_gpu::net::{Config, Model};
use fcl_gpu::procedural;
use std::time::Instant;

fn peak_rss_mib() -> f64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmHWM:"))
                .and_then(|l| l.split_whitespace().nth(1)?.parse::<f64>().ok())
        })
        .map_or(f64::NAN, |kb| kb / 1024.0)
}

fn main() {
    let model = Model::init(Config::small(), 0).unwrap();
    let g = match GpuDenoiser::with_own_device(&model) {
        Ok(g) => g,
        Err(e) => {
            eprintln!("*** SKIPPED: {e} ***");
            return;
        }
    };
    let mesh = procedural::cube(289);
    let limit = g.device().limits().max_storage_buffer_binding_size;
    let t = Instant::now();
    let p = g.prepare_owned(&mesh).unwrap();
    let secs = t.elapsed().as_secs_f64();
    let rows = p.max_rows();
    let widest = 4 * rows * widest_row(&model.config);
    println!("adapter: {}", g.adapter().unwrap_or_default());
    println!(
        "{} faces → {} chunks; largest chunk {} rows, {} patches; widest per-row buffer {:.1} MiB of the {:.0} MiB binding limit; prepare {:.1} s; peak RSS {:.0} MiB",
        mesh.num_faces(),
        p.chunks(),
        rows,
        p.max_patches(),
        widest as f64 / (1 << 20) as f64,
        limit as f64 / (1 << 20) as f64,
        secs,
        peak_rss_mib()
    );
    assert!(widest as u64 <= limit);
}
