//! GPU kernels against the CPU reference, on lavapipe in CI (FCL_REQUIRE_GPU=1 there).
//! Tolerances are written beside each check; f32 on the GPU against f32/f64 on the CPU.

mod common;

use common::max_abs;
use fcl_gpu::cpu;
use fcl_gpu::gpu::kernels::{Kernels, Variant};
use fcl_gpu::gpu::{GpuContext, GpuDenoiser, VertexLayout};
use fcl_gpu::net::{Config, Model};
use fcl_gpu::net::{DenoiseOptions, PassSignals};
use fcl_gpu::patch::FEAT;
use fcl_gpu::{features, io, metrics, noise, procedural, Mesh, Topology};
use glam::Vec3;
use std::sync::Arc;

/// A denoiser on our own device, or a loud skip (a failure under FCL_REQUIRE_GPU=1).
fn gpu(model: &Model) -> Option<GpuDenoiser> {
    common::gpu_or_skip(GpuDenoiser::with_own_device(model))
}

fn noisy_cube(n: usize, seed: u64) -> Mesh {
    noise::add_noise(
        &procedural::cube(n),
        &noise::NoiseSpec {
            gaussian: 0.25,
            seed,
            ..Default::default()
        },
    )
}

/// `m` with the noise of spec string `spec` and `seed`.
fn noised(m: &Mesh, spec: &str, seed: u64) -> Mesh {
    let spec: noise::NoiseSpec = spec.parse().unwrap();
    noise::add_noise(m, &spec.with_seed(seed))
}

fn real_mesh() -> Option<Mesh> {
    let shared = common::shared_dir()?;
    let clean = io::read(&shared.join("data/train/cow.obj")).unwrap().mesh;
    Some(noise::add_noise(
        &clean,
        &noise::NoiseSpec {
            gaussian: 0.2,
            seed: 5,
            ..Default::default()
        },
    ))
}

/// Face normals, mean-filter angle and patch features (frame + gather) against the CPU.
fn check_features(mesh: &Mesh, cfg: &Config) {
    let model = Model::init(cfg.clone(), 1).unwrap();
    let Some(mut g) = gpu(&model) else { return };
    let centers: Vec<u32> = (0..mesh.num_faces() as u32).step_by(7).collect();
    let (batch, pf) = common::cpu_batch(mesh, cfg, &centers);
    let (normals, angle, x8) = g.features_probe(mesh, &batch).unwrap();
    let cpu_n: Vec<f32> = pf.normals.iter().flat_map(|n| n.to_array()).collect();
    // Normals: f32 cross product on the GPU vs f64 on the CPU, both normalised: 1e-5.
    assert!(
        max_abs(&normals, &cpu_n) < 1e-5,
        "normals {}",
        max_abs(&normals, &cpu_n)
    );
    // a^M after I mean-filter rounds: f32 drift over 20 iterations, 1e-3 rad (0.06°) worst face.
    let da = max_abs(&angle, &pf.angle);
    assert!(da < 1e-3, "a^M differs by {da}");
    // Features: GPU frames in f32, CPU in f64; coordinates are unit-box scaled: 5e-4
    // (measured 1.2e-4 on cow).
    let mut r = 0;
    let mut worst = 0.0f32;
    for p in 0..batch.len() {
        for j in 0..batch.valid[p] as usize {
            let c = &batch.feat[(p * batch.n + j) * FEAT..(p * batch.n + j) * FEAT + 7];
            let gfe = &x8[8 * r..8 * r + 7];
            worst = worst.max(max_abs(c, gfe));
            assert_eq!(x8[8 * r + 7], 0.0);
            r += 1;
        }
    }
    assert!(worst < 5e-4, "features differ by {worst}");
    eprintln!(
        "features: normals {:.2e}, a^M {da:.2e}, patch features {worst:.2e}",
        max_abs(&normals, &cpu_n)
    );
}

#[test]
fn geometry_and_patch_features_match_the_cpu() {
    check_features(&noisy_cube(5, 1), &Config::tiny());
    if let Some(m) = real_mesh() {
        check_features(&m, &Config::small());
    }
}

/// The network on identical (CPU-made) features: every output against `cpu::forward`.
fn check_network(mesh: &Mesh, cfg: &Config, seed: u64) {
    let model = Model::init(cfg.clone(), seed).unwrap();
    let Some(mut g) = gpu(&model) else { return };
    let centers: Vec<u32> = (0..mesh.num_faces() as u32).step_by(3).take(300).collect();
    let (batch, pf) = common::cpu_batch(mesh, cfg, &centers);
    let want = cpu::forward(&model, &batch);
    let (got, filtered) = g.forward_batch(&batch, &pf.normals).unwrap();
    // Sigmoid outputs in (0, 1): absolute 1e-5 is ~1e-5 relative at their typical size.
    for (name, a, b) in [
        ("W^n", &got.wn, &want.wn),
        ("W^g", &got.wg, &want.wg),
        ("coefficients", &got.coeff, &want.coeff),
    ] {
        let e = max_abs(a, b);
        assert!(e < 2e-5, "{name}: {e}");
    }
    let scale = want.logits.iter().fold(1.0f32, |m, x| m.max(x.abs()));
    let e = max_abs(&got.logits, &want.logits);
    assert!(e < 1e-5 * scale * 10.0, "logits: {e} (scale {scale})");
    let cpu_f = cpu::filter_normals(&batch, &want.coeff, &pf.normals);
    let worst = common::max_distance(&cpu_f, &filtered);
    assert!(worst < 1e-5, "filtered normals differ by {worst}");
}

