//! Gradient checks: the hand-derived CPU backward of every op and of the whole network
//! (tiny config, all three stages) against central finite differences.
//!
//! Tolerance: the network runs in f32, so a difference with step h = 1e-3 carries ~1e-4
//! absolute rounding error; a gradient passes when |analytic − numeric| ≤ 1e-3 + 5% of
//! |numeric|. The network is piecewise linear (LReLU, max): where a ±h step crosses a kink
//! the central difference averages two slopes, and the analytic gradient is then one of the
//! one-sided differences, so a value passes if it matches the central, forward or backward
//! difference. Inputs are seeded, so every check is deterministic.

mod common;

use fcl_gpu::cpu::grad_ops::*;
use fcl_gpu::cpu::training::*;
use fcl_gpu::cpu::Rows;
use fcl_gpu::net::{Act, Stage, Targets};
use fcl_gpu::net::{Config, Model};
use fcl_gpu::patch::{self, ADJ, EMPTY};
use fcl_gpu::rng::Rng;
use fcl_gpu::{procedural, Topology};

const H: f32 = 1e-3;

fn close(a: f32, n: f32) -> bool {
    (a - n).abs() <= 1e-3 + 0.05 * n.abs()
}

/// Whether `analytic` matches the central, forward or backward difference of `loss(δ)`
/// (the loss with the checked value moved by δ); returns the central difference too.
fn fd_ok(analytic: f32, loss: impl Fn(f32) -> f64) -> (bool, f32) {
    let (lp, l0, lm) = (loss(H), loss(0.0), loss(-H));
    let h = H as f64;
    let central = ((lp - lm) / (2.0 * h)) as f32;
    let fwd = ((lp - l0) / h) as f32;
    let bwd = ((l0 - lm) / h) as f32;
    (
        close(analytic, central) || close(analytic, fwd) || close(analytic, bwd),
        central,
    )
}

/// Checks `grads` against finite differences of the stage loss for a few entries of every
/// tensor that has a non-zero gradient somewhere; returns the failures.
fn check_model(
    model: &Model,
    batch: &patch::PatchBatch,
    t: &Targets,
    stage: Stage,
    grads: &Grads,
) -> Vec<String> {
    let mut rng = Rng::new(11);
    let mut fails = Vec::new();
    let mut checked = 0;
    for (name, g) in grads {
        let picks: Vec<usize> = (0..4).map(|_| rng.below(g.len())).collect();
        for i in picks {
            let (ok, num) = fd_ok(g[i], |d| {
                let mut m = model.clone();
                m.get_mut(name)[i] += d;
                losses_and_grads(&m, batch, t, stage, false).0.total
            });
            checked += 1;
            if !ok {
                fails.push(format!("{name}[{i}]: analytic {} numeric {num}", g[i]));
            }
        }
    }
    assert!(checked > 20);
    fails
}

#[test]
fn whole_network_gradients_match_finite_differences_in_every_stage() {
    let cfg = Config::tiny();
    let model = Model::init(cfg.clone(), 3).unwrap();
    let (batch, t) = common::tiny_train_batch(&cfg);
    for stage in [Stage::Mn, Stage::Cls, Stage::Joint] {
        let (l, g) = losses_and_grads(&model, &batch, &t, stage, true);
        let g = g.unwrap();
        assert!(l.total.is_finite() && l.total > 0.0, "{stage:?}: {l:?}");
        // Stages 1 and 2 touch only their module.
        let nonzero: Vec<&String> = g
            .iter()
            .filter(|(_, v)| v.iter().any(|&x| x != 0.0))
            .map(|(k, _)| k)
            .collect();
        match stage {
            Stage::Mn => assert!(nonzero.iter().all(|k| k.starts_with("mn."))),
            Stage::Cls => assert!(nonzero.iter().all(|k| k.starts_with("cls."))),
            Stage::Joint => assert!(
                nonzero.iter().any(|k| k.starts_with("mg."))
                    && nonzero.iter().any(|k| k.starts_with("cls."))
                    && nonzero.iter().any(|k| k.starts_with("mn."))
            ),
        }
        let fails = check_model(&model, &batch, &t, stage, &g);
        assert!(
            fails.is_empty(),
            "{stage:?}: {} mismatches:\n{}",
            fails.len(),
            fails.join("\n")
        );
    }
}

#[test]
fn a_broken_backward_is_caught() {
    // Mutation test: drop the gradient routed through GraphConv's neighbour max (W_nb).
    let cfg = Config::tiny();
    let model = Model::init(cfg.clone(), 3).unwrap();
    let (batch, t) = common::tiny_train_batch(&cfg);
    let (_, g) = losses_and_grads(&model, &batch, &t, Stage::Mn, true);
    let mut g = g.unwrap();
    g.get_mut("mn.gc1.w_nb")
        .unwrap()
        .iter_mut()
        .for_each(|x| *x = 0.0);
    let fails = check_model(&model, &batch, &t, Stage::Mn, &g);
    assert!(
        fails.iter().any(|f| f.starts_with("mn.gc1.w_nb")),
        "the check missed a zeroed gradient: {fails:?}"
    );
}

/// Random data and a random linear read-out L = Σ c·y for the per-op checks.
fn rand_vec(rng: &mut Rng, n: usize) -> Vec<f32> {
    (0..n).map(|_| rng.normal() as f32).collect()
}

fn dot(a: &[f32], b: &[f32]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (*x as f64) * (*y as f64))
        .sum()
}

