//! Normal filtering and vertex updating on the CPU: the vertex update every method shares
//! (spec §5), and the two classic baselines FCL is measured against — bilateral normal
//! filtering (Zheng et al. 2011, local scheme) and Taubin λ|μ smoothing (Taubin 1995).

use crate::mesh::{face_centroids, Mesh};
use crate::topology::Topology;
use glam::Vec3;
use rayon::prelude::*;

/// Spec §5, Eq. 7: `iters` Jacobi steps moving each vertex towards the planes of its faces,
/// `normals` held fixed, centroids recomputed every step. Vertices flagged in `fixed` (and
/// isolated vertices) stay where they are.
///
/// With `tangential` > 0 (a deviation, docs/method.md) each step also moves an interior
/// vertex that share of the way towards its ring mean (the [`relax_tangential`] offset, from
/// the same step's input) along the surface as its faces' filtered normals describe it: in
/// their plane, along a crease, not at all on a corner ([`along_creases`]). Vertices that
/// noise slid along the surface spread out while the normal term pulls them onto the
/// planes; 0 is the spec's update.
pub fn update_vertices(
    positions: &mut [Vec3],
    faces: &[[u32; 3]],
    topo: &Topology,
    normals: &[Vec3],
    iters: usize,
    fixed: Option<&[bool]>,
    tangential: f32,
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
            let mut y = p + d / fs.len() as f32;
            if tangential > 0.0 {
                if let Some((_, r)) = ring_offset(cur, faces, topo, v) {
                    y += tangential * along_creases(r, fs.iter().map(|&f| normals[f as usize]));
                }
            }
            *out = y;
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
        0.0,
    );
    out
}

/// Parameters of Taubin λ|μ smoothing with uniform ("umbrella") weights.
#[derive(Clone, Debug, PartialEq)]
pub struct TaubinParams {
    /// Shrinking step factor λ > 0.
    pub lambda: f32,
    /// Inflating step factor μ < −λ.
    pub mu: f32,
    /// Steps; each is one λ pass and one μ pass.
    pub steps: usize,
}

impl Default for TaubinParams {
    /// MeshLab's defaults: λ = 0.5, μ = −0.53, 10 steps.
    fn default() -> Self {
        Self {
            lambda: 0.5,
            mu: -0.53,
            steps: 10,
        }
    }
}

/// Each vertex's distinct edge neighbours.
pub fn vertex_neighbors(mesh: &Mesh) -> Vec<Vec<u32>> {
    let mut nb = vec![Vec::new(); mesh.num_vertices()];
    for &[a, b, c] in &mesh.faces {
        for (u, v) in [(a, b), (b, c), (c, a)] {
            if u != v {
                nb[u as usize].push(v);
                nb[v as usize].push(u);
            }
        }
    }
    for row in &mut nb {
        row.sort_unstable();
        row.dedup();
    }
    nb
}

/// Taubin smoothing: `steps` times, `p += λ·L(p)` then `p += μ·L(p)`, where `L(p)_i` is the
/// mean of the edge neighbours minus `p_i`. Every vertex moves in every direction — which is
/// what undoes noise that slid vertices along the surface, where normal filters cannot see it.
/// Isolated vertices stay.
pub fn taubin(mesh: &Mesh, params: &TaubinParams) -> Mesh {
    let nb = vertex_neighbors(mesh);
    let mut p = mesh.positions.clone();
    let mut next = p.clone();
    for _ in 0..params.steps {
        for f in [params.lambda, params.mu] {
            let cur = &p;
            next.par_iter_mut().enumerate().for_each(|(v, out)| {
                let row = &nb[v];
                *out = if row.is_empty() {
                    cur[v]
                } else {
                    let mean =
                        row.iter().map(|&u| cur[u as usize]).sum::<Vec3>() / row.len() as f32;
                    cur[v] + f * (mean - cur[v])
                };
            });
            std::mem::swap(&mut p, &mut next);
        }
    }
    Mesh {
        positions: p,
        faces: mesh.faces.clone(),
    }
}

/// Share of the way [`relax_tangential`] moves a vertex towards its neighbours' mean (the
/// GPU's `RELAX_ALPHA`).
pub const RELAX_ALPHA: f32 = 0.5;

