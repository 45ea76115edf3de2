//! Vertex-update variants on one pass's filtered normals: for each validation mesh and
//! noise, one plain FCL pass (built-in model, CPU, seed 0) gives the filtered normals; each
//! variant then moves the *noisy* mesh onto them, and the CSV on stdout gives E_a of each
//! result (columns `k<K>t<tangential share>l<fidelity λ>r<relaxation rounds>`), and of the
//! update driven by the clean normals (`oracle_*`). The study behind the tangential share
//! (docs/method.md, "The vertex update").
//!
//! ```sh
//! cargo run --release --example vertex_update_study -- [--noise normal:0.1,...] [--only cow,...]
//! ```

use fcl_gpu::filter::{relax_tangential, update_vertices};
use fcl_gpu::net::{DenoiseOptions, PassCount};
use fcl_gpu::{cpu, io, metrics, net::Model, noise::NoiseSpec, Mesh, Topology};
use glam::Vec3;
use std::fmt::Write as _;

const MESHES: [(&str, &str, &str); 9] = [
    ("train", "cow", "organic"),
    ("train", "joint", "CAD"),
    ("train", "star", "CAD"),
    ("train", "lucy", "organic"),
    ("validation-extra", "girl", "organic"),
    ("validation-extra", "snoopy", "organic"),
    ("validation-extra", "armor-cat", "organic"),
    ("validation-extra", "building", "CAD"),
    ("validation-extra", "buildings-merged", "CAD"),
];

#[derive(Clone, Copy, Debug)]
struct Variant {
    k: usize,
    /// Tangential step inside each iteration (share of the way to the ring mean).
    tau: f32,
    /// Fidelity to the pass input.
    lam: f32,
    /// Existing relax rounds after the update.
    relax: usize,
}

/// The pass input moved onto `normals` by `var`.
fn apply(input: &Mesh, topo: &Topology, normals: &[Vec3], var: Variant) -> Mesh {
    let mut m = input.clone();
    let faces = &input.faces;
    if var.lam == 0.0 {
        update_vertices(&mut m.positions, faces, topo, normals, var.k, None, var.tau);
    } else {
        // Fidelity: each step's result pulled back towards the pass input, weight λ (the
        // fixed point balances the normal term against λ (x − x⁰)).
        let x0 = input.positions.clone();
        for _ in 0..var.k {
            update_vertices(&mut m.positions, faces, topo, normals, 1, None, var.tau);
            for (p, q) in m.positions.iter_mut().zip(&x0) {
                *p = (*p + var.lam * *q) / (1.0 + var.lam);
            }
        }
    }
    for _ in 0..var.relax {
        relax_tangential(&mut m.positions, faces, topo);
        update_vertices(&mut m.positions, faces, topo, normals, var.k, None, var.tau);
    }
    m
}

fn main() -> fcl_gpu::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let arg = |name: &str| {
        args.iter()
            .position(|a| a == name)
            .and_then(|i| args.get(i + 1))
            .cloned()
    };
    let noises = arg("--noise")
        .unwrap_or_else(|| "normal:0.1,normal:0.3,normal:0.5,iso:0.3,depth:0.3,corr:0.3".into());
    let only = arg("--only");
    let data = std::path::PathBuf::from("../shared/data");
    let model = Model::builtin();
    let v = |k, tau, lam, relax| Variant { k, tau, lam, relax };
    let variants = [
        v(10, 0.0, 0.0, 0),
        v(10, 0.0, 0.0, 1),
        v(10, 0.1, 0.0, 0),
        v(10, 0.25, 0.0, 0),
        v(10, 0.1, 0.0, 1),
        v(40, 0.0, 0.05, 0),
        v(40, 0.1, 0.02, 0),
    ];
    let mut out = String::from("mesh,kind,noise,filtered");
    for var in &variants {
        let _ = write!(out, ",k{}t{}l{}r{}", var.k, var.tau, var.lam, var.relax);
    }
    out.push_str(",oracle_base,oracle_t0.25\n");
    print!("{out}");
    for (dir, name, kind) in MESHES {
        if only
            .as_ref()
            .is_some_and(|o| !o.split(',').any(|x| x == name))
        {
            continue;
        }
        let clean = io::read(&data.join(dir).join(format!("{name}.obj")))?.mesh;
        let topo = Topology::new(&clean);
        let truth = clean.face_normals();
        for spec in noises.split(',') {
            let parsed: NoiseSpec = spec.parse().map_err(fcl_gpu::Error::Invalid)?;
            let noisy = fcl_gpu::noise::add_noise(&clean, &parsed.with_seed(0));
            let opts = PassCount::Fixed(1).apply(DenoiseOptions::plain());
            let mut filtered = Vec::new();
            cpu::denoise_observed(&noisy, &topo, &model, &opts, &|_, _| {}, &mut |_, _, f| {
                filtered = f.to_vec()
            });
            let mut line = format!(
                "{name},{kind},{spec},{:.3}",
                metrics::angle_error_normals(&filtered, &truth).0
            );
            for var in &variants {
                let m = apply(&noisy, &topo, &filtered, *var);
                let _ = write!(line, ",{:.3}", metrics::angle_error(&m, &clean).0);
            }
            for var in [v(10, 0.0, 0.0, 0), v(10, 0.25, 0.0, 0)] {
                let m = apply(&noisy, &topo, &truth, var);
                let _ = write!(line, ",{:.3}", metrics::angle_error(&m, &clean).0);
            }
            println!("{line}");
        }
    }
    Ok(())
}