#[test]
fn network_matches_the_cpu_on_random_and_real_patches() {
    check_network(&noisy_cube(5, 2), &Config::tiny(), 3);
    if let Some(m) = real_mesh() {
        check_network(&m, &Config::small(), 4);
    }
}

/// A custom config whose layers exercise rows/outputs that are not multiples of any tile.
fn awkward_config() -> Config {
    Config {
        n: 12,
        mn_gc: [4, 8, 12],
        mn_mlp: vec![20, 12, 4],
        ..Config::tiny()
    }
}

#[test]
fn gemm_kernel_matches_cpu_linear_on_awkward_sizes() {
    let cfg = awkward_config();
    let model = Model::init(cfg.clone(), 8).unwrap();
    let Some(mut g) = gpu(&model) else { return };
    check_awkward_network(&mut g, &model);
}

fn check_awkward_network(g: &mut GpuDenoiser, model: &Model) {
    let cfg = &model.config;
    let m = procedural::octahedron(1, true);
    let (batch, pf) = common::cpu_batch(&m, cfg, &(0..m.num_faces() as u32).collect::<Vec<_>>());
    let want = cpu::forward(model, &batch);
    let (got, _) = g.forward_batch(&batch, &pf.normals).unwrap();
    assert!(max_abs(&got.wn, &want.wn) < 2e-5);
    assert!(max_abs(&got.coeff, &want.coeff) < 2e-5);
}

fn angle_between(a: &Mesh, b: &Mesh) -> f64 {
    metrics::angle_error(a, b).0
}

/// The whole pipeline, GPU against CPU: face normals within 0.01° mean, vertices within
/// 1e-5 of the bounding-box diagonal.
fn check_denoise(mesh: &Mesh, cfg: &Config, opts: &DenoiseOptions) {
    check_denoise_with(&Model::init(cfg.clone(), 6).unwrap(), mesh, opts);
}

fn check_denoise_with(model: &Model, mesh: &Mesh, opts: &DenoiseOptions) {
    let Some(mut g) = gpu(model) else { return };
    check_denoise_on(&mut g, model, mesh, opts);
}

fn check_denoise_on(g: &mut GpuDenoiser, model: &Model, mesh: &Mesh, opts: &DenoiseOptions) {
    let topo = Topology::new(mesh);
    let (want, _) = cpu::denoise(mesh, &topo, model, opts, &|_, _| {});
    let got = g.denoise(mesh, opts).unwrap();
    let diag = mesh.bbox_diagonal();
    let worst = common::max_distance(&got.positions, &want.positions);
    let ang = angle_between(&got, &want);
    eprintln!(
        "denoise {} faces: normals {ang:.5}° mean, vertices {:.2e} × diagonal",
        mesh.num_faces(),
        worst / diag
    );
    assert!(ang < 0.01, "normals differ by {ang}° on average");
    assert!(
        worst < 1e-5 * diag,
        "vertices differ by {worst} ({} of the diagonal)",
        worst / diag
    );
}

/// The shapes whose adjacency the topology bound cuts (a fan wider than the vertex cap, a
/// book of pages on one edge, a triangle repeated): both backends walk the one bounded
/// adjacency, so they agree as on any mesh (same tolerances as the whole denoise).
#[test]
fn hostile_topologies_match_the_cpu() {
    let n = 3 * fcl_gpu::topology::VERTEX_FAN_CAP;
    let mut p = vec![Vec3::ZERO];
    p.extend((0..n).map(|k| {
        let a = std::f32::consts::TAU * k as f32 / n as f32;
        Vec3::new(a.cos(), a.sin(), 0.05 * (7.0 * a).sin())
    }));
    let mut faces: Vec<[u32; 3]> = (0..n as u32)
        .map(|k| [0, 1 + k, 1 + (k + 1) % n as u32])
        .collect();
    // Pages on the edge (0, 1), and the first face repeated.
    for k in 0..12 {
        let a = 0.3 + 0.2 * k as f32;
        p.push(Vec3::new(0.5, 0.2 * a.cos(), 0.2 * a.sin()));
        faces.push([0, 1, p.len() as u32 - 1]);
    }
    faces.extend(std::iter::repeat_n([0, 1, 2], 200));
    let fan = Mesh::new(p, faces).unwrap();
    let t = Topology::new(&fan);
    assert!(t.capped_fans >= 2 && t.duplicate_faces == 200, "{t:?}");
    check_denoise(&fan, &Config::tiny(), &DenoiseOptions::plain());
    check_denoise_with(&Model::builtin(), &fan, &DenoiseOptions::default());
}

/// `--relax auto`'s probe signals on both backends: both probed or neither, and then within
/// the f32/f16 rounding of the network (a tenth of a degree of predicted noise, half a point of
/// flat share).
fn same_probe(gpu: Option<PassSignals>, cpu: Option<PassSignals>, what: &str) {
    match (gpu, cpu) {
        (None, None) => {}
        (Some(g), Some(c)) => assert!(
            (g.noise_deg - c.noise_deg).abs() < 0.1
                && (g.flat_share - c.flat_share).abs() < 0.005
                && (g.shift_deg - c.shift_deg).abs() < 0.1,
            "{what}: GPU probe {g:?}, CPU probe {c:?}"
        ),
        (g, c) => panic!("{what}: GPU probe {g:?}, CPU probe {c:?}"),
    }
}