/// One tangential relaxation step (Jacobi): each vertex moves [`RELAX_ALPHA`] of the way
/// towards the mean of its ring with the component along its area-weighted vertex normal
/// removed, so the surface keeps its shape while vertices that noise slid along it spread out
/// again. The ring mean is taken over the incident faces' other two corners (on a manifold
/// interior vertex every edge neighbour appears twice: the uniform umbrella), the same walk
/// as the GPU's `relax.wgsl`. Boundary and isolated vertices stay.
pub fn relax_tangential(positions: &mut [Vec3], faces: &[[u32; 3]], topo: &Topology) {
    let cur = positions.to_vec();
    positions.par_iter_mut().enumerate().for_each(|(v, out)| {
        if let Some((n, d)) = ring_offset(&cur, faces, topo, v) {
            *out = cur[v] + RELAX_ALPHA * (d - n * n.dot(d));
        }
    });
}

/// Sine of the angle between a face normal and the directions already held by
/// [`along_creases`] from which that normal counts as another side of a crease (15°: a
/// dihedral of about 30° between two smooth sides).
pub const CREASE_SIN: f32 = 0.5;

/// `d` with its components along the vertex's constrained directions removed: the mean of
/// `normals` (its incident faces' filtered normals) first, then each normal's part
/// orthogonal to those held when that part reaches [`CREASE_SIN`] (at most three). On a
/// smooth patch that is the tangent plane; on a crease the vertex may slide along the crease
/// line only, at a corner not at all. The GPU's `vertex_update.wgsl` walks the same order.
pub fn along_creases(d: Vec3, normals: impl Iterator<Item = Vec3> + Clone) -> Vec3 {
    let mean = normals.clone().sum::<Vec3>().normalize_or_zero();
    if mean == Vec3::ZERO {
        return Vec3::ZERO;
    }
    let mut basis = [mean, Vec3::ZERO, Vec3::ZERO];
    let mut held = 1;
    for n in normals {
        if held == 3 {
            break;
        }
        let mut r = n;
        for b in &basis[..held] {
            r -= *b * b.dot(n);
        }
        let len = r.length();
        if len >= CREASE_SIN {
            basis[held] = r / len;
            held += 1;
        }
    }
    let mut out = d;
    for b in &basis[..held] {
        out -= *b * b.dot(d);
    }
    out
}

