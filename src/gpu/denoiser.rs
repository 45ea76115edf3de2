//! [`GpuDenoiser`]: the whole FCL denoise pipeline as WGSL kernels, embeddable the way
//! glyphon or egui-wgpu are: built on the host's device and queue, recording into the host's
//! command encoder, no hidden submit.

use super::geometry::{self, GeometryScratch, MeshBuffers};
use super::kernels::{params4, Kernels};
use super::network::{self, ChunkLayout, FaceInputs, GpuWeights, NetScratch};
use super::{read_back, read_back_many, storage, GpuContext};
use crate::net::DenoiseOptions;
use crate::net::{Config, Model};
use crate::{patch, Error, Mesh, Result, Topology};
use glam::Vec3;

/// Where the positions sit in a host's vertex buffer: `offset + i · stride` bytes, three f32.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct VertexLayout {
    /// Byte offset of vertex 0's position (multiple of 4).
    pub offset: u64,
    /// Bytes from one vertex to the next (multiple of 4, at least 12).
    pub stride: u64,
}

impl VertexLayout {
    /// Tightly packed xyz.
    pub const PACKED: Self = Self {
        offset: 0,
        stride: 12,
    };
}

/// A mesh's topology, patch layout and scratch buffers on the GPU, made once by
/// [`GpuDenoiser::prepare`] and reused by every [`GpuDenoiser::encode`].
pub struct Prepared {
    mesh: MeshBuffers,
    chunks: Vec<ChunkLayout>,
    geo: GeometryScratch,
    net: NetScratch,
    pos: wgpu::Buffer,
    /// Per chunk, Σ (1 − W^n) over its centre faces in the last pass (for `--passes auto`).
    noise_sum: wgpu::Buffer,
    /// Patches (one per face).
    pub patches: usize,
    /// Nominal network FLOPs of one pass (spec §8).
    pub flops_per_pass: f64,
}

impl Prepared {
    /// Number of network chunks.
    pub fn chunks(&self) -> usize {
        self.chunks.len()
    }

    /// Rows of the largest chunk (the pooled buffers' row capacity).
    pub fn max_rows(&self) -> usize {
        self.net.max_rows
    }

    /// Patches of the largest chunk.
    pub fn max_patches(&self) -> usize {
        self.net.max_patches
    }

    /// Number of vertices the host buffer must hold.
    pub fn vertices(&self) -> usize {
        self.mesh.vertices
    }
}

/// The FCL denoiser on a wgpu device.
///
/// ```no_run
/// use fcl_gpu::{gpu::GpuDenoiser, net::{Config, Model}, net::DenoiseOptions, procedural};
/// # fn main() -> fcl_gpu::Result<()> {
/// let model = Model::init(Config::small(), 0)?; // or Model::load(path)
/// let mesh = procedural::cube(8);
///
/// // Simplest: a device of its own.
/// let mut den = GpuDenoiser::with_own_device(&model)?;
/// let clean = den.denoise(&mesh, &DenoiseOptions::default())?;
///
/// // In a renderer: the host's device, queue, encoder and vertex buffer (STORAGE usage).
/// # let (device, queue) = (den.device().clone(), den.queue().clone());
/// # let vertex_buffer = device.create_buffer(&wgpu::BufferDescriptor { label: None, size: 12 * mesh.num_vertices() as u64, usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::VERTEX | wgpu::BufferUsages::COPY_DST, mapped_at_creation: false });
/// let mut den = GpuDenoiser::new(&device, &queue, &model)?;
/// let prepared = den.prepare(&mesh)?;
/// let mut encoder = device.create_command_encoder(&Default::default());
/// den.encode(&mut encoder, &prepared, &vertex_buffer, fcl_gpu::gpu::VertexLayout::PACKED, &DenoiseOptions::default())?;
/// queue.submit([encoder.finish()]); // the host decides when
/// # Ok(()) }
/// ```
pub struct GpuDenoiser {
    device: wgpu::Device,
    queue: wgpu::Queue,
    kernels: Kernels,
    weights: GpuWeights,
    config: Config,
    own: Option<GpuContext>,
    max_chunk_patches: Option<usize>,
    timer: Option<Timer>,
    last_gpu_seconds: Option<f64>,
    last_pass_noise_deg: Vec<f64>,
}

/// Timestamp queries around the denoise pass (when the device offers them and profiling is on).
struct Timer {
    set: wgpu::QuerySet,
    resolve: wgpu::Buffer,
}