#[test]
fn whole_denoise_matches_the_cpu() {
    check_denoise(&noisy_cube(6, 3), &Config::tiny(), &DenoiseOptions::plain());
    check_denoise(
        &noisy_cube(4, 4),
        &Config::tiny(),
        &DenoiseOptions {
            passes: 2,
            vertex_iters: 5,
            ..DenoiseOptions::plain()
        },
    );
    if let Some(m) = real_mesh() {
        check_denoise(&m, &Config::small(), &DenoiseOptions::plain());
    }
}

/// Tangential relaxation on the GPU against the CPU's port (same tolerances as the whole
/// denoise): several rounds on a closed noisy cube, one on a grid whose boundary stays; and
/// `--relax auto` reads the same signal, decides alike and pre-smooths alike on both
/// backends.
#[test]
fn tangential_relaxation_matches_the_cpu() {
    let iso = |m: Mesh, s: &str| noised(&m, s, 5);
    let rounds = DenoiseOptions {
        passes: 2,
        vertex_iters: 5,
        relax: 2,
        ..DenoiseOptions::plain()
    };
    check_denoise(&iso(noisy_cube(5, 2), "iso:0.3"), &Config::tiny(), &rounds);
    let grid = DenoiseOptions {
        relax: 1,
        ..DenoiseOptions::plain()
    };
    check_denoise(
        &iso(procedural::grid(14, 11), "iso:0.2"),
        &Config::tiny(),
        &grid,
    );
    let pre = DenoiseOptions {
        presmooth: 1,
        relax: 1,
        ..DenoiseOptions::plain()
    };
    check_denoise(
        &iso(procedural::sphere(3), "iso:0.3"),
        &Config::tiny(),
        &pre,
    );
    let model = Model::builtin();
    let Some(mut g) = gpu(&model) else { return };
    let auto = fcl_gpu::net::RelaxCount::Auto.apply(DenoiseOptions::plain());
    let mut decided = Vec::new();
    for spec in ["normal:0.3", "iso:0.4"] {
        let m = iso(procedural::sphere(3), spec);
        let (_, stats) = cpu::denoise(&m, &Topology::new(&m), &model, &auto, &|_, _| {});
        check_denoise_on(&mut g, &model, &m, &auto);
        let d = g.last_tangential().expect("auto records its decision");
        let c = stats.tangential.expect("auto records its decision");
        assert_eq!((d.ratio, d.relaxed), (c.ratio, c.relaxed), "{spec}");
        same_probe(d.probe, c.probe, spec);
        decided.push(d.relaxed);
    }
    assert_eq!(
        decided,
        [false, true],
        "normal noise stays, 3-D noise relaxes"
    );
    // A `Prepared` run twice: the host topology the ratio needs is built by the first run and
    // kept; both runs decide and denoise as a fresh layout does (the relaxing case only,
    // without FCL_FULL_TESTS).
    let cases = ["normal:0.3", "iso:0.4"].into_iter().zip(decided.clone());
    let cases: Vec<(&str, bool)> = if common::full_tests() {
        cases.collect()
    } else {
        cases.skip(1).collect()
    };
    for (spec, want) in &cases {
        let m = iso(procedural::sphere(3), spec);
        let fresh = g.denoise(&m, &auto).unwrap();
        let p = g.prepare_owned(&m).unwrap();
        for run in 0..2 {
            let again = g.denoise_prepared(&m, &p, &auto).unwrap();
            let relaxed = g.last_tangential().map(|d| d.relaxed);
            assert_eq!(relaxed, Some(*want), "{spec}, run {run}");
            assert_eq!(fresh, again, "{spec}, run {run}");
        }
    }
    // Pre-smoothing is host-side: `encode` (which only records) refuses it clearly.
    let m = procedural::sphere(2);
    let prepared = g.prepare_owned(&m).unwrap();
    let mut enc = g.device().create_command_encoder(&Default::default());
    let pre = DenoiseOptions {
        presmooth: 1,
        ..DenoiseOptions::plain()
    };
    let err = g.encode(&mut enc, &prepared, &pre).unwrap_err();
    assert!(matches!(err, fcl_gpu::Error::Unsupported(_)), "{err}");
}

/// A nearly clean part made of long thin triangles (a cube stretched forty-fold: four of
/// its six sides slivers): the sliver guard turns both backends' auto rules into one plain
/// pass, and the two runs agree as any denoise does.
#[test]
fn the_sliver_guard_decides_alike_on_both_backends() {
    let model = Model::builtin();
    let Some(mut g) = gpu(&model) else { return };
    let mut m = procedural::cube(6);
    for p in m.positions.iter_mut() {
        p.x *= 40.0;
    }
    let auto = DenoiseOptions::default();
    let (_, stats) = cpu::denoise(&m, &Topology::new(&m), &model, &auto, &|_, _| {});
    check_denoise_on(&mut g, &model, &m, &auto);
    let c = stats.slivers.expect("the auto rules record the guard");
    assert!(c.fired, "{c:?}");
    assert_eq!(g.last_slivers(), Some(c));
    assert_eq!(stats.pass_signals.len(), 1);
    assert_eq!((stats.tangential, g.last_tangential()), (None, None));
}

