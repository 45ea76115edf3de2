//! Picks `--passes auto`'s rule: for each mesh and noise, one run of P passes (default 3) and, after
//! every pass, E_a and E_v against the clean mesh beside the candidate signals the rule could
//! read: the network's predicted noise angle of that pass's input, how piecewise-flat the
//! filtered normals are (the share of edge-adjacent face pairs whose filtered normals lie
//! within 1° and 2°), the pass's normal shift (mean angle between filtered and input
//! normals), and how smooth the filtered normal field is at the scale of one face (the share
//! of faces within 1° and 2° of the normalised mean of their edge neighbours' normals, and the
//! mean of that angle, degrees: `smooth1`, `smooth2`, `resid_deg`; on curved surfaces as on
//! flat ones). One CSV row per mesh, noise and pass on stdout.
//!
//! ```sh
//! cargo run --release -p fcl-studies -- passes_study ../shared/data/train cow,star normal:0.1,iso:0.4 [P] [plain|shipped]
//! ```
//!
//! The first argument may name several folders, comma separated (each mesh is read from the
//! first that has it). `plain` (the default) runs the spec's pass (no relaxation, no
//! tangential share); `shipped` what `denoise` runs with `--passes P` and no other flag
//! (`--relax auto`, the default tangential share).

use fcl_gpu::cpu;
use fcl_gpu::net::{flat_pair_counts_within, flat_share, DenoiseOptions, PassCount, RelaxCount};
use fcl_gpu::{io, metrics, net::Model, noise::NoiseSpec, Topology};
use glam::Vec3;

/// Shares of edge-adjacent face pairs whose normals lie within each angle (degrees).
fn flat_shares(normals: &[Vec3], topo: &Topology, within_deg: &[f32]) -> Vec<f64> {
    within_deg
        .iter()
        .map(|d| {
            let (flat, pairs) = flat_pair_counts_within(normals, topo, d.to_radians().cos());
            flat_share(flat, pairs)
        })
        .collect()
}

/// Shares of faces whose normal lies within each angle (degrees) of the normalised mean of
/// its edge neighbours' normals, and the mean of that angle (degrees): how smooth the normal
/// field is at the scale of one face, on curved surfaces as on flat ones.
fn smooth_shares(normals: &[Vec3], topo: &Topology, within_deg: &[f32]) -> (Vec<f64>, f64) {
    let mut within = vec![0u64; within_deg.len()];
    let (mut sum, mut faces) = (0.0f64, 0u64);
    for (f, n) in normals.iter().enumerate() {
        let row = topo.face_edge_neighbors.row(f);
        if row.is_empty() {
            continue;
        }
        let mean: Vec3 = row.iter().map(|&g| normals[g as usize]).sum();
        let angle = f64::from(n.angle_between(mean.normalize_or_zero()).to_degrees());
        faces += 1;
        sum += angle;
        for (w, d) in within.iter_mut().zip(within_deg) {
            *w += u64::from(angle <= f64::from(*d));
        }
    }
    (
        within.into_iter().map(|c| flat_share(c, faces)).collect(),
        if faces == 0 { 0.0 } else { sum / faces as f64 },
    )
}

/// Runs the study; `args[0]` is its name, the rest its arguments.
pub fn run(args: Vec<String>) -> fcl_gpu::Result<()> {
    let dirs: Vec<std::path::PathBuf> = args
        .get(1)
        .map_or("../shared/data/train", |s| s)
        .split(',')
        .map(std::path::PathBuf::from)
        .collect();
    let meshes = args.get(2).map_or("cow,star", |s| s);
    let specs = args.get(3).map_or("normal:0.1,normal:0.5", |s| s);
    let passes: usize = args
        .get(4)
        .map_or(Ok(3), |s| s.parse())
        .expect("a pass count");
    let opts = match args.get(5).map_or("plain", |s| s) {
        "plain" => PassCount::Fixed(passes).apply(DenoiseOptions::plain()),
        "shipped" => DenoiseOptions::from_counts(PassCount::Fixed(passes), RelaxCount::Auto, None),
        other => panic!("'{other}': plain or shipped"),
    };
    let model = Model::builtin();
    println!(
        "mesh,noise,pass,e_a,e_v,pred_input_deg,flat1,flat2,noisy_flat1,noisy_flat2,shift_deg,smooth1,smooth2,resid_deg"
    );
    for name in meshes.split(',') {
        let path = dirs
            .iter()
            .map(|d| d.join(format!("{name}.obj")))
            .find(|p| p.exists())
            .unwrap_or_else(|| panic!("{name}.obj in none of {dirs:?}"));
        let clean = io::read(&path)?.mesh;
        let topo = Topology::new(&clean);
        for spec in specs.split(',') {
            let spec: NoiseSpec = spec.parse().map_err(fcl_gpu::Error::Invalid)?;
            let noisy = fcl_gpu::noise::add_noise(&clean, &spec.clone().with_seed(0));
            let noisy_flat = flat_shares(&noisy.face_normals(), &topo, &[1.0, 2.0]);
            let mut rows = Vec::new();
            let (_, stats) = cpu::denoise_observed(
                &noisy,
                &topo,
                &model,
                &opts,
                &|_, _| {},
                &mut |pass, mesh, filtered| {
                    let scores = metrics::evaluate(mesh, &clean).expect("same topology");
                    let flat = flat_shares(filtered, &topo, &[1.0, 2.0]);
                    let smooth = smooth_shares(filtered, &topo, &[1.0, 2.0]);
                    rows.push((pass, scores.e_a, scores.e_v, flat, smooth));
                },
            );
            for (pass, e_a, e_v, flat, (smooth, resid)) in rows {
                println!(
                    "{name},{spec},{},{e_a:.3},{:.4},{:.2},{:.4},{:.4},{:.4},{:.4},{:.3},{:.4},{:.4},{resid:.3}",
                    pass + 1,
                    e_v * 1e3,
                    stats.pass_signals[pass].noise_deg,
                    flat[0],
                    flat[1],
                    noisy_flat[0],
                    noisy_flat[1],
                    stats.pass_signals[pass].shift_deg,
                    smooth[0],
                    smooth[1],
                );
            }
        }
    }
    Ok(())
}
