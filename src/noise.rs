//! Noise synthesis (spec §6): Gaussian and impulsive displacement along the clean vertex
//! normals or in random 3-D directions, reproducible from a seed, and the one text form of
//! a noise kind that `noise`, `eval --noise` and `train --levels` all take.
//!
//! Spec strings (magnitudes × the mean edge length ē, fractions of the vertices):
//!
//! | string | noise |
//! |---|---|
//! | `normal:0.3` (or a bare `0.3`) | Gaussian σ = 0.3 ē along each vertex normal |
//! | `iso:0.3` | isotropic Gaussian: σ = 0.3 ē per axis of a random direction's length |
//! | `imp:0.5` | 50% of the vertices moved along their normal by N(0, (0.5 ē)²) |
//! | `imp:0.5@0.7` | the same with σ = 0.7 ē |
//! | `iso-imp:0.5` | impulses in random directions |
//! | `normal:0.2+imp:0.2` | mixed: Gaussian on every vertex plus impulses on 20% |
//!
//! In a mix the impulses follow the Gaussian term's direction (`iso:0.2+imp:0.2` moves both
//! in random directions).

use crate::{mesh::Mesh, rng::Rng};
use glam::Vec3;
use std::fmt;

/// What noise to add. Magnitudes are in units of the mesh's mean edge length ē.
#[derive(Clone, Debug, PartialEq)]
pub struct NoiseSpec {
    /// Gaussian σ (× ē) applied to every vertex; 0 for none.
    pub gaussian: f32,
    /// Fraction of vertices hit by impulsive noise of σ = [`Self::impulsive_sigma`]; 0 for none.
    pub impulsive: f32,
    /// σ of the impulsive displacement (× ē).
    pub impulsive_sigma: f32,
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
            impulsive_sigma: IMPULSIVE_SIGMA,
            isotropic: false,
            seed: 0,
        }
    }
}

/// Spec §6: σ of the impulsive displacement, × ē.
pub const IMPULSIVE_SIGMA: f32 = 0.5;

/// Largest magnitude a spec string may ask for (× ē).
pub const MAX_SIGMA: f32 = 5.0;

impl std::str::FromStr for NoiseSpec {
    type Err = String;

    /// Parses a spec string (see the module docs); the seed is 0.
    fn from_str(s: &str) -> Result<Self, String> {
        let mut spec = NoiseSpec {
            gaussian: 0.0,
            ..Default::default()
        };
        let mut direction: Option<bool> = None;
        let bad = |why: &str| {
            Err(format!(
                "noise '{s}': {why} (e.g. normal:0.3, iso:0.3, imp:0.5, imp:0.5@0.7, normal:0.2+imp:0.2)"
            ))
        };
        for term in s.split('+').map(str::trim) {
            let (kind, value) = term.split_once(':').unwrap_or(("normal", term));
            let (value, sigma) = match value.split_once('@') {
                Some((v, sg)) => (v, Some(sg)),
                None => (value, None),
            };
            let Ok(x) = value.trim().parse::<f32>() else {
                return bad(&format!("'{value}' is not a number"));
            };
            let iso = match kind.trim() {
                "normal" | "gauss" | "gaussian" => false,
                "iso" | "isotropic" => true,
                "imp" | "impulsive" => direction.unwrap_or(false),
                "iso-imp" => true,
                k => return bad(&format!("unknown kind '{k}'")),
            };
            let is_gaussian = !kind.contains("imp");
            if is_gaussian {
                if !(x > 0.0 && x <= MAX_SIGMA) || sigma.is_some() {
                    return bad(&format!("a Gaussian σ must be within (0, {MAX_SIGMA}]"));
                }
                if spec.gaussian > 0.0 {
                    return bad("only one Gaussian term");
                }
                spec.gaussian = x;
            } else {
                if !(x > 0.0 && x <= 1.0) {
                    return bad("an impulsive fraction must be within (0, 1]");
                }
                if spec.impulsive > 0.0 {
                    return bad("only one impulsive term");
                }
                spec.impulsive = x;
                if let Some(sg) = sigma {
                    match sg.trim().parse::<f32>() {
                        Ok(v) if v > 0.0 && v <= MAX_SIGMA => spec.impulsive_sigma = v,
                        _ => {
                            return bad(&format!("impulse σ '{sg}' is not within (0, {MAX_SIGMA}]"))
                        }
                    }
                }
            }
            // "imp" alone takes the direction of an earlier Gaussian term; other kinds state it.
            let states = kind.trim() != "imp" && kind.trim() != "impulsive";
            match direction {
                Some(d) if states && d != iso => {
                    return bad("the Gaussian and impulsive terms must share one direction")
                }
                _ if states => direction = Some(iso),
                _ => {}
            }
        }
        spec.isotropic = direction.unwrap_or(false);
        Ok(spec)
    }
}