/// A model's noise calibration moves both backends' noise estimates alike (the probe's and
/// every pass's), and with them the auto decisions: the built-in model relaxes a sphere under
/// 3-D noise; the same model told that it reads twice too high does not, on either backend.
#[test]
fn a_noise_calibration_moves_both_backends_alike() {
    // The raw reading (the built-in model may carry a calibration of its own).
    let mut base = Model::builtin();
    base.config.noise_calibration = None;
    let mut model = base.clone();
    model.config.noise_calibration = Some(fcl_gpu::net::NoiseCalibration {
        scale: 0.5,
        offset: 0.0,
    });
    let Some(mut g) = gpu(&model) else { return };
    let m = noised(&procedural::sphere(3), "iso:0.4", 5);
    let topo = Topology::new(&m);
    let auto = fcl_gpu::net::DenoiseOptions::from_counts(
        fcl_gpu::net::PassCount::Auto,
        fcl_gpu::net::RelaxCount::Auto,
        None,
    );
    let (_, plain) = cpu::denoise(&m, &topo, &base, &auto, &|_, _| {});
    let (_, cal) = cpu::denoise(&m, &topo, &model, &auto, &|_, _| {});
    let (p, c) = (plain.tangential.unwrap(), cal.tangential.unwrap());
    let (pp, cp) = (p.probe.unwrap(), c.probe.unwrap());
    assert!(
        (cp.noise_deg - 0.5 * pp.noise_deg).abs() < 1e-9,
        "{cp:?} vs {pp:?}"
    );
    assert!(
        p.relaxed && !c.relaxed,
        "calibration turns relaxation off: {p:?} {c:?}"
    );
    // Unrelaxed, the first pass has the same input as the base model's unrelaxed run.
    let unrelaxed = fcl_gpu::net::DenoiseOptions::from_counts(
        fcl_gpu::net::PassCount::Auto,
        fcl_gpu::net::RelaxCount::Fixed(0),
        None,
    );
    let (_, base_plain) = cpu::denoise(&m, &topo, &base, &unrelaxed, &|_, _| {});
    assert_eq!(
        (cal.pass_signals[0].noise_deg / base_plain.pass_signals[0].noise_deg * 1e6).round(),
        0.5e6,
        "the pass's estimate is scaled too"
    );
    check_denoise_on(&mut g, &model, &m, &auto);
    let d = g.last_tangential().expect("auto records its decision");
    assert_eq!((d.ratio, d.relaxed), (c.ratio, c.relaxed));
    same_probe(d.probe, c.probe, "calibrated");
    let gs = g.last_pass_signals();
    assert_eq!(gs.len(), cal.pass_signals.len(), "the same pass count");
    for (a, b) in gs.iter().zip(&cal.pass_signals) {
        assert!(
            (a.noise_deg - b.noise_deg).abs() < 1e-3 * b.noise_deg.max(1.0),
            "{a:?} vs {b:?}"
        );
    }
}

/// The vertex update with a tangential share against the CPU's (the whole denoise's
/// tolerances): the share `prepare` records besides 0 (`--tangential 0.1`) on a closed cube under 3-D noise
/// over two passes with a relaxation round, another share (recorded per run by `denoise`) on
/// a grid whose boundary stays; `encode` takes the recorded shares and refuses another one
/// clearly.
#[test]
fn the_tangential_vertex_update_matches_the_cpu() {
    let iso = |m: Mesh, s: &str| noised(&m, s, 7);
    let default = DenoiseOptions {
        passes: 2,
        vertex_iters: 5,
        relax: 1,
        tangential: fcl_gpu::net::HEAVY_NOISE_TANGENTIAL,
        ..DenoiseOptions::plain()
    };
    let cube = iso(noisy_cube(5, 2), "iso:0.3");
    check_denoise(&cube, &Config::tiny(), &default);
    // The share moves the result far beyond the tolerance, so the agreement says something.
    let model = Model::init(Config::tiny(), 6).unwrap();
    let topo = Topology::new(&cube);
    let plain = DenoiseOptions {
        tangential: 0.0,
        ..default.clone()
    };
    let [a, b] = [&default, &plain].map(|o| cpu::denoise(&cube, &topo, &model, o, &|_, _| {}).0);
    let moved = common::max_distance(&a.positions, &b.positions);
    assert!(
        moved > 1e-3 * cube.bbox_diagonal(),
        "the share moved vertices by {moved}"
    );
    let other = DenoiseOptions {
        tangential: 0.25,
        relax: 1,
        ..DenoiseOptions::plain()
    };
    check_denoise(
        &iso(procedural::grid(14, 11), "iso:0.2"),
        &Config::tiny(),
        &other,
    );
    let Some(g) = gpu(&model) else { return };
    let m = procedural::sphere(2);
    let prepared = g.prepare_owned(&m).unwrap();
    let mut enc = g.device().create_command_encoder(&Default::default());
    g.encode(&mut enc, &prepared, &default).unwrap();
    let err = g.encode(&mut enc, &prepared, &other).unwrap_err();
    assert!(matches!(err, fcl_gpu::Error::Unsupported(_)), "{err}");
}

/// Every kernel variant (what `FCL_KERNELS` forces) against the CPU with the tolerances
/// above: the network on awkward sizes, and whole denoises (one and two passes, and the
/// `small` config on cow when ../shared is there, for the variants the adapter does not pick).
#[test]
fn every_kernel_variant_matches_the_cpu() {
    let Some(c) = common::gpu_ctx() else { return };
    let features = c.device.features();
    for v in common::variants(&c.device) {
        eprintln!("kernel variant {}", v.name());
        let kernels = Arc::new(Kernels::with_variant(&c.device, v));
        let den = |m: &Model| GpuDenoiser::with_kernels(&c.device, &c.queue, kernels.clone(), m);
        let awkward = Model::init(awkward_config(), 8).unwrap();
        check_awkward_network(&mut den(&awkward).unwrap(), &awkward);
        let tiny = Model::init(Config::tiny(), 6).unwrap();
        let two = DenoiseOptions {
            passes: 2,
            vertex_iters: 5,
            ..DenoiseOptions::plain()
        };
        let mut g = den(&tiny).unwrap();
        check_denoise_on(&mut g, &tiny, &noisy_cube(6, 3), &DenoiseOptions::plain());
        check_denoise_on(&mut g, &tiny, &noisy_cube(4, 4), &two);
        // The adapter's own variant already does this in whole_denoise_matches_the_cpu.
        let auto = Variant::for_adapter(&c.info, features);
        if let Some(m) = real_mesh().filter(|_| v != auto) {
            let small = Model::init(Config::small(), 6).unwrap();
            check_denoise_on(
                &mut den(&small).unwrap(),
                &small,
                &m,
                &DenoiseOptions::plain(),
            );
        }
    }
}

