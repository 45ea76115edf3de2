//! Preparing a mesh for [`GpuDenoiser::encode`]: the host vertex buffer checked, the patch
//! layout cut into chunks that fit the device's bindings, connectivity uploaded and every
//! scratch buffer made, then the pipeline recorded once ([`Prepared`]).

use super::denoiser::{Programs, VertexLayout};
use super::geometry::{GeometryScratch, MeshBuffers};
use super::layout::{merge, ChunkLayout};
use super::network::{self, NetScratch};
use super::{storage, GpuDenoiser, Prepared};
use crate::{patch, Error, Mesh, Result, Topology};

impl GpuDenoiser {
    /// Rows a chunk may hold: the widest per-row buffer must fit one storage binding.
    pub(super) fn row_budget(&self) -> usize {
        let lim = self.device.limits();
        let bind = lim.max_storage_buffer_binding_size.min(lim.max_buffer_size) as usize;
        (bind / (4 * network::widest_row(&self.config))).min(65535 * 32)
    }

    /// Cuts the patch layout of every face of `mesh` (membership, order and adjacency from
    /// its current geometry) into chunks that fit the device; returns them with the nominal
    /// FLOPs of a pass.
    fn chunk_layouts(&self, mesh: &Mesh, topo: &Topology) -> Result<(Vec<ChunkLayout>, f64)> {
        let centers: Vec<u32> = (0..mesh.num_faces() as u32).collect();
        let max_patches = self.max_chunk_patches.unwrap_or(usize::MAX).max(1);
        self.chunks_of(mesh, topo, &centers, self.row_budget(), max_patches)
    }

