//! GPU training building blocks against their CPU counterparts (lavapipe in CI).
//! Tolerance 1e-4 absolute on O(1) values: f32 sums in a different order.

mod common;

use common::max_abs;
use fcl_gpu::cpu::grad_ops::{lin_bwd, lin_fwd};
use fcl_gpu::cpu::training::zero_grads;
use fcl_gpu::gpu::grad_ops::{
    adam, linear_backward, LinearBackward, LinearBackwardScratch, Strided,
};
use fcl_gpu::gpu::kernels::{Kernels, Program, LOSS_EXTRA};
use fcl_gpu::gpu::{read_back, GpuContext};
use fcl_gpu::net::Act;
use fcl_gpu::net::CATEGORIES;
use fcl_gpu::net::{Config, Model};
use fcl_gpu::rng::Rng;
use fcl_gpu::train::adam::{AdamConfig, AdamState};
use std::collections::BTreeMap;
use wgpu::util::DeviceExt;

fn buf(c: &GpuContext, data: &[f32]) -> wgpu::Buffer {
    let mut v = data.to_vec();
    v.resize(v.len().max(4), 0.0);
    c.device
        .create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: None,
            contents: bytemuck::cast_slice(&v),
            usage: wgpu::BufferUsages::STORAGE
                | wgpu::BufferUsages::COPY_SRC
                | wgpu::BufferUsages::COPY_DST,
        })
}

#[test]
fn linear_backward_matches_the_cpu() {
    let Some(c) = common::gpu_ctx() else { return };
    for variant in common::variants(&c.device) {
        let k = Kernels::with_variant(&c.device, variant);
        linear_backward_matches_the_cpu_on(&c, &k);
    }
}

/// On one kernel variant; the 3000-row case splits dW's reduction on the tiled kernels.
/// Tolerance 1e-4, scaled with the rows summed for the larger cases.
fn linear_backward_matches_the_cpu_on(c: &GpuContext, k: &Kernels) {
    let model = Model::init(Config::tiny(), 4).unwrap();
    let mut rng = Rng::new(2);
    // mn.mlp2 is [8, 16]; mn.mlp3 is the [1, 8] output layer (odd output width).
    for (layer, act, rows) in [
        ("mn.mlp2", Act::LRelu, 37usize),
        ("mn.mlp3", Act::Sigmoid, 50),
        ("mn.mlp1", Act::Linear, 5),
        ("mn.mlp2", Act::LRelu, 3000),
    ] {
        let tol = 1e-4 * (rows as f32 / 50.0).max(1.0);
        let buf = |d: &[f32]| buf(c, d);
        if rows > 1000 {
            let (out, kk) = (model.get(&format!("{layer}.b")).len(), 16);
            let splits = fcl_gpu::gpu::ops::splits_for(k, out, rows.div_ceil(4) * 4, kk);
            eprintln!("{:?}: dW of {rows} rows in {splits} splits", k.variant);
            assert_eq!(splits > 1, k.variant.tiled_gemm());
        }
        let w = model.get(&format!("{layer}.w")).to_vec();
        let out = model.get(&format!("{layer}.b")).len();
        let kk = w.len() / out;
        let x: Vec<f32> = (0..rows * kk).map(|_| rng.normal() as f32).collect();
        let dy: Vec<f32> = (0..rows * out).map(|_| rng.normal() as f32).collect();
        let (y, cache) = lin_fwd(&model, layer, x.clone(), rows, kk, act);
        let mut g = zero_grads(&model);
        let dx_cpu = lin_bwd(&model, layer, &cache, &dy, &mut g);
        // Pre-activations for the GPU (the CPU cache keeps its own).
        let b = model.get(&format!("{layer}.b"));
        let v: Vec<f32> = (0..rows * out)
            .map(|i| {
                let (r, o) = (i / out, i % out);
                b[o] + (0..kk).map(|j| x[r * kk + j] * w[o * kk + j]).sum::<f32>()
            })
            .collect();
        // x sits at column 4 of rows 8 floats wider than it, as inside F.
        let xs = kk + 8;
        let mut xwide = vec![0.5f32; rows * xs];
        for r in 0..rows {
            xwide[r * xs + 4..r * xs + 4 + kk].copy_from_slice(&x[r * kk..(r + 1) * kk]);
        }
        let (xb, vb, yb, dyb, wb) = (buf(&xwide), buf(&v), buf(&y), buf(&dy), buf(&w));
        let (dwb, dbb, dxb) = (
            buf(&vec![0.0; out * kk]),
            buf(&vec![0.0; out]),
            buf(&vec![0.0; rows * kk]),
        );
        let s = LinearBackwardScratch::new(&c.device, rows, kk, out);
        let gact = act;
        let mut enc = c.device.create_command_encoder(&Default::default());
        {
            let mut pass = Program::new();
            let l = LinearBackward {
                x: Strided {
                    buf: &xb,
                    stride: xs,
                    off: 4,
                },
                v: &vb,
                y: &yb,
                dy: &dyb,
                w: &wb,
                dw: &dwb,
                db: &dbb,
                bias_cols: out,
                dx: Some(&dxb),
                rows,
                k: kk,
                out,
                act: gact,
                slope: model.config.slope,
            };
            linear_backward(k, &c.device, &mut pass, &l, &s);
            k.run(&mut enc.begin_compute_pass(&Default::default()), &pass);
        }
        c.queue.submit([enc.finish()]);
        let dw: Vec<f32> = read_back(&c.device, &c.queue, &dwb, out * kk).unwrap();
        let db: Vec<f32> = read_back(&c.device, &c.queue, &dbb, out).unwrap();
        let dx: Vec<f32> = read_back(&c.device, &c.queue, &dxb, rows * kk).unwrap();
        assert!(c.take_error().is_none());
        assert!(
            max_abs(&dw, &g[&format!("{layer}.w")]) < tol,
            "{layer}: dW {}",
            max_abs(&dw, &g[&format!("{layer}.w")])
        );
        assert!(max_abs(&db, &g[&format!("{layer}.b")]) < tol, "{layer}: db");
        assert!(
            max_abs(&dx, &dx_cpu) < tol,
            "{layer}: dX {}",
            max_abs(&dx, &dx_cpu)
        );
    }
}

