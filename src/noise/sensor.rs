//! The sensor-like noise kinds: smooth random fields along the normals (`corr`) or one
//! viewing direction (`view`), and a depth-sensor model along a virtual camera's rays
//! (`depth`).

use super::{random_unit, Sensor, SensorKind};
use super::{DEPTH_CAMERA_DISTANCE, DEPTH_STEP, DEPTH_STRIPE, DEPTH_STRIPE_PERIOD};
use crate::{mesh::Mesh, rng::Rng};
use glam::Vec3;

/// Random Fourier features in one smooth field: enough that the field looks Gaussian.
const FIELD_FEATURES: usize = 128;

/// A smooth random field of unit variance and correlation length `length` (a Gaussian
/// process with a squared-exponential kernel, approximated by random Fourier features).
struct Field {
    omega: Vec<Vec3>,
    phase: Vec<f32>,
}

impl Field {
    fn new(rng: &mut Rng, length: f32) -> Self {
        let omega = (0..FIELD_FEATURES)
            .map(|_| {
                Vec3::new(
                    rng.normal() as f32,
                    rng.normal() as f32,
                    rng.normal() as f32,
                ) / length
            })
            .collect();
        let phase = (0..FIELD_FEATURES)
            .map(|_| (rng.uniform() * std::f64::consts::TAU) as f32)
            .collect();
        Self { omega, phase }
    }

    fn at(&self, p: Vec3) -> f32 {
        let sum: f32 = self
            .omega
            .iter()
            .zip(&self.phase)
            .map(|(w, ph)| (w.dot(p) + ph).cos())
            .sum();
        sum * (2.0 / FIELD_FEATURES as f32).sqrt()
    }
}

/// The viewing axis a `view` or `depth` term draws from `rng` (its stream from the start):
/// the same draws as [`add`] makes before it.
pub(super) fn axis(t: &Sensor, rng: &mut Rng) -> Vec3 {
    // The field's draws do not depend on its length.
    let _ = Field::new(rng, t.length);
    random_unit(rng)
}

