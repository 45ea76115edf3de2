//! [`GpuDenoiser`]: the whole FCL denoise pipeline as WGSL kernels, embeddable the way
//! glyphon or egui-wgpu are: built on the host's device and queue, recording into the host's
//! command encoder, no hidden submit.

use super::geometry::HostParams;
use super::geometry::{self, GeometryScratch, MeshBuffers};
use super::kernels::{params4, Kernel, Kernels, Program};
use super::layout::ChunkLayout;
use super::network::{self, FaceInputs, NetScratch};
pub use super::vertex_layout::VertexLayout;
use super::weights::GpuWeights;
use super::GpuContext;
use crate::net::{
    Architecture, Config, DenoiseOptions, Model, PassSignals, SliverGuard, TangentialDecision,
};
use crate::{Error, Mesh, Result, Topology};
use std::sync::Arc;

/// A mesh's topology, patch layout, scratch buffers and recorded dispatches on the GPU, made
/// once by [`GpuDenoiser::prepare`] for one vertex buffer and replayed by every
/// [`GpuDenoiser::encode`].
pub struct Prepared {
    pub(super) mesh: MeshBuffers,
    pub(super) chunks: Vec<ChunkLayout>,
    pub(super) geo: GeometryScratch,
    pub(super) net: NetScratch,
    pub(super) pos: wgpu::Buffer,
    /// Per chunk, Σ (1 − W^n) over its centre faces in the last pass (for `--passes auto`).
    pub(super) noise_sum: wgpu::Buffer,
    /// Coplanar and all edge-adjacent pairs of the last pass's filtered normals (the same).
    pub(super) flat_pairs: wgpu::Buffer,
    /// Σ of the last pass's normal shift, radians (one f32).
    pub(super) normal_shift: wgpu::Buffer,
    pub(super) target: wgpu::Buffer,
    pub(super) layout: VertexLayout,
    /// Vertices in the host buffer (more than the mesh's where copies are split at seams).
    pub(super) host_vertices: usize,
    /// Host copy of each welded vertex (gather), welded vertex of each host copy (scatter).
    pub(super) first_copy: wgpu::Buffer,
    pub(super) host_map: wgpu::Buffer,
    pub(super) programs: Programs,
    /// The mesh's topology on the host: built by the first `--relax auto` run (its tangential
    /// ratio) and kept, so later runs on the same layout do not rebuild it.
    pub(super) host_topology: std::sync::OnceLock<Topology>,
    /// Patches (one per face).
    pub patches: usize,
    /// Nominal network FLOPs of one pass (spec §8).
    pub flops_per_pass: f64,
}

/// The recorded pipeline. Positions ping-pong between two buffers (`side` 0: `pos`, 1:
/// `geo.pos_b`); every part that reads positions is recorded for both sides.
#[derive(Default)]
pub(super) struct Programs {
    /// Host vertex buffer → side 0.
    pub(super) load: Program,
    /// The last pass's flat pairs and normal shift (what `--passes auto` reads back).
    signals: Program,
    /// Features, network and filtering of every chunk, reading each side.
    network: [Program; 2],
    /// One vertex-update step from each side to the other (the spec's, tangential share 0).
    vertex_step: [Program; 2],
    /// The same with [`HEAVY_NOISE_TANGENTIAL`](crate::net::HEAVY_NOISE_TANGENTIAL).
    vertex_step_tangential: [Program; 2],
    /// One tangential relaxation step from each side to the other.
    relax_step: [Program; 2],
    /// Each side → host vertex buffer.
    store: [Program; 2],
}

impl Programs {
    /// The vertex steps recorded for tangential share `share`: 0 (the spec's) and
    /// [`HEAVY_NOISE_TANGENTIAL`](crate::net::HEAVY_NOISE_TANGENTIAL); `None` for any other,
    /// which a run records for itself.
    pub(super) fn vertex_steps(&self, share: f32) -> Option<&[Program; 2]> {
        if share == 0.0 {
            Some(&self.vertex_step)
        } else if share == crate::net::HEAVY_NOISE_TANGENTIAL {
            Some(&self.vertex_step_tangential)
        } else {
            None
        }
    }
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