#[test]
fn adam_kernel_matches_the_cpu() {
    let Some(c) = common::gpu_ctx() else { return };
    let k = Kernels::new(&c.device);
    let mut model = Model::init(Config::tiny(), 1).unwrap();
    let name = "mg.fc0.w";
    let n = model.get(name).len();
    let mut rng = Rng::new(3);
    let mut st = AdamState::new(&model);
    let cfg = AdamConfig::default();
    let (wb, mb, vb) = (
        buf(&c, model.get(name)),
        buf(&c, &vec![0.0; n]),
        buf(&c, &vec![0.0; n]),
    );
    for step in 1..=3u64 {
        let g: Vec<f32> = (0..n).map(|_| rng.normal() as f32).collect();
        let mut grads = BTreeMap::new();
        grads.insert(name.to_string(), g.clone());
        st.update(&mut model, &grads, &cfg, 0.01);
        let gb = buf(&c, &g);
        let mut enc = c.device.create_command_encoder(&Default::default());
        {
            let mut pass = Program::new();
            adam(
                &k, &c.device, &mut pass, &gb, &mb, &vb, &wb, n, &cfg, 0.01, step,
            );
            k.run(&mut enc.begin_compute_pass(&Default::default()), &pass);
        }
        c.queue.submit([enc.finish()]);
    }
    let w: Vec<f32> = read_back(&c.device, &c.queue, &wb, n).unwrap();
    assert!(
        max_abs(&w, model.get(name)) < 1e-6,
        "{}",
        max_abs(&w, model.get(name))
    );
}

