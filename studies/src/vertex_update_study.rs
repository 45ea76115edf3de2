//! Vertex-update variants on one pass's filtered normals: for each validation mesh and
//! noise, one plain FCL pass (built-in model, CPU, seed 0) gives the filtered normals; each
//! variant then moves the *noisy* mesh onto them, and the CSV on stdout gives E_a of each
//! result (columns `k<K>t<tangential share>[c<crease°>]l<fidelity λ>r<relaxation rounds>`),
//! and of the update driven by the clean normals (`oracle_*`). The variants: K; a
//! tangential share inside every iteration (towards the ring mean, projected off the vertex
//! normal, or off the filtered normals' crease directions); a fidelity term towards the pass
//! input; relaxation rounds after the update. The study behind the vertex-update decision
//! (docs/method.md, "The vertex update: what was tried").
//!
//! ```sh
//! cargo run --release -p fcl-studies -- vertex_update_study [--noise normal:0.1,...] [--only cow,...] [--data ../shared/data]
//! ```

use fcl_gpu::filter::{relax_tangential, ring_offset, update_vertices};
use fcl_gpu::net::{DenoiseOptions, PassCount};
use fcl_gpu::{cpu, metrics, net::Model, Mesh, Topology};
use glam::Vec3;
use rayon::prelude::*;
use std::fmt::Write as _;

use crate::validation;
use crate::validation::MESHES;

/// How the tangential offset is projected.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Projection {
    /// Off the vertex's area-weighted normal (the relaxation round's tangent plane).
    Plane,
    /// Off the filtered normals' mean and each normal that leaves it by more than the
    /// crease angle (at most three directions): on a crease only along the crease line.
    Crease(f32),
}

#[derive(Clone, Copy, Debug)]
struct Variant {
    k: usize,
    /// Tangential step inside each iteration (share of the way to the ring mean).
    tau: f32,
    proj: Projection,
    /// Fidelity to the pass input.
    lam: f32,
    /// Relaxation rounds (`filter::relax_tangential`, then the update again) after it.
    relax: usize,
}

impl Variant {
    fn name(&self) -> String {
        let proj = match self.proj {
            Projection::Plane => String::new(),
            Projection::Crease(deg) => format!("c{deg}"),
        };
        format!("k{}t{}{proj}l{}r{}", self.k, self.tau, self.lam, self.relax)
    }
}

/// `d` without its components along the mean of `normals` and along each normal's part
/// orthogonal to the directions held, when that part reaches sin(crease angle).
fn along_creases(d: Vec3, normals: &[Vec3], crease_deg: f32) -> Vec3 {
    let mean = normals.iter().sum::<Vec3>().normalize_or_zero();
    let mut basis = vec![mean];
    for &n in normals {
        if basis.len() == 3 {
            break;
        }
        let r = basis.iter().fold(n, |r, b| r - *b * b.dot(n));
        if r.length() >= crease_deg.to_radians().sin() {
            basis.push(r.normalize());
        }
    }
    basis.iter().fold(d, |out, b| out - *b * b.dot(d))
}

/// One Jacobi step of the normal-guided update with a tangential share: the plain step,
/// plus the share of each interior vertex's projected ring offset, both from the step's
/// input.
fn step(m: &mut Mesh, topo: &Topology, normals: &[Vec3], var: Variant) {
    let cur = m.positions.clone();
    update_vertices(&mut m.positions, &m.faces, topo, normals, 1, None, 0.0);
    let faces = &m.faces;
    m.positions.par_iter_mut().enumerate().for_each(|(v, out)| {
        if let Some((n, r)) = ring_offset(&cur, faces, topo, v) {
            *out += var.tau
                * match var.proj {
                    Projection::Plane => r - n * n.dot(r),
                    Projection::Crease(deg) => {
                        let fs = topo.vertex_faces.row(v);
                        let ns: Vec<Vec3> = fs.iter().map(|&f| normals[f as usize]).collect();
                        along_creases(r, &ns, deg)
                    }
                };
        }
    });
}

/// The pass input moved onto `normals` by `var`.
fn apply(input: &Mesh, topo: &Topology, normals: &[Vec3], var: Variant) -> Mesh {
    let mut m = input.clone();
    let update = |m: &mut Mesh| {
        if var.tau == 0.0 && var.lam == 0.0 {
            update_vertices(
                &mut m.positions,
                &input.faces,
                topo,
                normals,
                var.k,
                None,
                0.0,
            );
            return;
        }
        for _ in 0..var.k {
            step(m, topo, normals, var);
            if var.lam > 0.0 {
                // Fidelity: pulled back towards the pass input with weight λ.
                for (p, q) in m.positions.iter_mut().zip(&input.positions) {
                    *p = (*p + var.lam * *q) / (1.0 + var.lam);
                }
            }
        }
    };
    update(&mut m);
    for _ in 0..var.relax {
        relax_tangential(&mut m.positions, &input.faces, topo);
        update(&mut m);
    }
    m
}

/// Runs the study; `argv[0]` is its name, the rest its arguments.
pub fn run(argv: Vec<String>) -> fcl_gpu::Result<()> {
    let args: Vec<String> = argv.into_iter().skip(1).collect();
    let arg = |name: &str| validation::arg(&args, name);
    let noises = arg("--noise")
        .unwrap_or_else(|| "normal:0.1,normal:0.3,normal:0.5,iso:0.3,depth:0.3,corr:0.3".into());
    let only = arg("--only");
    let data = std::path::PathBuf::from(arg("--data").unwrap_or_else(|| "../shared/data".into()));
    let model = Model::builtin();
    let v = |k, tau, proj, lam, relax| Variant {
        k,
        tau,
        proj,
        lam,
        relax,
    };
    let (plane, crease) = (Projection::Plane, Projection::Crease(30.0));
    let variants = [
        v(10, 0.0, plane, 0.0, 0),
        v(10, 0.0, plane, 0.0, 1),
        v(10, 0.1, plane, 0.0, 0),
        v(10, 0.25, plane, 0.0, 0),
        v(10, 0.1, crease, 0.0, 0),
        v(10, 0.1, crease, 0.0, 1),
        v(40, 0.0, plane, 0.05, 0),
        v(40, 0.1, plane, 0.02, 0),
    ];
    let mut out = String::from("mesh,kind,noise,filtered");
    for var in &variants {
        let _ = write!(out, ",{}", var.name());
    }
    out.push_str(",oracle_k10,oracle_k10t0.25,oracle_k10t0.25c30\n");
    print!("{out}");
    for (dir, name) in MESHES {
        if only
            .as_ref()
            .is_some_and(|o| !o.split(',').any(|x| x == name))
        {
            continue;
        }
        let kind = validation::kind(&data, dir, name)?;
        let (clean, topo, truth) = validation::load(&data, dir, name)?;
        for spec in noises.split(',') {
            let noisy = validation::noisy(&clean, spec)?;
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
            for var in [
                v(10, 0.0, plane, 0.0, 0),
                v(10, 0.25, plane, 0.0, 0),
                v(10, 0.25, crease, 0.0, 0),
            ] {
                let m = apply(&noisy, &topo, &truth, var);
                let _ = write!(line, ",{:.3}", metrics::angle_error(&m, &clean).0);
            }
            println!("{line}");
        }
    }
    Ok(())
}
