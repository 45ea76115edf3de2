//! The CPU backend: the reference network ([`forward()`], module [`mod@forward`]), its building blocks ([`ops`]), the
//! training forward and hand-derived backward ([`grad_ops`], [`training`]), and the whole
//! denoise pipeline ([`denoise`]). Every WGSL kernel is tested against the functions here.

pub mod forward;
pub mod gemm;
pub mod grad_ops;
pub mod ops;
mod simd;
pub mod training;

pub use forward::{forward, forward_serial, Outputs};
pub use ops::*;

use crate::features::{mean_filter_angle, mean_filter_normals};
use crate::filter::update_vertices;
use crate::net::{
    auto_continue, flat_pair_counts, flat_share, normal_shift_deg, normal_shift_sum,
    plan_tangential, predicted_noise_deg, presmoothed, probe_sample, probe_signals,
    tangential_ratio, DenoiseOptions, DenoiseStats, Model, PassSignals, TangentialPlan,
};
use crate::patch::{self, PatchSource};
use crate::{Mesh, Topology};
use glam::Vec3;

/// Per-pass inputs of the network: noisy normals, centroids and a^M of the current mesh.
pub struct PassFeatures {
    /// Face normals.
    pub normals: Vec<Vec3>,
    /// Face centroids.
    pub centroids: Vec<Vec3>,
    /// a^M per face, radians.
    pub angle: Vec<f32>,
}

impl PassFeatures {
    /// Computes them for `mesh` (spec §2 with I = `mean_iters`).
    pub fn new(mesh: &Mesh, topo: &Topology, mean_iters: usize) -> Self {
        let normals = mesh.face_normals();
        let mean = mean_filter_normals(mesh, topo, mean_iters);
        Self {
            angle: mean_filter_angle(&normals, &mean),
            centroids: mesh.face_centroids(),
            normals,
        }
    }

    /// What patches of `mesh` are cut from with these features.
    pub fn source<'a>(&'a self, mesh: &'a Mesh, topo: &'a Topology) -> PatchSource<'a> {
        PatchSource {
            topo,
            positions: &mesh.positions,
            faces: &mesh.faces,
            normals: &self.normals,
            centroids: &self.centroids,
            angle: &self.angle,
        }
    }
}

/// FCL denoising on the CPU: P passes of features → patches → network → filtered normals →
/// K vertex iterations. `progress(done, total)` is called after each chunk.
pub fn denoise(
    mesh: &Mesh,
    topo: &Topology,
    model: &Model,
    opts: &DenoiseOptions,
    progress: &dyn Fn(usize, usize),
) -> (Mesh, DenoiseStats) {
    denoise_observed(mesh, topo, model, opts, progress, &mut |_, _, _| {})
}

/// [`denoise`], calling `after_pass(pass, mesh, filtered_normals)` after each pass's vertex
/// update (studies read every pass of one run instead of re-running shorter ones).
pub fn denoise_observed(
    mesh: &Mesh,
    topo: &Topology,
    model: &Model,
    opts: &DenoiseOptions,
    progress: &dyn Fn(usize, usize),
    after_pass: &mut dyn FnMut(usize, &Mesh, &[Vec3]),
) -> (Mesh, DenoiseStats) {
    denoise_run(mesh, topo, model, opts, progress, after_pass, &|| true)
        .expect("a run that always keeps going finishes")
}

/// [`denoise`] that asks `keep_going()` before every chunk of patches (and so between
/// passes): `None` as soon as it answers false (an interrupt from a host such as Python).
pub fn denoise_until(
    mesh: &Mesh,
    topo: &Topology,
    model: &Model,
    opts: &DenoiseOptions,
    progress: &dyn Fn(usize, usize),
    keep_going: &dyn Fn() -> bool,
) -> Option<(Mesh, DenoiseStats)> {
    denoise_run(
        mesh,
        topo,
        model,
        opts,
        progress,
        &mut |_, _, _| {},
        keep_going,
    )
}

