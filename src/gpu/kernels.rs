//! The typed kernel registry: every compute kernel declared once ([`Kernel::decl`]) with its
//! WGSL file, entry point, parameter block size and the access of each storage binding; the
//! shared constants generated into the WGSL prelude from Rust; pipelines with explicit
//! bind-group layouts compiled once per device ([`Kernels`], shareable between denoisers);
//! and [`Program`], a recorded list of dispatches whose bind groups and parameter blocks are
//! made once and replayed by [`Kernels::run`] with nothing allocated.

use super::program::Dispatch;
pub use super::program::Program;
pub use super::sources::{module, source, Source, COMMON, SOURCES};
pub use super::variant::Variant;
use crate::net::{Act, Precision, CATEGORIES};
use wgpu::util::DeviceExt;

/// Threads per workgroup of the 1-D kernels (`WG` in the prelude).
pub const WG: u32 = 64;

/// In-patch adjacency packs four slots in bytes; this byte means "no neighbour".
pub const NO_SLOT: u32 = 255;

/// `gemm.wgsl`'s workgroup is GEMM_WG × GEMM_WG threads, each computing
/// [`GEMM_THREAD_ROWS`] rows × [`GEMM_THREAD_OUTS`] outputs (its register blocking).
pub const GEMM_WG: u32 = 8;
/// Rows per GEMM thread.
pub const GEMM_THREAD_ROWS: u32 = 8;
/// Outputs per GEMM thread (one vec4).
pub const GEMM_THREAD_OUTS: u32 = 4;

/// `gemm_tiled.wgsl` computes a GEMM_TILE × GEMM_TILE block of outputs per workgroup…
pub const GEMM_TILE: u32 = 64;
/// …with GEMM_TILE_WG × GEMM_TILE_WG threads (4 × 4 outputs each)…
pub const GEMM_TILE_WG: u32 = 16;
/// …staging GEMM_TILE_K columns of x and W at a time in workgroup memory.
pub const GEMM_TILE_K: u32 = 16;

/// Floats per patch after the N W^g gradients in `loss_grads.wgsl`'s output: three losses,
/// then the [`CATEGORIES`] logit gradients.
pub const LOSS_EXTRA: usize = 3 + CATEGORIES;

/// The WGSL constants generated from the Rust ones: the single source of every number both
/// sides must agree on; and `act`, the storage type of the network's activations and weights
/// (f32, or f16 in the half-precision kernel set, which also enables the f16 extension).
pub fn prelude(precision: Precision) -> String {
    let act = match precision {
        Precision::F32 => "alias act = f32;\n",
        Precision::F16 => "enable f16;\nalias act = f16;\n",
    };
    format!(
        "// Generated from Rust (gpu::kernels::prelude).\n{act}\
         const EMPTY: u32 = {:#x}u;\n\
         const WG: u32 = {WG}u;\n\
         const NO_SLOT: u32 = {NO_SLOT}u;\n\
         const ACT_LINEAR: u32 = {}u;\n\
         const ACT_LRELU: u32 = {}u;\n\
         const ACT_SIGMOID: u32 = {}u;\n\
         const CATEGORIES: u32 = {CATEGORIES}u;\n\
         const LOSS_EXTRA: u32 = {LOSS_EXTRA}u;\n\
         const GEMM_WG: u32 = {GEMM_WG}u;\n\
         const GEMM_THREAD_ROWS: u32 = {GEMM_THREAD_ROWS}u;\n\
         const GEMM_TILE: u32 = {GEMM_TILE}u;\n\
         const GEMM_TILE_WG: u32 = {GEMM_TILE_WG}u;\n\
         const GEMM_TILE_K: u32 = {GEMM_TILE_K}u;\n\
         const FLAT_PAIR_COS: f32 = {:?}f;\n\
         const RELAX_ALPHA: f32 = {:?}f;\n\
         const CREASE_SIN: f32 = {:?}f;\n",
        crate::patch::EMPTY,
        Act::Linear.code(),
        Act::LRelu.code(),
        Act::Sigmoid.code(),
        crate::net::flat_pair_cos(),
        crate::filter::RELAX_ALPHA,
        crate::filter::CREASE_SIN,
    )
}

