//! Embedding `GpuDenoiser` in a renderer, headless: the host owns the device, draws a noisy
//! mesh from its own interleaved vertex buffer ([position | normal | uv], split at every face
//! corner the way a flat-shaded or UV-seamed glTF gives it), records the denoise into the same
//! command encoder, draws again, and writes before.png, after.png and clean.png.
//!
//! `cargo run --release --example embed_headless [OUT_DIR]` (on Linux without a GPU:
//! `WGPU_BACKEND=vulkan` with mesa-vulkan-drivers installed).

use fcl_gpu::glam::{Mat4, Vec3};
use fcl_gpu::gpu::{GpuDenoiser, VertexLayout};
use fcl_gpu::net::{DenoiseOptions, Model};
use fcl_gpu::wgpu::{self, util::DeviceExt};
use fcl_gpu::{noise, procedural, render, Mesh};
use std::path::Path;

const SIZE: u32 = 256;
const STRIDE: usize = 8; // floats per vertex: position, normal, uv

const SHADER: &str = r#"
struct V { @builtin(position) clip: vec4<f32>, @location(0) n: vec3<f32> }
@group(0) @binding(0) var<uniform> mvp: mat4x4<f32>;
@vertex fn vs(@location(0) p: vec3<f32>, @location(1) n: vec3<f32>) -> V {
    return V(mvp * vec4<f32>(p, 1.0), n);
}
@fragment fn fs(v: V) -> @location(0) vec4<f32> {
    let l = max(dot(normalize(v.n), normalize(vec3<f32>(0.4, 0.6, 1.0))), 0.0);
    return vec4<f32>(vec3<f32>(0.15 + 0.85 * l), 1.0);
}
"#;

/// Mean absolute differences (0–255 grey levels) between the three pictures.
#[derive(Debug)]
pub struct Report {
    /// before vs after.
    pub before_after: f64,
    /// before vs clean.
    pub before_clean: f64,
    /// after vs clean.
    pub after_clean: f64,
}

/// Vertices split at every face corner, with area-weighted normals of the welded mesh, and
/// the map from each to its welded vertex.
fn split_vertices(m: &Mesh) -> (Vec<f32>, Vec<u32>) {
    let normals = m.vertex_normals();
    let (mut data, mut map) = (Vec::new(), Vec::new());
    for (f, tri) in m.faces.iter().enumerate() {
        for (c, &v) in tri.iter().enumerate() {
            data.extend(m.positions[v as usize].to_array());
            data.extend(normals[v as usize].to_array());
            data.extend([f as f32, c as f32]); // uv: the renderer's own, untouched
            map.push(v);
        }
    }
    (data, map)
}

struct Renderer {
    pipeline: wgpu::RenderPipeline,
    bind: wgpu::BindGroup,
}

impl Renderer {
    fn new(d: &wgpu::Device, mvp: Mat4) -> Self {
        let attrs = wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x3];
        let layout = wgpu::VertexBufferLayout {
            array_stride: (STRIDE * 4) as u64,
            step_mode: wgpu::VertexStepMode::Vertex,
            attributes: &attrs,
        };
        // The crate's picture pipeline (colour + depth targets) with this host's shader.
        let pipeline = render::mesh_pipeline(d, SHADER, layout, render::COLOR_FORMAT);
        let ubuf = d.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: None,
            contents: bytemuck::cast_slice(&mvp.to_cols_array()),
            usage: wgpu::BufferUsages::UNIFORM,
        });
        let entries = [wgpu::BindGroupEntry {
            binding: 0,
            resource: ubuf.as_entire_binding(),
        }];
        let layout = pipeline.get_bind_group_layout(0);
        let desc = wgpu::BindGroupDescriptor {
            label: None,
            layout: &layout,
            entries: &entries,
        };
        let bind = d.create_bind_group(&desc);
        Self { pipeline, bind }
    }

    /// Draws `vb` into a new picture texture; returns the texture.
    fn draw(
        &self,
        d: &wgpu::Device,
        enc: &mut wgpu::CommandEncoder,
        vb: &wgpu::Buffer,
        n: u32,
    ) -> wgpu::Texture {
        let (target, depth) = render::picture_target(d, SIZE);
        let view = target.create_view(&Default::default());
        let mut pass = render::begin_pass(enc, &view, &depth, wgpu::Color::BLACK);
        pass.set_pipeline(&self.pipeline);
        pass.set_bind_group(0, &self.bind, &[]);
        pass.set_vertex_buffer(0, vb.slice(..));
        pass.draw(0..n, 0..1);
        drop(pass);
        target
    }
}