fn denoise_run(
    mesh: &Mesh,
    topo: &Topology,
    model: &Model,
    opts: &DenoiseOptions,
    progress: &dyn Fn(usize, usize),
    after_pass: &mut dyn FnMut(usize, &Mesh, &[Vec3]),
    keep_going: &dyn Fn() -> bool,
) -> Option<(Mesh, DenoiseStats)> {
    let stopped = std::cell::Cell::new(false);
    let keep_going = || {
        let go = !stopped.get() && keep_going();
        stopped.set(!go);
        go
    };
    let t0 = std::time::Instant::now();
    let mut stats = DenoiseStats {
        faces: mesh.num_faces(),
        ..Default::default()
    };
    // A nearly clean sliver-made part: the auto rules give way to one plain pass (as on
    // the GPU).
    let (guarded, slivers) = crate::net::guard_slivers(mesh, || topo, opts);
    let opts = &guarded;
    stats.slivers = slivers;
    // `--relax auto`: the probe (the network on a sample of the input's patches) decides
    // before the one run (as on the GPU).
    let (plan, decision) = plan_tangential(
        opts,
        || tangential_ratio(mesh, topo),
        || Ok::<_, std::convert::Infallible>(probe(mesh, topo, model, opts.chunk, &mut stats)),
    )
    .unwrap_or_else(|never| match never {});
    let run = Run {
        mesh,
        topo,
        model,
        opts,
        plan,
        keep_going: &keep_going,
    };
    let cur = run.passes(&mut stats, progress, after_pass);
    if stopped.get() {
        return None;
    }
    stats.tangential = decision;
    stats.seconds = t0.elapsed().as_secs_f64();
    Some((cur, stats))
}

/// One run of the passes with a fixed tangential plan.
struct Run<'a> {
    mesh: &'a Mesh,
    topo: &'a Topology,
    model: &'a Model,
    opts: &'a DenoiseOptions,
    plan: TangentialPlan,
    /// Asked before every chunk; false ends the run (its result is then discarded).
    keep_going: &'a dyn Fn() -> bool,
}

impl Run<'_> {
    /// The passes (their signals replace any in `stats`); stops early, returning the mesh as
    /// it stands, when `keep_going` says so.
    fn passes(
        &self,
        stats: &mut DenoiseStats,
        progress: &dyn Fn(usize, usize),
        after_pass: &mut dyn FnMut(usize, &Mesh, &[Vec3]),
    ) -> Mesh {
        let (mesh, topo, model, opts, plan) =
            (self.mesh, self.topo, self.model, self.opts, self.plan);
        let cfg = &model.config;
        let nf = mesh.num_faces();
        // Pre-smoothing moves only the positions (the patch layout below still comes from the
        // input, as on the GPU).
        let mut cur = presmoothed(mesh, plan.presmooth).unwrap_or_else(|| mesh.clone());
        let total = nf * opts.passes;
        // Patch membership and order come from the input mesh and stay fixed over the passes (the
        // GPU uploads them once); each chunk's layout is rebuilt from these centroids, so memory
        // stays bounded by the chunk size.
        let layout_centroids = mesh.face_centroids();
        let chunk = opts.chunk.max(1);
        let since = |t: std::time::Instant| t.elapsed().as_secs_f64();
        stats.pass_signals.clear();
        for pass in 0..opts.passes {
            let t = std::time::Instant::now();
            let pf = PassFeatures::new(&cur, topo, cfg.mean_iters);
            stats.features_seconds += since(t);
            let src = pf.source(&cur, topo);
            let mut filtered = Vec::with_capacity(nf);
            let mut one_minus_wn = 0.0f64;
            for start in (0..nf).step_by(chunk) {
                if !(self.keep_going)() {
                    return cur;
                }
                let centers: Vec<u32> = (start as u32..(start + chunk).min(nf) as u32).collect();
                let (normals, noise) =
                    network_chunk(model, topo, &layout_centroids, &centers, &pf, &src, stats);
                filtered.extend(normals);
                one_minus_wn += noise;
                progress(pass * nf + start + centers.len(), total);
            }
            // The vertex update, then `relax` rounds of one relaxation step and the update again.
            let t = std::time::Instant::now();
            for round in 0..=plan.relax {
                if round > 0 {
                    crate::filter::relax_tangential(&mut cur.positions, &cur.faces, topo);
                }
                update_vertices(
                    &mut cur.positions,
                    &cur.faces,
                    topo,
                    &filtered,
                    opts.vertex_iters,
                    None,
                    opts.tangential,
                );
            }
            stats.vertex_seconds += since(t);
            let (flat, pairs) = flat_pair_counts(&filtered, topo);
            let signals = PassSignals {
                noise_deg: cfg.rule_noise_deg(predicted_noise_deg(one_minus_wn, nf)),
                flat_share: flat_share(flat, pairs),
                shift_deg: normal_shift_deg(normal_shift_sum(&filtered, &pf.normals), nf),
            };
            stats.pass_signals.push(signals);
            after_pass(pass, &cur, &filtered);
            if opts.auto_passes && !auto_continue(opts.passes, &stats.pass_signals) {
                break;
            }
        }
        cur
    }
}