    /// Dispatches recorded for one pass with `vertex_iters` vertex steps.
    pub fn dispatches_per_pass(&self, vertex_iters: usize) -> usize {
        self.programs.network[0].len() + vertex_iters * self.programs.vertex_step[0].len()
    }
}

/// The FCL denoiser on a wgpu device.
///
/// ```no_run
/// use fcl_gpu::{gpu::{GpuDenoiser, VertexLayout}, net::{Config, DenoiseOptions, Model}, procedural};
/// # fn main() -> fcl_gpu::Result<()> {
/// let model = Model::init(Config::small(), 0)?; // or Model::load(path), Model::builtin()
/// let mesh = procedural::cube(8);
///
/// // Simplest: a device of its own.
/// let mut den = GpuDenoiser::with_own_device(&model)?;
/// let clean = den.denoise(&mesh, &DenoiseOptions::plain())?;
///
/// // In a renderer: the host's device, queue, encoder and vertex buffer (STORAGE usage).
/// # let (device, queue) = (den.device().clone(), den.queue().clone());
/// # let vertex_buffer = device.create_buffer(&wgpu::BufferDescriptor { label: None, size: 12 * mesh.num_vertices() as u64, usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::VERTEX | wgpu::BufferUsages::COPY_DST, mapped_at_creation: false });
/// let den = GpuDenoiser::new(&device, &queue, &model)?;
/// let prepared = den.prepare(&mesh, &vertex_buffer, VertexLayout::PACKED)?; // once
/// let mut encoder = device.create_command_encoder(&Default::default());
/// den.encode(&mut encoder, &prepared, &DenoiseOptions::plain())?; // records only
/// queue.submit([encoder.finish()]); // the host decides when
/// # Ok(()) }
/// ```
pub struct GpuDenoiser {
    pub(super) device: wgpu::Device,
    pub(super) queue: wgpu::Queue,
    pub(super) kernels: Arc<Kernels>,
    pub(super) weights: GpuWeights,
    pub(super) config: Config,
    pub(super) arch: Architecture,
    pub(super) own: Option<GpuContext>,
    pub(super) max_chunk_patches: Option<usize>,
    pub(super) timer: Option<Timer>,
    pub(super) last_gpu_seconds: Option<f64>,
    pub(super) last_pass_signals: Vec<PassSignals>,
    pub(super) last_tangential: Option<TangentialDecision>,
    pub(super) last_slivers: Option<SliverGuard>,
}

/// Timestamp queries around the denoise pass (when the device offers them and profiling is on).
pub(super) struct Timer {
    pub(super) set: wgpu::QuerySet,
    pub(super) resolve: wgpu::Buffer,
}

impl GpuDenoiser {
    /// A denoiser on the host's device and queue (compiles the kernels, storing activations
    /// and weights as f16 on GPUs whose device has `SHADER_F16`: [`Kernels::for_inference`];
    /// see [`Self::with_kernels`] to share one compilation).
    pub fn new(device: &wgpu::Device, queue: &wgpu::Queue, model: &Model) -> Result<Self> {
        Self::with_kernels(
            device,
            queue,
            Arc::new(Kernels::for_inference(device)),
            model,
        )
    }

    /// A denoiser using kernels already compiled for `device` (shared with other denoisers).
    pub fn with_kernels(
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        kernels: Arc<Kernels>,
        model: &Model,
    ) -> Result<Self> {
        GpuWeights::check(&model.config)?;
        let precision = kernels.precision;
        Ok(Self {
            device: device.clone(),
            queue: queue.clone(),
            kernels,
            weights: GpuWeights::new(device, model, precision)?,
            config: model.config.clone(),
            arch: model.config.arch(),
            own: None,
            max_chunk_patches: None,
            timer: None,
            last_gpu_seconds: None,
            last_pass_signals: Vec::new(),
            last_tangential: None,
            last_slivers: None,
        })
    }

