//! The per-vertex noise kinds: Gaussian and impulsive displacement along the clean vertex
//! normals, in random directions or along one viewing axis, every vertex drawn on its own.

use super::{random_unit, NoiseSpec};
use crate::rng::Rng;
use glam::Vec3;

/// Adds `spec`'s Gaussian and impulsive terms to `pos` (the clean positions), drawn from the
/// stream seeded by `spec.seed`; `normals` are the clean vertex normals, `axis` the viewing
/// axis of an `axis:` spec, `e` the mean edge.
pub(super) fn add(
    spec: &NoiseSpec,
    normals: &[Vec3],
    axis: Option<Vec3>,
    e: f32,
    pos: &mut [Vec3],
) {
    let mut rng = Rng::new(spec.seed);
    let direction = |rng: &mut Rng, v: usize| {
        if let Some(a) = axis {
            a
        } else if spec.isotropic && normals[v] != Vec3::ZERO {
            random_unit(rng)
        } else {
            normals[v]
        }
    };
    if spec.gaussian > 0.0 {
        let s = (spec.gaussian * e) as f64;
        for (v, p) in pos.iter_mut().enumerate() {
            let d = direction(&mut rng, v);
            *p += d * (rng.normal() * s) as f32;
        }
    }
    if spec.impulsive > 0.0 {
        let n = pos.len();
        let k = ((spec.impulsive.clamp(0.0, 1.0) as f64) * n as f64).round() as usize;
        // Partial Fisher–Yates: k distinct vertices.
        let mut idx: Vec<u32> = (0..n as u32).collect();
        let s = (spec.impulsive_sigma * e) as f64;
        for i in 0..k {
            let j = i + rng.below(n - i);
            idx.swap(i, j);
            let v = idx[i] as usize;
            let d = direction(&mut rng, v);
            pos[v] += d * (rng.normal() * s) as f32;
        }
    }
}

#[cfg(test)]
mod tests {
    use crate::noise::{add_noise, NoiseSpec};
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
        for (f, iso) in [(0.1f32, false), (0.2, false), (0.5, true), (0.6, false)] {
            let spec = NoiseSpec {
                gaussian: 0.0,
                impulsive: f,
                isotropic: iso,
                seed: 1,
                ..Default::default()
            };
            let noisy = add_noise(&clean, &spec);
            let moved = clean
                .positions
                .iter()
                .zip(&noisy.positions)
                .filter(|(a, b)| a != b)
                .count();
            let want = (f * clean.num_vertices() as f32).round() as usize;
            assert_eq!(moved, want, "fraction {f}");
        }
    }

    #[test]
    fn isotropic_noise_has_a_tangential_part_and_normal_noise_none() {
        let clean = procedural::sphere(5);
        let normals = clean.vertex_normals();
        let tangential = |spec: &str| {
            let noisy = add_noise(&clean, &spec.parse::<NoiseSpec>().unwrap().with_seed(4));
            let (mut t, mut all) = (0.0f64, 0.0f64);
            for (v, (a, b)) in clean.positions.iter().zip(&noisy.positions).enumerate() {
                let d = *b - *a;
                t += (d - normals[v] * d.dot(normals[v])).length_squared() as f64;
                all += d.length_squared() as f64;
            }
            t / all
        };
        // A random direction puts 2/3 of the squared length in the tangent plane.
        let iso = tangential("iso:0.3");
        assert!((iso - 2.0 / 3.0).abs() < 0.05, "{iso}");
        assert!(tangential("normal:0.3") < 1e-8);
        assert!(tangential("iso-imp:0.5") > 0.5);
    }

    #[test]
    fn axis_noise_moves_every_vertex_along_one_direction_by_its_sigma() {
        let clean = procedural::sphere(4);
        let e = clean.mean_edge_length() as f64;
        let noisy = add_noise(
            &clean,
            &"axis:0.3".parse::<NoiseSpec>().unwrap().with_seed(6),
        );
        let ds: Vec<_> = clean
            .positions
            .iter()
            .zip(&noisy.positions)
            .map(|(a, b)| *b - *a)
            .collect();
        let axis = ds[0].normalize();
        let mut sq = 0.0f64;
        for d in &ds {
            assert!(d.cross(axis).length() < 1e-4 * (1.0 + d.length()));
            sq += d.length_squared() as f64;
        }
        let rms = (sq / ds.len() as f64).sqrt() / e;
        assert!((rms - 0.3).abs() < 0.03, "rms {rms} ē");
    }
}
