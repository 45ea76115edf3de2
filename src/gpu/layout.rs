//! The stacked-row layout of a chunk of patches on the GPU (row → patch, row → face, packed
//! in-patch adjacency, patch → first row), and the reverse adjacency GraphConv's backward needs.

use super::kernels::NO_SLOT;
use super::storage;
use crate::patch::{PatchBatch, ADJ, EMPTY};

/// The stacked-row layout of one chunk of patches, uploaded once per mesh.
pub struct ChunkLayout {
    /// Patches in the chunk.
    pub patches: usize,
    /// Valid rows in the chunk.
    pub rows: usize,
    /// Patch of each row.
    pub row_patch: wgpu::Buffer,
    /// Face of each row.
    pub row_face: wgpu::Buffer,
    /// In-patch adjacency of each row: four slots packed in bytes (255 = none).
    pub row_adj: wgpu::Buffer,
    /// First row of each patch, plus the end.
    pub row_off: wgpu::Buffer,
}

impl ChunkLayout {
    /// Packs the layout of `batch` (features unused).
    pub fn new(device: &wgpu::Device, batch: &PatchBatch) -> Self {
        let (row_patch, row_face, row_adj, row_off) = pack_rows(batch);
        Self {
            patches: batch.len(),
            rows: row_face.len(),
            row_patch: storage(device, "row_patch", &row_patch),
            row_face: storage(device, "row_face", &row_face),
            row_adj: storage(device, "row_adj", &row_adj),
            row_off: storage(device, "row_off", &row_off),
        }
    }
}

/// Stacked rows of a batch: (row → patch, row → face, packed adjacency, patch → first row).
pub fn pack_rows(batch: &PatchBatch) -> (Vec<u32>, Vec<u32>, Vec<u32>, Vec<u32>) {
    let mut row_patch = Vec::new();
    let mut row_face = Vec::new();
    let mut row_adj = Vec::new();
    let mut row_off = vec![0u32];
    for p in 0..batch.len() {
        for s in 0..batch.valid[p] as usize {
            let i = p * batch.n + s;
            row_patch.push(p as u32);
            row_face.push(batch.faces[i]);
            let mut packed = 0u32;
            for e in 0..ADJ {
                let k = batch.adj[i * ADJ + e];
                let byte = if k == EMPTY { NO_SLOT } else { k };
                packed |= byte << (8 * e);
            }
            row_adj.push(packed);
        }
        row_off.push(row_face.len() as u32);
    }
    (row_patch, row_face, row_adj, row_off)
}

/// Reverse in-patch adjacency as CSR over stacked rows: for each row k, the rows j (ascending)
/// whose adjacency lists k — the gather lists of GraphConv's backward.
pub fn reverse_adjacency(
    row_patch: &[u32],
    row_adj: &[u32],
    row_off: &[u32],
) -> (Vec<u32>, Vec<u32>) {
    let rows = row_patch.len();
    let target = |j: usize, e: usize| {
        let slot = (row_adj[j] >> (8 * e)) & 0xff;
        (slot != NO_SLOT).then(|| row_off[row_patch[j] as usize] + slot)
    };
    let mut off = vec![0u32; rows + 1];
    for j in 0..rows {
        for e in 0..ADJ {
            if let Some(k) = target(j, e) {
                off[k as usize + 1] += 1;
            }
        }
    }
    for k in 0..rows {
        off[k + 1] += off[k];
    }
    let mut fill = off.clone();
    let mut items = vec![0u32; off[rows] as usize];
    for j in 0..rows {
        for e in 0..ADJ {
            if let Some(k) = target(j, e) {
                items[fill[k as usize] as usize] = j as u32;
                fill[k as usize] += 1;
            }
        }
    }
    (off, items)
}

/// `b` appended to the pending batch `a` (chunks are cut across layout blocks).
pub(super) fn merge(a: Option<PatchBatch>, b: PatchBatch) -> PatchBatch {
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
