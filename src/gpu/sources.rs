//! The shader modules: which `shaders/*.wgsl` files each is made of ([`SOURCES`]) and its full
//! text for a storage precision ([`source`]: the generated prelude, `common.wgsl`, the files).

use super::kernels::prelude;
use crate::net::Precision;

/// Shared WGSL helpers, prepended (after the generated constants) to every kernel.
pub const COMMON: &str = include_str!("../../shaders/common.wgsl");

/// One compiled shader module: a name, the files it is made of (in order) and their text.
#[derive(Clone, Copy, Debug)]
pub struct Source {
    /// The module's name (what [`KernelDecl::file`](super::kernels::KernelDecl::file) names).
    pub name: &'static str,
    /// Its `shaders/*.wgsl` files without the extension, concatenated in this order.
    pub files: &'static [&'static str],
    /// Their text, without the prelude and `common.wgsl`.
    pub text: &'static str,
    /// Whether it uses subgroup operations (compiled only on devices with
    /// `wgpu::Features::SUBGROUP`).
    pub subgroup: bool,
}

macro_rules! sources {
    ($($name:literal $(+ $sg:ident)? = [$($file:literal),+];)*) => {
        /// Every shader module. A per-group body (patch_frame, filter, col_sum) is made with
        /// each frame its variants run (per_group_thread/workgroup/subgroup); the GEMMs share
        /// their bindings and epilogue (gemm_io); the subgroup pooling and per-patch sums add
        /// entry points to the one-thread forms' bindings.
        pub const SOURCES: &[Source] = &[$(Source {
            name: $name,
            files: &[$($file),+],
            text: concat!($(include_str!(concat!("../../shaders/", $file, ".wgsl"))),+),
            subgroup: sources!(@sg $($sg)?),
        },)*];
    };
    (@sg subgroup) => { true };
    (@sg) => { false };
}

sources! {
    "face_geometry" = ["face_geometry"];
    "mean_filter" = ["mean_filter"];
    "vertex_update" = ["vertex_update"];
    "relax" = ["relax"];
    "angle" = ["angle"];
    "positions_io" = ["positions_io"];
    "patch_frame" = ["per_group_thread", "patch_frame"];
    "patch_frame_workgroup" = ["per_group_workgroup", "patch_frame"];
    "patch_frame_subgroup" + subgroup = ["per_group_subgroup", "patch_frame"];
    "patch_features" = ["patch_features"];
    "gemm" = ["gemm_io", "gemm"];
    "gemm_tiled" = ["gemm_io", "gemm_tiled"];
    "graph_max" = ["graph_max"];
    "pool" = ["pool"];
    "pool_subgroup" + subgroup = ["pool", "pool_subgroup"];
    "similarity" = ["similarity"];
    "filter" = ["per_group_thread", "filter"];
    "filter_workgroup" = ["per_group_workgroup", "filter"];
    "filter_subgroup" + subgroup = ["per_group_subgroup", "filter"];
    "adam" = ["adam"];
    "act_backward" = ["act_backward"];
    "col_sum" = ["per_group_workgroup", "col_sum"];
    "col_sum_subgroup" + subgroup = ["per_group_subgroup", "col_sum"];
    "transpose" = ["transpose"];
    "graph_max_backward" = ["graph_max_backward"];
    "pool_backward" = ["pool_backward"];
    "patch_sum" = ["patch_sum"];
    "patch_sum_subgroup" + subgroup = ["patch_sum", "patch_sum_subgroup"];
    "similarity_backward" = ["similarity_backward"];
    "loss_grads" = ["loss_grads"];
    "copy_block" = ["copy_block"];
    "loss_sum" = ["loss_sum"];
    "split_sum" = ["split_sum"];
    "centre_noise" = ["per_group_workgroup", "centre_noise"];
    "flat_pairs" = ["flat_pairs"];
    "normal_shift" = ["per_group_workgroup", "normal_shift"];
    "host_vertices" = ["host_vertices"];
}

/// The module `name` of [`SOURCES`].
pub fn module(name: &str) -> &'static Source {
    SOURCES
        .iter()
        .find(|s| s.name == name)
        .unwrap_or_else(|| panic!("no shader module {name}"))
}

/// The full source of shader module `name` for `precision`: generated constants, common
/// helpers, its files.
pub fn source(name: &str, precision: Precision) -> String {
    format!("{}\n{COMMON}\n{}", prelude(precision), module(name).text)
}
