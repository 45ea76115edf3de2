//! Pictures of meshes, headless through wgpu (any adapter, lavapipe included): a shaded view
//! from a chosen direction, flat or smooth, optionally with each face coloured by its
//! normal-angle error against a clean mesh and a colour bar in degrees.

use crate::{Error, Mesh, Result};
use glam::{Mat4, Vec3};
use wgpu::util::DeviceExt;

/// The render shader (vertex and fragment stages).
pub const SHADER: &str = include_str!("../shaders/render.wgsl");

/// Colour target format of every picture.
pub const COLOR_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8Unorm;
/// Depth format of every picture.
pub const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;

/// Floats per vertex: position, normal, colour.
const VERTEX_FLOATS: usize = 9;

/// Where the camera looks from, in degrees (azimuth about +y from +z, elevation above the
/// xz plane).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct View {
    /// Azimuth in degrees.
    pub azimuth: f32,
    /// Elevation in degrees.
    pub elevation: f32,
}

impl std::str::FromStr for View {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let preset = |azimuth, elevation| Ok(View { azimuth, elevation });
        match s {
            "iso" => preset(35.0, 25.0),
            "front" => preset(0.0, 0.0),
            "back" => preset(180.0, 0.0),
            "left" => preset(-90.0, 0.0),
            "right" => preset(90.0, 0.0),
            "top" => preset(0.0, 89.9),
            "bottom" => preset(0.0, -89.9),
            _ => {
                let bad = || {
                    format!("view '{s}': iso, front, back, left, right, top, bottom or AZ,EL in degrees")
                };
                let (a, e) = s.split_once(',').ok_or_else(bad)?;
                let (az, el) = (crate::limits::AZIMUTH, crate::limits::ELEVATION);
                Ok(View {
                    azimuth: az
                        .parse_f32(a)
                        .map_err(|w| format!("view '{s}': the azimuth must be {w}"))?,
                    elevation: el
                        .parse_f32(e)
                        .map_err(|w| format!("view '{s}': the elevation must be {w}"))?,
                })
            }
        }
    }
}

/// How faces are shaded.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Shading {
    /// One normal per face (shows every facet, and noise).
    Flat,
    /// Area-weighted vertex normals.
    Smooth,
}

/// An RGBA8 picture.
#[derive(Clone, Debug, PartialEq)]
pub struct Image {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Row-major RGBA, 4 bytes a pixel.
    pub rgba: Vec<u8>,
}

impl Image {
    /// The pixel at (x, y).
    pub fn pixel(&self, x: u32, y: u32) -> [u8; 4] {
        let i = 4 * (y * self.width + x) as usize;
        [
            self.rgba[i],
            self.rgba[i + 1],
            self.rgba[i + 2],
            self.rgba[i + 3],
        ]
    }

    fn set(&mut self, x: u32, y: u32, c: [u8; 3]) {
        if x < self.width && y < self.height {
            let i = 4 * (y * self.width + x) as usize;
            self.rgba[i..i + 3].copy_from_slice(&c);
        }
    }
}

/// Background colour of every picture.
pub const BACKGROUND: [u8; 3] = [255, 255, 255];

/// The colour of an error of `deg` degrees on a scale up to `max_deg`: blue (0) through
/// cyan, green, yellow to red (at and above `max_deg`).
pub fn heat(deg: f32, max_deg: f32) -> [f32; 3] {
    let t = (deg / max_deg.max(1e-6)).clamp(0.0, 1.0) * 4.0;
    let (k, f) = ((t.floor() as usize).min(3), t - t.floor().min(3.0));
    let stops = [
        [0.0, 0.0, 1.0],
        [0.0, 1.0, 1.0],
        [0.0, 1.0, 0.0],
        [1.0, 1.0, 0.0],
        [1.0, 0.0, 0.0],
    ];
    let (a, b) = (stops[k], stops[k + 1]);
    [0, 1, 2].map(|i| a[i] + (b[i] - a[i]) * f)
}

/// Per-face normal-angle errors of `mesh` against `clean` (same faces), in degrees (E_a's
/// per-face angle; 0 for degenerate faces).
pub fn face_errors_deg(mesh: &Mesh, clean: &Mesh) -> Result<Vec<f32>> {
    if mesh.faces != clean.faces {
        return Err(Error::Invalid(
            "the clean mesh must have the same faces in the same order".into(),
        ));
    }
    Ok(mesh
        .face_normals()
        .iter()
        .zip(clean.face_normals())
        .map(|(&a, b)| crate::metrics::normal_angle_deg(a, b).unwrap_or(0.0) as f32)
        .collect())
}