/// f16 storage of activations and weights (f32 arithmetic), where the device has SHADER_F16
/// (lavapipe does): the whole denoise with the built-in model against the CPU's f32, mean
/// normal difference ≤ 0.05° on a procedural cube for every kernel variant, and on cow from
/// the validation split (when ../shared is there) with the kernels a real GPU with this
/// device's features would run.
#[test]
fn f16_denoise_stays_within_a_twentieth_of_a_degree_of_the_cpu() {
    let Some(c) = common::gpu_ctx() else { return };
    if !c.device.features().contains(wgpu::Features::SHADER_F16) {
        assert!(
            std::env::var("FCL_REQUIRE_GPU").as_deref() != Ok("1")
                || c.info.device_type != wgpu::DeviceType::Cpu,
            "lavapipe offers SHADER_F16: the f16 check must run in CI"
        );
        common::skip("the adapter has no SHADER_F16");
        return;
    }
    let model = Model::builtin();
    let mut meshes = vec![("cube", noisy_cube(10, 11))];
    meshes.extend(real_mesh().map(|m| ("cow", m)));
    let opts = DenoiseOptions::plain();
    let features = c.device.features();
    let real_gpu = if Variant::Subgroup.available(features) {
        Variant::Subgroup
    } else {
        Variant::Tiled
    };
    // Without FCL_FULL_TESTS: the kernels a real GPU with these features would run.
    let variants: Vec<Variant> = common::variants(&c.device)
        .into_iter()
        .filter(|v| common::full_tests() || *v == real_gpu)
        .collect();
    for v in variants {
        let k = Arc::new(Kernels::with_options(
            &c.device,
            v,
            fcl_gpu::net::Precision::F16,
        ));
        let mut g = GpuDenoiser::with_kernels(&c.device, &c.queue, k, &model).unwrap();
        for (name, mesh) in &meshes {
            if *name == "cow" && v != real_gpu {
                continue;
            }
            let (want, _) = cpu::denoise(mesh, &Topology::new(mesh), &model, &opts, &|_, _| {});
            let got = g.denoise(mesh, &opts).unwrap();
            let ang = angle_between(&got, &want);
            eprintln!(
                "f16 {} on {name}: normals {ang:.4}° from the CPU's f32",
                v.name()
            );
            assert!(ang <= 0.05, "f16 {} on {name}: {ang}°", v.name());
        }
    }
}

#[test]
fn chunked_equals_unchunked() {
    let model = Model::init(Config::tiny(), 2).unwrap();
    let Some(mut g) = gpu(&model) else { return };
    let m = noisy_cube(5, 7);
    let opts = DenoiseOptions::plain();
    let one = g.denoise(&m, &opts).unwrap();
    g.set_max_chunk_patches(Some(37));
    let p = g.prepare_owned(&m).unwrap();
    assert!(p.chunks() > 1, "the test needs several chunks");
    let many = g.denoise_prepared(&m, &p, &opts).unwrap();
    // Rows are independent and every reduction runs in the same order: bit-identical.
    assert_eq!(one, many);
}

#[test]
fn encode_on_a_host_device_moves_a_strided_vertex_buffer_like_denoise() {
    let model = Model::init(Config::tiny(), 5).unwrap();
    let Some(mut own) = gpu(&model) else { return };
    let m = noisy_cube(5, 9);
    let opts = DenoiseOptions::plain();
    let want = own.denoise(&m, &opts).unwrap();

    // A renderer's device and an interleaved vertex buffer: [uv(2) | pos(3) | pad(3)] floats.
    let ctx = GpuContext::new().unwrap();
    let (device, queue) = (&ctx.device, &ctx.queue);
    let stride = 8usize;
    let mut data = vec![0.0f32; stride * m.num_vertices()];
    for (i, p) in m.positions.iter().enumerate() {
        data[i * stride] = 0.25; // uv, must survive
        data[i * stride + 1] = 0.75;
        data[i * stride + 2..i * stride + 5].copy_from_slice(&p.to_array());
    }
    use wgpu::util::DeviceExt;
    let vb = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: Some("host vertices"),
        contents: bytemuck::cast_slice(&data),
        usage: wgpu::BufferUsages::VERTEX
            | wgpu::BufferUsages::STORAGE
            | wgpu::BufferUsages::COPY_SRC,
    });
    let den = GpuDenoiser::new(device, queue, &model).unwrap();
    let layout = VertexLayout::interleaved(8, (stride * 4) as u64);
    let prepared = den.prepare(&m, &vb, layout).unwrap();
    let mut enc = device.create_command_encoder(&Default::default());
    den.encode(&mut enc, &prepared, &opts).unwrap();
    queue.submit([enc.finish()]);
    let out: Vec<f32> = fcl_gpu::gpu::read_back(device, queue, &vb, data.len()).unwrap();
    assert!(ctx.take_error().is_none());
    for (i, w) in want.positions.iter().enumerate() {
        assert_eq!(out[i * stride], 0.25);
        assert_eq!(out[i * stride + 1], 0.75);
        let got = Vec3::from_slice(&out[i * stride + 2..i * stride + 5]);
        assert_eq!(got, *w, "vertex {i}");
    }
    // A bad layout is an error a host can match, not a GPU fault.
    let bad = VertexLayout::interleaved(2, 32);
    assert!(matches!(
        den.prepare(&m, &vb, bad),
        Err(fcl_gpu::Error::VertexBuffer(_))
    ));
}

