//! The CPU reference of FCL against the spec: patch order, padding, invariance, GraphConv
//! against EdgeConv, filtering, and the whole pipeline.

mod common;

use fcl_gpu::cpu;
use fcl_gpu::net::DenoiseOptions;
use fcl_gpu::net::{Config, Model};
use fcl_gpu::patch::{self, ADJ, EMPTY, FEAT};
use fcl_gpu::rng::Rng;
use fcl_gpu::{noise, procedural, Mesh, Topology};
use glam::{Mat3, Vec3};

fn batch_for(mesh: &Mesh, cfg: &Config, centers: &[u32]) -> patch::PatchBatch {
    common::cpu_batch(mesh, cfg, centers).0
}

#[test]
fn octahedron_patch_order_by_hand() {
    // Face 0 = (+x, +y, +z). Edge neighbours 1, 3, 4 have centroids 2/3 away, vertex-only
    // neighbours 2, 5, 7 are √8/3 away; face 6 (−x, −y, −z side) shares no vertex: ring 2.
    let m = procedural::octahedron(0, false);
    let topo = Topology::new(&m);
    let c = m.face_centroids();
    assert_eq!(
        patch::patch_faces(&topo, &c, 0, 3, 128),
        vec![0, 1, 3, 4, 2, 5, 7, 6]
    );
    assert_eq!(
        patch::patch_faces(&topo, &c, 0, 1, 128),
        vec![0, 1, 3, 4, 2, 5, 7]
    );
    assert_eq!(
        patch::patch_faces(&topo, &c, 0, 3, 5),
        vec![0, 1, 3, 4, 2],
        "cap keeps the first N"
    );
    let b = batch_for(
        &m,
        &Config {
            n: 10,
            ..Config::tiny()
        },
        &[0],
    );
    assert_eq!(b.valid, vec![8]);
    assert_eq!(&b.faces[..10], &[0, 1, 3, 4, 2, 5, 7, 6, EMPTY, EMPTY]);
    // Slot 0 (face 0) touches faces 1, 3, 4 across edges: slots 1, 2, 3.
    assert_eq!(&b.adj[..ADJ], &[0, 1, 2, 3]);
    // Slot 7 (face 6 = [4,3,5]) touches faces 2 ([3,4,2]), 5 ([3,1,5]), 7 ([0,4,5]): slots 4, 5, 6.
    assert_eq!(&b.adj[7 * ADJ..8 * ADJ], &[7, 4, 5, 6]);
    assert!(b.adj[8 * ADJ..].iter().all(|&x| x == EMPTY));
}

#[test]
fn subdivided_octahedron_rings_match_a_brute_force_definition() {
    let m = procedural::octahedron(2, true);
    let topo = Topology::new(&m);
    let c = m.face_centroids();
    for center in [0u32, 17, 101] {
        // Brute force straight from spec §1, with no adjacency structure.
        let share = |a: usize, b: usize| m.faces[a].iter().any(|v| m.faces[b].contains(v));
        let mut inside = vec![center as usize];
        let mut order = vec![center];
        for _ in 0..3 {
            let mut ring: Vec<usize> = (0..m.num_faces())
                .filter(|&g| !inside.contains(&g) && inside.iter().any(|&f| share(f, g)))
                .collect();
            ring.sort_by(|&a, &b| {
                let d =
                    |g: usize| (c[g].as_dvec3() - c[center as usize].as_dvec3()).length_squared();
                d(a).total_cmp(&d(b)).then(a.cmp(&b))
            });
            inside.extend(&ring);
            order.extend(ring.iter().map(|&g| g as u32));
        }
        order.truncate(128);
        assert_eq!(
            patch::patch_faces(&topo, &c, center, 3, 128),
            order,
            "centre {center}"
        );
    }
}