    /// [`Self::chunk_layouts`] for the patches centred on `centers` only, in chunks of at
    /// most `budget` rows and `max_patches` patches.
    pub(super) fn chunks_of(
        &self,
        mesh: &Mesh,
        topo: &Topology,
        centers: &[u32],
        budget: usize,
        max_patches: usize,
    ) -> Result<(Vec<ChunkLayout>, f64)> {
        let cfg = &self.config;
        let centroids = mesh.face_centroids();
        if budget < cfg.n {
            return Err(Error::Gpu(format!(
                "the device's storage bindings are too small for one patch of {} rows",
                cfg.n
            )));
        }
        let mut chunks = Vec::new();
        let mut flops = 0.0;
        // Lay out in blocks (parallel on the CPU), then cut blocks into chunks by rows and patches.
        let mut pending: Option<patch::PatchBatch> = None;
        for block in centers.chunks(8192) {
            let lay = patch::layout(topo, &centroids, block, cfg.r, cfg.n);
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
                    let full = merge(pending.take(), lay.slice(lo, p));
                    if !full.is_empty() {
                        chunks.push(ChunkLayout::new(&self.device, &full));
                    }
                    lo = p;
                    rows = 0;
                }
                rows += v;
            }
            pending = Some(merge(pending.take(), lay.slice(lo, lay.len())));
        }
        if let Some(b) = pending.filter(|b| !b.is_empty()) {
            chunks.push(ChunkLayout::new(&self.device, &b));
        }
        Ok((chunks, flops))
    }

    /// Checks that `positions` can hold `vertices` positions (and normals) laid out as `layout`.
    fn check_target(positions: &wgpu::Buffer, layout: VertexLayout, vertices: usize) -> Result<()> {
        let n_off = layout.normal_offset.unwrap_or(layout.offset);
        if !layout.offset.is_multiple_of(4)
            || !n_off.is_multiple_of(4)
            || !layout.stride.is_multiple_of(4)
            || layout.stride < 12
        {
            return Err(Error::VertexBuffer(format!(
                "vertex layout {layout:?}: offsets and stride must be multiples of 4, stride ≥ 12"
            )));
        }
        if layout.normal_offset.is_some() && layout.offset.abs_diff(n_off) < 12 {
            return Err(Error::VertexBuffer(format!(
                "vertex layout {layout:?}: the normal overlaps the position"
            )));
        }
        let need = layout.offset.max(n_off) + layout.stride * (vertices.max(1) as u64 - 1) + 12;
        if positions.size() < need {
            return Err(Error::VertexBuffer(format!(
                "the vertex buffer holds {} bytes, {need} needed for {vertices} vertices",
                positions.size()
            )));
        }
        if !positions.usage().contains(wgpu::BufferUsages::STORAGE) {
            return Err(Error::VertexBuffer(
                "the vertex buffer needs wgpu::BufferUsages::STORAGE".into(),
            ));
        }
        Ok(())
    }

    /// Uploads `mesh`'s connectivity and patch layout, sized into chunks, makes every scratch
    /// buffer and records every dispatch, all bound to the host's vertex buffer `positions`
    /// (laid out as `layout`, `STORAGE` usage), which [`Self::encode`] then moves in place.
    ///
    /// Host vertex i is the mesh's vertex i. For a buffer whose vertices are split copies of
    /// the mesh's (seams), see [`Self::prepare_split`].
    pub fn prepare(
        &self,
        mesh: &Mesh,
        positions: &wgpu::Buffer,
        layout: VertexLayout,
    ) -> Result<Prepared> {
        let identity: Vec<u32> = (0..mesh.num_vertices() as u32).collect();
        self.prepare_split(mesh, positions, layout, &identity)
    }

    /// [`Self::prepare`] for a host buffer whose vertex i is a copy of the mesh's vertex
    /// `host_to_mesh[i]` — the split-at-seams vertices a glTF loader gives, with `mesh` the
    /// welded mesh ([`crate::io::LoadedMesh::file_to_mesh`] is this map for a file). Every
    /// copy receives the result; every mesh vertex needs at least one copy.
    pub fn prepare_split(
        &self,
        mesh: &Mesh,
        positions: &wgpu::Buffer,
        layout: VertexLayout,
        host_to_mesh: &[u32],
    ) -> Result<Prepared> {
        Self::check_target(positions, layout, host_to_mesh.len())?;
        let nv = mesh.num_vertices();
        let mut first = vec![u32::MAX; nv];
        for (i, &v) in host_to_mesh.iter().enumerate() {
            let slot = first.get_mut(v as usize).ok_or_else(|| {
                Error::VertexBuffer(format!(
                    "host vertex {i} maps to mesh vertex {v}, the mesh has {nv}"
                ))
            })?;
            if *slot == u32::MAX {
                *slot = i as u32;
            }
        }
        if let Some(v) = first.iter().position(|&f| f == u32::MAX) {
            return Err(Error::VertexBuffer(format!(
                "mesh vertex {v} has no copy in the host buffer"
            )));
        }
        let topo = Topology::new(mesh);
        let (chunks, flops) = self.chunk_layouts(mesh, &topo)?;
        let max_rows = chunks.iter().map(|c| c.rows).max().unwrap_or(0);
        let max_pat = chunks.iter().map(|c| c.patches).max().unwrap_or(0);
        let (d, nv, nf) = (&self.device, mesh.num_vertices(), mesh.num_faces());
        let mut p = Prepared {
            geo: GeometryScratch::new(d, nv, nf),
            net: NetScratch::new(d, &self.config, max_rows.max(1), max_pat.max(1)),
            pos: super::scratch(d, "pos", 3 * nv),
            noise_sum: super::scratch(d, "noise_sum", chunks.len().max(1)),
            flat_pairs: super::scratch(d, "flat_pairs", 2),
            normal_shift: super::scratch(d, "normal_shift", 1),
            mesh: MeshBuffers::new(d, mesh, &topo),
            chunks,
            target: positions.clone(),
            layout,
            host_vertices: host_to_mesh.len(),
            first_copy: storage(d, "first_copy", &first),
            host_map: storage(d, "host_map", host_to_mesh),
            // Recorded below, once the buffers it binds exist.
            programs: Programs::default(),
            host_topology: std::sync::OnceLock::new(),
            patches: nf,
            flops_per_pass: flops,
        };
        p.programs = self.record(&p);
        Ok(p)
    }

    /// [`Self::prepare`] with a packed vertex buffer of the denoiser's own, holding `mesh`'s
    /// positions (what [`Self::denoise_prepared`] reads back).
    pub fn prepare_owned(&self, mesh: &Mesh) -> Result<Prepared> {
        let buf = storage(&self.device, "positions", &mesh.positions);
        self.prepare(mesh, &buf, VertexLayout::PACKED)
    }
}