/// A renderer's buffer split at seams (several copies of one welded vertex) with normals:
/// every copy gets the denoised position and the new surface's area-weighted normal; the
/// other attributes stay.
#[test]
fn encode_on_a_seam_split_buffer_moves_every_copy_and_rewrites_normals() {
    let model = Model::init(Config::tiny(), 5).unwrap();
    let Some(mut own) = gpu(&model) else { return };
    let m = noisy_cube(5, 9);
    let want = own.denoise(&m, &DenoiseOptions::plain()).unwrap();
    let want_n = want.vertex_normals();
    // Every vertex once, then a second copy of every third one (as a UV seam would give).
    let mut map: Vec<u32> = (0..m.num_vertices() as u32).collect();
    map.extend((0..m.num_vertices() as u32).step_by(3));
    map.reverse(); // copies in any order
    let stride = 8usize; // [pos(3) | normal(3) | uv(2)]
    let mut data = vec![0.0f32; stride * map.len()];
    for (i, &v) in map.iter().enumerate() {
        data[i * stride..i * stride + 3].copy_from_slice(&m.positions[v as usize].to_array());
        data[i * stride + 6] = i as f32; // uv, must survive
    }
    use wgpu::util::DeviceExt;
    let device = own.device().clone();
    let vb = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: Some("split vertices"),
        contents: bytemuck::cast_slice(&data),
        usage: wgpu::BufferUsages::VERTEX
            | wgpu::BufferUsages::STORAGE
            | wgpu::BufferUsages::COPY_SRC,
    });
    let layout = VertexLayout::interleaved(0, (stride * 4) as u64).with_normals(12);
    let den = GpuDenoiser::new(&device, own.queue(), &model).unwrap();
    let prepared = den.prepare_split(&m, &vb, layout, &map).unwrap();
    let mut enc = device.create_command_encoder(&Default::default());
    den.encode(&mut enc, &prepared, &DenoiseOptions::plain())
        .unwrap();
    own.queue().submit([enc.finish()]);
    let out: Vec<f32> = fcl_gpu::gpu::read_back(&device, own.queue(), &vb, data.len()).unwrap();
    for (i, &v) in map.iter().enumerate() {
        let o = &out[i * stride..(i + 1) * stride];
        assert_eq!(
            Vec3::from_slice(&o[..3]),
            want.positions[v as usize],
            "copy {i}"
        );
        let n = Vec3::from_slice(&o[3..6]);
        assert!(
            (n - want_n[v as usize]).length() < 1e-4,
            "normal of copy {i}: {n} vs {}",
            want_n[v as usize]
        );
        assert_eq!(o[6], i as f32, "uv of copy {i}");
    }
    // A map that leaves a mesh vertex without a copy is an error a host can match.
    let without_1: Vec<u32> = map.iter().copied().filter(|&v| v != 1).collect();
    assert!(matches!(
        den.prepare_split(&m, &vb, layout, &without_1),
        Err(fcl_gpu::Error::VertexBuffer(_))
    ));
}

/// `encode` only replays what `prepare` made: the device's live buffer and bind-group counts
/// (wgpu's internal counters, on in test builds) do not move while it records.
#[test]
fn encode_creates_no_buffers_or_bind_groups() {
    let model = Model::init(Config::tiny(), 5).unwrap();
    let Some(own) = gpu(&model) else { return };
    let m = noisy_cube(5, 9);
    let device = own.device().clone();
    let den =
        GpuDenoiser::with_kernels(&device, own.queue(), own.kernels().clone(), &model).unwrap();
    let prepared = den.prepare_owned(&m).unwrap();
    let live = || {
        let c = device.get_internal_counters();
        (c.hal.buffers.read(), c.hal.bind_groups.read())
    };
    let before = live();
    assert!(before.0 > 0 && before.1 > 0, "counters are on: {before:?}");
    let mut enc = device.create_command_encoder(&Default::default());
    for passes in [1, 3] {
        let opts = DenoiseOptions {
            passes,
            ..DenoiseOptions::plain()
        };
        den.encode(&mut enc, &prepared, &opts).unwrap();
    }
    assert_eq!(live(), before, "encode created buffers or bind groups");
    assert!(
        prepared.dispatches_per_pass(10) >= 2 * 10,
        "10 vertex steps of two dispatches each"
    );
    own.queue().submit([enc.finish()]);
}

#[test]
fn mean_filter_of_a_plane_on_the_gpu_keeps_it_flat() {
    let cfg = Config::tiny();
    let model = Model::init(cfg.clone(), 1).unwrap();
    let Some(mut g) = gpu(&model) else { return };
    let m = procedural::grid(6, 6);
    let (batch, _) = common::cpu_batch(&m, &cfg, &[0, 10]);
    let (_, angle, _) = g.features_probe(&m, &batch).unwrap();
    assert!(angle.iter().all(|a| a.abs() < 1e-3));
    let _ = features::CATEGORY_DEGREES;
}

