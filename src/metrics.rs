//! Error metrics (spec §7): E_a (face-normal angle), E_v (vertex to nearest clean vertex) and
//! E_s (vertex to clean surface), with a small BVH for the nearest-neighbour queries.

use crate::mesh::Mesh;
use crate::{Error, Result};
use glam::Vec3;
use rayon::prelude::*;

/// The three errors of a denoised mesh against its clean original.
#[derive(Clone, Debug, PartialEq)]
pub struct Scores {
    /// Mean face-normal angle error in degrees.
    pub e_a: f64,
    /// Mean distance to the nearest clean vertex, in units of the clean bounding-box diagonal.
    pub e_v: f64,
    /// Mean distance to the clean surface, same units.
    pub e_s: f64,
    /// Faces skipped by E_a because they are degenerate in either mesh.
    pub skipped_faces: usize,
}

/// Scores `denoised` against `clean` (same connectivity required for E_a).
pub fn evaluate(denoised: &Mesh, clean: &Mesh) -> Result<Scores> {
    if denoised.faces != clean.faces {
        return Err(Error::Invalid(format!(
            "the meshes differ in connectivity ({} vs {} faces, or another order): E_a needs the same faces",
            denoised.num_faces(),
            clean.num_faces()
        )));
    }
    let (e_a, skipped_faces) = angle_error(denoised, clean);
    Ok(Scores {
        e_a,
        e_v: vertex_error(denoised, clean),
        e_s: surface_error(denoised, clean),
        skipped_faces,
    })
}

/// E_a in degrees and the number of degenerate faces skipped.
pub fn angle_error(denoised: &Mesh, clean: &Mesh) -> (f64, usize) {
    let a = denoised.face_normals();
    let b = clean.face_normals();
    angle_error_normals(&a, &b)
}

/// The angle between two face normals in degrees, `None` when either is zero (a degenerate
/// face).
pub fn normal_angle_deg(x: Vec3, y: Vec3) -> Option<f64> {
    if x == Vec3::ZERO || y == Vec3::ZERO {
        return None;
    }
    // atan2 of |a×b| and a·b stays accurate near 0°, where acos of an f32 dot does not.
    let (x, y) = (x.as_dvec3(), y.as_dvec3());
    Some(x.cross(y).length().atan2(x.dot(y)).to_degrees())
}

/// E_a for given normal sets (zero normals are degenerate faces and are skipped).
pub fn angle_error_normals(a: &[Vec3], b: &[Vec3]) -> (f64, usize) {
    let mut sum = 0.0f64;
    let mut n = 0usize;
    for d in a
        .iter()
        .zip(b)
        .filter_map(|(&x, &y)| normal_angle_deg(x, y))
    {
        sum += d;
        n += 1;
    }
    (if n > 0 { sum / n as f64 } else { 0.0 }, a.len() - n)
}

/// E_v: mean distance of every denoised vertex to its nearest clean vertex, / clean bbox diagonal.
pub fn vertex_error(denoised: &Mesh, clean: &Mesh) -> f64 {
    let d = clean.bbox_diagonal().max(f32::MIN_POSITIVE);
    let pts: Vec<Vec3> = clean.positions.iter().map(|&p| p / d).collect();
    let bvh = Bvh::new(&pts.iter().map(|&p| (p, p)).collect::<Vec<_>>());
    mean_par(&denoised.positions, |q| {
        let q = q / d;
        bvh.nearest(q, |i| pts[i].distance_squared(q)).0.sqrt() as f64
    })
}

/// E_s: mean distance of every denoised vertex to the clean surface, / clean bbox diagonal.
pub fn surface_error(denoised: &Mesh, clean: &Mesh) -> f64 {
    let d = clean.bbox_diagonal().max(f32::MIN_POSITIVE);
    let tris: Vec<[Vec3; 3]> = (0..clean.num_faces())
        .map(|f| clean.corners(f).map(|p| p / d))
        .collect();
    let boxes: Vec<(Vec3, Vec3)> = tris
        .iter()
        .map(|t| (t[0].min(t[1]).min(t[2]), t[0].max(t[1]).max(t[2])))
        .collect();
    let bvh = Bvh::new(&boxes);
    mean_par(&denoised.positions, |q| {
        let q = q / d;
        bvh.nearest(q, |i| {
            let t = &tris[i];
            closest_point_on_triangle(q, t[0], t[1], t[2]).distance_squared(q)
        })
        .0
        .sqrt() as f64
    })
}

