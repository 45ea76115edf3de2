//! Patches (spec §1): r-ring vertex-sharing neighbourhoods in the spec's exact order, capped
//! at N slots, with in-patch edge adjacency and per-patch normalisation, packed N-strided so
//! the arrays upload to the GPU unchanged.

use crate::topology::Topology;
use glam::{DMat3, DVec3, Vec3};
use rayon::prelude::*;
use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};

/// Hashes a face index with one multiply (Fibonacci hashing). Patch building looks up a few
/// hundred faces per patch and SipHash was most of its time; face indices are not attacker
/// keys worth SipHash's flooding resistance (a crafted mesh can only slow its own denoise).
#[derive(Default)]
struct FaceHasher(u64);

impl Hasher for FaceHasher {
    fn finish(&self) -> u64 {
        self.0
    }
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.write_u64(b as u64);
        }
    }
    fn write_u32(&mut self, v: u32) {
        self.write_u64(v as u64);
    }
    fn write_u64(&mut self, v: u64) {
        self.0 = (self.0 ^ v).wrapping_mul(0x9e37_79b9_7f4a_7c15);
    }
}

/// Face index → value maps of one patch.
type FaceMap<V> = HashMap<u32, V, BuildHasherDefault<FaceHasher>>;

/// Sentinel for an empty slot (padding, or an unused adjacency entry).
pub const EMPTY: u32 = u32::MAX;
/// Adjacency entries per slot: the slot itself plus up to three edge neighbours.
pub const ADJ: usize = 4;
/// Features per slot: n^p (3), c^p (3), a^M/π (1).
pub const FEAT: usize = 7;

/// The face order of one patch: centre first, then each ring by distance and index.
///
/// Rings stop growing once N faces are collected (later rings would be cut anyway).
pub fn patch_faces(
    topo: &Topology,
    centroids: &[Vec3],
    center: u32,
    rings: usize,
    cap: usize,
) -> Vec<u32> {
    let mut faces = vec![center];
    let mut member: FaceMap<()> =
        FaceMap::with_capacity_and_hasher(cap.min(1024) * 2, Default::default());
    member.insert(center, ());
    let mut frontier = vec![center];
    let c0 = centroids[center as usize];
    for _ in 0..rings {
        if faces.len() >= cap {
            break;
        }
        let mut ring: Vec<u32> = Vec::new();
        for &f in &frontier {
            for &g in topo.face_vertex_neighbors.row(f as usize) {
                if member.insert(g, ()).is_none() {
                    ring.push(g);
                }
            }
        }
        // Distances in f64 so ties are real ties, broken by face index; each computed once.
        let mut keyed: Vec<(f64, u32)> = ring
            .iter()
            .map(|&g| {
                let d = centroids[g as usize]
                    .as_dvec3()
                    .distance_squared(c0.as_dvec3());
                (d, g)
            })
            .collect();
        keyed.sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        ring.clear();
        ring.extend(keyed.iter().map(|&(_, g)| g));
        faces.extend_from_slice(&ring);
        frontier = ring;
    }
    faces.truncate(cap);
    faces
}

/// A batch of patches, N-strided: slot `s` of patch `p` lives at `p * n + s`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PatchBatch {
    /// Slots per patch (N).
    pub n: usize,
    /// Centre face of each patch.
    pub centers: Vec<u32>,
    /// Number of valid slots of each patch (valid slots are a prefix).
    pub valid: Vec<u32>,
    /// Face in each slot, [`EMPTY`] for padding.
    pub faces: Vec<u32>,
    /// In-patch adjacency, [`ADJ`] slot indices per slot, [`EMPTY`]-padded; entry 0 is the slot itself.
    pub adj: Vec<u32>,
    /// Normalised features, [`FEAT`] per slot, zero for padding.
    pub feat: Vec<f32>,
}

impl PatchBatch {
    /// Number of patches.
    pub fn len(&self) -> usize {
        self.centers.len()
    }