#[test]
fn cli_backend_gpu_matches_backend_cpu() {
    let model = Model::init(Config::tiny(), 1).unwrap();
    if gpu(&model).is_none() {
        return;
    }
    let dir = common::tempdir();
    let input = dir.path().join("box.obj");
    io::write_mesh(&noisy_cube(5, 11), &input).unwrap();
    let mpath = dir.path().join("tiny.safetensors");
    model.save(&mpath, fcl_gpu::net::Precision::F32).unwrap();
    let run = |backend: &str| {
        let out = dir.path().join(format!("{backend}.obj"));
        let r = common::bin()
            .args([
                "denoise",
                input.to_str().unwrap(),
                "--method",
                "fcl",
                "--model",
                mpath.to_str().unwrap(),
                "--backend",
                backend,
                "-o",
                out.to_str().unwrap(),
            ])
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&r.stderr).to_string();
        assert!(r.status.success(), "{err}");
        (io::read(&out).unwrap().mesh, err)
    };
    let (g, gerr) = run("gpu");
    let (c, _) = run("cpu");
    assert!(gerr.contains("GPU:"), "prints the adapter: {gerr}");
    assert_eq!(g.faces, c.faces);
    let diag = c.bbox_diagonal();
    let worst = common::max_distance(&g.positions, &c.positions);
    assert!(worst < 1e-5 * diag, "{worst}");
}

#[test]
fn shipped_model_gives_the_same_result_on_gpu_and_cpu() {
    check_denoise_with(
        &Model::builtin(),
        &noisy_cube(6, 21),
        &DenoiseOptions::plain(),
    );
}

#[test]
fn the_slivers_model_gives_the_same_result_on_gpu_and_cpu() {
    check_denoise_with(
        &Model::builtin_slivers(),
        &noisy_cube(6, 21),
        &DenoiseOptions::plain(),
    );
}

/// The command line's default hands a mesh made largely of long thin triangles to the
/// built-in model for them, on the GPU (a second denoiser beside the first, sharing its
/// kernels) as on the CPU: the same result as naming that model. (GPU = CPU for the model
/// itself is the test above; on this bar of near-degenerate patches the two backends differ
/// by ~2e-3 of the diagonal with either built-in model, as f32 and f64 frames flip apart.)
#[test]
fn the_default_model_hands_long_thin_triangles_to_their_model_on_both_backends() {
    if gpu(&Model::builtin()).is_none() {
        return;
    }
    let dir = common::tempdir();
    // A noisy box stretched 60 times along x: its four long sides are slivers.
    let mut m = noisy_cube(6, 21);
    for p in &mut m.positions {
        p.x *= 60.0;
    }
    let input = dir.path().join("bar.obj");
    io::write_mesh(&m, &input).unwrap();
    let slivers = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/assets/models/fcl-small-slivers.safetensors"
    );
    let run = |backend: &str, model: Option<&str>| {
        let out = dir
            .path()
            .join(format!("{backend}-{}.obj", model.is_some()));
        let mut cmd = common::bin();
        cmd.args(["denoise", input.to_str().unwrap(), "--backend", backend]);
        if let Some(m) = model {
            cmd.args(["--model", m]);
        }
        let r = cmd.arg("-o").arg(&out).output().unwrap();
        let err = String::from_utf8_lossy(&r.stderr).to_string();
        assert!(r.status.success(), "{err}");
        assert_eq!(
            err.contains("'small' model for long thin triangles"),
            model.is_none(),
            "{err}"
        );
        io::read(&out).unwrap().mesh
    };
    for backend in ["gpu", "cpu"] {
        let (routed, named) = (run(backend, None), run(backend, Some(slivers)));
        let worst = common::max_distance(&routed.positions, &named.positions);
        assert!(worst < 1e-6 * routed.bbox_diagonal(), "{backend}: {worst}");
    }
}