/// Adds a sensor-like term to `pos` (the clean positions plus any per-vertex noise so far);
/// the field and the camera are evaluated at the clean positions.
pub(super) fn add(
    clean: &Mesh,
    normals: &[Vec3],
    e: f32,
    t: &Sensor,
    rng: &mut Rng,
    pos: &mut [Vec3],
) {
    let field = Field::new(rng, t.length * e);
    let s = t.sigma * e;
    // `axis` replays the draws up to here: keep the two in step.
    match t.kind {
        SensorKind::Normal => {
            for (v, p) in pos.iter_mut().enumerate() {
                *p += normals[v] * (s * field.at(clean.positions[v]));
            }
        }
        SensorKind::View => {
            let dir = random_unit(rng);
            for (v, p) in pos.iter_mut().enumerate() {
                *p += dir * (s * field.at(clean.positions[v]));
            }
        }
        SensorKind::Depth => {
            let axis = random_unit(rng);
            // The stripes run across one image axis, perpendicular to the view.
            let across = axis.any_orthonormal_vector();
            let stripe_phase = (rng.uniform() * std::f64::consts::TAU) as f32;
            let (lo, hi) = clean.bbox();
            let centre = (lo + hi) * 0.5;
            let radius = clean
                .positions
                .iter()
                .map(|p| p.distance(centre))
                .fold(0.0f32, f32::max)
                .max(e);
            let mean_depth = DEPTH_CAMERA_DISTANCE * radius;
            let camera = centre - axis * mean_depth;
            let k = std::f32::consts::TAU / (DEPTH_STRIPE_PERIOD * e);
            for (v, p) in pos.iter_mut().enumerate() {
                let c = clean.positions[v];
                let ray = (c - camera).normalize_or_zero();
                let cos = ray.dot(axis);
                if cos <= 1e-3 {
                    continue;
                }
                let depth = (*p - camera).dot(axis);
                let sigma = s * (depth / mean_depth).powi(2);
                let iid = rng.normal() as f32;
                let mut d = depth
                    + sigma
                        * (std::f32::consts::FRAC_1_SQRT_2 * (field.at(c) + iid)
                            + DEPTH_STRIPE * (k * c.dot(across) + stripe_phase).sin());
                let step = DEPTH_STEP * sigma;
                if step > 0.0 {
                    d = (d / step).round() * step;
                }
                // Along the camera ray through the vertex, to the new depth.
                *p += ray * ((d - depth) / cos);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use crate::noise::{add_noise, NoiseSpec};
    use crate::{procedural, Mesh};
    use glam::Vec3;

    /// Each vertex's displacement from `clean` to `noisy`.
    fn moves(clean: &Mesh, noisy: &Mesh) -> Vec<Vec3> {
        clean
            .positions
            .iter()
            .zip(&noisy.positions)
            .map(|(a, b)| *b - *a)
            .collect()
    }

    /// Mean over edges of the product of the endpoints' displacements along `dir(v)`,
    /// over the mean square: 1 for a field smooth across an edge, ~0 for per-vertex noise.
    fn edge_correlation(clean: &Mesh, noisy: &Mesh, dir: impl Fn(usize) -> Vec3) -> f64 {
        let d: Vec<f64> = (0..clean.num_vertices())
            .map(|v| (noisy.positions[v] - clean.positions[v]).dot(dir(v)) as f64)
            .collect();
        let (mut prod, mut n) = (0.0, 0usize);
        for f in &clean.faces {
            for k in 0..3 {
                prod += d[f[k] as usize] * d[f[(k + 1) % 3] as usize];
                n += 1;
            }
        }
        let sq = d.iter().map(|x| x * x).sum::<f64>() / d.len() as f64;
        prod / n as f64 / sq
    }

    #[test]
    fn correlated_noise_is_smooth_along_the_normals_and_has_its_size() {
        let clean = procedural::sphere(5);
        let e = clean.mean_edge_length();
        let normals = clean.vertex_normals();
        let noisy = add_noise(
            &clean,
            &"corr:0.3".parse::<NoiseSpec>().unwrap().with_seed(3),
        );
        let mut sq = 0.0f64;
        for (v, (a, b)) in clean.positions.iter().zip(&noisy.positions).enumerate() {
            let d = *b - *a;
            assert!((d - normals[v] * d.dot(normals[v])).length() < 1e-5);
            sq += d.length_squared() as f64;
        }
        let rms = (sq / clean.num_vertices() as f64).sqrt() as f32 / e;
        assert!((0.18..0.42).contains(&rms), "rms {rms} ē, want ~0.3");
        let smooth = edge_correlation(&clean, &noisy, |v| normals[v]);
        let iid = add_noise(
            &clean,
            &"normal:0.3".parse::<NoiseSpec>().unwrap().with_seed(3),
        );
        let rough = edge_correlation(&clean, &iid, |v| normals[v]);
        assert!(smooth > 0.8, "correlated noise: edge correlation {smooth}");
        assert!(
            rough.abs() < 0.2,
            "per-vertex noise: edge correlation {rough}"
        );
        // A longer correlation length is smoother still.
        let long = add_noise(
            &clean,
            &"corr:0.3@8".parse::<NoiseSpec>().unwrap().with_seed(3),
        );
        assert!(edge_correlation(&clean, &long, |v| normals[v]) > smooth);
    }

    #[test]
    fn view_noise_moves_every_vertex_along_one_direction() {
        let clean = procedural::sphere(4);
        let noisy = add_noise(
            &clean,
            &"view:0.3".parse::<NoiseSpec>().unwrap().with_seed(2),
        );
        let ds = moves(&clean, &noisy);
        let axis = ds
            .iter()
            .max_by(|a, b| a.length().total_cmp(&b.length()))
            .unwrap()
            .normalize();
        for d in &ds {
            assert!(
                d.cross(axis).length() < 1e-4 * (1.0 + d.length()),
                "{d} not along {axis}"
            );
        }
    }

    #[test]
    fn a_scan_mix_moves_every_vertex_along_the_view_axis() {
        let clean = procedural::sphere(4);
        let spec = "view:0.5@10+axis:0.4"
            .parse::<NoiseSpec>()
            .unwrap()
            .with_seed(2);
        let ds = moves(&clean, &add_noise(&clean, &spec));
        // The field alone gives the axis; the per-vertex part follows it.
        let field = moves(
            &clean,
            &add_noise(
                &clean,
                &"view:0.5@10".parse::<NoiseSpec>().unwrap().with_seed(2),
            ),
        );
        let axis = field
            .iter()
            .max_by(|a, b| a.length().total_cmp(&b.length()))
            .unwrap()
            .normalize();
        let mut off_field = 0usize;
        for (d, f) in ds.iter().zip(&field) {
            assert!(
                d.cross(axis).length() < 1e-4 * (1.0 + d.length()),
                "{d} not along {axis}"
            );
            off_field += usize::from((*d - *f).length() > 1e-6);
        }
        assert!(
            off_field > clean.num_vertices() * 9 / 10,
            "the per-vertex part is missing"
        );
    }

    #[test]
    fn depth_noise_grows_with_depth_and_follows_the_camera_rays() {
        let clean = procedural::sphere(5);
        let noisy = add_noise(
            &clean,
            &"depth:0.3".parse::<NoiseSpec>().unwrap().with_seed(7),
        );
        let ds = moves(&clean, &noisy);
        // Every move lies on the ray from the camera through its vertex: the lines meet at
        // one point (least squares: Σ (I − d dᵀ) c = Σ (I − d dᵀ) p), away from the mesh.
        let (mut a, mut b) = (glam::Mat3::ZERO, Vec3::ZERO);
        let moved: Vec<(Vec3, Vec3)> = clean
            .positions
            .iter()
            .zip(&ds)
            .filter(|(_, d)| d.length() > 1e-6)
            .map(|(p, d)| (*p, d.normalize()))
            .collect();
        assert!(
            moved.len() > clean.num_vertices() * 9 / 10,
            "{} moved",
            moved.len()
        );
        for (p, d) in &moved {
            let m = glam::Mat3::IDENTITY - glam::Mat3::from_cols(*d * d.x, *d * d.y, *d * d.z);
            a += m;
            b += m * *p;
        }
        let camera = a.inverse() * b;
        let miss = moved
            .iter()
            .map(|(p, d)| (camera - *p).cross(*d).length())
            .fold(0.0f32, f32::max);
        assert!(
            camera.length() > 2.0 && miss < 1e-2 * camera.length(),
            "camera {camera}, a ray misses it by {miss}"
        );
        // Near half against far half: σ grows with the squared depth.
        let mid = clean
            .positions
            .iter()
            .map(|p| p.distance(camera))
            .sum::<f32>()
            / clean.num_vertices() as f32;
        let mut near = (0.0f64, 0usize);
        let mut far = (0.0f64, 0usize);
        for (p, d) in clean.positions.iter().zip(&ds) {
            let slot = if p.distance(camera) < mid {
                &mut near
            } else {
                &mut far
            };
            slot.0 += d.length_squared() as f64;
            slot.1 += 1;
        }
        let (near, far) = (near.0 / near.1 as f64, far.0 / far.1 as f64);
        assert!(far > 1.5 * near, "far {far} vs near {near}");
    }
}