fn mean_par(pts: &[Vec3], f: impl Fn(Vec3) -> f64 + Sync) -> f64 {
    if pts.is_empty() {
        return 0.0;
    }
    pts.par_iter().map(|&p| f(p)).sum::<f64>() / pts.len() as f64
}

/// Closest point to `p` on triangle `abc` (Ericson, Real-Time Collision Detection §5.1.5).
pub fn closest_point_on_triangle(p: Vec3, a: Vec3, b: Vec3, c: Vec3) -> Vec3 {
    let ab = b - a;
    let ac = c - a;
    let ap = p - a;
    let d1 = ab.dot(ap);
    let d2 = ac.dot(ap);
    if d1 <= 0.0 && d2 <= 0.0 {
        return a;
    }
    let bp = p - b;
    let d3 = ab.dot(bp);
    let d4 = ac.dot(bp);
    if d3 >= 0.0 && d4 <= d3 {
        return b;
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        let den = d1 - d3;
        return if den > 0.0 { a + ab * (d1 / den) } else { a };
    }
    let cp = p - c;
    let d5 = ab.dot(cp);
    let d6 = ac.dot(cp);
    if d6 >= 0.0 && d5 <= d6 {
        return c;
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        let den = d2 - d6;
        return if den > 0.0 { a + ac * (d2 / den) } else { a };
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        let den = (d4 - d3) + (d5 - d6);
        return if den > 0.0 {
            b + (c - b) * ((d4 - d3) / den)
        } else {
            b
        };
    }
    let sum = va + vb + vc;
    if sum.abs() < f32::MIN_POSITIVE {
        // Degenerate triangle: fall back to the nearest corner.
        return [a, b, c]
            .into_iter()
            .min_by(|x, y| x.distance_squared(p).total_cmp(&y.distance_squared(p)))
            .unwrap();
    }
    let v = vb / sum;
    let w = vc / sum;
    a + ab * v + ac * w
}

/// A bounding-volume hierarchy over axis-aligned boxes, for nearest-item queries.
pub struct Bvh {
    nodes: Vec<Node>,
    items: Vec<u32>,
}

struct Node {
    lo: Vec3,
    hi: Vec3,
    /// Leaf: first item and count; inner: left child index (right = left + 1) and count 0.
    start: u32,
    count: u32,
}

const LEAF: usize = 4;

impl Bvh {
    /// Builds the hierarchy by median splits along the widest axis.
    pub fn new(boxes: &[(Vec3, Vec3)]) -> Self {
        let mut items: Vec<u32> = (0..boxes.len() as u32).collect();
        let centers: Vec<Vec3> = boxes.iter().map(|(l, h)| (*l + *h) * 0.5).collect();
        let mut nodes = vec![Node {
            lo: Vec3::ZERO,
            hi: Vec3::ZERO,
            start: 0,
            count: 0,
        }];
        let mut stack = vec![(0usize, 0usize, items.len())];
        while let Some((ni, s, e)) = stack.pop() {
            let (mut lo, mut hi) = (Vec3::splat(f32::MAX), Vec3::splat(f32::MIN));
            for &i in &items[s..e] {
                lo = lo.min(boxes[i as usize].0);
                hi = hi.max(boxes[i as usize].1);
            }
            nodes[ni].lo = lo;
            nodes[ni].hi = hi;
            if e - s <= LEAF {
                nodes[ni].start = s as u32;
                nodes[ni].count = (e - s) as u32;
                continue;
            }
            let ext = hi - lo;
            let axis = if ext.x >= ext.y && ext.x >= ext.z {
                0
            } else if ext.y >= ext.z {
                1
            } else {
                2
            };
            let mid = (s + e) / 2;
            items[s..e].select_nth_unstable_by(mid - s, |&a, &b| {
                centers[a as usize][axis].total_cmp(&centers[b as usize][axis])
            });
            let left = nodes.len();
            nodes.push(Node {
                lo,
                hi,
                start: 0,
                count: 0,
            });
            nodes.push(Node {
                lo,
                hi,
                start: 0,
                count: 0,
            });
            nodes[ni].start = left as u32;
            stack.push((left, s, mid));
            stack.push((left + 1, mid, e));
        }
        Self { nodes, items }
    }

