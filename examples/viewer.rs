//! An interactive viewer with `GpuDenoiser` inside a winit + wgpu render loop. Drag to orbit,
//! scroll to zoom; `D` denoises in place on the GPU (encoded into the frame's own encoder,
//! before the draw), `N` back to the noisy mesh, `B` bilateral normal filtering (CPU), `W`
//! wireframe on/off, `Esc` quits.
//!
//! `cargo run --release --features viewer --example viewer [MESH]` (a noisy sphere without
//! one). `--frames N` draws N frames, pressing D, W, B and N on the first four, then exits
//! (the CI smoke test, under Xvfb).

use fcl_gpu::glam::{Mat4, Vec3};
use fcl_gpu::gpu::{GpuDenoiser, Prepared, VertexLayout};
use fcl_gpu::net::{DenoiseOptions, Model};
use fcl_gpu::wgpu::{self, util::DeviceExt};
use fcl_gpu::{filter, noise, procedural, render, Mesh};
use std::sync::Arc;
use winit::event::{ElementState, MouseButton, MouseScrollDelta, WindowEvent};
use winit::event_loop::{ActiveEventLoop, EventLoop};
use winit::keyboard::{Key, NamedKey};
use winit::window::{Window, WindowId};

const FLOATS: usize = 9; // per vertex: position, normal, barycentric (for the wireframe)
const SHADER: &str = r#"
struct U { mvp: mat4x4<f32>, wire: vec4<f32> }
struct V { @builtin(position) clip: vec4<f32>, @location(0) n: vec3<f32>, @location(1) b: vec3<f32> }
@group(0) @binding(0) var<uniform> u: U;
@vertex fn vs(@location(0) p: vec3<f32>, @location(1) n: vec3<f32>, @location(2) b: vec3<f32>) -> V {
    return V(u.mvp * vec4<f32>(p, 1.0), n, b);
}
@fragment fn fs(v: V) -> @location(0) vec4<f32> {
    let l = abs(dot(normalize(v.n), normalize(vec3<f32>(0.4, 0.6, 1.0))));
    let e = smoothstep(vec3<f32>(0.0), 1.5 * fwidth(v.b), v.b);
    let edge = u.wire.x * (1.0 - min(min(e.x, e.y), e.z));
    return vec4<f32>(mix(vec3<f32>(0.2 + 0.7 * l), vec3<f32>(0.1, 0.3, 0.9), edge), 1.0);
}"#;

/// Every face corner its own vertex (as a seam-split glTF loader gives it), with the welded
/// mesh's normals; the map from each to its welded vertex.
fn corners(m: &Mesh) -> (Vec<f32>, Vec<u32>) {
    let n = m.vertex_normals();
    let (mut data, mut map) = (Vec::new(), Vec::new());
    for tri in &m.faces {
        for (c, &v) in tri.iter().enumerate() {
            data.extend(m.positions[v as usize].to_array());
            data.extend(n[v as usize].to_array());
            data.extend(Vec3::AXES[c].to_array());
            map.push(v);
        }
    }
    (data, map)
}

struct Gpu {
    window: Arc<Window>,
    surface: wgpu::Surface<'static>,
    config: wgpu::SurfaceConfiguration,
    device: wgpu::Device,
    queue: wgpu::Queue,
    pipeline: wgpu::RenderPipeline,
    uniforms: wgpu::Buffer,
    bind: wgpu::BindGroup,
    depth: wgpu::TextureView,
    vertices: wgpu::Buffer,
    denoiser: GpuDenoiser,
    prepared: Prepared,
}

#[derive(Default)]
struct App {
    gpu: Option<Gpu>,
    noisy: Mesh,
    orbit: (f32, f32, f32), // azimuth, elevation (degrees), zoom
    wire: bool,
    denoise: bool,
    dragging: bool,
    cursor: (f64, f64),
    frames: Option<u32>,
    drawn: u32,
    error: Option<Box<dyn std::error::Error>>,
}

