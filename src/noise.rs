//! Noise synthesis (spec §6): Gaussian and impulsive displacement along the clean vertex
//! normals, reproducible from a seed.

use crate::{mesh::Mesh, rng::Rng};
use glam::Vec3;

/// What noise to add. Magnitudes are in units of the mesh's mean edge length ē.
#[derive(Clone, Debug, PartialEq)]
pub struct NoiseSpec {
    /// Gaussian σ (× ē) applied to every vertex; 0 for none.
    pub gaussian: f32,
    /// Fraction of vertices hit by impulsive noise of σ = 0.5 ē; 0 for none.
    pub impulsive: f32,
    /// Move along a random direction instead of the vertex normal.
    pub isotropic: bool,
    /// Seed of the random stream.
    pub seed: u64,
}

impl Default for NoiseSpec {
    fn default() -> Self {
        Self {
            gaussian: 0.2,
            impulsive: 0.0,
            isotropic: false,
            seed: 0,
        }
    }
}

/// Spec §6: σ of the impulsive displacement, × ē.
pub const IMPULSIVE_SIGMA: f32 = 0.5;

/// Returns a noisy copy of `clean` (same vertex and face order).
pub fn add_noise(clean: &Mesh, spec: &NoiseSpec) -> Mesh {
    let e = clean.mean_edge_length();
    let normals = clean.vertex_normals();
    let mut rng = Rng::new(spec.seed);
    let mut out = clean.clone();
    let direction = |rng: &mut Rng, v: usize| {
        if spec.isotropic && normals[v] != Vec3::ZERO {
            random_unit(rng)
        } else {
            normals[v]
        }
    };
    if spec.gaussian > 0.0 {
        let s = (spec.gaussian * e) as f64;
        for v in 0..out.positions.len() {
            let d = direction(&mut rng, v);
            out.positions[v] += d * (rng.normal() * s) as f32;
        }
    }
    if spec.impulsive > 0.0 {
        let n = out.positions.len();
        let k = ((spec.impulsive.clamp(0.0, 1.0) as f64) * n as f64).round() as usize;
        // Partial Fisher–Yates: k distinct vertices.
        let mut idx: Vec<u32> = (0..n as u32).collect();
        let s = (IMPULSIVE_SIGMA * e) as f64;
        for i in 0..k {
            let j = i + rng.below(n - i);
            idx.swap(i, j);
            let v = idx[i] as usize;
            let d = direction(&mut rng, v);
            out.positions[v] += d * (rng.normal() * s) as f32;
        }
    }
    out
}

fn random_unit(rng: &mut Rng) -> Vec3 {
    loop {
        let v = Vec3::new(
            rng.normal() as f32,
            rng.normal() as f32,
            rng.normal() as f32,
        );
        if v.length_squared() > 1e-12 {
            return v.normalize();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::procedural;

    #[test]
    fn gaussian_along_normals_has_the_right_size() {
        let clean = procedural::sphere(3);
        let e = clean.mean_edge_length();
        let spec = NoiseSpec {
            gaussian: 0.3,
            seed: 5,
            ..Default::default()
        };
        let noisy = add_noise(&clean, &spec);
        assert_eq!(noisy, add_noise(&clean, &spec), "same seed, same mesh");
        assert_ne!(
            noisy,
            add_noise(
                &clean,
                &NoiseSpec {
                    seed: 6,
                    ..spec.clone()
                }
            )
        );
        let normals = clean.vertex_normals();
        let mut sq = 0.0f64;
        for (v, (a, b)) in clean.positions.iter().zip(&noisy.positions).enumerate() {
            let d = *b - *a;
            // Along the normal: no tangential part.
            assert!((d - normals[v] * d.dot(normals[v])).length() < 1e-5);
            sq += (d.length() as f64).powi(2);
        }
        let rms = (sq / clean.num_vertices() as f64).sqrt() as f32;
        assert!((rms / e - 0.3).abs() < 0.03, "rms {rms} vs {}", 0.3 * e);
    }

    #[test]
    fn impulsive_moves_the_given_fraction() {
        let clean = procedural::sphere(3);
        let spec = NoiseSpec {
            gaussian: 0.0,
            impulsive: 0.2,
            seed: 1,
            isotropic: false,
        };
        let noisy = add_noise(&clean, &spec);
        let moved = clean
            .positions
            .iter()
            .zip(&noisy.positions)
            .filter(|(a, b)| a != b)
            .count();
        let want = (0.2 * clean.num_vertices() as f32).round() as usize;
        assert!(moved <= want && moved + 2 >= want, "{moved} vs {want}");
    }
}