impl fmt::Display for NoiseSpec {
    /// The canonical spec string (without the seed).
    fn fmt(&self, f: &mut fmt::Formatter) -> fmt::Result {
        let dir = if self.isotropic { "iso" } else { "normal" };
        let mut terms = Vec::new();
        if self.gaussian > 0.0 {
            terms.push(format!("{dir}:{}", self.gaussian));
        }
        if self.impulsive > 0.0 {
            let kind = if self.isotropic && self.gaussian <= 0.0 {
                "iso-imp"
            } else {
                "imp"
            };
            let mut t = format!("{kind}:{}", self.impulsive);
            if self.impulsive_sigma != IMPULSIVE_SIGMA {
                t.push_str(&format!("@{}", self.impulsive_sigma));
            }
            terms.push(t);
        }
        if terms.is_empty() {
            terms.push("none".into());
        }
        write!(f, "{}", terms.join("+"))
    }
}

impl NoiseSpec {
    /// The spec with another seed.
    pub fn with_seed(mut self, seed: u64) -> Self {
        self.seed = seed;
        self
    }
}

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
        let s = (spec.impulsive_sigma * e) as f64;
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
    fn spec_strings_parse_print_and_reproduce() {
        let cases = [
            ("normal:0.3", "normal:0.3"),
            ("0.2", "normal:0.2"),
            ("iso:0.4", "iso:0.4"),
            ("imp:0.5", "imp:0.5"),
            ("imp:0.5@0.7", "imp:0.5@0.7"),
            ("iso-imp:0.3", "iso-imp:0.3"),
            ("normal:0.2+imp:0.2", "normal:0.2+imp:0.2"),
            ("iso:0.2 + imp:0.1", "iso:0.2+imp:0.1"),
        ];
        for (s, canonical) in cases {
            let spec: NoiseSpec = s.parse().unwrap();
            assert_eq!(spec.to_string(), canonical, "{s}");
            assert_eq!(canonical.parse::<NoiseSpec>().unwrap(), spec);
        }
        let spec: NoiseSpec = "normal:0.2+imp:0.2".parse().unwrap();
        assert_eq!(
            (spec.gaussian, spec.impulsive, spec.isotropic),
            (0.2, 0.2, false)
        );
        for bad in [
            "",
            "x:1",
            "normal:-1",
            "imp:1.5",
            "normal:9",
            "iso:0.2+iso-imp:0.1x",
            "normal:0.2+iso-imp:0.2",
            "imp:0.2@0",
        ] {
            assert!(bad.parse::<NoiseSpec>().is_err(), "{bad}");
        }
        let clean = procedural::sphere(2);
        let a = add_noise(
            &clean,
            &"normal:0.2+imp:0.2"
                .parse::<NoiseSpec>()
                .unwrap()
                .with_seed(9),
        );
        let b = add_noise(
            &clean,
            &"normal:0.2+imp:0.2"
                .parse::<NoiseSpec>()
                .unwrap()
                .with_seed(9),
        );
        let c = add_noise(
            &clean,
            &"normal:0.2+imp:0.2"
                .parse::<NoiseSpec>()
                .unwrap()
                .with_seed(8),
        );
        assert_eq!(a, b);
        assert_ne!(a, c);
    }
}