#[test]
fn sub_batches_do_not_change_the_result() {
    // 37 patches: whole sub-batches and a remainder on rayon's threads, against one thread.
    let cfg = Config::tiny();
    let sb = cpu::forward::sub_batch(&fcl_gpu::net::Architecture::new(&cfg));
    let m = procedural::sphere(2);
    let centers: Vec<u32> = (0..37).map(|i| i * 3).collect();
    assert!(
        centers.len() > sb && !centers.len().is_multiple_of(sb),
        "test needs several sub-batches"
    );
    let model = Model::init(cfg.clone(), 3).unwrap();
    let b = batch_for(&m, &cfg, &centers);
    let (par, one) = (cpu::forward(&model, &b), cpu::forward_serial(&model, &b));
    for (what, a, b) in [
        ("coefficients", &par.coeff, &one.coeff),
        ("W^n", &par.wn, &one.wn),
        ("W^g", &par.wg, &one.wg),
        ("logits", &par.logits, &one.logits),
    ] {
        let d = common::max_abs(a, b);
        assert!(d <= 1e-5, "{what} differ by {d}");
    }
}

#[test]
fn mn_centre_features_end_in_the_forwards_wn() {
    // M_n's last layer on the hidden part of each centre row must give the forward's W^n
    // there; F_0 and g are the other parts (37 patches: several sub-batches).
    use fcl_gpu::net::{Act, Architecture, Param};
    let cfg = Config::tiny();
    let a = Architecture::new(&cfg);
    let m = procedural::sphere(2);
    let centers: Vec<u32> = (0..37).map(|i| i * 3).collect();
    let model = Model::init(cfg.clone(), 4).unwrap();
    let b = batch_for(&m, &cfg, &centers);
    let out = cpu::forward(&model, &b);
    let feats = cpu::forward::mn_centre_features(&model, &b);
    let width = cpu::forward::mn_centre_width(&a);
    assert_eq!(feats.len(), centers.len() * width);
    let last = a.mn_mlp.layers.last().unwrap();
    let (w, bias) = (
        model.get(&last.id.tensor(Param::W)),
        model.get(&last.id.tensor(Param::B)),
    );
    for p in 0..centers.len() {
        let h = &feats[p * width..p * width + last.input];
        let z: f32 = h.iter().zip(w).map(|(x, w)| x * w).sum::<f32>() + bias[0];
        let wn = Act::Sigmoid.apply(z, cfg.slope);
        let got = out.wn[p * b.n];
        assert!((wn - got).abs() <= 1e-5, "patch {p}: {wn} vs W^n {got}");
    }
}

#[test]
fn sub_batches_hold_the_widest_row_matrix_within_budget() {
    use fcl_gpu::net::Architecture;
    let (small, paper) = (
        Architecture::new(&Config::small()),
        Architecture::new(&Config::paper()),
    );
    assert_eq!((small.widest_row(), paper.widest_row()), (128, 512));
    assert_eq!(cpu::forward::sub_batch(&small), 32);
    assert_eq!(cpu::forward::sub_batch(&paper), 8);
}

#[test]
fn padded_slots_cannot_change_valid_outputs() {
    // 32 faces and N = 40: every patch is padded.
    let cfg = Config {
        n: 40,
        ..Config::tiny()
    };
    let m = procedural::sphere(1);
    let model = Model::init(cfg.clone(), 1).unwrap();
    let mut b = batch_for(&m, &cfg, &[0, 5, 9]);
    let base = cpu::forward(&model, &b);
    let mut rng = Rng::new(4);
    for p in 0..b.len() {
        for s in b.valid[p] as usize..b.n {
            for k in 0..FEAT {
                b.feat[(p * b.n + s) * FEAT + k] = rng.normal() as f32 * 100.0;
            }
        }
    }
    assert!(
        b.valid.iter().all(|&v| (v as usize) < b.n),
        "test needs padding"
    );
    let pert = cpu::forward(&model, &b);
    for p in 0..b.len() {
        for s in 0..b.valid[p] as usize {
            let i = p * b.n + s;
            assert_eq!(base.wn[i], pert.wn[i]);
            assert_eq!(base.wg[i], pert.wg[i]);
            assert_eq!(base.coeff[i], pert.coeff[i]);
        }
        for s in b.valid[p] as usize..b.n {
            assert_eq!(pert.coeff[p * b.n + s], 0.0);
        }
    }
    assert_eq!(base.logits, pert.logits);
}

