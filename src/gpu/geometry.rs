//! Mesh-geometry stages on the GPU: face normals and centroids, the mean filter (spec §2),
//! the mean-filter angle, the vertex update (spec §5) and moving positions in and out of a
//! host's vertex buffer. CPU counterparts: `Mesh::face_normals`, `features::*`, `filter::update_vertices`.

use super::kernels::{params4, Kernel, Kernels, Program};
use super::{scratch, storage};
use crate::{Mesh, Topology};

/// Topology buffers of one mesh, uploaded once.
pub struct MeshBuffers {
    /// Vertices.
    pub vertices: usize,
    /// Faces.
    pub faces: usize,
    /// Triangles, 3 u32 each.
    pub tri: wgpu::Buffer,
    /// Vertex → faces CSR.
    pub vf_off: wgpu::Buffer,
    /// Vertex → faces items.
    pub vf: wgpu::Buffer,
    /// Face edge-neighbour CSR offsets.
    pub fe_off: wgpu::Buffer,
    /// Face edge-neighbour items.
    pub fe: wgpu::Buffer,
    /// 1 per boundary vertex (tangential relaxation leaves them), 0 elsewhere.
    pub fixed: wgpu::Buffer,
}

impl MeshBuffers {
    /// Uploads the connectivity of `mesh`.
    pub fn new(device: &wgpu::Device, mesh: &Mesh, topo: &Topology) -> Self {
        let fixed: Vec<u32> = topo.boundary_vertex.iter().map(|&b| b as u32).collect();
        Self {
            vertices: mesh.num_vertices(),
            faces: mesh.num_faces(),
            tri: storage(device, "tri", &mesh.faces),
            vf_off: storage(device, "vf_off", &topo.vertex_faces.offsets),
            vf: storage(device, "vf", &topo.vertex_faces.items),
            fe_off: storage(device, "fe_off", &topo.face_edge_neighbors.offsets),
            fe: storage(device, "fe", &topo.face_edge_neighbors.items),
            fixed: storage(device, "fixed", &fixed),
        }
    }
}

/// Per-face and per-vertex scratch buffers of the geometry stages.
pub struct GeometryScratch {
    /// Spare positions (vertex-update ping-pong).
    pub pos_b: wgpu::Buffer,
    /// Mean-filter working positions, two of them.
    pub pos_m: [wgpu::Buffer; 2],
    /// Face normals of the current mesh (the "noisy" normals of the pass).
    pub normal: wgpu::Buffer,
    /// Face centroids of the current mesh.
    pub centroid: wgpu::Buffer,
    /// Mean-filter normals and centroids.
    pub normal_m: wgpu::Buffer,
    /// Mean-filter centroids.
    pub centroid_m: wgpu::Buffer,
    /// Edge-neighbour mean normals.
    pub normal_f: wgpu::Buffer,
    /// a^M per face.
    pub angle: wgpu::Buffer,
    /// Filtered normals n'.
    pub filtered: wgpu::Buffer,
}

impl GeometryScratch {
    /// Buffers for a mesh of `v` vertices and `f` faces.
    pub fn new(device: &wgpu::Device, v: usize, f: usize) -> Self {
        Self {
            pos_b: scratch(device, "pos_b", 3 * v),
            pos_m: [
                scratch(device, "pos_m0", 3 * v),
                scratch(device, "pos_m1", 3 * v),
            ],
            normal: scratch(device, "normal", 3 * f),
            centroid: scratch(device, "centroid", 3 * f),
            normal_m: scratch(device, "normal_m", 3 * f),
            centroid_m: scratch(device, "centroid_m", 3 * f),
            normal_f: scratch(device, "normal_f", 3 * f),
            angle: scratch(device, "angle", f),
            filtered: scratch(device, "filtered", 3 * f),
        }
    }
}

/// Records face normals and centroids of `pos`.
pub fn face_geometry(
    k: &Kernels,
    d: &wgpu::Device,
    pass: &mut Program,
    m: &MeshBuffers,
    pos: &wgpu::Buffer,
    normal: &wgpu::Buffer,
    centroid: &wgpu::Buffer,
) {
    k.dispatch_1d(
        d,
        pass,
        Kernel::FaceGeometry,
        &params4(m.faces as u32, 0, 0, 0),
        &[pos, &m.tri, normal, centroid],
        m.faces,
    );
}

