//! GPU training building blocks against their CPU counterparts (lavapipe in CI).
//! Tolerance 1e-4 absolute on O(1) values: f32 sums in a different order.

use fcl_gpu::gpu::backward::{adam, linear_backward, LinearBackward, LinearBackwardScratch};
use fcl_gpu::gpu::kernels::Kernels;
use fcl_gpu::gpu::network::Act as GAct;
use fcl_gpu::gpu::{read_back, GpuContext};
use fcl_gpu::model::{Config, Model};
use fcl_gpu::rng::Rng;
use fcl_gpu::train::adam::{AdamConfig, AdamState};
use fcl_gpu::train::backward::{lin_bwd, lin_fwd, zero_grads, Act};
use std::collections::BTreeMap;
use wgpu::util::DeviceExt;

fn ctx() -> Option<GpuContext> {
    match GpuContext::new() {
        Ok(c) => Some(c),
        Err(e) => {
            if std::env::var("FCL_REQUIRE_GPU").as_deref() == Ok("1") {
                panic!("FCL_REQUIRE_GPU=1 but no GPU: {e}");
            }
            eprintln!("\n*** SKIPPED: no GPU adapter ({e}) ***\n");
            None
        }
    }
}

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

fn max_abs(a: &[f32], b: &[f32]) -> f32 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f32::max)
}

#[test]
fn linear_backward_matches_the_cpu() {
    let Some(c) = ctx() else { return };
    let k = Kernels::new(&c.device);
    let model = Model::init(Config::tiny(), 4).unwrap();
    let mut rng = Rng::new(2);
    // mn.mlp2 is [8, 16]; mn.mlp3 is the [1, 8] output layer (odd output width).
    for (layer, act, rows) in [
        ("mn.mlp2", Act::LRelu, 37usize),
        ("mn.mlp3", Act::Sigmoid, 50),
        ("mn.mlp1", Act::Linear, 5),
    ] {
        let w = model.get(&format!("{layer}.w")).to_vec();
        let out = model.get(&format!("{layer}.b")).len();
        let kk = w.len() / out;
        let x: Vec<f32> = (0..rows * kk).map(|_| rng.normal() as f32).collect();
        let dy: Vec<f32> = (0..rows * out).map(|_| rng.normal() as f32).collect();
        let (y, cache) = lin_fwd(&model, layer, &x, rows, kk, act);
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
        let (xb, vb, yb, dyb, wb) = (
            buf(&c, &x),
            buf(&c, &v),
            buf(&c, &y),
            buf(&c, &dy),
            buf(&c, &w),
        );
        let (dwb, dbb, dxb) = (
            buf(&c, &vec![0.0; out * kk]),
            buf(&c, &vec![0.0; out]),
            buf(&c, &vec![0.0; rows * kk]),
        );
        let s = LinearBackwardScratch::new(&c.device, rows, kk, out);
        let gact = match act {
            Act::Linear => GAct::Linear,
            Act::LRelu => GAct::LRelu,
            Act::Sigmoid => GAct::Sigmoid,
        };
        let mut enc = c.device.create_command_encoder(&Default::default());
        {
            let mut pass = enc.begin_compute_pass(&Default::default());
            let l = LinearBackward {
                x: &xb,
                v: &vb,
                y: &yb,
                dy: &dyb,
                w: &wb,
                dw: &dwb,
                db: &dbb,
                dx: &dxb,
                rows,
                k: kk,
                out,
                act: gact,
                slope: model.config.slope,
            };
            linear_backward(&k, &c.device, &mut pass, &l, &s);
        }
        c.queue.submit([enc.finish()]);
        let dw: Vec<f32> = read_back(&c.device, &c.queue, &dwb, out * kk).unwrap();
        let db: Vec<f32> = read_back(&c.device, &c.queue, &dbb, out).unwrap();
        let dx: Vec<f32> = read_back(&c.device, &c.queue, &dxb, rows * kk).unwrap();
        assert!(c.take_error().is_none());
        assert!(
            max_abs(&dw, &g[&format!("{layer}.w")]) < 1e-4,
            "{layer}: dW {}",
            max_abs(&dw, &g[&format!("{layer}.w")])
        );
        assert!(
            max_abs(&db, &g[&format!("{layer}.b")]) < 1e-4,
            "{layer}: db"
        );
        assert!(
            max_abs(&dx, &dx_cpu) < 1e-4,
            "{layer}: dX {}",
            max_abs(&dx, &dx_cpu)
        );
    }
}

#[test]
fn adam_kernel_matches_the_cpu() {
    let Some(c) = ctx() else { return };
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
            let mut pass = enc.begin_compute_pass(&Default::default());
            adam(
                &k, &c.device, &mut pass, &gb, &mb, &vb, &wb, n, &cfg, 0.01, step,
            );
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