/// The network on the patches centred on `centers` (laid out from `layout_centroids`, with
/// the features of `pf` / `src`): their filtered centre normals, in `centers`' order, and
/// Σ (1 − W^n) over the centres. Times, FLOPs and patches add to `stats`. One chunk of a pass,
/// or of the probe.
fn network_chunk(
    model: &Model,
    topo: &Topology,
    layout_centroids: &[Vec3],
    centers: &[u32],
    pf: &PassFeatures,
    src: &PatchSource,
    stats: &mut DenoiseStats,
) -> (Vec<Vec3>, f64) {
    let cfg = &model.config;
    let since = |t: std::time::Instant| t.elapsed().as_secs_f64();
    let t = std::time::Instant::now();
    let mut batch = patch::layout(topo, layout_centroids, centers, cfg.r, cfg.n);
    patch::fill_features(&mut batch, src);
    stats.patch_seconds += since(t);
    let t = std::time::Instant::now();
    let out = forward(model, &batch);
    stats.network_seconds += since(t);
    stats.flops += batch
        .valid
        .iter()
        .map(|&v| cfg.flops_per_patch(v as usize))
        .sum::<f64>();
    let t = std::time::Instant::now();
    let filtered = filter_normals(&batch, &out.coeff, &pf.normals);
    stats.filter_seconds += since(t);
    stats.patches += batch.len();
    // Slot 0 of each patch is its centre face.
    let one_minus_wn = (0..batch.len())
        .map(|p| 1.0 - out.wn[p * batch.n] as f64)
        .sum::<f64>();
    (filtered, one_minus_wn)
}

/// `--relax auto`'s probe: the network on the [`probe_sample`]'s patches of the input, in
/// chunks of `chunk`, and the signals a plain first pass would show, estimated from them
/// ([`probe_signals`]; the GPU runs the same sample). Its work counts in `stats`. Public for
/// studies that compare it with a whole pass (`studies/src/relax_probe_study.rs`).
pub fn probe(
    mesh: &Mesh,
    topo: &Topology,
    model: &Model,
    chunk: usize,
    stats: &mut DenoiseStats,
) -> PassSignals {
    let sample = probe_sample(topo, mesh.num_faces());
    let pf = PassFeatures::new(mesh, topo, model.config.mean_iters);
    let src = pf.source(mesh, topo);
    let mut filtered = vec![Vec3::ZERO; mesh.num_faces()];
    let mut one_minus_wn = 0.0f64;
    // The sampled faces (whose W^n is the noise estimate), then their partners.
    for (group, counts) in [(&sample.faces, true), (&sample.partners, false)] {
        for centers in group.chunks(chunk.max(1)) {
            let (normals, noise) =
                network_chunk(model, topo, &pf.centroids, centers, &pf, &src, stats);
            for (&c, n) in centers.iter().zip(normals) {
                filtered[c as usize] = n;
            }
            if counts {
                one_minus_wn += noise;
            }
        }
    }
    probe_signals(&model.config, &sample, one_minus_wn, &filtered, &pf.normals)
}