/// Finite-difference check of dL/dx for `f(x) · c` against `analytic`.
fn check_input(name: &str, x: &[f32], c: &[f32], analytic: &[f32], f: impl Fn(&[f32]) -> Vec<f32>) {
    let mut worst = 0;
    for i in 0..x.len() {
        let (ok, num) = fd_ok(analytic[i], |d| {
            let mut xp = x.to_vec();
            xp[i] += d;
            dot(&f(&xp), c)
        });
        assert!(
            ok,
            "{name}: d/dx[{i}] analytic {} numeric {num}",
            analytic[i]
        );
        worst += 1;
    }
    assert!(worst > 0);
}

fn small_rows() -> (patch::PatchBatch, Rows) {
    let m = procedural::octahedron(1, true);
    let topo = Topology::new(&m);
    let c = m.face_centroids();
    let b = patch::layout(&topo, &c, &[0, 9, 20], 2, 12);
    let rows = Rows::new(&b);
    (b, rows)
}

#[test]
fn per_op_gradients_match_finite_differences() {
    let cfg = Config {
        n: 12,
        mn_gc: [4, 4, 4],
        ..Config::tiny()
    };
    let mut rng = Rng::new(5);
    let model = Model::init(cfg.clone(), 9).unwrap();
    let (_, rows) = small_rows();
    let nr = rows.len();

    // Linear + LReLU / sigmoid (dx and dW).
    let lin_in = cfg.mn_mlp[1];
    let lin_out = cfg.mn_mlp[2];
    for act in [Act::Linear, Act::LRelu, Act::Sigmoid] {
        let x = rand_vec(&mut rng, nr * lin_in);
        let c = rand_vec(&mut rng, nr * lin_out);
        let (_, cache) = lin_fwd(&model, "mn.mlp2", x.clone(), nr, lin_in, act);
        let mut g = zero_grads(&model);
        let dx = lin_bwd(&model, "mn.mlp2", &cache, &c, &mut g);
        check_input(&format!("linear {act:?}"), &x, &c, &dx, |x| {
            lin_fwd(&model, "mn.mlp2", x.to_vec(), nr, lin_in, act).0
        });
        // dW entries.
        for i in [0usize, 7, 33] {
            let (ok, num) = fd_ok(g["mn.mlp2.w"][i], |d| {
                let mut m = model.clone();
                m.get_mut("mn.mlp2.w")[i] += d;
                dot(&lin_fwd(&m, "mn.mlp2", x.clone(), nr, lin_in, act).0, &c)
            });
            assert!(ok, "linear {act:?} dW[{i}]: {} vs {num}", g["mn.mlp2.w"][i]);
        }
    }

    // GraphConv with the neighbour max (dx, dW_nb through the arg-max).
    let x = rand_vec(&mut rng, nr * 7);
    let w0 = cfg.mn_gc[0];
    let c = rand_vec(&mut rng, nr * w0);
    let (_, cache) = gc_fwd(&model, "mn.gc0", x.clone(), nr, 7, &rows.adj);
    let mut g = zero_grads(&model);
    let dx = gc_bwd(&model, "mn.gc0", &cache, &rows.adj, &c, &mut g, true).unwrap();
    check_input("graph conv", &x, &c, &dx, |x| {
        gc_fwd(&model, "mn.gc0", x.to_vec(), nr, 7, &rows.adj).0
    });
    for (i, &gi) in g["mn.gc0.w_nb"].iter().enumerate() {
        let (ok, num) = fd_ok(gi, |d| {
            let mut m = model.clone();
            m.get_mut("mn.gc0.w_nb")[i] += d;
            dot(&gc_fwd(&m, "mn.gc0", x.clone(), nr, 7, &rows.adj).0, &c)
        });
        assert!(
            ok,
            "graph conv dW_nb[{i}]: {} vs {num}",
            g["mn.gc0.w_nb"][i]
        );
    }
    assert!(rows.adj.iter().any(|&a| a != EMPTY) && rows.adj.len() == nr * ADJ);

    // Masked max/mean pooling.
    let w = 3;
    let h = rand_vec(&mut rng, nr * w);
    let c = rand_vec(&mut rng, (rows.off.len() - 1) * 2 * w);
    let (_, arg) = pool_fwd(&h, w, &rows.off);
    let mut dh = vec![0.0; h.len()];
    pool_bwd(&c, &arg, w, &rows.off, &mut dh);
    check_input("pooling", &h, &c, &dh, |h| pool_fwd(h, w, &rows.off).0);

    // Similarity.
    let d = 4;
    let gm = rand_vec(&mut rng, nr * d);
    let c = rand_vec(&mut rng, (rows.off.len() - 1) * cfg.n);
    let dg = sim_bwd(&c, &gm, d, &rows, cfg.n);
    check_input("similarity", &gm, &c, &dg, |g| sim_fwd(g, d, &rows, cfg.n));

    // Split first layer [F_j, z_patch] (dF and dz).
    let fw = Config::face_width(&cfg.mn_gc);
    let zw = 2 * cfg.mn_gc[2];
    let f = rand_vec(&mut rng, nr * fw);
    let z = rand_vec(&mut rng, (rows.off.len() - 1) * zw);
    let c = rand_vec(&mut rng, nr * cfg.mn_mlp[0]);
    let (_, cache) = split_fwd(&model, "mn.mlp0", &f, fw, &z, zw, &rows);
    let mut g = zero_grads(&model);
    let (df, dz) = split_bwd(&model, "mn.mlp0", &cache, &f, &c, &rows, &mut g);
    check_input("split F", &f, &c, &df, |f| {
        split_fwd(&model, "mn.mlp0", f, fw, &z, zw, &rows).0
    });
    check_input("split z", &z, &c, &dz, |z| {
        split_fwd(&model, "mn.mlp0", &f, fw, z, zw, &rows).0
    });
}