    /// Whether the batch is empty.
    pub fn is_empty(&self) -> bool {
        self.centers.is_empty()
    }

    /// 1.0 for a valid slot, 0.0 for padding, N-strided.
    pub fn mask(&self) -> Vec<f32> {
        let mut m = vec![0.0; self.len() * self.n];
        for (p, &v) in self.valid.iter().enumerate() {
            m[p * self.n..p * self.n + v as usize].fill(1.0);
        }
        m
    }

    /// Patches `lo..hi` as a batch of their own.
    pub fn slice(&self, lo: usize, hi: usize) -> PatchBatch {
        let n = self.n;
        PatchBatch {
            n,
            centers: self.centers[lo..hi].to_vec(),
            valid: self.valid[lo..hi].to_vec(),
            faces: self.faces[lo * n..hi * n].to_vec(),
            adj: self.adj[lo * n * ADJ..hi * n * ADJ].to_vec(),
            feat: if self.feat.is_empty() {
                Vec::new()
            } else {
                self.feat[lo * n * FEAT..hi * n * FEAT].to_vec()
            },
        }
    }

    /// Total number of valid slots.
    pub fn total_valid(&self) -> usize {
        self.valid.iter().map(|&v| v as usize).sum()
    }
}

/// What patches are cut from: the mesh's current geometry and the a^M feature.
pub struct PatchSource<'a> {
    /// Mesh adjacency.
    pub topo: &'a Topology,
    /// Vertex positions.
    pub positions: &'a [Vec3],
    /// Faces.
    pub faces: &'a [[u32; 3]],
    /// Face normals of the (noisy) mesh.
    pub normals: &'a [Vec3],
    /// Face centroids.
    pub centroids: &'a [Vec3],
    /// Mean filtering angle a^M per face, radians.
    pub angle: &'a [f32],
}

/// The rotation of spec §1 step 3: minimal rotation taking unit `m` onto +z.
pub fn align_to_z(m: DVec3) -> DMat3 {
    let c = m.z; // m · z
    if c > 1.0 - 1e-9 {
        return DMat3::IDENTITY;
    }
    if c < -1.0 + 1e-9 {
        return DMat3::from_rotation_x(std::f64::consts::PI);
    }
    // Rodrigues with k = m × z (|k| = sin θ): R = I + [k]× + [k]×² (1 − cos θ) / sin² θ,
    // the form that stays accurate near θ = π, where 1 / (1 + cos θ) loses its digits.
    let k = m.cross(DVec3::Z);
    let kx = DMat3::from_cols(
        DVec3::new(0.0, k.z, -k.y),
        DVec3::new(-k.z, 0.0, k.x),
        DVec3::new(k.y, -k.x, 0.0),
    );
    DMat3::IDENTITY + kx + kx * kx * ((1.0 - c) / k.length_squared())
}

/// Builds the patches centred at `centers`, in parallel: layout and features.
pub fn build(src: &PatchSource, centers: &[u32], rings: usize, n: usize) -> PatchBatch {
    let mut b = layout(src.topo, src.centroids, centers, rings, n);
    fill_features(&mut b, src);
    b
}

/// The membership, order and adjacency of the patches centred at `centers` (no features):
/// what the pipeline fixes once per mesh, from the input geometry.
pub fn layout(
    topo: &Topology,
    centroids: &[Vec3],
    centers: &[u32],
    rings: usize,
    n: usize,
) -> PatchBatch {
    let per: Vec<(u32, Vec<u32>, Vec<u32>)> = centers
        .par_iter()
        .map(|&c| one_layout(topo, centroids, c, rings, n))
        .collect();
    let mut b = PatchBatch {
        n,
        centers: centers.to_vec(),
        valid: Vec::with_capacity(centers.len()),
        faces: Vec::with_capacity(centers.len() * n),
        adj: Vec::with_capacity(centers.len() * n * ADJ),
        feat: Vec::new(),
    };
    for (valid, faces, adj) in per {
        b.valid.push(valid);
        b.faces.extend(faces);
        b.adj.extend(adj);
    }
    b
}

