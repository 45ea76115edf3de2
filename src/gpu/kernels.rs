//! The WGSL kernels: their sources (each prefixed with `shaders/common.wgsl`), pipelines, and
//! a helper that binds buffers and a parameter block and records one dispatch.

use std::collections::HashMap;
use wgpu::util::DeviceExt;

/// Shared WGSL helpers, prepended to every kernel.
pub const COMMON: &str = include_str!("../../shaders/common.wgsl");

/// Every kernel file: (name, source without the common prefix).
pub const SOURCES: &[(&str, &str)] = &[
    (
        "face_geometry",
        include_str!("../../shaders/face_geometry.wgsl"),
    ),
    (
        "mean_filter",
        include_str!("../../shaders/mean_filter.wgsl"),
    ),
    (
        "vertex_update",
        include_str!("../../shaders/vertex_update.wgsl"),
    ),
    ("angle", include_str!("../../shaders/angle.wgsl")),
    (
        "positions_io",
        include_str!("../../shaders/positions_io.wgsl"),
    ),
    (
        "patch_frame",
        include_str!("../../shaders/patch_frame.wgsl"),
    ),
    (
        "patch_features",
        include_str!("../../shaders/patch_features.wgsl"),
    ),
    ("gemm", include_str!("../../shaders/gemm.wgsl")),
    ("graph_max", include_str!("../../shaders/graph_max.wgsl")),
    ("pool", include_str!("../../shaders/pool.wgsl")),
    ("similarity", include_str!("../../shaders/similarity.wgsl")),
    ("filter", include_str!("../../shaders/filter.wgsl")),
    ("adam", include_str!("../../shaders/adam.wgsl")),
    (
        "act_backward",
        include_str!("../../shaders/act_backward.wgsl"),
    ),
    ("col_sum", include_str!("../../shaders/col_sum.wgsl")),
    ("transpose", include_str!("../../shaders/transpose.wgsl")),
    (
        "graph_max_backward",
        include_str!("../../shaders/graph_max_backward.wgsl"),
    ),
    (
        "pool_backward",
        include_str!("../../shaders/pool_backward.wgsl"),
    ),
    ("patch_sum", include_str!("../../shaders/patch_sum.wgsl")),
    (
        "similarity_backward",
        include_str!("../../shaders/similarity_backward.wgsl"),
    ),
    ("loss_grads", include_str!("../../shaders/loss_grads.wgsl")),
    ("copy_block", include_str!("../../shaders/copy_block.wgsl")),
    (
        "centre_noise",
        include_str!("../../shaders/centre_noise.wgsl"),
    ),
];

/// (pipeline name, file, entry point).
const PIPELINES: &[(&str, &str, &str)] = &[
    ("face_geometry", "face_geometry", "main"),
    ("mean_filter", "mean_filter", "main"),
    ("vertex_update", "vertex_update", "main"),
    ("angle", "angle", "main"),
    ("positions_load", "positions_io", "load"),
    ("positions_store", "positions_io", "store"),
    ("patch_frame", "patch_frame", "main"),
    ("patch_features", "patch_features", "main"),
    ("gemm", "gemm", "main"),
    ("graph_max", "graph_max", "main"),
    ("pool", "pool", "main"),
    ("similarity", "similarity", "main"),
    ("filter", "filter", "main"),
    ("adam", "adam", "main"),
    ("act_backward", "act_backward", "main"),
    ("col_sum", "col_sum", "main"),
    ("transpose", "transpose", "main"),
    ("graph_max_train", "graph_max", "train"),
    ("graph_max_backward", "graph_max_backward", "main"),
    ("pool_train", "pool", "train"),
    ("pool_backward", "pool_backward", "main"),
    ("patch_sum", "patch_sum", "main"),
    ("similarity_backward", "similarity_backward", "main"),
    ("loss_grads", "loss_grads", "main"),
    ("copy_block", "copy_block", "main"),
    ("centre_noise", "centre_noise", "main"),
];

/// The full source of kernel file `name`.
pub fn source(name: &str) -> String {
    let body = SOURCES
        .iter()
        .find(|(n, _)| *n == name)
        .unwrap_or_else(|| panic!("no shader {name}"))
        .1;
    format!("{COMMON}\n{body}")
}

/// Threads per workgroup of the 1-D kernels (`WG` in common.wgsl).
pub const WG: u32 = 64;