impl App {
    fn start(&self, el: &ActiveEventLoop) -> Result<Gpu, Box<dyn std::error::Error>> {
        let attrs = Window::default_attributes()
            .with_title("fcl-gpu viewer — D denoise, N noisy, B BNF, W wireframe");
        let window = Arc::new(el.create_window(attrs)?);
        let desc = wgpu::InstanceDescriptor::new_with_display_handle_from_env(Box::new(
            el.owned_display_handle(),
        ));
        let instance = wgpu::Instance::new(desc);
        let surface = instance.create_surface(window.clone())?;
        let adapter = pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions {
            compatible_surface: Some(&surface),
            ..Default::default()
        }))?;
        let desc = wgpu::DeviceDescriptor {
            required_limits: adapter.limits(),
            ..Default::default()
        };
        let (device, queue) = pollster::block_on(adapter.request_device(&desc))?;
        let size = window.inner_size();
        let config = surface
            .get_default_config(&adapter, size.width.max(1), size.height.max(1))
            .ok_or("the surface does not fit the adapter")?;
        surface.configure(&device, &config);

        let attrs = wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x3, 2 => Float32x3];
        let stride = (FLOATS * 4) as u64;
        let layout = wgpu::VertexBufferLayout {
            array_stride: stride,
            step_mode: wgpu::VertexStepMode::Vertex,
            attributes: &attrs,
        };
        let pipeline = render::mesh_pipeline(&device, SHADER, layout, config.format);
        let uniforms = device.create_buffer(&wgpu::BufferDescriptor {
            label: None,
            size: 80,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let entries = [wgpu::BindGroupEntry {
            binding: 0,
            resource: uniforms.as_entire_binding(),
        }];
        let bind = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: None,
            layout: &pipeline.get_bind_group_layout(0),
            entries: &entries,
        });
        let (data, map) = corners(&self.noisy);
        let vertices = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("mesh"),
            contents: bytemuck::cast_slice(&data),
            usage: wgpu::BufferUsages::VERTEX
                | wgpu::BufferUsages::STORAGE
                | wgpu::BufferUsages::COPY_DST,
        });
        let denoiser = GpuDenoiser::new(&device, &queue, &Model::builtin())?;
        if denoiser.is_software() {
            eprintln!("note: software adapter: D takes a while on large meshes");
        }
        let vl = VertexLayout::interleaved(0, stride).with_normals(12);
        let prepared = denoiser.prepare_split(&self.noisy, &vertices, vl, &map)?;
        let depth = render::depth_view(&device, config.width, config.height);
        Ok(Gpu {
            window,
            surface,
            config,
            device,
            queue,
            pipeline,
            uniforms,
            bind,
            depth,
            vertices,
            denoiser,
            prepared,
        })
    }

    fn key(&mut self, k: &str) {
        let Some(g) = &self.gpu else { return };
        let show = |m: &Mesh| {
            g.queue
                .write_buffer(&g.vertices, 0, bytemuck::cast_slice(&corners(m).0))
        };
        match k {
            "d" => self.denoise = true,
            "n" => show(&self.noisy),
            "b" => show(&filter::bnf(&self.noisy, &Default::default())),
            "w" => self.wire = !self.wire,
            _ => {}
        }
        g.window.request_redraw();
    }

    fn draw(&mut self) -> Result<(), fcl_gpu::Error> {
        let Some(g) = &mut self.gpu else {
            return Ok(());
        };
        let frame = match g.surface.get_current_texture() {
            wgpu::CurrentSurfaceTexture::Success(t)
            | wgpu::CurrentSurfaceTexture::Suboptimal(t) => t,
            wgpu::CurrentSurfaceTexture::Outdated | wgpu::CurrentSurfaceTexture::Lost => {
                g.surface.configure(&g.device, &g.config);
                return Ok(());
            }
            _ => return Ok(()),
        };
        let (az, el, zoom) = self.orbit;
        let (m, _) = render::camera(
            &self.noisy,
            render::View {
                azimuth: az,
                elevation: el,
            },
        );
        let aspect = g.config.width as f32 / g.config.height as f32;
        let mvp = Mat4::from_scale(Vec3::new(zoom / aspect, zoom, 1.0)) * m;
        let mut u = mvp.to_cols_array().to_vec();
        u.extend([self.wire as u32 as f32, 0.0, 0.0, 0.0]);
        g.queue
            .write_buffer(&g.uniforms, 0, bytemuck::cast_slice(&u));

        let mut enc = g.device.create_command_encoder(&Default::default());
        if std::mem::take(&mut self.denoise) {
            g.denoiser
                .encode(&mut enc, &g.prepared, &DenoiseOptions::plain())?;
        }
        let view = frame.texture.create_view(&Default::default());
        let mut pass = render::begin_pass(&mut enc, &view, &g.depth, wgpu::Color::WHITE);
        pass.set_pipeline(&g.pipeline);
        pass.set_bind_group(0, &g.bind, &[]);
        pass.set_vertex_buffer(0, g.vertices.slice(..));
        pass.draw(0..3 * self.noisy.faces.len() as u32, 0..1);
        drop(pass);
        g.queue.submit([enc.finish()]);
        g.queue.present(frame);
        self.drawn += 1;
        Ok(())
    }
}