#[test]
fn graph_conv_forward_and_backward_match_the_cpu() {
    use fcl_gpu::cpu::grad_ops::{gc_bwd, gc_fwd};
    use fcl_gpu::cpu::Rows;
    use fcl_gpu::gpu::grad_ops::{
        graph_conv_backward, graph_conv_forward, GraphConvBuffers, GraphRows,
    };
    use fcl_gpu::gpu::layout::{pack_rows, reverse_adjacency};
    use fcl_gpu::{noise, procedural};
    let Some(c) = common::gpu_ctx() else { return };
    let k = Kernels::new(&c.device);
    let cfg = Config::tiny();
    let model = Model::init(cfg.clone(), 6).unwrap();
    let mesh = noise::add_noise(
        &procedural::cube(4),
        &noise::NoiseSpec {
            gaussian: 0.3,
            seed: 1,
            ..Default::default()
        },
    );
    let (batch, _) = common::cpu_batch(&mesh, &cfg, &[0, 11, 40, 77]);
    let rows = Rows::new(&batch);
    let nr = rows.len();
    let (kin, out) = (cfg.mn_gc[0], cfg.mn_gc[1]);
    let mut rng = Rng::new(9);
    let x: Vec<f32> = (0..nr * kin).map(|_| rng.normal() as f32).collect();
    let dh: Vec<f32> = (0..nr * out).map(|_| rng.normal() as f32).collect();
    let (h_cpu, cache) = gc_fwd(&model, "mn.gc1", x.clone(), nr, kin, &rows.adj);
    let mut g = zero_grads(&model);
    let dx_cpu = gc_bwd(&model, "mn.gc1", &cache, &rows.adj, &dh, &mut g, true).unwrap();

    let (row_patch, _, row_adj, row_off) = pack_rows(&batch);
    let (rev_off, rev) = reverse_adjacency(&row_patch, &row_adj, &row_off);
    let ub = |v: &[u32]| {
        let mut v = v.to_vec();
        v.resize(v.len().max(4), 0);
        c.device
            .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: None,
                contents: bytemuck::cast_slice(&v),
                usage: wgpu::BufferUsages::STORAGE,
            })
    };
    let (rpb, rab, rob, revob, revb) = (
        ub(&row_patch),
        ub(&row_adj),
        ub(&row_off),
        ub(&rev_off),
        ub(&rev),
    );
    let gr = GraphRows {
        row_patch: &rpb,
        row_adj: &rab,
        row_off: &rob,
        rev_off: &revob,
        rev: &revb,
        rows: nr,
    };
    let mut w2 = model.get("mn.gc1.w_self").to_vec();
    w2.extend_from_slice(model.get("mn.gc1.w_nb"));
    let mut b2 = model.get("mn.gc1.b").to_vec();
    b2.resize(2 * out, 0.0);
    let z = |n: usize| buf(&c, &vec![0.0; n]);
    let (xb, w2b, b2b, dhb) = (buf(&c, &x), buf(&c, &w2), buf(&c, &b2), buf(&c, &dh));
    let (sn, hb, pre, arg, dvn, dw2, db2, dxb, dummy) = (
        z(nr * 2 * out),
        z(nr * out),
        z(nr * out),
        z(nr * out),
        z(nr * 2 * out),
        z(2 * out * kin),
        z(2 * out),
        z(nr * kin),
        z(4),
    );
    let s = LinearBackwardScratch::new(&c.device, nr, kin, 2 * out);
    let mut enc = c.device.create_command_encoder(&Default::default());
    {
        let mut pass = Program::new();
        let mut l = GraphConvBuffers {
            x: Strided::dense(&xb, kin),
            kin,
            w2: &w2b,
            b2: &b2b,
            out,
            h: Strided::dense(&hb, out),
            pre: &pre,
            arg: &arg,
            sn: &sn,
            slope: cfg.slope,
        };
        graph_conv_forward(&k, &c.device, &mut pass, &gr, &l, &dummy);
        l.h = Strided::dense(&dhb, out);
        l.sn = &dvn;
        graph_conv_backward(
            &k,
            &c.device,
            &mut pass,
            &gr,
            &l,
            &dw2,
            &db2,
            Some(&dxb),
            &s,
        );
        k.run(&mut enc.begin_compute_pass(&Default::default()), &pass);
    }
    c.queue.submit([enc.finish()]);
    let rd =
        |b: &wgpu::Buffer, n: usize| -> Vec<f32> { read_back(&c.device, &c.queue, b, n).unwrap() };
    assert!(max_abs(&rd(&hb, nr * out), &h_cpu) < 1e-5, "forward h");
    let dw = rd(&dw2, 2 * out * kin);
    assert!(
        max_abs(&dw[..out * kin], &g["mn.gc1.w_self"]) < 1e-4,
        "dW_self"
    );
    assert!(max_abs(&dw[out * kin..], &g["mn.gc1.w_nb"]) < 1e-4, "dW_nb");
    assert!(
        max_abs(&rd(&db2, 2 * out)[..out], &g["mn.gc1.b"]) < 1e-4,
        "db"
    );
    assert!(max_abs(&rd(&dxb, nr * kin), &dx_cpu) < 1e-4, "dX");
    assert!(c.take_error().is_none());
}