/// Workgroup counts for `n` threads of a 1-D kernel, folded into y past 65535 groups.
pub fn groups_1d(n: usize, max_per_dim: u32) -> (u32, u32, u32) {
    let g = (n as u64).div_ceil(WG as u64).max(1);
    if g <= max_per_dim as u64 {
        (g as u32, 1, 1)
    } else {
        (max_per_dim, g.div_ceil(max_per_dim as u64) as u32, 1)
    }
}

/// All compute pipelines, built once per device.
pub struct Kernels {
    pipelines: HashMap<&'static str, wgpu::ComputePipeline>,
    /// The device's workgroups-per-dimension limit.
    pub max_groups: u32,
}

impl Kernels {
    /// Compiles every kernel for `device`.
    pub fn new(device: &wgpu::Device) -> Self {
        let mut modules = HashMap::new();
        for (name, _) in SOURCES {
            let m = device.create_shader_module(wgpu::ShaderModuleDescriptor {
                label: Some(name),
                source: wgpu::ShaderSource::Wgsl(source(name).into()),
            });
            modules.insert(*name, m);
        }
        let pipelines = PIPELINES
            .iter()
            .map(|&(name, file, entry)| {
                let p = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                    label: Some(name),
                    layout: None,
                    module: &modules[file],
                    entry_point: Some(entry),
                    compilation_options: Default::default(),
                    cache: None,
                });
                (name, p)
            })
            .collect();
        Self {
            pipelines,
            max_groups: device.limits().max_compute_workgroups_per_dimension,
        }
    }

    /// Records one dispatch of `kernel` with `params` at binding 0 and `buffers` at 1, 2, ...
    pub fn dispatch(
        &self,
        device: &wgpu::Device,
        pass: &mut wgpu::ComputePass,
        kernel: &str,
        params: &[u8],
        buffers: &[&wgpu::Buffer],
        groups: (u32, u32, u32),
    ) {
        let pipeline = &self.pipelines[kernel];
        let ubuf = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some(kernel),
            contents: params,
            usage: wgpu::BufferUsages::UNIFORM,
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
        let bg = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some(kernel),
            layout: &pipeline.get_bind_group_layout(0),
            entries: &entries,
        });
        pass.set_pipeline(pipeline);
        pass.set_bind_group(0, &bg, &[]);
        pass.dispatch_workgroups(groups.0, groups.1, groups.2);
    }

    /// [`Self::dispatch`] for a 1-D kernel over `n` threads.
    pub fn dispatch_1d(
        &self,
        device: &wgpu::Device,
        pass: &mut wgpu::ComputePass,
        kernel: &str,
        params: &[u8],
        buffers: &[&wgpu::Buffer],
        n: usize,
    ) {
        self.dispatch(
            device,
            pass,
            kernel,
            params,
            buffers,
            groups_1d(n, self.max_groups),
        );
    }
}

/// Four u32 parameters (the common parameter block of the simple kernels).
pub fn params4(a: u32, b: u32, c: u32, d: u32) -> [u8; 16] {
    bytemuck::cast([a, b, c, d])
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every WGSL file parses and validates with naga, with no adapter needed.
    #[test]
    fn every_shader_validates_with_naga() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("shaders");
        let mut on_disk: Vec<String> = std::fs::read_dir(&dir)
            .unwrap()
            .filter_map(|e| e.ok())
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .filter(|n| n.ends_with(".wgsl") && n != "common.wgsl")
            .collect();
        on_disk.sort();
        let mut listed: Vec<String> = SOURCES.iter().map(|(n, _)| format!("{n}.wgsl")).collect();
        listed.sort();
        assert_eq!(
            on_disk, listed,
            "every shaders/*.wgsl file is listed in SOURCES"
        );
        for (name, _) in SOURCES {
            let src = source(name);
            let module = naga::front::wgsl::parse_str(&src)
                .unwrap_or_else(|e| panic!("{name}.wgsl: {}", e.emit_to_string(&src)));
            naga::valid::Validator::new(
                naga::valid::ValidationFlags::all(),
                naga::valid::Capabilities::empty(),
            )
            .validate(&module)
            .unwrap_or_else(|e| panic!("{name}.wgsl: {}", e.emit_to_string(&src)));
        }
        for (_, file, entry) in PIPELINES {
            assert!(
                source(file).contains(&format!("fn {entry}(")),
                "{file}: no entry {entry}"
            );
        }
    }

    #[test]
    fn workgroup_folding() {
        assert_eq!(groups_1d(1, 65535), (1, 1, 1));
        assert_eq!(groups_1d(64 * 65535, 65535), (65535, 1, 1));
        assert_eq!(groups_1d(64 * 65535 + 1, 65535), (65535, 2, 1));
    }
}