/// Renders `mesh` at `size` × `size` pixels from `view`, each face in `colors[f]` (grey
/// when `None`), on `device`.
pub fn render(
    device: &wgpu::Device,
    queue: &wgpu::Queue,
    mesh: &Mesh,
    size: u32,
    view: View,
    shading: Shading,
    colors: Option<&[[f32; 3]]>,
) -> Result<Image> {
    if !(8..=8192).contains(&size) {
        return Err(Error::Invalid(format!(
            "picture size {size}: 8..=8192 pixels"
        )));
    }
    let data = vertices(mesh, shading, colors);
    let vb = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: Some("render vertices"),
        contents: bytemuck::cast_slice(&data),
        usage: wgpu::BufferUsages::VERTEX,
    });
    let (mvp, light) = camera(mesh, view);
    let mut u = mvp.to_cols_array().to_vec();
    u.extend(light.extend(0.0).to_array());
    let ubuf = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: Some("render uniforms"),
        contents: bytemuck::cast_slice(&u),
        usage: wgpu::BufferUsages::UNIFORM,
    });
    let pipeline = pipeline(device);
    let bind = device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: None,
        layout: &pipeline.get_bind_group_layout(0),
        entries: &[wgpu::BindGroupEntry {
            binding: 0,
            resource: ubuf.as_entire_binding(),
        }],
    });
    let (color, depth) = picture_target(device, size);
    let mut enc = device.create_command_encoder(&Default::default());
    {
        let cv = color.create_view(&Default::default());
        let bg = BACKGROUND.map(|c| c as f64 / 255.0);
        let clear = wgpu::Color {
            r: bg[0],
            g: bg[1],
            b: bg[2],
            a: 1.0,
        };
        let mut pass = begin_pass(&mut enc, &cv, &depth, clear);
        pass.set_pipeline(&pipeline);
        pass.set_bind_group(0, &bind, &[]);
        pass.set_vertex_buffer(0, vb.slice(..));
        pass.draw(0..(data.len() / VERTEX_FLOATS) as u32, 0..1);
    }
    read_texture(device, queue, enc, &color, size)
}

/// Three vertices per face: position, normal (face or vertex), colour.
fn vertices(mesh: &Mesh, shading: Shading, colors: Option<&[[f32; 3]]>) -> Vec<f32> {
    let fnorm = mesh.face_normals();
    let vnorm = (shading == Shading::Smooth).then(|| mesh.vertex_normals());
    let mut data = Vec::with_capacity(mesh.num_faces() * 3 * VERTEX_FLOATS);
    for (f, tri) in mesh.faces.iter().enumerate() {
        let c = colors.and_then(|c| c.get(f).copied()).unwrap_or([0.8; 3]);
        for &v in tri {
            let n = vnorm.as_ref().map_or(fnorm[f], |vn| vn[v as usize]);
            data.extend(mesh.positions[v as usize].to_array());
            data.extend(n.to_array());
            data.extend(c);
        }
    }
    data
}

/// An orthographic view (to clip space) framing the mesh's bounding sphere from `view`, and
/// the light direction (from the camera, a little above and to the left).
pub fn camera(mesh: &Mesh, view: View) -> (Mat4, Vec3) {
    let (lo, hi) = mesh.bbox();
    let (c, r) = ((lo + hi) * 0.5, ((hi - lo).length() * 0.5).max(1e-6));
    let (az, el) = (view.azimuth.to_radians(), view.elevation.to_radians());
    let dir = Vec3::new(az.sin() * el.cos(), el.sin(), az.cos() * el.cos());
    let up = if dir.y.abs() > 0.99 { Vec3::Z } else { Vec3::Y };
    let look = Mat4::look_at_rh(c + dir * 3.0 * r, c, up);
    let proj = Mat4::orthographic_rh(-r, r, -r, r, 0.5 * r, 5.5 * r);
    let side = up.cross(dir).normalize();
    (proj * look, (dir + 0.3 * up - 0.3 * side).normalize())
}

fn pipeline(device: &wgpu::Device) -> wgpu::RenderPipeline {
    let attrs = wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x3, 2 => Float32x3];
    mesh_pipeline(
        device,
        SHADER,
        wgpu::VertexBufferLayout {
            array_stride: (VERTEX_FLOATS * 4) as u64,
            step_mode: wgpu::VertexStepMode::Vertex,
            attributes: &attrs,
        },
        COLOR_FORMAT,
    )
}