    /// The item minimising `dist2(item)` (a squared distance to `q`): (that distance, item).
    pub fn nearest(&self, q: Vec3, dist2: impl Fn(usize) -> f32) -> (f32, usize) {
        let mut best = (f32::INFINITY, usize::MAX);
        if self.items.is_empty() {
            return best;
        }
        let box_d2 = |n: &Node| {
            let d = (n.lo - q).max(q - n.hi).max(Vec3::ZERO);
            d.length_squared()
        };
        let mut stack = vec![(0usize, box_d2(&self.nodes[0]))];
        while let Some((ni, d)) = stack.pop() {
            if d >= best.0 {
                continue;
            }
            let n = &self.nodes[ni];
            if n.count > 0 {
                for &it in &self.items[n.start as usize..(n.start + n.count) as usize] {
                    let dd = dist2(it as usize);
                    if dd < best.0 {
                        best = (dd, it as usize);
                    }
                }
            } else {
                let l = n.start as usize;
                let (dl, dr) = (box_d2(&self.nodes[l]), box_d2(&self.nodes[l + 1]));
                // Visit the nearer child first (pushed last).
                if dl < dr {
                    stack.push((l + 1, dr));
                    stack.push((l, dl));
                } else {
                    stack.push((l, dl));
                    stack.push((l + 1, dr));
                }
            }
        }
        best
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::procedural;
    use crate::rng::Rng;

    #[test]
    fn bvh_matches_brute_force() {
        let m = procedural::sphere(2);
        let mut rng = Rng::new(3);
        let tris: Vec<[Vec3; 3]> = (0..m.num_faces()).map(|f| m.corners(f)).collect();
        let boxes: Vec<_> = tris
            .iter()
            .map(|t| (t[0].min(t[1]).min(t[2]), t[0].max(t[1]).max(t[2])))
            .collect();
        let bvh = Bvh::new(&boxes);
        for _ in 0..200 {
            let q = Vec3::new(
                rng.normal() as f32,
                rng.normal() as f32,
                rng.normal() as f32,
            ) * 1.5;
            let d = |i: usize| {
                closest_point_on_triangle(q, tris[i][0], tris[i][1], tris[i][2]).distance_squared(q)
            };
            let brute = (0..tris.len()).map(d).fold(f32::INFINITY, f32::min);
            assert!((bvh.nearest(q, d).0 - brute).abs() < 1e-6);
        }
    }

    #[test]
    fn metrics_of_identical_and_shifted_meshes() {
        let m = procedural::sphere(3);
        let s = evaluate(&m, &m).unwrap();
        assert!(s.e_a < 1e-3 && s.e_v == 0.0 && s.e_s < 1e-7, "{s:?}");
        let mut moved = m.clone();
        for p in &mut moved.positions {
            *p *= 1.01; // radius 1 → 1.01: surface distance ≈ 0.01 / diagonal
        }
        let s = evaluate(&moved, &m).unwrap();
        let diag = m.bbox_diagonal() as f64;
        assert!(s.e_a < 1e-3);
        assert!((s.e_s - 0.01 / diag).abs() < 0.002 / diag, "{s:?}");
        assert!(s.e_v >= s.e_s);
    }

    #[test]
    fn closest_point_regions() {
        let (a, b, c) = (Vec3::ZERO, Vec3::X, Vec3::Y);
        let p = closest_point_on_triangle(Vec3::new(0.2, 0.2, 1.0), a, b, c);
        assert!(p.distance(Vec3::new(0.2, 0.2, 0.0)) < 1e-6);
        assert_eq!(
            closest_point_on_triangle(Vec3::new(-1.0, -1.0, 0.0), a, b, c),
            a
        );
        assert_eq!(
            closest_point_on_triangle(Vec3::new(0.5, -1.0, 0.0), a, b, c),
            Vec3::new(0.5, 0.0, 0.0)
        );
    }
}