#[test]
fn features_are_invariant_to_translation_and_scale_and_to_rotation_up_to_yaw_and_box() {
    let cfg = Config::tiny();
    let clean = procedural::cube(4);
    let m = noise::add_noise(
        &clean,
        &noise::NoiseSpec {
            gaussian: 0.2,
            seed: 3,
            ..Default::default()
        },
    );
    let centers: Vec<u32> = vec![0, 7, 40, 77];
    let base = batch_for(&m, &cfg, &centers);
    let moved = |f: &dyn Fn(Vec3) -> Vec3| Mesh {
        positions: m.positions.iter().map(|&p| f(p)).collect(),
        faces: m.faces.clone(),
    };

    // Translation and uniform scale: the same features.
    let ts = batch_for(
        &moved(&|p| p * 3.5 + Vec3::new(10.0, -4.0, 2.0)),
        &cfg,
        &centers,
    );
    assert_eq!(ts.faces, base.faces);
    for (a, b) in base.feat.iter().zip(&ts.feat) {
        assert!((a - b).abs() < 2e-4, "{a} vs {b}");
    }

    // Rotation: the spec's frame fixes the mean normal on +z but leaves the yaw about z free,
    // and its scale comes from a world-axis box. So n^p agree up to one rotation about z,
    // c^p up to that rotation and a positive factor, and a^M exactly.
    let q = Mat3::from_axis_angle(Vec3::new(1.0, 2.0, 0.5).normalize(), 0.7);
    let rot = batch_for(&moved(&|p| q * p), &cfg, &centers);
    assert_eq!(rot.faces, base.faces);
    for p in 0..base.len() {
        let v = base.valid[p] as usize;
        let at = |b: &patch::PatchBatch, s: usize, k: usize| {
            Vec3::from_slice(&b.feat[(p * b.n + s) * FEAT + k..(p * b.n + s) * FEAT + k + 3])
        };
        // The yaw from the centroid of the slot farthest from the centre.
        let far = (1..v)
            .max_by(|&a, &b| {
                at(&base, a, 3)
                    .length()
                    .total_cmp(&at(&base, b, 3).length())
            })
            .unwrap();
        let (a, b) = (at(&base, far, 3), at(&rot, far, 3));
        let yaw = b.y.atan2(b.x) - a.y.atan2(a.x);
        let scale = b.length() / a.length();
        let rz = Mat3::from_rotation_z(yaw);
        for s in 0..v {
            assert!(
                (rz * at(&base, s, 0) - at(&rot, s, 0)).length() < 1e-3,
                "normal, patch {p} slot {s}"
            );
            assert!(
                (rz * at(&base, s, 3) * scale - at(&rot, s, 3)).length() < 1e-3,
                "centroid, patch {p} slot {s}"
            );
            let i = (p * base.n + s) * FEAT + 6;
            assert!((base.feat[i] - rot.feat[i]).abs() < 1e-4, "a^M");
        }
    }
}

/// EdgeConv as the paper writes it: max_k LReLU(Θ₁ (x_k − x_j) + Θ₂ x_j + b).
#[test]
fn graph_conv_equals_edge_conv() {
    let cfg = Config::tiny();
    let mut model = Model::init(cfg.clone(), 2).unwrap();
    let (a, o) = (7usize, cfg.mn_gc[0]);
    let mut rng = Rng::new(5);
    let theta1: Vec<f32> = (0..o * a).map(|_| rng.normal() as f32).collect();
    let theta2: Vec<f32> = (0..o * a).map(|_| rng.normal() as f32).collect();
    let bias: Vec<f32> = (0..o).map(|_| rng.normal() as f32).collect();
    *model.get_mut("mn.gc0.w_nb") = theta1.clone();
    *model.get_mut("mn.gc0.w_self") = theta2.iter().zip(&theta1).map(|(t2, t1)| t2 - t1).collect();
    *model.get_mut("mn.gc0.b") = bias.clone();
    let rows = 50;
    let x: Vec<f32> = (0..rows * a).map(|_| rng.normal() as f32).collect();
    let adj: Vec<u32> = (0..rows)
        .flat_map(|r| {
            let k = rng.below(4);
            let mut v = vec![r as u32];
            v.extend((0..k).map(|_| rng.below(rows) as u32));
            v.resize(ADJ, EMPTY);
            v
        })
        .collect();
    let h = cpu::graph_conv(&model, "mn.gc0", &x, rows, a, &adj, cfg.slope);
    for r in 0..rows {
        for oo in 0..o {
            let mut best = f32::NEG_INFINITY;
            for &k in adj[r * ADJ..(r + 1) * ADJ].iter().filter(|&&k| k != EMPTY) {
                let mut v = bias[oo];
                for i in 0..a {
                    v += theta1[oo * a + i] * (x[k as usize * a + i] - x[r * a + i])
                        + theta2[oo * a + i] * x[r * a + i];
                }
                best = best.max(if v < 0.0 { cfg.slope * v } else { v });
            }
            let got = h[r * o + oo];
            assert!(
                (got - best).abs() < 1e-4 * (1.0 + best.abs()),
                "{got} vs {best}"
            );
        }
    }
}