/// A triangle pipeline drawing into `format` (pictures use [`COLOR_FORMAT`], a window its
/// surface's format) with a [`DEPTH_FORMAT`] depth test, from WGSL `shader` with entry points
/// `vs` and `fs` and one vertex buffer laid out as `vertices` (what `render` uses; a host
/// drawing its own buffer can take it too).
pub fn mesh_pipeline(
    device: &wgpu::Device,
    shader: &str,
    vertices: wgpu::VertexBufferLayout,
    format: wgpu::TextureFormat,
) -> wgpu::RenderPipeline {
    let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some("mesh picture"),
        source: wgpu::ShaderSource::Wgsl(shader.into()),
    });
    device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
        label: Some("mesh picture"),
        layout: None,
        vertex: wgpu::VertexState {
            module: &module,
            entry_point: Some("vs"),
            compilation_options: Default::default(),
            buffers: &[Some(vertices)],
        },
        fragment: Some(wgpu::FragmentState {
            module: &module,
            entry_point: Some("fs"),
            compilation_options: Default::default(),
            targets: &[Some(format.into())],
        }),
        primitive: Default::default(),
        depth_stencil: Some(wgpu::DepthStencilState {
            format: DEPTH_FORMAT,
            depth_write_enabled: Some(true),
            depth_compare: Some(wgpu::CompareFunction::Less),
            stencil: Default::default(),
            bias: Default::default(),
        }),
        multisample: Default::default(),
        multiview_mask: None,
        cache: None,
    })
}

/// A [`COLOR_FORMAT`] texture of `size` × `size` pixels to draw a picture into (readable by
/// [`read_texture`]) and a depth view of the same size.
pub fn picture_target(device: &wgpu::Device, size: u32) -> (wgpu::Texture, wgpu::TextureView) {
    let color = device.create_texture(&wgpu::TextureDescriptor {
        label: Some("picture"),
        size: wgpu::Extent3d {
            width: size,
            height: size,
            depth_or_array_layers: 1,
        },
        mip_level_count: 1,
        sample_count: 1,
        dimension: wgpu::TextureDimension::D2,
        format: COLOR_FORMAT,
        usage: wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC,
        view_formats: &[],
    });
    (color, depth_view(device, size, size))
}

/// A [`DEPTH_FORMAT`] depth buffer of `width` × `height` (a window's, or a picture's).
pub fn depth_view(device: &wgpu::Device, width: u32, height: u32) -> wgpu::TextureView {
    device
        .create_texture(&wgpu::TextureDescriptor {
            label: Some("depth"),
            size: wgpu::Extent3d {
                width,
                height,
                depth_or_array_layers: 1,
            },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: DEPTH_FORMAT,
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT,
            view_formats: &[],
        })
        .create_view(&Default::default())
}

/// Begins a render pass into `color` and `depth`, clearing them to `clear` and 1.0 (for
/// pipelines from [`mesh_pipeline`]).
pub fn begin_pass<'e>(
    enc: &'e mut wgpu::CommandEncoder,
    color: &wgpu::TextureView,
    depth: &wgpu::TextureView,
    clear: wgpu::Color,
) -> wgpu::RenderPass<'e> {
    enc.begin_render_pass(&wgpu::RenderPassDescriptor {
        color_attachments: &[Some(wgpu::RenderPassColorAttachment {
            view: color,
            resolve_target: None,
            depth_slice: None,
            ops: wgpu::Operations {
                load: wgpu::LoadOp::Clear(clear),
                store: wgpu::StoreOp::Store,
            },
        })],
        depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
            view: depth,
            depth_ops: Some(wgpu::Operations {
                load: wgpu::LoadOp::Clear(1.0),
                store: wgpu::StoreOp::Store,
            }),
            stencil_ops: None,
        }),
        ..Default::default()
    })
}

/// Copies a drawn [`COLOR_FORMAT`] texture of `size` × `size` pixels out (submitting `enc`
/// first, with the copy at its end) and waits for it.
pub fn read_texture(
    device: &wgpu::Device,
    queue: &wgpu::Queue,
    mut enc: wgpu::CommandEncoder,
    t: &wgpu::Texture,
    size: u32,
) -> Result<Image> {
    // Rows padded to wgpu's copy alignment.
    let row = (size * 4).div_ceil(wgpu::COPY_BYTES_PER_ROW_ALIGNMENT)
        * wgpu::COPY_BYTES_PER_ROW_ALIGNMENT;
    let buf = device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("render readback"),
        size: (row * size) as u64,
        usage: wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::MAP_READ,
        mapped_at_creation: false,
    });
    enc.copy_texture_to_buffer(
        t.as_image_copy(),
        wgpu::TexelCopyBufferInfo {
            buffer: &buf,
            layout: wgpu::TexelCopyBufferLayout {
                offset: 0,
                bytes_per_row: Some(row),
                rows_per_image: None,
            },
        },
        t.size(),
    );
    queue.submit([enc.finish()]);
    let (tx, rx) = std::sync::mpsc::channel();
    buf.slice(..).map_async(wgpu::MapMode::Read, move |r| {
        let _ = tx.send(r);
    });
    device
        .poll(wgpu::PollType::wait_indefinitely())
        .map_err(|e| Error::Gpu(format!("render: {e}")))?;
    rx.recv()
        .map_err(|e| Error::Gpu(format!("render: {e}")))?
        .map_err(|e| Error::Gpu(format!("render: {e}")))?;
    let view = buf
        .slice(..)
        .get_mapped_range()
        .map_err(|e| Error::Gpu(format!("render: {e:?}")))?;
    let mut rgba = Vec::with_capacity((size * size * 4) as usize);
    for y in 0..size as usize {
        rgba.extend_from_slice(&view[y * row as usize..y * row as usize + 4 * size as usize]);
    }
    Ok(Image {
        width: size,
        height: size,
        rgba,
    })
}

