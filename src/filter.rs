//! Normal filtering and vertex updating on the CPU: the vertex update every method shares
//! (spec §5) and bilateral normal filtering (Zheng et al. 2011, local scheme), the classic
//! baseline FCL is measured against.

use crate::mesh::{face_centroids, Mesh};
use crate::topology::Topology;
use glam::Vec3;
use rayon::prelude::*;

/// Spec §5, Eq. 7: `iters` Jacobi steps moving each vertex towards the planes of its faces,
/// `normals` held fixed, centroids recomputed every step. Vertices flagged in `fixed` (and
/// isolated vertices) stay where they are.
pub fn update_vertices(
    positions: &mut [Vec3],
    faces: &[[u32; 3]],
    topo: &Topology,
    normals: &[Vec3],
    iters: usize,
    fixed: Option<&[bool]>,
) {
    let mut next = positions.to_vec();
    for _ in 0..iters {
        let c = face_centroids(positions, faces);
        let cur = &*positions;
        next.par_iter_mut().enumerate().for_each(|(v, out)| {
            let fs = topo.vertex_faces.row(v);
            if fs.is_empty() || fixed.is_some_and(|f| f[v]) {
                *out = cur[v];
                return;
            }
            let p = cur[v];
            let mut d = Vec3::ZERO;
            for &f in fs {
                let n = normals[f as usize];
                d += n * n.dot(c[f as usize] - p);
            }
            *out = p + d / fs.len() as f32;
        });
        positions.copy_from_slice(&next);
    }
}

/// Parameters of bilateral normal filtering.
#[derive(Clone, Debug, PartialEq)]
pub struct BnfParams {
    /// σ_c as a multiple of the mean centroid distance of edge-adjacent faces.
    pub sigma_c_scale: f32,
    /// σ_r, the range (normal difference) width.
    pub sigma_r: f32,
    /// Normal filtering iterations (centroids fixed).
    pub normal_iters: usize,
    /// Vertex update iterations (boundary vertices fixed).
    pub vertex_iters: usize,
}

impl Default for BnfParams {
    fn default() -> Self {
        Self {
            sigma_c_scale: 1.0,
            sigma_r: 0.35,
            normal_iters: 20,
            vertex_iters: 10,
        }
    }
}

/// Mean distance between the centroids of edge-adjacent faces (each pair counted once).
pub fn mean_adjacent_centroid_distance(centroids: &[Vec3], topo: &Topology) -> f32 {
    let (sum, n) = (0..centroids.len())
        .into_par_iter()
        .map(|f| {
            let mut s = 0.0f64;
            let mut n = 0usize;
            for &g in topo.face_edge_neighbors.row(f) {
                if (g as usize) > f {
                    s += centroids[f].distance(centroids[g as usize]) as f64;
                    n += 1;
                }
            }
            (s, n)
        })
        .reduce(|| (0.0, 0), |a, b| (a.0 + b.0, a.1 + b.1));
    if n == 0 {
        0.0
    } else {
        (sum / n as f64) as f32
    }
}

/// Filters face normals bilaterally; returns the filtered normals.
///
/// Neighbours are the faces sharing a vertex with the face (the face itself excluded),
/// weighted by `A_j · G(|c_i − c_j|; σ_c) · G(|n_i − n_j|; σ_r)`. The spatial part is fixed
/// (centroids do not move) and computed once; only the range part changes per iteration.
pub fn bilateral_normals(mesh: &Mesh, topo: &Topology, params: &BnfParams) -> Vec<Vec3> {
    let c = mesh.face_centroids();
    let areas = mesh.face_areas();
    let sigma_c = params.sigma_c_scale * mean_adjacent_centroid_distance(&c, topo);
    let nb = &topo.face_vertex_neighbors;
    let inv2c = if sigma_c > 0.0 {
        1.0 / (2.0 * sigma_c * sigma_c)
    } else {
        0.0
    };
    let spatial: Vec<f32> = (0..mesh.num_faces())
        .into_par_iter()
        .flat_map_iter(|f| {
            let ci = c[f];
            nb.row(f).iter().map(move |&g| (ci, g))
        })
        .map(|(ci, g)| areas[g as usize] * (-(ci.distance_squared(c[g as usize])) * inv2c).exp())
        .collect();
    let inv2r = 1.0 / (2.0 * params.sigma_r * params.sigma_r);
    let mut n = mesh.face_normals();
    let mut next = n.clone();
    for _ in 0..params.normal_iters {
        let cur = &n;
        next.par_iter_mut().enumerate().for_each(|(f, out)| {
            let ni = cur[f];
            let lo = nb.offsets[f] as usize;
            let mut acc = Vec3::ZERO;
            for (k, &g) in nb.row(f).iter().enumerate() {
                let nj = cur[g as usize];
                acc += nj * (spatial[lo + k] * (-(ni.distance_squared(nj)) * inv2r).exp());
            }
            let len = acc.length();
            *out = if len > 1e-12 { acc / len } else { ni };
        });
        std::mem::swap(&mut n, &mut next);
    }
    n
}

/// Bilateral normal filtering followed by the vertex update (boundary vertices fixed).
pub fn bnf(mesh: &Mesh, params: &BnfParams) -> Mesh {
    let topo = Topology::new(mesh);
    bnf_with(mesh, &topo, params)
}

/// [`bnf`] with a precomputed topology.
pub fn bnf_with(mesh: &Mesh, topo: &Topology, params: &BnfParams) -> Mesh {
    let normals = bilateral_normals(mesh, topo, params);
    let mut out = mesh.clone();
    update_vertices(
        &mut out.positions,
        &mesh.faces,
        topo,
        &normals,
        params.vertex_iters,
        Some(&topo.boundary_vertex),
    );
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{metrics, noise, procedural};

    #[test]
    fn vertex_update_with_true_normals_restores_a_plane() {
        let clean = procedural::grid(12, 12);
        let topo = Topology::new(&clean);
        let mut noisy = clean.clone();
        for (i, p) in noisy.positions.iter_mut().enumerate() {
            if !topo.boundary_vertex[i] {
                p.z += 0.05 * ((i * 7919 % 13) as f32 / 13.0 - 0.5);
            }
        }
        let normals = clean.face_normals();
        let before: f32 = noisy.positions.iter().map(|p| p.z.abs()).sum();
        update_vertices(
            &mut noisy.positions,
            &clean.faces,
            &topo,
            &normals,
            30,
            Some(&topo.boundary_vertex),
        );
        let interior: f32 = noisy
            .positions
            .iter()
            .zip(&topo.boundary_vertex)
            .filter(|(_, &b)| !b)
            .map(|(p, _)| p.z.abs())
            .sum();
        assert!(interior < 0.1 * before, "{interior} vs {before}");
    }

    #[test]
    fn bnf_halves_the_angle_error_on_a_cube() {
        let clean = procedural::cube(16);
        let noisy = noise::add_noise(
            &clean,
            &noise::NoiseSpec {
                gaussian: 0.2,
                seed: 1,
                ..Default::default()
            },
        );
        let out = bnf(&noisy, &BnfParams::default());
        let (before, _) = metrics::angle_error(&noisy, &clean);
        let (after, _) = metrics::angle_error(&out, &clean);
        assert!(after < 0.5 * before, "E_a {before} -> {after}");
    }
}