/// On every variant the device runs (pooling and patch sums have a subgroup form), at a width
/// below and one above the subgroup count of a 64-thread workgroup on lavapipe (8).
#[test]
fn pooling_similarity_and_patch_sums_match_the_cpu() {
    let Some(c) = common::gpu_ctx() else { return };
    for v in common::variants(&c.device) {
        let k = Kernels::with_variant(&c.device, v);
        for w in [8, 19] {
            eprintln!("{} kernels, width {w}", v.name());
            pooling_similarity_and_patch_sums_on(&c, &k, w);
        }
    }
}

fn pooling_similarity_and_patch_sums_on(c: &GpuContext, k: &Kernels, w: usize) {
    use fcl_gpu::cpu::grad_ops::{pool_bwd, pool_fwd, sim_bwd};
    use fcl_gpu::cpu::Rows;
    use fcl_gpu::gpu::grad_ops::{
        patch_sum, pool_backward, pool_forward, similarity_backward, Strided,
    };
    use fcl_gpu::gpu::layout::pack_rows;
    use fcl_gpu::patch;
    use fcl_gpu::procedural;
    use fcl_gpu::Topology;
    let m = procedural::sphere(2);
    let topo = Topology::new(&m);
    let n = 24;
    let batch = patch::layout(&topo, &m.face_centroids(), &[0, 9, 50, 100, 101], 2, n);
    let rows = Rows::new(&batch);
    let (nr, b) = (rows.len(), batch.len());
    let (row_patch, _, _, row_off) = pack_rows(&batch);
    let ub = |v: &[u32]| {
        c.device
            .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: None,
                contents: bytemuck::cast_slice(v),
                usage: wgpu::BufferUsages::STORAGE,
            })
    };
    let (rpb, rob) = (ub(&row_patch), ub(&row_off));
    let mut rng = Rng::new(4);
    let h: Vec<f32> = (0..nr * w).map(|_| rng.normal() as f32).collect();
    let dg: Vec<f32> = (0..b * 2 * w).map(|_| rng.normal() as f32).collect();
    let d = 4;
    let gm: Vec<f32> = (0..nr * d).map(|_| rng.normal() as f32).collect();
    let ds: Vec<f32> = (0..b * n).map(|_| rng.normal() as f32).collect();
    let (g_cpu, arg_cpu) = pool_fwd(&h, w, &rows.off);
    let mut dh_cpu = vec![0.0; nr * w];
    pool_bwd(&dg, &arg_cpu, w, &rows.off, &mut dh_cpu);
    let dgm_cpu = sim_bwd(&ds, &gm, d, &rows, n);
    let mut sums_cpu = vec![0.0f32; b * w];
    for r in 0..nr {
        for o in 0..w {
            sums_cpu[rows.patch[r] as usize * w + o] += h[r * w + o];
        }
    }
    let z = |n: usize| buf(c, &vec![0.0; n]);
    let (hb, dgb, gmb, dsb) = (buf(c, &h), buf(c, &dg), buf(c, &gm), buf(c, &ds));
    let (gb, argb, dhb, dgmb, sumb) = (z(b * 2 * w), z(b * w), z(nr * w), z(nr * d), z(b * w));
    let mut enc = c.device.create_command_encoder(&Default::default());
    {
        let mut pass = Program::new();
        pool_forward(k, &c.device, &mut pass, &hb, w, 0, w, &rob, b, &gb, &argb);
        pool_backward(
            k, &c.device, &mut pass, &dgb, &argb, w, &rpb, &rob, nr, &dhb, w, 0,
        );
        similarity_backward(
            k, &c.device, &mut pass, &dsb, &gmb, n, d, &rpb, &rob, nr, &dgmb,
        );
        patch_sum(
            k,
            &c.device,
            &mut pass,
            Strided::dense(&hb, w),
            w,
            &rob,
            b,
            &sumb,
        );
        k.run(&mut enc.begin_compute_pass(&Default::default()), &pass);
    }
    c.queue.submit([enc.finish()]);
    let rd = |bf: &wgpu::Buffer, n: usize| -> Vec<f32> {
        read_back(&c.device, &c.queue, bf, n).unwrap()
    };
    assert!(max_abs(&rd(&gb, b * 2 * w), &g_cpu) < 1e-6, "pool forward");
    let arg: Vec<u32> = read_back(&c.device, &c.queue, &argb, b * w).unwrap();
    assert_eq!(arg, arg_cpu, "pool arg-max rows");
    assert!(max_abs(&rd(&dhb, nr * w), &dh_cpu) < 1e-5, "pool backward");
    assert!(
        max_abs(&rd(&dgmb, nr * d), &dgm_cpu) < 1e-4,
        "similarity backward"
    );
    assert!(max_abs(&rd(&sumb, b * w), &sums_cpu) < 1e-4, "patch sums");
}