#[test]
fn unit_coefficients_give_the_patch_mean_normal() {
    let cfg = Config::tiny();
    let m = noise::add_noise(
        &procedural::sphere(2),
        &noise::NoiseSpec {
            gaussian: 0.3,
            seed: 1,
            ..Default::default()
        },
    );
    let b = batch_for(&m, &cfg, &[0, 3, 60]);
    let normals = m.face_normals();
    let ones = b.mask();
    let f = cpu::filter_normals(&b, &ones, &normals);
    for p in 0..b.len() {
        let mut s = Vec3::ZERO;
        for j in 0..b.valid[p] as usize {
            s += normals[b.faces[p * b.n + j] as usize];
        }
        let mean = s / b.valid[p] as f32;
        assert!((f[p] - mean.normalize()).length() < 1e-5);
    }
}

#[test]
fn chunking_does_not_change_the_result() {
    let cfg = Config::tiny();
    let model = Model::init(cfg, 9).unwrap();
    let m = noise::add_noise(
        &procedural::cube(4),
        &noise::NoiseSpec {
            gaussian: 0.2,
            seed: 2,
            ..Default::default()
        },
    );
    let topo = Topology::new(&m);
    let (a, sa) = cpu::denoise(
        &m,
        &topo,
        &model,
        &DenoiseOptions {
            chunk: 1000,
            ..DenoiseOptions::plain()
        },
        &|_, _| {},
    );
    let (b, sb) = cpu::denoise(
        &m,
        &topo,
        &model,
        &DenoiseOptions {
            chunk: 7,
            ..DenoiseOptions::plain()
        },
        &|_, _| {},
    );
    // GEMM blocking depends on the row count, so chunks reorder float sums: equal to rounding.
    let diag = m.bbox_diagonal();
    let worst = common::max_distance(&a.positions, &b.positions);
    assert!(
        worst < 1e-5 * diag,
        "chunked vs unchunked differ by {worst}"
    );
    assert_eq!(sa.patches, m.num_faces());
    assert_eq!(sa.flops, sb.flops);
    assert_eq!(a.faces, m.faces);
    assert_ne!(a.positions, m.positions);
}

/// `--passes auto` with the built-in model: a lightly noisy sphere stops after one pass; a
/// noisy cube, piecewise flat once filtered, gets more; every pass run reports its signals,
/// and the rule is what stopped the run.
#[test]
fn auto_passes_give_flat_parts_more_passes() {
    use fcl_gpu::net::{auto_continue, PassCount};
    let model = Model::builtin();
    let opts = PassCount::Auto.apply(DenoiseOptions::plain());
    let run = |clean: Mesh, spec: &str| {
        let spec: noise::NoiseSpec = spec.parse().unwrap();
        let m = noise::add_noise(&clean, &spec.with_seed(3));
        let (_, st) = cpu::denoise(&m, &Topology::new(&m), &model, &opts, &|_, _| {});
        let s = st.pass_signals.clone();
        assert_eq!(st.patches, m.num_faces() * s.len());
        for (i, sig) in s.iter().enumerate() {
            assert!((0.0..=1.0).contains(&sig.flat_share), "{sig:?}");
            let went_on = i + 1 < s.len();
            assert_eq!(auto_continue(opts.passes, &s[..=i]), went_on, "{s:?}");
        }
        s
    };
    let sphere = run(procedural::sphere(4), "normal:0.05");
    let cube = run(procedural::cube(12), "normal:0.2");
    assert_eq!(sphere.len(), 1, "{sphere:?}");
    assert!(cube.len() > 1, "{cube:?}");
    assert!(
        cube[0].flat_share > sphere[0].flat_share,
        "{cube:?} {sphere:?}"
    );
}