/// `--passes auto`: the GPU reads the network's noise estimate and the flat-pair counts back
/// after each pass and takes the same decision as the CPU, from signals that agree to within
/// f32 rounding (light noise on a sphere: one pass; heavy noise: more; a cube: more, by
/// its flatness).
#[test]
fn auto_passes_decide_alike_on_both_backends() {
    let model = Model::builtin();
    let Some(mut g) = gpu(&model) else { return };
    g.set_max_chunk_patches(Some(500)); // several chunks: the per-chunk sums add up
    let opts = fcl_gpu::net::PassCount::Auto.apply(DenoiseOptions::plain());
    // Without FCL_FULL_TESTS a coarser sphere (1 280 faces instead of 5 120): the same
    // checks at a quarter of lavapipe's time.
    let level = if common::full_tests() { 4 } else { 3 };
    let light = noise::add_noise(
        &procedural::sphere(level),
        &"normal:0.05"
            .parse::<noise::NoiseSpec>()
            .unwrap()
            .with_seed(1),
    );
    // The lightest of these the CPU's rule gives a second pass (the threshold is tuned on
    // real meshes; this keeps the test independent of its value).
    let heavy = [0.7f32, 1.0, 1.5, 2.0, 3.0, 5.0]
        .iter()
        .map(|s| {
            let spec: noise::NoiseSpec = format!("iso:{s}").parse().unwrap();
            noise::add_noise(&procedural::sphere(level), &spec.with_seed(1))
        })
        .find(|m| {
            let (_, st) = cpu::denoise(m, &Topology::new(m), &model, &opts, &|_, _| {});
            st.pass_signals.len() > 1
        })
        .expect("some noise level gets a second pass");
    let cube = noisy_cube(6, 21);
    let mut passes = Vec::new();
    for (case, m) in [&light, &heavy, &cube].into_iter().enumerate() {
        let topo = Topology::new(m);
        let (want, stats) = cpu::denoise(m, &topo, &model, &opts, &|_, _| {});
        let got = g.denoise(m, &opts).unwrap();
        let est = g.last_pass_signals().to_vec();
        assert_eq!(
            est.len(),
            stats.pass_signals.len(),
            "{est:?} vs {:?}",
            stats.pass_signals
        );
        for (pass, (a, b)) in est.iter().zip(&stats.pass_signals).enumerate() {
            // Σ(1 − W^n) in f32 per chunk on the GPU against f64 on the CPU, W^n within 2e-5.
            // Past the heavy case's first pass the two backends' inputs already differ (its
            // few flipped frames, below: the first pass moved a few vertices apart), and the
            // mean of 1 − W^n with them: measured 0.06° of 65° with the shipped model.
            let tol = if case == 1 && pass > 0 { 0.2 } else { 0.01 };
            assert!((a.noise_deg - b.noise_deg).abs() < tol, "{a:?} vs {b:?}");
            // Filtered normals agree to ~1e-6 rad: only pairs within that of the 2° bound
            // may count differently.
            assert!(
                (a.flat_share - b.flat_share).abs() < 0.002,
                "{a:?} vs {b:?}"
            );
            // The same normals, summed in f32 on the GPU; a face whose frame flips (the heavy
            // case, below) moves the mean by at most 180° / faces.
            assert!((a.shift_deg - b.shift_deg).abs() < 0.05, "{a:?} vs {b:?}");
        }
        // The heavy case is a tangled mesh (σ ≥ 0.7 ē in 3-D) where f32 against f64 frames
        // can flip a near-degenerate face's patch frame: a few vertices move apart, the mean
        // stays tiny. The tight whole-denoise check is `whole_denoise_matches_the_cpu`.
        let diag = m.bbox_diagonal();
        let d = common::max_distance(&want.positions, &got.positions);
        let mean = want
            .positions
            .iter()
            .zip(&got.positions)
            .map(|(a, b)| a.distance(*b))
            .sum::<f32>()
            / m.num_vertices() as f32;
        assert!(
            d < 1e-2 * diag && mean < 1e-4 * diag,
            "positions differ by {d} (mean {mean})"
        );
        passes.push(est.len());
    }
    assert!(
        passes[1] > passes[0] && passes[2] > passes[0],
        "heavy noise and the flat cube get more passes: {passes:?}"
    );
}

/// `--relax auto`'s probe where it samples (more than 2 × `PROBE_FACES` faces): the GPU runs the
/// same sampled patches as the CPU, estimates the same signals within rounding and decides
/// alike (`FCL_FULL_TESTS` only: a 10k-face mesh through the built-in model on lavapipe).
#[test]
fn the_sampled_relax_probe_matches_the_cpu() {
    if !common::full_tests() {
        eprintln!("skipped: set FCL_FULL_TESTS=1 for the 10k-face probe");
        return;
    }
    let model = Model::builtin();
    let Some(mut g) = gpu(&model) else { return };
    let clean = procedural::cube(30);
    assert!(clean.num_faces() > 4 * fcl_gpu::net::PROBE_FACES);
    let spec: noise::NoiseSpec = "iso:0.3".parse().unwrap();
    let m = noise::add_noise(&clean, &spec.with_seed(7));
    let auto = fcl_gpu::net::RelaxCount::Auto.apply(DenoiseOptions::plain());
    let (_, stats) = cpu::denoise(&m, &Topology::new(&m), &model, &auto, &|_, _| {});
    check_denoise_on(&mut g, &model, &m, &auto);
    let (d, c) = (g.last_tangential().unwrap(), stats.tangential.unwrap());
    assert_eq!((d.ratio, d.relaxed), (c.ratio, c.relaxed));
    assert!(c.probe.is_some(), "{c:?}");
    same_probe(d.probe, c.probe, "cube(30), iso:0.3");
}

/// The GPU report emits its table as it goes: the head before the first measurement, every
/// row before the next measurement starts, and all of it is the finished table.
#[test]
fn gpu_report_emits_each_row_when_measured() {
    use fcl_gpu::gpu::report::{run, ReportOptions};
    use std::cell::RefCell;
    let emitted = RefCell::new(String::new());
    // (what started, emitted lines at that moment)
    let seen = RefCell::new(Vec::<(String, usize)>::new());
    let opts = ReportOptions {
        quick: true,
        peak_gflops: None,
    };
    let progress = |what: &str| {
        let lines = emitted.borrow().lines().count();
        seen.borrow_mut().push((what.to_string(), lines));
    };
    let emit = |text: &str| emitted.borrow_mut().push_str(text);
    let Some(report) = common::gpu_or_skip(run(&opts, &progress, &emit)) else {
        return;
    };
    let emitted = emitted.into_inner();
    assert_eq!(emitted, report.table());
    let head = report.table().lines().count() - report.rows.len();
    let seen = seen.into_inner();
    assert!(seen.first().is_some_and(|(_, n)| *n == head), "{seen:?}");
    // Each measurement but the first starts after at least one more row came out, and the
    // last (training, one row) after all the others.
    assert!(seen.windows(2).all(|w| w[1].1 > w[0].1), "{seen:?}");
    assert_eq!(
        seen.last().unwrap().1,
        head + report.rows.len() - 1,
        "{seen:?}"
    );
}