#[test]
fn loss_kernel_matches_the_cpu_losses_and_its_gradients_match_finite_differences() {
    use fcl_gpu::cpu::training::losses_and_grads;
    use fcl_gpu::cpu::{self, Rows};
    use fcl_gpu::gpu::grad_ops::{loss_grads, LossParams};
    use fcl_gpu::gpu::layout::pack_rows;
    use fcl_gpu::net::Stage;
    let Some(c) = common::gpu_ctx() else { return };
    let k = Kernels::new(&c.device);
    let cfg = Config::tiny();
    let model = Model::init(cfg.clone(), 3).unwrap();
    let (batch, t) = common::tiny_train_batch(&cfg);
    let (n, b) = (cfg.n, batch.len());
    let out = cpu::forward(&model, &batch);
    let rows = Rows::new(&batch);
    let nr = rows.len();
    let (_, _, _, row_off) = pack_rows(&batch);
    let mut wn_rows = Vec::new();
    let mut row_t = Vec::new();
    for p in 0..b {
        for j in 0..batch.valid[p] as usize {
            wn_rows.push(out.wn[p * n + j]);
            let v = t.normals[p * n + j];
            row_t.extend([t.wn[p * n + j], v.x, v.y, v.z]);
        }
    }
    let patch_t: Vec<f32> = (0..b)
        .flat_map(|p| [t.clean[p].x, t.clean[p].y, t.clean[p].z, t.labels[p] as f32])
        .collect();
    let rob = c
        .device
        .create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: None,
            contents: bytemuck::cast_slice(&row_off),
            usage: wgpu::BufferUsages::STORAGE,
        });
    let (rtb, ptb) = (buf(&c, &row_t), buf(&c, &patch_t));
    let run = |stage: Stage, wn: &[f32], wg: &[f32], lg: &[f32]| -> (Vec<f32>, Vec<f32>) {
        let (w_mn, w_cls, w_norm) = stage.loss_weights();
        let p = LossParams {
            patches: b as u32,
            n: n as u32,
            w_mn,
            w_cls,
            w_norm,
            inv_b: 1.0 / b as f32,
            p0: 0,
            p1: 0,
        };
        let (wnb, wgb, lgb) = (buf(&c, wn), buf(&c, wg), buf(&c, lg));
        let (dwn, po) = (
            buf(&c, &vec![0.0; nr]),
            buf(&c, &vec![0.0; b * (n + LOSS_EXTRA)]),
        );
        let mut enc = c.device.create_command_encoder(&Default::default());
        {
            let mut pass = Program::new();
            loss_grads(
                &k, &c.device, &mut pass, &p, &wnb, &wgb, &lgb, &rtb, &ptb, &rob, &dwn, &po,
            );
            k.run(&mut enc.begin_compute_pass(&Default::default()), &pass);
        }
        c.queue.submit([enc.finish()]);
        (
            read_back(&c.device, &c.queue, &dwn, nr).unwrap(),
            read_back(&c.device, &c.queue, &po, b * (n + LOSS_EXTRA)).unwrap(),
        )
    };
    let total = |stage: Stage, po: &[f32]| -> f64 {
        let (w_mn, w_cls, w_norm) = stage.loss_weights();
        (0..b)
            .map(|q| {
                let o = q * (n + LOSS_EXTRA) + n;
                (w_mn * po[o] + w_cls * po[o + 1] + w_norm * po[o + 2]) as f64 / b as f64
            })
            .sum()
    };
    for stage in [Stage::Mn, Stage::Cls, Stage::Joint] {
        let (dwn, po) = run(stage, &wn_rows, &out.wg, &out.logits);
        let (want, _) = losses_and_grads(&model, &batch, &t, stage, false);
        assert!(
            (total(stage, &po) - want.total).abs() < 1e-5 * (1.0 + want.total.abs()),
            "{stage:?}: {} vs {}",
            total(stage, &po),
            want.total
        );
        // Finite differences of the kernel's own loss (f32: step 1e-3, tolerance 1e-3 + 5%).
        let h = 1e-3f32;
        for r in [0usize, 7, nr - 1] {
            let mut a = wn_rows.clone();
            a[r] += h;
            let lp = total(stage, &run(stage, &a, &out.wg, &out.logits).1);
            a[r] -= 2.0 * h;
            let lm = total(stage, &run(stage, &a, &out.wg, &out.logits).1);
            let num = ((lp - lm) / (2.0 * h as f64)) as f32;
            assert!(
                (dwn[r] - num).abs() <= 1e-3 + 0.05 * num.abs(),
                "{stage:?} dW^n[{r}]: {} vs {num}",
                dwn[r]
            );
        }
        for (q, j) in [(0usize, 0usize), (2, 3)] {
            let mut a = out.wg.clone();
            a[q * n + j] += h;
            let lp = total(stage, &run(stage, &wn_rows, &a, &out.logits).1);
            a[q * n + j] -= 2.0 * h;
            let lm = total(stage, &run(stage, &wn_rows, &a, &out.logits).1);
            let num = ((lp - lm) / (2.0 * h as f64)) as f32;
            let got = po[q * (n + LOSS_EXTRA) + j];
            assert!(
                (got - num).abs() <= 1e-3 + 0.05 * num.abs(),
                "{stage:?} dW^g[{q},{j}]: {got} vs {num}"
            );
        }
        for (q, cc) in [(1usize, 0usize), (4, 3)] {
            let mut a = out.logits.clone();
            a[q * 4 + cc] += h;
            let lp = total(stage, &run(stage, &wn_rows, &out.wg, &a).1);
            a[q * 4 + cc] -= 2.0 * h;
            let lm = total(stage, &run(stage, &wn_rows, &out.wg, &a).1);
            let num = ((lp - lm) / (2.0 * h as f64)) as f32;
            let got = po[q * (n + LOSS_EXTRA) + n + LOSS_EXTRA - CATEGORIES + cc];
            assert!(
                (got - num).abs() <= 1e-3 + 0.05 * num.abs(),
                "{stage:?} dlogits[{q},{cc}]: {got} vs {num}"
            );
        }
    }
}