/// Records one Jacobi vertex step `src → dst` with fixed `normal` and the centroids of `src`,
/// moving interior vertices `tangential` of the way to their ring mean along the surface as
/// well (in its plane, along a crease; 0: the spec's step; [`crate::filter::update_vertices`]
/// on the CPU).
#[allow(clippy::too_many_arguments)]
pub fn vertex_step(
    k: &Kernels,
    d: &wgpu::Device,
    pass: &mut Program,
    m: &MeshBuffers,
    src: &wgpu::Buffer,
    normal: &wgpu::Buffer,
    centroid: &wgpu::Buffer,
    dst: &wgpu::Buffer,
    tangential: f32,
) {
    k.dispatch_1d(
        d,
        pass,
        Kernel::VertexUpdate,
        &params4(m.vertices as u32, tangential.to_bits(), 0, 0),
        &[
            src, normal, centroid, &m.vf_off, &m.vf, &m.tri, &m.fixed, dst,
        ],
        m.vertices,
    );
}

/// Records one tangential relaxation step from `src` into `dst`
/// ([`crate::filter::relax_tangential`]'s GPU port).
pub fn relax_step(
    k: &Kernels,
    d: &wgpu::Device,
    pass: &mut Program,
    m: &MeshBuffers,
    src: &wgpu::Buffer,
    dst: &wgpu::Buffer,
) {
    k.dispatch_1d(
        d,
        pass,
        Kernel::Relax,
        &params4(m.vertices as u32, 0, 0, 0),
        &[src, &m.tri, &m.vf_off, &m.vf, &m.fixed, dst],
        m.vertices,
    );
}

/// Records `iters` vertex-update steps (tangential share `tangential`) starting from
/// `bufs[0]`, ping-ponging with `bufs[1]`, normals fixed; `tmp_normal` receives the (unused) normals of the centroid pass. Returns the
/// index into `bufs` that holds the result.
#[allow(clippy::too_many_arguments)]
pub fn update_vertices(
    k: &Kernels,
    d: &wgpu::Device,
    pass: &mut Program,
    m: &MeshBuffers,
    bufs: [&wgpu::Buffer; 2],
    normal: &wgpu::Buffer,
    tmp_normal: &wgpu::Buffer,
    centroid: &wgpu::Buffer,
    iters: usize,
    tangential: f32,
) -> usize {
    let mut cur = 0;
    for _ in 0..iters {
        face_geometry(k, d, pass, m, bufs[cur], tmp_normal, centroid);
        vertex_step(
            k,
            d,
            pass,
            m,
            bufs[cur],
            normal,
            centroid,
            bufs[1 - cur],
            tangential,
        );
        cur = 1 - cur;
    }
    cur
}

/// Records the mean filter of spec §2 on `pos` (left unchanged) and a^M into `s.angle`;
/// `s.normal`/`s.centroid` must already hold the current mesh's normals and centroids.
pub fn mean_filter_angle(
    k: &Kernels,
    d: &wgpu::Device,
    pass: &mut Program,
    m: &MeshBuffers,
    pos: &wgpu::Buffer,
    s: &GeometryScratch,
    iters: usize,
) {
    // Start from a copy of the positions: positions_store/load with stride 3 is a plain copy.
    k.dispatch_1d(
        d,
        pass,
        Kernel::PositionsLoad,
        &params4(m.vertices as u32, 0, 3, 0),
        &[pos, &s.pos_m[0]],
        m.vertices,
    );
    let mut cur = 0;
    for _ in 0..iters {
        face_geometry(k, d, pass, m, &s.pos_m[cur], &s.normal_m, &s.centroid_m);
        k.dispatch_1d(
            d,
            pass,
            Kernel::MeanFilter,
            &params4(m.faces as u32, 0, 0, 0),
            &[&s.normal_m, &m.fe_off, &m.fe, &s.normal_f],
            m.faces,
        );
        vertex_step(
            k,
            d,
            pass,
            m,
            &s.pos_m[cur],
            &s.normal_f,
            &s.centroid_m,
            &s.pos_m[1 - cur],
            0.0,
        );
        cur = 1 - cur;
    }
    face_geometry(k, d, pass, m, &s.pos_m[cur], &s.normal_m, &s.centroid_m);
    k.dispatch_1d(
        d,
        pass,
        Kernel::Angle,
        &params4(m.faces as u32, 0, 0, 0),
        &[&s.normal, &s.normal_m, &s.angle],
        m.faces,
    );
}

/// Parameter block of `host_vertices.wgsl`: the host buffer's layout in floats.
#[repr(C)]
#[derive(Clone, Copy, Debug, bytemuck::Pod, bytemuck::Zeroable)]
pub struct HostParams {
    /// Welded vertices (gather) or host vertices (scatter).
    pub count: u32,
    /// Float offset of vertex 0's position.
    pub offset: u32,
    /// Floats from one vertex to the next.
    pub stride: u32,
    /// Float offset of vertex 0's normal.
    pub normal_offset: u32,
    /// Whether normals are written (scatter).
    pub has_normals: u32,
    /// Padding.
    pub pad: [u32; 3],
}
