//! Per-face inputs and training targets of the FCL network: the mean-filter mesh M^M and
//! angle a^M (spec §2), category labels and coefficient targets (spec §6).

use crate::filter::update_vertices;
use crate::mesh::face_normals;
use crate::patch::patch_faces;
use crate::topology::Topology;
use crate::Mesh;
use glam::Vec3;
use rayon::prelude::*;

/// Spec §2: `iters` rounds of (edge-neighbour mean of the current face normals, then one
/// vertex update with them). Returns the face normals n^M of the result.
pub fn mean_filter_normals(mesh: &Mesh, topo: &Topology, iters: usize) -> Vec<Vec3> {
    let mut pos = mesh.positions.clone();
    for _ in 0..iters {
        let n = face_normals(&pos, &mesh.faces);
        let filtered: Vec<Vec3> = (0..n.len())
            .into_par_iter()
            .map(|f| {
                let mut s = n[f];
                for &g in topo.face_edge_neighbors.row(f) {
                    s += n[g as usize];
                }
                // The mean's direction: dividing by the count does not change it.
                s.normalize_or_zero()
            })
            .collect();
        update_vertices(&mut pos, &mesh.faces, topo, &filtered, 1, None, 0.0);
    }
    face_normals(&pos, &mesh.faces)
}

/// a^M per face in radians: the angle between the noisy normal and the mean-filter normal
/// (0 for degenerate faces).
pub fn mean_filter_angle(noisy_normals: &[Vec3], mean_normals: &[Vec3]) -> Vec<f32> {
    noisy_normals
        .par_iter()
        .zip(mean_normals)
        .map(|(a, b)| {
            if *a == Vec3::ZERO || *b == Vec3::ZERO {
                0.0
            } else {
                a.dot(*b).clamp(-1.0, 1.0).acos()
            }
        })
        .collect()
}

/// Category thresholds in degrees (spec §6): ≤ 20 smooth, ≤ 50 curved, ≤ 80 small edge, else large edge.
pub const CATEGORY_DEGREES: [f32; 3] = [20.0, 50.0, 80.0];

/// Category label (0..4) of every face of the CLEAN mesh: from the largest angle between the
/// clean normals of any two faces of its 2-ring patch (uncapped, the face included).
pub fn category_labels(clean: &Mesh, topo: &Topology) -> Vec<u8> {
    let n = clean.face_normals();
    let c = clean.face_centroids();
    (0..clean.num_faces() as u32)
        .into_par_iter()
        .map(|f| {
            let ring = patch_faces(topo, &c, f, 2, usize::MAX);
            // Largest angle = smallest dot product over all pairs of non-degenerate normals.
            let ns: Vec<Vec3> = ring
                .iter()
                .map(|&g| n[g as usize])
                .filter(|v| *v != Vec3::ZERO)
                .collect();
            let mut min_dot = 1.0f32;
            for (i, a) in ns.iter().enumerate() {
                for b in &ns[i + 1..] {
                    min_dot = min_dot.min(a.dot(*b));
                }
            }
            let deg = min_dot.clamp(-1.0, 1.0).acos().to_degrees();
            CATEGORY_DEGREES.iter().filter(|&&t| deg > t).count() as u8
        })
        .collect()
}

/// Coefficient targets ŵ^n = 1 − angle(noisy, clean)/π per face (spec §6).
pub fn coefficient_targets(noisy_normals: &[Vec3], clean_normals: &[Vec3]) -> Vec<f32> {
    noisy_normals
        .iter()
        .zip(clean_normals)
        .map(|(a, b)| 1.0 - a.dot(*b).clamp(-1.0, 1.0).acos() / std::f32::consts::PI)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::procedural;

    #[test]
    fn mean_filter_of_a_plane_stays_flat_with_zero_angle() {
        let m = procedural::grid(10, 10);
        let topo = Topology::new(&m);
        let nm = mean_filter_normals(&m, &topo, 20);
        let a = mean_filter_angle(&m.face_normals(), &nm);
        assert!(nm.iter().all(|n| (*n - Vec3::Z).length() < 1e-6));
        assert!(
            a.iter().all(|&x| x.abs() < 1e-3),
            "{:?}",
            a.iter().cloned().fold(0.0f32, f32::max)
        );
    }

    #[test]
    fn labels_on_a_cube() {
        // Cube side faces far from edges are smooth; faces at edges and corners see 90°.
        let m = procedural::cube(8);
        let topo = Topology::new(&m);
        let l = category_labels(&m, &topo);
        let c = m.face_centroids();
        for (f, &lab) in l.iter().enumerate() {
            let near_edge = c[f].abs().to_array().iter().filter(|&&x| x > 0.5).count() >= 2;
            if near_edge {
                assert_eq!(lab, 3, "face {f} at {:?}", c[f]);
            }
        }
        assert!(l.contains(&0) && l.contains(&3));
    }

    #[test]
    fn targets_are_one_for_clean_normals() {
        let n = vec![Vec3::Z, Vec3::X];
        assert_eq!(coefficient_targets(&n, &n), vec![1.0, 1.0]);
        let t = coefficient_targets(&[Vec3::Z], &[-Vec3::Z]);
        assert!(t[0].abs() < 1e-6);
    }
}