/// `--relax auto` with the built-in model: 3-D noise on a sphere is pre-smoothed and relaxed
/// and comes out closer to the clean sphere than without; noise along the normals is left to
/// the normal-driven update (the same result as `--relax 0`).
#[test]
fn auto_relaxation_helps_where_noise_slid_vertices_along_the_surface() {
    use fcl_gpu::metrics;
    use fcl_gpu::net::{RelaxCount, AUTO_RELAX_RATIO};
    let model = Model::builtin();
    let clean = procedural::sphere(4);
    let topo = Topology::new(&clean);
    let run = |spec: &str, relax: RelaxCount| {
        let spec: noise::NoiseSpec = spec.parse().unwrap();
        let m = noise::add_noise(&clean, &spec.with_seed(4));
        let opts = relax.apply(DenoiseOptions::plain());
        let (out, st) = cpu::denoise(&m, &topo, &model, &opts, &|_, _| {});
        (metrics::evaluate(&out, &clean).unwrap(), out, st.tangential)
    };
    let (auto, _, d) = run("iso:0.4", RelaxCount::Auto);
    let (off, _, _) = run("iso:0.4", RelaxCount::Fixed(0));
    let d = d.unwrap();
    assert!(d.relaxed && d.ratio >= AUTO_RELAX_RATIO, "{d:?}");
    assert!(auto.e_a < 0.9 * off.e_a, "{} vs {}", auto.e_a, off.e_a);
    let (_, kept, d) = run("normal:0.3", RelaxCount::Auto);
    let (_, plain, _) = run("normal:0.3", RelaxCount::Fixed(0));
    let d = d.unwrap();
    assert!(!d.relaxed && d.ratio < AUTO_RELAX_RATIO, "{d:?}");
    assert_eq!(kept.positions, plain.positions);
}

/// `--relax auto`'s probe on meshes large enough to be sampled (more than 2 × `PROBE_FACES`
/// faces): its estimate of a plain first pass's signals is within 1.5° of
/// predicted noise and three points of flat share of the whole pass's (about three standard
/// errors of 2048 sampled pairs), and away from the rule's bounds it decides as the whole
/// pass's signals would (sphere(6) under iso 0.2 reads about 35° of predicted noise, on the
/// rule's 35° bound: there either decision is a coin toss).
#[test]
fn the_relax_probe_estimates_a_plain_first_pass() {
    use fcl_gpu::net::{relax_fires, RelaxCount, PROBE_FACES};
    let model = Model::builtin();
    for (clean, spec) in [
        (procedural::cube(40), "iso:0.3"),
        (procedural::sphere(6), "iso:0.4"),
    ] {
        let topo = Topology::new(&clean);
        assert!(clean.num_faces() > 8 * PROBE_FACES);
        let m = noise::add_noise(
            &clean,
            &spec.parse::<noise::NoiseSpec>().unwrap().with_seed(6),
        );
        let auto = RelaxCount::Auto.apply(DenoiseOptions::plain());
        let (_, st) = cpu::denoise(&m, &topo, &model, &auto, &|_, _| {});
        let d = st.tangential.expect("auto records its decision");
        let probe = d
            .probe
            .expect("3-D noise reaches the ratio, so the probe runs");
        let (_, plain) = cpu::denoise(&m, &topo, &model, &DenoiseOptions::plain(), &|_, _| {});
        let whole = plain.pass_signals[0];
        assert!(
            (probe.noise_deg - whole.noise_deg).abs() < 1.5
                && (probe.flat_share - whole.flat_share).abs() < 0.03,
            "{spec}: probe {probe:?} vs the whole pass {whole:?}"
        );
        assert_eq!(d.relaxed, relax_fires(d.ratio, whole), "{spec}");
        // The probe's work is counted: a sample, not a second pass.
        let extra = st.patches - st.pass_signals.len() * m.num_faces();
        assert!(extra <= 2 * PROBE_FACES && extra > PROBE_FACES, "{extra}");
    }
}