/// Computes the normalised features of every patch of `batch` from `src` (spec §1).
pub fn fill_features(batch: &mut PatchBatch, src: &PatchSource) {
    let n = batch.n;
    let mut feat = vec![0.0f32; batch.len() * n * FEAT];
    feat.par_chunks_mut(n * FEAT)
        .enumerate()
        .for_each(|(p, out)| {
            let v = batch.valid[p] as usize;
            patch_features(src, batch.centers[p], &batch.faces[p * n..p * n + v], out);
        });
    batch.feat = feat;
}

fn one_layout(
    topo: &Topology,
    centroids: &[Vec3],
    center: u32,
    rings: usize,
    n: usize,
) -> (u32, Vec<u32>, Vec<u32>) {
    let list = patch_faces(topo, centroids, center, rings, n);
    let valid = list.len();
    let slot: FaceMap<u32> = list
        .iter()
        .enumerate()
        .map(|(s, &f)| (f, s as u32))
        .collect();
    let mut faces = vec![EMPTY; n];
    faces[..valid].copy_from_slice(&list);
    let mut adj = vec![EMPTY; n * ADJ];
    let mut nb: Vec<u32> = Vec::with_capacity(ADJ);
    for (s, &f) in list.iter().enumerate() {
        nb.clear();
        nb.extend(
            topo.face_edge_neighbors
                .row(f as usize)
                .iter()
                .filter_map(|g| slot.get(g).copied()),
        );
        nb.sort_unstable();
        nb.truncate(ADJ - 1);
        adj[s * ADJ] = s as u32;
        adj[s * ADJ + 1..s * ADJ + 1 + nb.len()].copy_from_slice(&nb);
    }
    (valid as u32, faces, adj)
}

/// Features of one patch (`list` = its valid faces, centre first) into `feat` (N·FEAT floats).
fn patch_features(src: &PatchSource, center: u32, list: &[u32], feat: &mut [f32]) {
    // Normalisation in f64: translate, scale by the vertex box, rotate the mean normal to +z.
    let ci = src.centroids[center as usize].as_dvec3();
    let (mut lo, mut hi) = (DVec3::splat(f64::MAX), DVec3::splat(f64::MIN));
    let mut m = DVec3::ZERO;
    for &f in list {
        for v in src.faces[f as usize] {
            let p = src.positions[v as usize].as_dvec3() - ci;
            lo = lo.min(p);
            hi = hi.max(p);
        }
        m += src.normals[f as usize].as_dvec3();
    }
    let side = (hi - lo).max_element();
    let s = if side > 0.0 { 1.0 / side } else { 1.0 };
    // A patch whose normals cancel has no mean direction: leave it unrotated.
    let r = if m.length() > 1e-12 {
        align_to_z(m.normalize())
    } else {
        DMat3::IDENTITY
    };
    for (k, &f) in list.iter().enumerate() {
        let np = r * src.normals[f as usize].as_dvec3();
        let cp = r * ((src.centroids[f as usize].as_dvec3() - ci) * s);
        let o = k * FEAT;
        feat[o..o + 3].copy_from_slice(&np.as_vec3().to_array());
        feat[o + 3..o + 6].copy_from_slice(&cp.as_vec3().to_array());
        feat[o + 6] = src.angle[f as usize] / std::f32::consts::PI;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn align_to_z_cases() {
        for m in [
            DVec3::new(1.0, 2.0, 3.0).normalize(),
            DVec3::X,
            -DVec3::Z,
            DVec3::Z,
            DVec3::new(0.0, 1e-3, -1.0).normalize(),
        ] {
            let r = align_to_z(m);
            assert!((r * m - DVec3::Z).length() < 1e-9, "{m} -> {}", r * m);
            assert!((r.determinant() - 1.0).abs() < 1e-9);
        }
        assert_eq!(
            align_to_z(-DVec3::Z),
            DMat3::from_rotation_x(std::f64::consts::PI)
        );
    }
}