/// Vertex `v`'s area-weighted unit normal and the offset from it to its ring mean (the
/// incident faces' other corners), or `None` for boundary and isolated vertices: the walk
/// [`relax_tangential`] and the tangential-noise signal share.
pub fn ring_offset(
    p: &[Vec3],
    faces: &[[u32; 3]],
    topo: &Topology,
    v: usize,
) -> Option<(Vec3, Vec3)> {
    let fs = topo.vertex_faces.row(v);
    if fs.is_empty() || topo.boundary_vertex[v] {
        return None;
    }
    let (mut n, mut sum) = (Vec3::ZERO, Vec3::ZERO);
    for &f in fs {
        let [a, b, c] = faces[f as usize].map(|i| p[i as usize]);
        n += (b - a).cross(c - a);
        sum += a + b + c - p[v];
    }
    Some((n.normalize_or_zero(), sum / (2 * fs.len()) as f32 - p[v]))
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
            0.0,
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
    fn tangential_relaxation_evens_a_plane_out_within_it() {
        let clean = procedural::grid(10, 10);
        let topo = Topology::new(&clean);
        let mut m = clean.clone();
        // Slide interior vertices within the plane z = 0.
        for (i, p) in m.positions.iter_mut().enumerate() {
            if !topo.boundary_vertex[i] {
                p.x += 0.02 * ((i * 7919 % 11) as f32 / 11.0 - 0.5);
                p.y += 0.02 * ((i * 104729 % 13) as f32 / 13.0 - 0.5);
            }
        }
        let spread = |m: &Mesh| {
            m.positions
                .iter()
                .zip(&clean.positions)
                .map(|(a, b)| a.distance(*b))
                .sum::<f32>()
        };
        let before = spread(&m);
        let moved = m.clone();
        for _ in 0..5 {
            relax_tangential(&mut m.positions, &m.faces, &topo);
        }
        assert!(spread(&m) < 0.5 * before, "{} vs {before}", spread(&m));
        for (i, (a, b)) in m.positions.iter().zip(&moved.positions).enumerate() {
            assert!(a.z.abs() < 1e-6, "left the plane: {a}");
            if topo.boundary_vertex[i] {
                assert_eq!(a, b, "boundary vertex {i} moved");
            }
        }
    }

    #[test]
    fn taubin_matches_two_steps_by_hand() {
        // A tetrahedron: every vertex neighbours the other three, so L(p)_i = c − p_i·4/3 + ...
        // computed here by hand from the mean of the other three.
        let m = Mesh {
            positions: vec![
                Vec3::new(0.0, 0.0, 0.0),
                Vec3::new(3.0, 0.0, 0.0),
                Vec3::new(0.0, 3.0, 0.0),
                Vec3::new(0.0, 0.0, 3.0),
            ],
            faces: vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]],
        };
        let params = TaubinParams {
            lambda: 0.5,
            mu: -0.5,
            steps: 2,
        };
        // With centroid c = (0.75, 0.75, 0.75), the mean of the others is (4c − p)/3, so
        // L(p) = 4(c − p)/3 and each pass scales p − c by (1 − 4f/3): λ 0.5 → 1/3, μ −0.5 → 5/3.
        // Two steps: (1/3 · 5/3)² = 25/81.
        let c = Vec3::splat(0.75);
        let want: Vec<Vec3> = m
            .positions
            .iter()
            .map(|&p| c + (p - c) * (25.0 / 81.0))
            .collect();
        let got = taubin(&m, &params).positions;
        for (g, w) in got.iter().zip(&want) {
            assert!((*g - *w).length() < 1e-5, "{g} vs {w}");
        }
        // And by plain loops for one λ pass on a path-shaped open strip, vertex 0 by hand:
        let strip = Mesh {
            positions: vec![Vec3::ZERO, Vec3::X, Vec3::Y, Vec3::new(1.0, 1.0, 1.0)],
            faces: vec![[0, 1, 2], [1, 3, 2]],
        };
        let one = taubin(
            &strip,
            &TaubinParams {
                lambda: 0.5,
                mu: 0.0,
                steps: 1,
            },
        );
        // Vertex 0's neighbours are 1 and 2: mean (0.5, 0.5, 0), half way there.
        assert_eq!(one.positions[0], Vec3::new(0.25, 0.25, 0.0));
        // Vertex 3's neighbours are 1 and 2: mean (0.5, 0.5, 0); from (1, 1, 1) half way.
        assert_eq!(one.positions[3], Vec3::new(0.75, 0.75, 0.5));
    }

    /// Vertices slid along a plane (noise inside the surface only): the plain update, whose
    /// steps follow the face normals, leaves them where they are; a tangential share spreads
    /// them back towards the even grid and keeps them on the plane; boundary vertices stay.
    #[test]
    fn a_tangential_share_spreads_vertices_slid_along_the_surface() {
        let clean = procedural::grid(12, 12);
        let topo = Topology::new(&clean);
        let mut slid = clean.clone();
        for (i, p) in slid.positions.iter_mut().enumerate() {
            if !topo.boundary_vertex[i] {
                let h = (i * 7919 % 17) as f32 / 17.0 - 0.5;
                let g = (i * 104_729 % 13) as f32 / 13.0 - 0.5;
                *p += Vec3::new(0.3 * h, 0.3 * g, 0.0);
            }
        }
        let normals = clean.face_normals();
        let off_grid = |m: &[Vec3]| -> f32 {
            m.iter()
                .zip(&clean.positions)
                .map(|(a, b)| a.distance(*b))
                .sum()
        };
        let run = |t: f32| {
            let mut p = slid.positions.clone();
            update_vertices(&mut p, &clean.faces, &topo, &normals, 20, None, t);
            p
        };
        let (plain, spread) = (run(0.0), run(0.25));
        let before = off_grid(&slid.positions);
        assert!((off_grid(&plain) - before).abs() < 1e-3 * before);
        assert!(
            off_grid(&spread) < 0.5 * before,
            "{} vs {before}",
            off_grid(&spread)
        );
        for (i, (p, q)) in spread.iter().zip(&slid.positions).enumerate() {
            assert!(p.z.abs() < 1e-6, "vertex {i} left the plane: {p}");
            if topo.boundary_vertex[i] {
                assert_eq!(p, q, "boundary vertex {i} moved");
            }
        }
    }

    /// A smooth ring keeps its tangent plane, a crease its line, a corner nothing; normals
    /// within 15° of the mean count as one side.
    #[test]
    fn along_creases_keeps_the_tangent_plane_the_crease_line_or_nothing() {
        let d = Vec3::new(0.3, -0.2, 0.5);
        let tilt = |deg: f32| Vec3::new(deg.to_radians().sin(), 0.0, deg.to_radians().cos());
        let smooth = along_creases(d, [tilt(5.0), tilt(-5.0), Vec3::Z].into_iter());
        assert!(smooth.z.abs() < 1e-6 && (smooth.truncate() - d.truncate()).length() < 1e-6);
        let crease = along_creases(d, [Vec3::X, Vec3::X, Vec3::Z, Vec3::Z].into_iter());
        assert!(
            (crease - Vec3::new(0.0, -0.2, 0.0)).length() < 1e-6,
            "{crease}"
        );
        let corner = along_creases(d, [Vec3::X, Vec3::Y, Vec3::Z].into_iter());
        assert!(corner.length() < 1e-6, "{corner}");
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