    /// Another denoiser, for `model`, on this one's device, sharing its compiled kernels
    /// (the command line and the Python package keep one for the built-in model for long
    /// thin triangles beside the default one).
    pub fn sibling(&self, model: &Model) -> Result<Self> {
        Self::with_kernels(&self.device, &self.queue, self.kernels.clone(), model)
    }

    /// The compiled kernels, to share with another denoiser on the same device.
    pub fn kernels(&self) -> &Arc<Kernels> {
        &self.kernels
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

    /// Whether the device (its own or the host's) is a CPU (software) adapter such as
    /// lavapipe, where one `encode` of a large mesh keeps the queue busy for minutes and the
    /// CPU backend is faster.
    pub fn is_software(&self) -> bool {
        self.device.adapter_info().device_type == wgpu::DeviceType::Cpu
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

    /// What each pass measured in the last [`Self::denoise_prepared`] with `auto_passes`
    /// (one per pass run; empty without it).
    pub fn last_pass_signals(&self) -> &[PassSignals] {
        &self.last_pass_signals
    }

    /// Caps the patches per network chunk (the default follows the device's buffer limits).
    pub fn set_max_chunk_patches(&mut self, max: Option<usize>) {
        self.max_chunk_patches = max;
    }

    /// The network part of a pass from positions `pos`: face normals and centroids, a^M,
    /// then features, network and filtering of every chunk of `chunks` (filtered normals of
    /// their centre faces into the geometry scratch), each chunk's Σ (1 − W^n) into its slot
    /// of `noise_sum`.
    pub(super) fn record_network(
        &self,
        p: &Prepared,
        pos: &wgpu::Buffer,
        chunks: &[ChunkLayout],
        noise_sum: &wgpu::Buffer,
    ) -> Program {
        let (k, d, cfg) = (&*self.kernels, &self.device, &self.config);
        let (m, g, s) = (&p.mesh, &p.geo, &p.net);
        let mut net = Program::new();
        geometry::face_geometry(k, d, &mut net, m, pos, &g.normal, &g.centroid);
        geometry::mean_filter_angle(k, d, &mut net, m, pos, g, cfg.mean_iters);
        let f = FaceInputs {
            pos,
            tri: &m.tri,
            normal: &g.normal,
            centroid: &g.centroid,
            angle: &g.angle,
        };
        for (ci, c) in chunks.iter().enumerate() {
            network::encode_features(k, d, &mut net, c, &f, s);
            let (w, a) = (&self.weights, &self.arch);
            network::encode_network(k, d, &mut net, a, w, c, s, &g.normal, &g.filtered);
            k.dispatch(
                d,
                &mut net,
                Kernel::CentreNoise,
                &params4(c.patches as u32, ci as u32, 0, 0),
                &[&s.wn, &c.row_off, noise_sum],
                (1, 1, 1),
            );
        }
        net
    }

    /// Records one vertex-update step of `p` from `src` to `dst` (face geometry, then the
    /// step) with tangential share `tangential`.
    pub(super) fn record_vertex_step(
        &self,
        p: &Prepared,
        src: &wgpu::Buffer,
        dst: &wgpu::Buffer,
        tangential: f32,
    ) -> Program {
        let (k, d) = (&*self.kernels, &self.device);
        let (m, g) = (&p.mesh, &p.geo);
        let mut step = Program::new();
        geometry::face_geometry(k, d, &mut step, m, src, &g.normal_m, &g.centroid);
        geometry::vertex_step(
            k,
            d,
            &mut step,
            m,
            src,
            &g.filtered,
            &g.centroid,
            dst,
            tangential,
        );
        step
    }

    /// Both sides' vertex steps of `p` with tangential share `tangential`, recorded now (for
    /// shares other than the two `prepare` records).
    pub(super) fn record_vertex_steps(&self, p: &Prepared, tangential: f32) -> [Program; 2] {
        let side = [&p.pos, &p.geo.pos_b];
        [0, 1].map(|i| self.record_vertex_step(p, side[i], side[1 - i], tangential))
    }

    /// Records the whole pipeline of `p` once.
    pub(super) fn record(&self, p: &Prepared) -> Programs {
        let (k, d) = (&*self.kernels, &self.device);
        let (m, g) = (&p.mesh, &p.geo);
        let v = m.vertices;
        let host = |count: usize| HostParams {
            count: count as u32,
            offset: (p.layout.offset / 4) as u32,
            stride: (p.layout.stride / 4) as u32,
            normal_offset: (p.layout.normal_offset.unwrap_or(0) / 4) as u32,
            has_normals: p.layout.normal_offset.is_some() as u32,
            pad: [0; 3],
        };
        let side = [&p.pos, &g.pos_b];
        let mut load = Program::new();
        k.dispatch_1d(
            d,
            &mut load,
            Kernel::HostGather,
            bytemuck::bytes_of(&host(v)),
            &[&p.target, side[0], &p.first_copy],
            v,
        );
        let per_side = |i: usize| {
            let net = self.record_network(p, side[i], &p.chunks, &p.noise_sum);
            let [step, tangential] = [0.0, crate::net::HEAVY_NOISE_TANGENTIAL]
                .map(|t| self.record_vertex_step(p, side[i], side[1 - i], t));
            let mut relax = Program::new();
            geometry::relax_step(k, d, &mut relax, m, side[i], side[1 - i]);
            let mut store = Program::new();
            k.dispatch_1d(
                d,
                &mut store,
                Kernel::HostScatter,
                bytemuck::bytes_of(&host(p.host_vertices)),
                &[&p.target, side[i], &p.host_map, &m.tri, &m.vf_off, &m.vf],
                p.host_vertices,
            );
            (net, [step, tangential], relax, store)
        };
        // `--passes auto`'s flatness and shift of the pass just run, for `denoise` only: they
        // read the filtered normals and the pass input's normals (g.normal), which the vertex
        // update, relaxation and store leave alone.
        let mut signals = Program::new();
        k.dispatch(
            d,
            &mut signals,
            Kernel::FlatPairs,
            &params4(m.faces as u32, 0, 0, 0),
            &[&g.filtered, &m.fe_off, &m.fe, &p.flat_pairs],
            (1, 1, 1),
        );
        k.dispatch(
            d,
            &mut signals,
            Kernel::NormalShift,
            &params4(m.faces as u32, 0, 0, 0),
            &[&g.filtered, &g.normal, &p.normal_shift],
            (1, 1, 1),
        );
        let (n0, [v0, t0], r0, s0) = per_side(0);
        let (n1, [v1, t1], r1, s1) = per_side(1);
        Programs {
            load,
            signals,
            network: [n0, n1],
            vertex_step: [v0, v1],
            vertex_step_tangential: [t0, t1],
            relax_step: [r0, r1],
            store: [s0, s1],
        }
    }

    /// Records the whole pipeline into `encoder`: P passes of mean filter, patches, network,
    /// filtering and K vertex iterations, moving the positions of the vertex buffer given to
    /// [`Self::prepare`] in place. Only sets pipelines and bind groups made by `prepare` and
    /// dispatches: nothing is allocated and nothing is submitted. Counts are explicit here:
    /// `opts.passes` passes and `opts.relax` relaxation rounds per pass. The `auto` rules
    /// ([`DenoiseOptions::default`], what the command line does) decide from numbers read
    /// back after each pass, which a recording that is submitted later cannot do, so
    /// `encode` refuses them: give fixed counts ([`DenoiseOptions::plain`]), or call
    /// [`Self::denoise`], which submits and decides. The vertex update's tangential share
    /// ([`DenoiseOptions::tangential`]) must be 0 (the spec's) or
    /// [`HEAVY_NOISE_TANGENTIAL`](crate::net::HEAVY_NOISE_TANGENTIAL) (`--tangential 0.1`):
    /// `prepare` records those two; `denoise` takes any share.
    pub fn encode(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        prepared: &Prepared,
        opts: &DenoiseOptions,
    ) -> Result<()> {
        opts.validate()?;
        if opts.auto_passes || opts.auto_relax {
            return Err(Error::Unsupported(
                "encode records fixed counts (auto passes and auto relaxation read the GPU back between passes): use DenoiseOptions::plain() or fixed counts, or denoise".into(),
            ));
        }
        if opts.presmooth > 0 {
            return Err(Error::Unsupported(
                "pre-smoothing (DenoiseOptions::presmooth) runs on the host in denoise; encode records passes only".into(),
            ));
        }
        let share = opts.tangential;
        let Some(steps) = prepared.programs.vertex_steps(share) else {
            return Err(Error::Unsupported(format!(
                "encode records the vertex update with tangential share 0 or {} (prepared once); {share} needs denoise, which records it per run",
                crate::net::HEAVY_NOISE_TANGENTIAL,
            )));
        };
        self.encode_with(encoder, prepared, opts, steps);
        Ok(())
    }

    /// [`Self::encode`] once the options are checked, with the vertex steps to run.
    pub(super) fn encode_with(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        prepared: &Prepared,
        opts: &DenoiseOptions,
        steps: &[Program; 2],
    ) {
        let (k, pr) = (&*self.kernels, &prepared.programs);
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
        k.run(&mut pass, &pr.load);
        let mut side = 0;
        for _ in 0..opts.passes {
            k.run(&mut pass, &pr.network[side]);
            // The vertex update, then `relax` rounds of one relaxation step and the update
            // again (as on the CPU).
            for round in 0..=opts.relax {
                if round > 0 {
                    k.run(&mut pass, &pr.relax_step[side]);
                    side = 1 - side;
                }
                for _ in 0..opts.vertex_iters {
                    k.run(&mut pass, &steps[side]);
                    side = 1 - side;
                }
            }
        }
        k.run(&mut pass, &pr.store[side]);
        drop(pass);
        if let Some(t) = &self.timer {
            encoder.resolve_query_set(&t.set, 0..2, &t.resolve, 0);
        }
    }

    /// Denoises `mesh` and returns the result (submits and waits: the convenience path).
    /// With [`DenoiseOptions::default`] it does what `fcl-gpu denoise` does.
    pub fn denoise(&mut self, mesh: &Mesh, opts: &DenoiseOptions) -> Result<Mesh> {
        let prepared = self.prepare_owned(mesh)?;
        self.denoise_prepared(mesh, &prepared, opts)
    }

    /// Records the flat-pair count and normal shift of the last pass [`Self::encode`]
    /// recorded into `encoder` (`denoise`'s read-back between passes; hosts never need it).
    pub(super) fn encode_signals(&self, encoder: &mut wgpu::CommandEncoder, prepared: &Prepared) {
        let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
            label: Some("fcl pass signals"),
            timestamp_writes: None,
        });
        self.kernels.run(&mut pass, &prepared.programs.signals);
    }

    /// An error the device reported (only when it is our own device).
    pub fn check_errors(&self) -> Result<()> {
        match self.own.as_ref().and_then(|c| c.take_error()) {
            Some(e) => Err(Error::Gpu(e)),
            None => Ok(()),
        }
    }

    /// With [`DenoiseOptions::auto_relax`], what the last [`Self::denoise`]'s rule measured
    /// and decided.
    pub fn last_tangential(&self) -> Option<TangentialDecision> {
        self.last_tangential
    }

    /// With either auto rule, what the last [`Self::denoise`]'s sliver guard measured and
    /// whether it made the run one plain pass.
    pub fn last_slivers(&self) -> Option<SliverGuard> {
        self.last_slivers
    }

    /// The model config.
    pub fn config(&self) -> &Config {
        &self.config
    }
}