/// How a kernel uses one storage binding.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Access {
    /// `var<storage, read>`.
    Read,
    /// `var<storage, read_write>`.
    ReadWrite,
}

/// One kernel's declaration: binding 0 is its uniform parameter block of `params` bytes,
/// bindings 1.. are storage buffers with the listed access.
#[derive(Clone, Copy, Debug)]
pub struct KernelDecl {
    /// WGSL file (a name in [`SOURCES`]).
    pub file: &'static str,
    /// Entry point.
    pub entry: &'static str,
    /// Size of the parameter block (the `#[repr(C)]` struct the caller fills).
    pub params: usize,
    /// Access of bindings 1, 2, ...
    pub storage: &'static [Access],
}

/// Four u32s (or f32s): the parameter block of the simple kernels.
#[repr(C)]
#[derive(Clone, Copy, Debug, bytemuck::Pod, bytemuck::Zeroable)]
pub struct Params4(pub [u32; 4]);

/// Four u32 parameters as bytes.
pub fn params4(a: u32, b: u32, c: u32, d: u32) -> [u8; 16] {
    bytemuck::cast(Params4([a, b, c, d]))
}

macro_rules! kernels {
    ($($(#[$doc:meta])* $name:ident = $file:literal : $entry:literal, $params:ty, [$($acc:ident),*];)*) => {
        /// Every compute kernel.
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
        pub enum Kernel {
            $($(#[$doc])* $name,)*
        }

        impl Kernel {
            /// All kernels, in declaration order.
            pub const ALL: &'static [Kernel] = &[$(Kernel::$name,)*];

            /// The kernel's declaration.
            pub fn decl(self) -> KernelDecl {
                match self {
                    $(Kernel::$name => KernelDecl {
                        file: $file,
                        entry: $entry,
                        params: std::mem::size_of::<$params>(),
                        storage: &[$(Access::$acc),*],
                    },)*
                }
            }
        }
    };
}

use super::geometry::HostParams;
use super::grad_ops::{AdamParams, CopyParams, LossParams, TransposeParams};
use super::ops::{GemmParams, GraphMaxParams};

kernels! {
    /// Face normals and centroids.
    FaceGeometry = "face_geometry": "main", Params4, [Read, Read, ReadWrite, ReadWrite];
    /// One mean-filter step over edge neighbours (spec §2).
    MeanFilter = "mean_filter": "main", Params4, [Read, Read, Read, ReadWrite];
    /// One Jacobi vertex-update step (with an optional tangential share).
    VertexUpdate = "vertex_update": "main", Params4, [Read, Read, Read, Read, Read, Read, Read, ReadWrite];
    /// One tangential relaxation step.
    Relax = "relax": "main", Params4, [Read, Read, Read, Read, Read, ReadWrite];
    /// a^M from noisy and mean-filtered normals.
    Angle = "angle": "main", Params4, [Read, Read, ReadWrite];
    /// Strided positions → packed (the mean filter's copy of the current positions).
    PositionsLoad = "positions_io": "load", Params4, [ReadWrite, ReadWrite];
    /// One host copy per welded vertex → packed positions.
    HostGather = "host_vertices": "gather", HostParams, [ReadWrite, ReadWrite, Read];
    /// Packed positions (and vertex normals) → every host copy.
    HostScatter = "host_vertices": "scatter", HostParams, [ReadWrite, ReadWrite, Read, Read, Read, Read];
    /// Per-patch local frames, one thread per patch.
    PatchFrame = "patch_frame": "main", Params4, [Read, Read, Read, Read, Read, Read, ReadWrite];
    /// The same, one workgroup per patch.
    PatchFrameWorkgroup = "patch_frame_workgroup": "main", Params4, [Read, Read, Read, Read, Read, Read, ReadWrite];
    /// The same, one workgroup per patch, summing with subgroup operations.
    PatchFrameSubgroup = "patch_frame_subgroup": "main", Params4, [Read, Read, Read, Read, Read, Read, ReadWrite];
    /// Per-row input features in the patch frame.
    PatchFeatures = "patch_features": "main", Params4, [Read, Read, Read, Read, Read, Read, ReadWrite];
    /// Register-blocked GEMM with bias, per-patch addend and activation ([`Variant::Cpu`]).
    Gemm = "gemm": "main", GemmParams, [Read, Read, Read, Read, Read, ReadWrite];
    /// The same product tiled in workgroup memory (the tiled and subgroup variants).
    GemmTiled = "gemm_tiled": "main", GemmParams, [Read, Read, Read, Read, Read, ReadWrite];
    /// GraphConv's neighbour max and activation.
    GraphMax = "graph_max": "main", GraphMaxParams, [Read, Read, Read, Read, ReadWrite];
    /// The same, keeping pre-activations and arg-max rows for the backward.
    GraphMaxTrain = "graph_max": "train", GraphMaxParams, [Read, Read, Read, Read, ReadWrite, ReadWrite, ReadWrite];
    /// Masked max and mean pooling per patch.
    Pool = "pool": "main", Params4, [Read, Read, ReadWrite];
    /// The same, keeping arg-max rows.
    PoolTrain = "pool": "train", Params4, [Read, Read, ReadWrite, ReadWrite];
    /// Pooling, one workgroup per patch, subgroups over its rows.
    PoolSubgroup = "pool_subgroup": "main_subgroup", Params4, [Read, Read, ReadWrite];
    /// The same, keeping arg-max rows.
    PoolTrainSubgroup = "pool_subgroup": "train_subgroup", Params4, [Read, Read, ReadWrite, ReadWrite];
    /// σ_j = G_j · G_0 / d_G.
    Similarity = "similarity": "main", Params4, [Read, Read, ReadWrite];
    /// Coefficients and filtered centre normals (spec §4), one thread per patch.
    Filter = "filter": "main", Params4, [Read, Read, Read, Read, Read, ReadWrite, ReadWrite];
    /// The same, one workgroup per patch.
    FilterWorkgroup = "filter_workgroup": "main", Params4, [Read, Read, Read, Read, Read, ReadWrite, ReadWrite];
    /// The same, one workgroup per patch, summing with subgroup operations.
    FilterSubgroup = "filter_subgroup": "main", Params4, [Read, Read, Read, Read, Read, ReadWrite, ReadWrite];
    /// Per-chunk Σ (1 − W^n) over centre faces (`--passes auto`).
    CentreNoise = "centre_noise": "main", Params4, [Read, Read, ReadWrite];
    /// Coplanar edge-adjacent pairs of the filtered normals, and all pairs (`--passes auto`).
    FlatPairs = "flat_pairs": "main", Params4, [Read, Read, Read, ReadWrite];
    /// Σ angle between filtered and input normals over all faces (`--passes auto`).
    NormalShift = "normal_shift": "main", Params4, [Read, Read, ReadWrite];
    /// Adam update.
    Adam = "adam": "main", AdamParams, [Read, ReadWrite, ReadWrite, ReadWrite];
    /// dv from dy through an activation.
    ActBackward = "act_backward": "main", Params4, [Read, Read, Read, ReadWrite];
    /// Column sums (bias gradients), one workgroup per column.
    ColSum = "col_sum": "main", Params4, [Read, ReadWrite];
    /// The same, summing with subgroup operations.
    ColSumSubgroup = "col_sum_subgroup": "main", Params4, [Read, ReadWrite];
    /// Strided transpose.
    Transpose = "transpose": "main", TransposeParams, [Read, ReadWrite];
    /// GraphConv backward: routes dh through the arg-max rows.
    GraphMaxBackward = "graph_max_backward": "main", GraphMaxParams, [Read, Read, Read, Read, Read, ReadWrite];
    /// Pooling backward.
    PoolBackward = "pool_backward": "main", Params4, [Read, Read, Read, Read, ReadWrite];
    /// Per-patch column sums of per-row columns.
    PatchSum = "patch_sum": "main", Params4, [Read, Read, ReadWrite];
    /// The same, one workgroup per patch, subgroups over its rows.
    PatchSumSubgroup = "patch_sum_subgroup": "main_subgroup", Params4, [Read, Read, ReadWrite];
    /// Similarity backward.
    SimilarityBackward = "similarity_backward": "main", Params4, [Read, Read, Read, Read, ReadWrite];
    /// Losses of spec §6 and their gradients at the outputs.
    LossGrads = "loss_grads": "main", LossParams, [Read, Read, Read, Read, Read, Read, ReadWrite, ReadWrite];
    /// Strided block copy (optionally accumulating, optionally broadcasting per patch).
    CopyBlock = "copy_block": "main", CopyParams, [Read, Read, ReadWrite];
    /// Sum of the tiled GEMM's split-K partial products.
    SplitSum = "split_sum": "main", Params4, [Read, ReadWrite];
    /// A step's losses summed over its patches, added to the trainer's running total.
    LossSum = "loss_sum": "main", Params4, [Read, ReadWrite];
}

/// Workgroup counts for `n` threads of a 1-D kernel, folded into y past 65535 groups.
pub fn groups_1d(n: usize, max_per_dim: u32) -> (u32, u32, u32) {
    let g = (n as u64).div_ceil(WG as u64).max(1);
    if g <= max_per_dim as u64 {
        (g as u32, 1, 1)
    } else {
        (max_per_dim, g.div_ceil(max_per_dim as u64) as u32, 1)
    }
}

/// Workgroup counts for one workgroup per item of `n`, folded into y past `max_per_dim`
/// (the per-group frames read the item as `x + y · num_workgroups.x`).
pub fn groups_per_item(n: usize, max_per_dim: u32) -> (u32, u32, u32) {
    let n = (n as u64).max(1);
    if n <= max_per_dim as u64 {
        (n as u32, 1, 1)
    } else {
        (max_per_dim, n.div_ceil(max_per_dim as u64) as u32, 1)
    }
}

impl Kernel {
    /// The form of this kernel that `variant` runs. Kernels with a single form map to
    /// themselves; the GEMMs are chosen in `ops::gemm`.
    pub fn form(self, variant: Variant) -> Kernel {
        use Kernel::*;
        let (wg, sg) = (variant.workgroup_per_patch(), variant.subgroups());
        match self {
            PatchFrame if sg => PatchFrameSubgroup,
            PatchFrame if wg => PatchFrameWorkgroup,
            Filter if sg => FilterSubgroup,
            Filter if wg => FilterWorkgroup,
            Pool if sg => PoolSubgroup,
            PoolTrain if sg => PoolTrainSubgroup,
            PatchSum if sg => PatchSumSubgroup,
            ColSum if sg => ColSumSubgroup,
            k => k,
        }
    }

    /// Whether the kernel takes one workgroup per item (patch, column, a whole sum) rather
    /// than one thread per output.
    pub fn per_item(self) -> bool {
        use Kernel::*;
        matches!(
            self,
            PatchFrameWorkgroup
                | PatchFrameSubgroup
                | FilterWorkgroup
                | FilterSubgroup
                | PoolSubgroup
                | PoolTrainSubgroup
                | PatchSumSubgroup
                | ColSum
                | ColSumSubgroup
                | CentreNoise
                | NormalShift
        )
    }
}

struct Compiled {
    layout: wgpu::BindGroupLayout,
    pipeline: wgpu::ComputePipeline,
}

/// All compute pipelines of one device, compiled once; share them between denoisers and
/// trainers by cloning the `Arc` ([`Kernels::shared`]).
pub struct Kernels {
    compiled: Vec<Option<Compiled>>,
    created: std::sync::atomic::AtomicUsize,
    /// The kernel forms this device runs.
    pub variant: Variant,
    /// How the network's activations and weights are stored (f32 accumulation always).
    pub precision: Precision,
    /// The device's workgroups-per-dimension limit.
    pub max_groups: u32,
}

impl Kernels {
    /// Compiles every kernel for `device` (each WGSL file once), in f32, in the variant
    /// chosen for its adapter or by `FCL_KERNELS` (an unknown value is reported on stderr and
    /// ignored). Training always uses these.
    pub fn new(device: &wgpu::Device) -> Self {
        Self::with_variant(device, Self::variant_for(device))
    }

    /// The variant [`Self::new`] picks for `device`.
    pub fn variant_for(device: &wgpu::Device) -> Variant {
        let features = device.features();
        let auto = Variant::for_adapter(&device.adapter_info(), features);
        let env = std::env::var("FCL_KERNELS").ok();
        Variant::choose(env.as_deref(), auto, features).unwrap_or_else(|e| {
            eprintln!("warning: {e}; choosing for the adapter");
            auto
        })
    }

    /// The kernels a denoiser on `device` uses: [`Self::new`]'s variant, with activations and
    /// weights stored as f16 where the device has `SHADER_F16` and is not a software
    /// rasteriser (where f16 saves nothing); `FCL_PRECISION=f32|f16` overrides (f16 only where
    /// the device has the feature).
    pub fn for_inference(device: &wgpu::Device) -> Self {
        let variant = Self::variant_for(device);
        let has_f16 = device.features().contains(wgpu::Features::SHADER_F16);
        let software = device.adapter_info().device_type == wgpu::DeviceType::Cpu;
        let precision = match std::env::var("FCL_PRECISION").as_deref() {
            Ok("f16") if has_f16 => Precision::F16,
            Ok("f16") => {
                eprintln!("warning: FCL_PRECISION=f16 but the device has no SHADER_F16; using f32");
                Precision::F32
            }
            Ok("f32") => Precision::F32,
            _ if has_f16 && !software => Precision::F16,
            _ => Precision::F32,
        };
        Self::with_options(device, variant, precision)
    }

    /// Compiles every kernel for `device`, running `variant`'s forms, in f32. Panics if the
    /// device cannot run `variant` ([`Variant::available`]).
    pub fn with_variant(device: &wgpu::Device, variant: Variant) -> Self {
        Self::with_options(device, variant, Precision::F32)
    }

    /// Compiles every kernel for `device`, running `variant`'s forms with activations and
    /// weights stored in `precision` (f16 needs `SHADER_F16`). Panics if the device cannot
    /// run `variant` ([`Variant::available`]); [`Self::variant_for`] only picks ones it can.
    pub fn with_options(device: &wgpu::Device, variant: Variant, precision: Precision) -> Self {
        assert!(
            variant.available(device.features()),
            "{variant:?} kernels need wgpu::Features::SUBGROUP"
        );
        // Subgroup modules only where the device has subgroups (creating them elsewhere is a
        // validation error); their kernels stay `None` there and no variant dispatches them.
        let subgroups = device.features().contains(wgpu::Features::SUBGROUP);
        let modules: std::collections::HashMap<&str, wgpu::ShaderModule> = SOURCES
            .iter()
            .filter(|s| subgroups || !s.subgroup)
            .map(|s| {
                let m = device.create_shader_module(wgpu::ShaderModuleDescriptor {
                    label: Some(s.name),
                    source: wgpu::ShaderSource::Wgsl(source(s.name, precision).into()),
                });
                (s.name, m)
            })
            .collect();
        let compiled = Kernel::ALL
            .iter()
            .map(|&k| {
                let d = k.decl();
                let module = modules.get(d.file)?;
                let label = Some(d.entry);
                let mut entries = vec![layout_entry(
                    0,
                    wgpu::BufferBindingType::Uniform,
                    d.params as u64,
                )];
                for (i, a) in d.storage.iter().enumerate() {
                    let ty = wgpu::BufferBindingType::Storage {
                        read_only: *a == Access::Read,
                    };
                    entries.push(layout_entry(i as u32 + 1, ty, 0));
                }
                let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
                    label,
                    entries: &entries,
                });
                let pl = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
                    label,
                    bind_group_layouts: &[Some(&layout)],
                    immediate_size: 0,
                });
                let pipeline = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                    label: Some(d.file),
                    layout: Some(&pl),
                    module,
                    entry_point: Some(d.entry),
                    compilation_options: Default::default(),
                    cache: None,
                });
                Some(Compiled { layout, pipeline })
            })
            .collect();
        Self {
            compiled,
            created: Default::default(),
            variant,
            precision,
            max_groups: device.limits().max_compute_workgroups_per_dimension,
        }
    }

    /// [`Self::new`] behind an `Arc`, to share one compilation between denoisers.
    pub fn shared(device: &wgpu::Device) -> std::sync::Arc<Self> {
        std::sync::Arc::new(Self::new(device))
    }

    fn get(&self, k: Kernel) -> &Compiled {
        // `compiled` follows `Kernel::ALL`, which lists the variants in declaration order.
        self.compiled[k as usize]
            .as_ref()
            .unwrap_or_else(|| panic!("{k:?} is not compiled on this device (no subgroups)"))
    }

    /// Records one dispatch of `kernel` into `prog`: its parameter block and bind group are
    /// made now, once; [`Self::run`] replays them.
    pub fn dispatch(
        &self,
        device: &wgpu::Device,
        prog: &mut Program,
        kernel: Kernel,
        params: &[u8],
        buffers: &[&wgpu::Buffer],
        groups: (u32, u32, u32),
    ) {
        let d = kernel.decl();
        assert_eq!(params.len(), d.params, "{kernel:?}: parameter block size");
        assert_eq!(buffers.len(), d.storage.len(), "{kernel:?}: binding count");
        let buffers: Vec<wgpu::Buffer> = buffers.iter().map(|&b| b.clone()).collect();
        if prog.spec {
            prog.dispatches.push(Dispatch {
                kernel,
                bound: None,
                params: params.to_vec(),
                buffers,
                groups,
            });
            return;
        }
        let ubuf = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some(d.entry),
            contents: params,
            // COPY_DST: `Program::update` rewrites it.
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
        });
        let mut entries = vec![wgpu::BindGroupEntry {
            binding: 0,
            resource: ubuf.as_entire_binding(),
        }];
        for (i, b) in buffers.iter().enumerate() {
            entries.push(wgpu::BindGroupEntry {
                binding: i as u32 + 1,
                resource: b.as_entire_binding(),
            });
        }
        let bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some(d.file),
            layout: &self.get(kernel).layout,
            entries: &entries,
        });
        self.created
            .fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        prog.dispatches.push(Dispatch {
            kernel,
            bound: Some((bind_group, ubuf)),
            params: Vec::new(),
            buffers,
            groups,
        });
    }

    /// How many bind groups (each with its parameter block) [`Self::dispatch`] has made on
    /// this device so far: what tests watch to prove a repeated path creates nothing.
    pub fn bind_groups_created(&self) -> usize {
        self.created.load(std::sync::atomic::Ordering::Relaxed)
    }

    /// [`Self::dispatch`] for a 1-D kernel over `n` threads.
    pub fn dispatch_1d(
        &self,
        device: &wgpu::Device,
        prog: &mut Program,
        kernel: Kernel,
        params: &[u8],
        buffers: &[&wgpu::Buffer],
        n: usize,
    ) {
        let groups = groups_1d(n, self.max_groups);
        self.dispatch(device, prog, kernel, params, buffers, groups);
    }

    /// [`Self::dispatch`] of the form of `kernel` this device's variant runs
    /// ([`Kernel::form`]): one workgroup per item of `items` ([`Kernel::per_item`]), or a 1-D
    /// kernel over `threads`.
    #[allow(clippy::too_many_arguments)]
    pub fn dispatch_form(
        &self,
        device: &wgpu::Device,
        prog: &mut Program,
        kernel: Kernel,
        params: &[u8],
        buffers: &[&wgpu::Buffer],
        items: usize,
        threads: usize,
    ) {
        let form = kernel.form(self.variant);
        let groups = if form.per_item() {
            groups_per_item(items, self.max_groups)
        } else {
            groups_1d(threads, self.max_groups)
        };
        self.dispatch(device, prog, form, params, buffers, groups);
    }

    /// Replays `prog` into `pass`: sets pipelines and bind groups and dispatches, creating
    /// nothing.
    pub fn run(&self, pass: &mut wgpu::ComputePass, prog: &Program) {
        let mut last = None;
        for d in &prog.dispatches {
            if last != Some(d.kernel) {
                pass.set_pipeline(&self.get(d.kernel).pipeline);
                last = Some(d.kernel);
            }
            let (bind_group, _) = d
                .bound
                .as_ref()
                .expect("a spec program is never run: it only feeds Program::update");
            pass.set_bind_group(0, bind_group, &[]);
            pass.dispatch_workgroups(d.groups.0, d.groups.1, d.groups.2);
        }
    }
}

fn layout_entry(
    binding: u32,
    ty: wgpu::BufferBindingType,
    size: u64,
) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding,
        visibility: wgpu::ShaderStages::COMPUTE,
        ty: wgpu::BindingType::Buffer {
            ty,
            has_dynamic_offset: false,
            min_binding_size: std::num::NonZeroU64::new(size),
        },
        count: None,
    }
}

#[cfg(test)]
#[path = "kernels_tests.rs"]
mod tests;