/// Grey levels of a drawn texture.
fn read(d: &wgpu::Device, q: &wgpu::Queue, t: &wgpu::Texture) -> fcl_gpu::Result<Vec<u8>> {
    let enc = d.create_command_encoder(&Default::default());
    let img = render::read_texture(d, q, enc, t, SIZE)?;
    Ok(img.rgba.chunks_exact(4).map(|p| p[0]).collect())
}

fn write_png(path: &Path, grey: &[u8]) {
    let f = std::io::BufWriter::new(std::fs::File::create(path).expect("create png"));
    let mut e = png::Encoder::new(f, SIZE, SIZE);
    e.set_color(png::ColorType::Grayscale);
    e.write_header()
        .and_then(|mut w| w.write_image_data(grey))
        .expect("write png");
}

fn mad(a: &[u8], b: &[u8]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(&x, &y)| (x as f64 - y as f64).abs())
        .sum::<f64>()
        / a.len() as f64
}

/// The whole example: pictures into `out`, differences returned. `normals`: let the
/// denoiser rewrite the buffer's normals (what a host wants; off only to show the difference).
pub fn run(out: &Path, normals: bool) -> fcl_gpu::Result<Report> {
    // The host's own instance, adapter and device.
    let instance =
        wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env());
    let adapter = pollster::block_on(instance.request_adapter(&Default::default()))
        .map_err(|e| fcl_gpu::Error::NoAdapter(e.to_string()))?;
    let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
        required_limits: adapter.limits(),
        ..Default::default()
    }))
    .map_err(|e| fcl_gpu::Error::NoAdapter(e.to_string()))?;

    let clean = procedural::sphere(3);
    let noisy = noise::add_noise(
        &clean,
        &noise::NoiseSpec {
            gaussian: 0.3,
            seed: 1,
            ..Default::default()
        },
    );
    let (data, map) = split_vertices(&noisy);
    let usage =
        wgpu::BufferUsages::VERTEX | wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST;
    let vb = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: Some("mesh"),
        contents: bytemuck::cast_slice(&data),
        usage,
    });
    let clean_vb = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: Some("clean"),
        contents: bytemuck::cast_slice(&split_vertices(&clean).0),
        usage,
    });

    let den = GpuDenoiser::new(&device, &queue, &Model::builtin())?;
    if den.is_software() {
        eprintln!("note: software adapter: the denoise takes a while");
    }
    let mut layout = VertexLayout::interleaved(0, (STRIDE * 4) as u64);
    if normals {
        layout = layout.with_normals(12);
    }
    let prepared = den.prepare_split(&noisy, &vb, layout, &map)?;

    let mvp = Mat4::perspective_rh(0.6, 1.0, 0.1, 10.0)
        * Mat4::look_at_rh(Vec3::new(2.2, 1.5, 3.6), Vec3::ZERO, Vec3::Y);
    let r = Renderer::new(&device, mvp);
    let n = map.len() as u32;
    // One encoder: draw, denoise in place, draw again.
    let mut enc = device.create_command_encoder(&Default::default());
    let before = r.draw(&device, &mut enc, &vb, n);
    den.encode(&mut enc, &prepared, &DenoiseOptions::plain())?;
    let after = r.draw(&device, &mut enc, &vb, n);
    let truth = r.draw(&device, &mut enc, &clean_vb, n);
    queue.submit([enc.finish()]);

    let made = std::fs::create_dir_all(out);
    made.map_err(|source| fcl_gpu::Error::Io {
        path: out.into(),
        source,
    })?;
    let [b, a, c] = [&before, &after, &truth].map(|t| read(&device, &queue, t));
    let [b, a, c] = [b?, a?, c?];
    for (name, px) in [("before.png", &b), ("after.png", &a), ("clean.png", &c)] {
        write_png(&out.join(name), px);
    }
    Ok(Report {
        before_after: mad(&b, &a),
        before_clean: mad(&b, &c),
        after_clean: mad(&a, &c),
    })
}

#[allow(dead_code)] // the test includes this file as a module
fn main() {
    let out = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "target/embed".into());
    match run(Path::new(&out), true) {
        Ok(r) => println!("{out}/before.png, after.png, clean.png; mean |Δ| grey: {r:?}"),
        Err(e) => {
            eprintln!("error: {e}");
            std::process::exit(1);
        }
    }
}
