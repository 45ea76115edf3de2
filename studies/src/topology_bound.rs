//! What the topology bound buys (docs/benchmarks.md, "Hostile topology"): for a fan of N faces
//! around one vertex, one triangle repeated N times and an ordinary noisy cube of about N
//! faces, the time and peak memory of preparing a denoise (adjacency and every patch: the
//! work that grew with the faces around a vertex) and, up to `--pass-max` faces, of one whole
//! CPU pass with the built-in model. Each case runs in a child process of its own, so its
//! peak resident memory (VmHWM) is its own. One CSV row per case on stdout.
//!
//! ```sh
//! cargo run --release -p fcl-studies -- topology_bound [--sizes 2000,10000,100000,1000000] [--pass-max 100000]
//! ```

use crate::validation;
use fcl_gpu::net::{DenoiseOptions, Model};
use fcl_gpu::{cpu, noise, patch, procedural, Error, Mesh, Topology};
use glam::Vec3;
use std::time::Instant;

/// A fan of `n` faces around vertex 0, its rim rippled a little so the faces have normals
/// to filter.
fn fan(n: usize) -> Mesh {
    let mut p = vec![Vec3::ZERO];
    p.extend((0..n).map(|k| {
        let a = std::f32::consts::TAU * k as f32 / n as f32;
        Vec3::new(a.cos(), a.sin(), 0.01 * (7.0 * k as f32).sin())
    }));
    let n32 = n as u32;
    let faces = (0..n32).map(|k| [0, 1 + k, 1 + (k + 1) % n32]).collect();
    Mesh::new(p, faces).expect("a fan")
}

/// The mesh of one case.
fn shape(name: &str, n: usize) -> fcl_gpu::Result<Mesh> {
    Ok(match name {
        "fan" => fan(n),
        "repeated" => Mesh::new(vec![Vec3::ZERO, Vec3::X, Vec3::Y], vec![[0, 1, 2]; n])?,
        "ordinary" => {
            // A cube of 12 k² faces, the nearest to n, with per-vertex noise.
            let k = ((n as f64 / 12.0).sqrt().round() as usize).max(1);
            noise::add_noise(
                &procedural::cube(k),
                &"normal:0.2"
                    .parse::<noise::NoiseSpec>()
                    .map_err(Error::Invalid)?,
            )
        }
        s => {
            return Err(Error::Invalid(format!(
                "shape '{s}': fan, repeated or ordinary"
            )))
        }
    })
}

/// Peak resident memory of this process so far, KiB.
fn peak_kb() -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmHWM:"))
                .and_then(|l| l.split_whitespace().nth(1)?.parse().ok())
        })
        .unwrap_or(0)
}

/// The child: one case, one line `faces,seconds,peak_kb`.
fn child(name: &str, n: usize, mode: &str) -> fcl_gpu::Result<()> {
    let mesh = shape(name, n)?;
    let model = Model::builtin();
    let base = peak_kb();
    let t0 = Instant::now();
    match mode {
        "prepare" => {
            let topo = Topology::new(&mesh);
            let centers: Vec<u32> = (0..mesh.num_faces() as u32).collect();
            let centroids = mesh.face_centroids();
            let (r, slots) = (model.config.r, model.config.n);
            // In blocks, as a denoise lays them out.
            let mut rows = 0usize;
            for block in centers.chunks(8192) {
                rows += patch::layout(&topo, &centroids, block, r, slots).total_valid();
            }
            std::hint::black_box(rows);
        }
        "pass" => {
            let topo = Topology::new(&mesh);
            let (out, _) = cpu::denoise(&mesh, &topo, &model, &DenoiseOptions::plain(), &|_, _| {});
            std::hint::black_box(out);
        }
        m => return Err(Error::Invalid(format!("mode '{m}': prepare or pass"))),
    }
    let secs = t0.elapsed().as_secs_f64();
    println!("{},{secs:.3},{},{}", mesh.num_faces(), peak_kb(), base);
    Ok(())
}

/// Runs the study; `args[0]` is its name, the rest its arguments.
pub fn run(args: Vec<String>) -> fcl_gpu::Result<()> {
    if args.get(1).map(String::as_str) == Some("--child") {
        let n = args[3].parse().map_err(|_| Error::Invalid("N".into()))?;
        return child(&args[2], n, &args[4]);
    }
    let rest = &args[1..];
    let sizes: Vec<usize> = validation::arg(rest, "--sizes")
        .unwrap_or_else(|| "2000,10000,100000,1000000".into())
        .split(',')
        .map(|s| {
            s.trim()
                .parse()
                .map_err(|_| Error::Invalid(format!("size '{s}'")))
        })
        .collect::<fcl_gpu::Result<_>>()?;
    let pass_max: usize = validation::arg(rest, "--pass-max")
        .map_or(Ok(100_000), |s| s.parse())
        .map_err(|_| Error::Invalid("--pass-max N".into()))?;
    let exe = std::env::current_exe().map_err(|e| Error::Invalid(e.to_string()))?;
    println!("shape,n,mode,faces,seconds,faces_per_s,peak_mb,baseline_mb");
    for &n in &sizes {
        for mode in ["prepare", "pass"] {
            if mode == "pass" && n > pass_max {
                continue;
            }
            for name in ["ordinary", "fan", "repeated"] {
                let out = std::process::Command::new(&exe)
                    .args([&args[0], "--child", name, &n.to_string(), mode])
                    .output()
                    .map_err(|e| Error::Invalid(e.to_string()))?;
                let line = String::from_utf8_lossy(&out.stdout).trim().to_string();
                let f: Vec<f64> = line.split(',').filter_map(|x| x.parse().ok()).collect();
                if !out.status.success() || f.len() != 4 {
                    println!(
                        "{name},{n},{mode},failed: {:?} {}",
                        out.status,
                        String::from_utf8_lossy(&out.stderr).trim()
                    );
                    continue;
                }
                println!(
                    "{name},{n},{mode},{},{:.3},{:.0},{:.1},{:.1}",
                    f[0],
                    f[1],
                    f[0] / f[1].max(1e-9),
                    f[2] / 1024.0,
                    f[3] / 1024.0
                );
            }
        }
    }
    Ok(())
}