/// Digits 0–9 and '.', 3 × 5 pixels, rows top to bottom, bit 2 the left column.
const DIGITS: [[u8; 5]; 11] = [
    [7, 5, 5, 5, 7],
    [2, 6, 2, 2, 7],
    [7, 1, 7, 4, 7],
    [7, 1, 7, 1, 7],
    [5, 5, 7, 1, 1],
    [7, 4, 7, 1, 7],
    [7, 4, 7, 5, 7],
    [7, 1, 1, 1, 1],
    [7, 5, 7, 5, 7],
    [7, 5, 7, 1, 7],
    [0, 0, 0, 0, 2],
];

fn text(img: &mut Image, x: u32, y: u32, s: &str, scale: u32) {
    let mut cx = x;
    for ch in s.chars() {
        let g = match ch {
            '0'..='9' => DIGITS[ch as usize - '0' as usize],
            '.' => DIGITS[10],
            _ => {
                cx += 4 * scale;
                continue;
            }
        };
        for (r, bits) in g.iter().enumerate() {
            for c in 0..3 {
                if bits & (4 >> c) != 0 {
                    for dy in 0..scale {
                        for dx in 0..scale {
                            img.set(cx + c * scale + dx, y + r as u32 * scale + dy, [0, 0, 0]);
                        }
                    }
                }
            }
        }
        cx += 4 * scale;
    }
}

/// Draws a vertical colour bar from 0 (bottom) to `max_deg` (top) at the right edge, labelled
/// at its ends and middle in degrees.
pub fn color_bar(img: &mut Image, max_deg: f32) {
    let (w, h) = (img.width, img.height);
    let scale = (h / 160).max(1);
    let (bw, x0) = (w / 32 + 2, w - w / 32 - 2 - 14 * scale);
    let (top, bottom) = (h / 10, h - h / 10);
    for y in top..bottom {
        let c = heat(
            max_deg * (bottom - y) as f32 / (bottom - top) as f32,
            max_deg,
        );
        for x in x0..x0 + bw {
            img.set(x, y, c.map(|v| (v * 255.0) as u8));
        }
    }
    for (deg, y) in [
        (max_deg, top),
        (max_deg / 2.0, (top + bottom) / 2),
        (0.0, bottom - 5 * scale),
    ] {
        let label = if max_deg >= 10.0 {
            format!("{deg:.0}")
        } else {
            format!("{deg:.1}")
        };
        text(img, x0 + bw + 2 * scale, y, &label, scale);
    }
}

/// A contact sheet: the top row shows each result then the clean mesh (smooth shading), the
/// row below each result's per-face error heat map (blue 0°, red ≥ `max_deg`, with a colour
/// bar on the last), `size` pixels a tile.
pub fn contact_sheet(
    device: &wgpu::Device,
    queue: &wgpu::Queue,
    clean: &Mesh,
    results: &[&Mesh],
    size: u32,
    view: View,
    max_deg: f32,
) -> Result<Image> {
    let cols = results.len() as u32 + 1;
    let mut sheet = Image {
        width: cols * size,
        height: 2 * size,
        rgba: [BACKGROUND[0], BACKGROUND[1], BACKGROUND[2], 255]
            .repeat((cols * 2 * size * size) as usize),
    };
    let shaded = results.iter().copied().chain([clean]);
    for (i, m) in shaded.enumerate() {
        let img = render(device, queue, m, size, view, Shading::Smooth, None)?;
        blit(&mut sheet, &img, i as u32 * size, 0);
    }
    for (i, m) in results.iter().enumerate() {
        let colors: Vec<[f32; 3]> = face_errors_deg(m, clean)?
            .iter()
            .map(|&e| heat(e, max_deg))
            .collect();
        let mut img = render(device, queue, m, size, view, Shading::Flat, Some(&colors))?;
        if i + 1 == results.len() {
            color_bar(&mut img, max_deg);
        }
        blit(&mut sheet, &img, i as u32 * size, size);
    }
    Ok(sheet)
}

fn blit(dst: &mut Image, src: &Image, x0: u32, y0: u32) {
    for y in 0..src.height {
        let s = 4 * (y * src.width) as usize;
        let d = 4 * ((y0 + y) * dst.width + x0) as usize;
        dst.rgba[d..d + 4 * src.width as usize]
            .copy_from_slice(&src.rgba[s..s + 4 * src.width as usize]);
    }
}