impl winit::application::ApplicationHandler for App {
    fn resumed(&mut self, el: &ActiveEventLoop) {
        if self.gpu.is_none() {
            match self.start(el) {
                Ok(g) => self.gpu = Some(g),
                Err(e) => {
                    self.error = Some(e);
                    el.exit();
                }
            }
        }
    }

    fn window_event(&mut self, el: &ActiveEventLoop, _: WindowId, event: WindowEvent) {
        match event {
            WindowEvent::CloseRequested => el.exit(),
            WindowEvent::Resized(s) => {
                if let Some(g) = &mut self.gpu {
                    (g.config.width, g.config.height) = (s.width.max(1), s.height.max(1));
                    g.surface.configure(&g.device, &g.config);
                    g.depth = render::depth_view(&g.device, s.width.max(1), s.height.max(1));
                }
            }
            WindowEvent::KeyboardInput { event: k, .. } if k.state == ElementState::Pressed => {
                match k.logical_key {
                    Key::Named(NamedKey::Escape) => el.exit(),
                    Key::Character(c) => self.key(&c.to_lowercase()),
                    _ => {}
                }
            }
            WindowEvent::MouseInput {
                state,
                button: MouseButton::Left,
                ..
            } => {
                self.dragging = state == ElementState::Pressed;
            }
            WindowEvent::CursorMoved { position: p, .. } => {
                let (x, y) = std::mem::replace(&mut self.cursor, (p.x, p.y));
                if self.dragging {
                    self.orbit.0 -= 0.5 * (p.x - x) as f32;
                    self.orbit.1 = (self.orbit.1 + 0.5 * (p.y - y) as f32).clamp(-89.0, 89.0);
                }
            }
            WindowEvent::MouseWheel { delta, .. } => {
                let d = match delta {
                    MouseScrollDelta::LineDelta(_, y) => y,
                    MouseScrollDelta::PixelDelta(p) => p.y as f32 / 40.0,
                };
                self.orbit.2 = (self.orbit.2 * 1.1f32.powf(d)).clamp(0.2, 20.0);
            }
            WindowEvent::RedrawRequested => {
                if let Err(e) = self.draw() {
                    self.error = Some(e.into());
                    el.exit();
                }
                if let Some(n) = self.frames {
                    // Smoke test: the keys on the first frames, then quit.
                    if let Some(k) = ["d", "w", "b", "n"].get(self.drawn as usize - 1) {
                        self.key(k);
                    }
                    if self.drawn >= n {
                        el.exit();
                    }
                }
            }
            _ => return,
        }
        if let Some(g) = &self.gpu {
            g.window.request_redraw();
        }
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    let mut frames = None;
    if let Some(i) = args.iter().position(|a| a == "--frames") {
        frames = Some(args.get(i + 1).ok_or("--frames N")?.parse()?);
        args.drain(i..i + 2);
    }
    let noisy = match args.first() {
        Some(f) => fcl_gpu::io::read(f.as_ref())?.mesh,
        None => noise::add_noise(&procedural::sphere(4), &"normal:0.3".parse()?),
    };
    let mut app = App {
        noisy,
        orbit: (35.0, 25.0, 1.0),
        frames,
        ..Default::default()
    };
    EventLoop::new()?.run_app(&mut app)?;
    if let Some(e) = app.error {
        return Err(e);
    }
    println!("viewer: {} frames drawn", app.drawn);
    Ok(())
}