impl GpuDenoiser {
    /// A denoiser on the host's device and queue.
    pub fn new(device: &wgpu::Device, queue: &wgpu::Queue, model: &Model) -> Result<Self> {
        GpuWeights::check(&model.config)?;
        Ok(Self {
            device: device.clone(),
            queue: queue.clone(),
            kernels: Kernels::new(device),
            weights: GpuWeights::new(device, model)?,
            config: model.config.clone(),
            own: None,
            max_chunk_patches: None,
            timer: None,
            last_gpu_seconds: None,
            last_pass_noise_deg: Vec::new(),
        })
    }

    /// A denoiser on a device of its own (see [`GpuContext::new`] for how the adapter is chosen).
    pub fn with_own_device(model: &Model) -> Result<Self> {
        let ctx = GpuContext::new()?;
        let mut d = Self::new(&ctx.device, &ctx.queue, model)?;
        d.own = Some(ctx);
        Ok(d)
    }

    /// The device it runs on.
    pub fn device(&self) -> &wgpu::Device {
        &self.device
    }

    /// Its queue.
    pub fn queue(&self) -> &wgpu::Queue {
        &self.queue
    }

    /// The adapter, when the denoiser owns its device.
    pub fn adapter(&self) -> Option<String> {
        self.own.as_ref().map(|c| c.describe())
    }

    /// Whether the denoiser's own device is a CPU (software) adapter such as lavapipe.
    pub fn is_software(&self) -> bool {
        self.own
            .as_ref()
            .is_some_and(|c| c.info.device_type == wgpu::DeviceType::Cpu)
    }

    /// Turns GPU timing of [`Self::denoise_prepared`] on or off; returns whether the device
    /// supports it (TIMESTAMP_QUERY).
    pub fn set_profiling(&mut self, on: bool) -> bool {
        if !on
            || !self
                .device
                .features()
                .contains(wgpu::Features::TIMESTAMP_QUERY)
        {
            self.timer = None;
            return false;
        }
        let set = self.device.create_query_set(&wgpu::QuerySetDescriptor {
            label: Some("fcl timer"),
            ty: wgpu::QueryType::Timestamp,
            count: 2,
        });
        let resolve = self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("fcl timer"),
            size: 16,
            usage: wgpu::BufferUsages::QUERY_RESOLVE
                | wgpu::BufferUsages::COPY_SRC
                | wgpu::BufferUsages::STORAGE,
            mapped_at_creation: false,
        });
        self.timer = Some(Timer { set, resolve });
        true
    }

    /// GPU seconds of the last profiled [`Self::denoise_prepared`] (pass begin to end).
    pub fn last_gpu_seconds(&self) -> Option<f64> {
        self.last_gpu_seconds
    }

    /// The network's predicted mean noise angle (degrees) of each pass's input in the last
    /// [`Self::denoise_prepared`] with `auto_passes` (one per pass run; empty without it).
    pub fn last_pass_noise_deg(&self) -> &[f64] {
        &self.last_pass_noise_deg
    }

    /// Caps the patches per network chunk (the default follows the device's buffer limits).
    pub fn set_max_chunk_patches(&mut self, max: Option<usize>) {
        self.max_chunk_patches = max;
    }

    /// Rows a chunk may hold: the widest per-row buffer must fit one storage binding.
    fn row_budget(&self) -> usize {
        let lim = self.device.limits();
        let bind = lim.max_storage_buffer_binding_size.min(lim.max_buffer_size) as usize;
        (bind / (4 * network::widest_row(&self.config))).min(65535 * 32)
    }

    /// Uploads `mesh`'s connectivity and its patch layout (membership, order and adjacency
    /// from its current geometry), sized into chunks, plus all scratch buffers.
    pub fn prepare(&mut self, mesh: &Mesh) -> Result<Prepared> {
        let topo = Topology::new(mesh);
        let cfg = &self.config;
        let centroids = mesh.face_centroids();
        let budget = self.row_budget();
        if budget < cfg.n {
            return Err(Error::Gpu(format!(
                "the device's storage bindings are too small for one patch of {} rows",
                cfg.n
            )));
        }
        let max_patches = self.max_chunk_patches.unwrap_or(usize::MAX).max(1);
        let nf = mesh.num_faces();
        let mut chunks = Vec::new();
        let mut flops = 0.0;
        let (mut max_rows, mut max_pat) = (0, 0);
        // Lay out in blocks (parallel on the CPU), then cut blocks into chunks by rows and patches.
        let block = 8192;
        let mut pending: Option<patch::PatchBatch> = None;
        let flush = |b: &patch::PatchBatch,
                     chunks: &mut Vec<ChunkLayout>,
                     max_rows: &mut usize,
                     max_pat: &mut usize| {
            let c = ChunkLayout::new(&self.device, b);
            *max_rows = (*max_rows).max(c.rows);
            *max_pat = (*max_pat).max(c.patches);
            chunks.push(c);
        };
        for start in (0..nf).step_by(block) {
            let centers: Vec<u32> = (start as u32..(start + block).min(nf) as u32).collect();
            let lay = patch::layout(&topo, &centroids, &centers, cfg.r, cfg.n);
            flops += lay
                .valid
                .iter()
                .map(|&v| cfg.flops_per_patch(v as usize))
                .sum::<f64>();
            let (mut lo, mut rows) = (0, 0);
            for p in 0..lay.len() {
                let v = lay.valid[p] as usize;
                let have = pending
                    .as_ref()
                    .map_or((0, 0), |b| (b.total_valid(), b.len()));
                if have.0 + rows + v > budget || have.1 + (p - lo) + 1 > max_patches {
                    let part = lay.slice(lo, p);
                    let full = merge(pending.take(), part);
                    if !full.is_empty() {
                        flush(&full, &mut chunks, &mut max_rows, &mut max_pat);
                    }
                    lo = p;
                    rows = 0;
                }
                rows += v;
            }
            pending = Some(merge(pending.take(), lay.slice(lo, lay.len())));
        }
        if let Some(b) = pending.filter(|b| !b.is_empty()) {
            flush(&b, &mut chunks, &mut max_rows, &mut max_pat);
        }
        let mb = MeshBuffers::new(&self.device, mesh, &topo);
        Ok(Prepared {
            geo: GeometryScratch::new(&self.device, mesh.num_vertices(), nf),
            net: NetScratch::new(&self.device, cfg, max_rows.max(1), max_pat.max(1)),
            pos: super::scratch(&self.device, "pos", 3 * mesh.num_vertices()),
            noise_sum: super::scratch(&self.device, "noise_sum", chunks.len().max(1)),
            mesh: mb,
            chunks,
            patches: nf,
            flops_per_pass: flops,
        })
    }

    /// Records the whole pipeline into `encoder`: P passes of mean filter, patches, network,
    /// filtering and K vertex iterations, moving the positions of `positions` (laid out as
    /// `layout`) in place. `positions` needs `STORAGE` usage. Nothing is submitted.
    pub fn encode(
        &mut self,
        encoder: &mut wgpu::CommandEncoder,
        prepared: &Prepared,
        positions: &wgpu::Buffer,
        layout: VertexLayout,
        opts: &DenoiseOptions,
    ) -> Result<()> {
        if opts.relax > 0 {
            return Err(Error::Invalid(
                "tangential relaxation (DenoiseOptions::relax) runs on the CPU backend only".into(),
            ));
        }
        if !layout.offset.is_multiple_of(4)
            || !layout.stride.is_multiple_of(4)
            || layout.stride < 12
        {
            return Err(Error::Invalid(format!(
                "vertex layout {layout:?}: offset and stride must be multiples of 4, stride ≥ 12"
            )));
        }
        let v = prepared.mesh.vertices;
        let need = layout.offset + layout.stride * (v.max(1) as u64 - 1) + 12;
        if positions.size() < need {
            return Err(Error::Invalid(format!(
                "the vertex buffer holds {} bytes, {need} needed for {v} vertices",
                positions.size()
            )));
        }
        if !positions.usage().contains(wgpu::BufferUsages::STORAGE) {
            return Err(Error::Invalid(
                "the vertex buffer needs wgpu::BufferUsages::STORAGE".into(),
            ));
        }
        let (k, d, cfg) = (&self.kernels, &self.device, &self.config);
        let (m, g, s) = (&prepared.mesh, &prepared.geo, &prepared.net);
        let io = params4(
            v as u32,
            (layout.offset / 4) as u32,
            (layout.stride / 4) as u32,
            0,
        );
        let timestamp_writes = self
            .timer
            .as_ref()
            .map(|t| wgpu::ComputePassTimestampWrites {
                query_set: &t.set,
                beginning_of_pass_write_index: Some(0),
                end_of_pass_write_index: Some(1),
            });
        let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
            label: Some("fcl denoise"),
            timestamp_writes,
        });
        k.dispatch_1d(
            d,
            &mut pass,
            "positions_load",
            &io,
            &[positions, &prepared.pos],
            v,
        );
        let mut bufs = [&prepared.pos, &g.pos_b];
        for _ in 0..opts.passes {
            geometry::face_geometry(k, d, &mut pass, m, bufs[0], &g.normal, &g.centroid);
            geometry::mean_filter_angle(k, d, &mut pass, m, bufs[0], g, cfg.mean_iters);
            let f = FaceInputs {
                pos: bufs[0],
                tri: &m.tri,
                normal: &g.normal,
                centroid: &g.centroid,
                angle: &g.angle,
            };
            for (ci, c) in prepared.chunks.iter().enumerate() {
                network::encode_features(k, d, &mut pass, c, &f, s);
                network::encode_network(
                    k,
                    d,
                    &mut pass,
                    cfg,
                    &self.weights,
                    c,
                    s,
                    &g.normal,
                    &g.filtered,
                );
                k.dispatch(
                    d,
                    &mut pass,
                    "centre_noise",
                    &params4(c.patches as u32, ci as u32, 0, 0),
                    &[&s.wn, &c.row_off, &prepared.noise_sum],
                    (1, 1, 1),
                );
            }
            let end = geometry::update_vertices(
                k,
                d,
                &mut pass,
                m,
                bufs,
                &g.filtered,
                &g.normal_m,
                &g.centroid,
                opts.vertex_iters,
            );
            if end == 1 {
                bufs.swap(0, 1);
            }
        }
        k.dispatch_1d(
            d,
            &mut pass,
            "positions_store",
            &io,
            &[positions, bufs[0]],
            v,
        );
        drop(pass);
        if let Some(t) = &self.timer {
            encoder.resolve_query_set(&t.set, 0..2, &t.resolve, 0);
        }
        Ok(())
    }

    /// Denoises `mesh` and returns the result (submits and waits: the convenience path).
    pub fn denoise(&mut self, mesh: &Mesh, opts: &DenoiseOptions) -> Result<Mesh> {
        let prepared = self.prepare(mesh)?;
        self.denoise_prepared(mesh, &prepared, opts)
    }

    /// [`Self::denoise`] with a layout from [`Self::prepare`].
    pub fn denoise_prepared(
        &mut self,
        mesh: &Mesh,
        prepared: &Prepared,
        opts: &DenoiseOptions,
    ) -> Result<Mesh> {
        let host = storage(&self.device, "positions", &mesh.positions);
        // Auto: one pass per submit, with the network's noise estimate read back between
        // them (one float per chunk); the same rule as the CPU's decides.
        let (rounds, per_round) = if opts.auto_passes {
            (opts.passes, 1)
        } else {
            (1, opts.passes)
        };
        let round_opts = DenoiseOptions {
            passes: per_round,
            ..opts.clone()
        };
        let mut gpu_seconds = 0.0;
        self.last_pass_noise_deg.clear();
        for round in 0..rounds {
            let mut enc = self.device.create_command_encoder(&Default::default());
            self.encode(&mut enc, prepared, &host, VertexLayout::PACKED, &round_opts)?;
            self.queue.submit([enc.finish()]);
            if let Some(t) = &self.timer {
                let ts: Vec<u64> = read_back::<u32>(&self.device, &self.queue, &t.resolve, 4)?
                    .chunks_exact(2)
                    .map(|c| c[0] as u64 | ((c[1] as u64) << 32))
                    .collect();
                let period = self.queue.get_timestamp_period() as f64;
                gpu_seconds += ts[1].saturating_sub(ts[0]) as f64 * period * 1e-9;
            }
            if opts.auto_passes {
                // Only auto needs the estimate: a fixed count costs no extra round trip.
                let sums: Vec<f32> = read_back(
                    &self.device,
                    &self.queue,
                    &prepared.noise_sum,
                    prepared.chunks.len(),
                )?;
                self.check_errors()?;
                let sum: f64 = sums.iter().map(|&x| x as f64).sum();
                let noise = crate::net::predicted_noise_deg(sum, prepared.patches);
                self.last_pass_noise_deg.push(noise);
                if !crate::net::auto_continue(round + 1, opts.passes, noise) {
                    break;
                }
            }
        }
        if self.timer.is_some() {
            self.last_gpu_seconds = Some(gpu_seconds);
        }
        let flat: Vec<f32> = read_back(&self.device, &self.queue, &host, 3 * mesh.num_vertices())?;
        self.check_errors()?;
        let positions = flat
            .chunks_exact(3)
            .map(|c| Vec3::new(c[0], c[1], c[2]))
            .collect();
        Ok(Mesh {
            positions,
            faces: mesh.faces.clone(),
        })
    }

    /// An error the device reported (only when it is our own device).
    pub fn check_errors(&self) -> Result<()> {
        match self.own.as_ref().and_then(|c| c.take_error()) {
            Some(e) => Err(Error::Gpu(e)),
            None => Ok(()),
        }
    }

    /// Runs only the network (and the filter step) on a batch whose features were made on the
    /// CPU: the same inputs `cpu::forward` gets, so the two can be compared number by number.
    /// `normals` are the world-frame face normals the filter step sums.
    pub fn forward_batch(
        &mut self,
        batch: &patch::PatchBatch,
        normals: &[Vec3],
    ) -> Result<(crate::cpu::Outputs, Vec<Vec3>)> {
        let (d, q) = (&self.device, &self.queue);
        let chunk = ChunkLayout::new(d, batch);
        let net = NetScratch::new(d, &self.config, chunk.rows.max(1), chunk.patches.max(1));
        network::upload_features(q, batch, &net);
        let normal = storage(d, "normal", normals);
        let filtered = super::scratch(d, "filtered", 3 * normals.len());
        let mut enc = d.create_command_encoder(&Default::default());
        {
            let mut pass = enc.begin_compute_pass(&Default::default());
            network::encode_network(
                &self.kernels,
                d,
                &mut pass,
                &self.config,
                &self.weights,
                &chunk,
                &net,
                &normal,
                &filtered,
            );
        }
        q.submit([enc.finish()]);
        let n = self.config.n;
        let b = batch.len();
        let wanted = [
            (&net.wn, chunk.rows),
            (&net.wg, b * n),
            (&net.coeff, b * n),
            (&net.logits, b * crate::net::CATEGORIES),
            (&filtered, 3 * normals.len()),
        ];
        let [wn_rows, wg, coeff, logits, f]: [Vec<f32>; 5] = read_back_many(d, q, &wanted)?
            .try_into()
            .expect("five buffers read");
        self.check_errors()?;
        let mut wn = vec![0.0; b * n];
        let mut r = 0;
        for p in 0..b {
            for j in 0..batch.valid[p] as usize {
                wn[p * n + j] = wn_rows[r];
                r += 1;
            }
        }
        let filtered = batch
            .centers
            .iter()
            .map(|&c| Vec3::from_slice(&f[3 * c as usize..3 * c as usize + 3]))
            .collect();
        Ok((
            crate::cpu::Outputs {
                wn,
                wg,
                coeff,
                logits,
            },
            filtered,
        ))
    }

    /// Runs the per-pass geometry stages on `mesh` and the patch features of `batch` (its
    /// layout), returning (face normals, a^M, features as `[rows, 8]`), for comparison with
    /// the CPU (`Mesh::face_normals`, `features::*`, `patch::fill_features`).
    pub fn features_probe(
        &mut self,
        mesh: &Mesh,
        batch: &patch::PatchBatch,
    ) -> Result<(Vec<f32>, Vec<f32>, Vec<f32>)> {
        let (d, q, k) = (&self.device, &self.queue, &self.kernels);
        let topo = Topology::new(mesh);
        let m = MeshBuffers::new(d, mesh, &topo);
        let g = GeometryScratch::new(d, mesh.num_vertices(), mesh.num_faces());
        let pos = storage(d, "pos", &mesh.positions);
        let chunk = ChunkLayout::new(d, batch);
        let net = NetScratch::new(d, &self.config, chunk.rows.max(1), chunk.patches.max(1));
        let mut enc = d.create_command_encoder(&Default::default());
        {
            let mut pass = enc.begin_compute_pass(&Default::default());
            geometry::face_geometry(k, d, &mut pass, &m, &pos, &g.normal, &g.centroid);
            geometry::mean_filter_angle(k, d, &mut pass, &m, &pos, &g, self.config.mean_iters);
            let f = FaceInputs {
                pos: &pos,
                tri: &m.tri,
                normal: &g.normal,
                centroid: &g.centroid,
                angle: &g.angle,
            };
            network::encode_features(k, d, &mut pass, &chunk, &f, &net);
        }
        q.submit([enc.finish()]);
        let wanted = [
            (&g.normal, 3 * mesh.num_faces()),
            (&g.angle, mesh.num_faces()),
            (&net.x8, 8 * chunk.rows),
        ];
        let [normals, angle, x8]: [Vec<f32>; 3] = read_back_many(d, q, &wanted)?
            .try_into()
            .expect("three buffers read");
        self.check_errors()?;
        Ok((normals, angle, x8))
    }

    /// The model config.
    pub fn config(&self) -> &Config {
        &self.config
    }
}

fn merge(a: Option<patch::PatchBatch>, b: patch::PatchBatch) -> patch::PatchBatch {
    match a {
        None => b,
        Some(mut a) => {
            a.centers.extend(b.centers);
            a.valid.extend(b.valid);
            a.faces.extend(b.faces);
            a.adj.extend(b.adj);
            a
        }
    }
}
