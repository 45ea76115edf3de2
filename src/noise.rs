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
//! | `corr:0.3` | spatially correlated: a smooth random field of σ = 0.3 ē, correlation length 3 ē, along the vertex normals |
//! | `corr:0.3@5` | the same with a correlation length of 5 ē |
//! | `view:0.3` | the correlated field along one viewing direction (seeded) instead of the normals |
//! | `depth:0.3` | a depth sensor: σ = 0.3 ē at the mean depth, growing with the squared depth, along the camera rays; half correlated, half per vertex, depth quantised, with stripes |
//! | `depth:0.3+normal:0.1` | sensor-like kinds mix with the per-vertex ones |
//!
//! In a mix the impulses follow the Gaussian term's direction (`iso:0.2+imp:0.2` moves both
//! in random directions). A mix holds at most one sensor-like term (`corr`, `view`, `depth`);
//! it draws from a random stream of its own, so `corr:0.3+normal:0.1` holds exactly the
//! displacement of `normal:0.1` (same seed) plus the field.
//!
//! Why these: real depth scans (Kinect-like sensors) have noise that is bumps several faces
//! wide, mostly along the viewing direction, growing with the squared distance, with the
//! depth quantised into steps — none of which independent per-vertex noise shows.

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
    /// A sensor-like term (spatially correlated or a depth-sensor model), if any.
    pub sensor: Option<Sensor>,
}

/// Which sensor-like noise a [`Sensor`] term adds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SensorKind {
    /// A smooth random field along the vertex normals (`corr:`).
    Normal,
    /// A smooth random field along one viewing direction (`view:`).
    View,
    /// A depth-sensor model along the rays of a virtual camera (`depth:`).
    Depth,
}

/// A sensor-like noise term: magnitudes × the mean edge length ē.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sensor {
    /// What it models.
    pub kind: SensorKind,
    /// σ of the displacement (for `Depth`: at the mean depth).
    pub sigma: f32,
    /// Correlation length of the smooth field (× ē).
    pub length: f32,
}

impl SensorKind {
    fn name(self) -> &'static str {
        match self {
            SensorKind::Normal => "corr",
            SensorKind::View => "view",
            SensorKind::Depth => "depth",
        }
    }
}

impl Default for NoiseSpec {
    fn default() -> Self {
        Self {
            gaussian: 0.2,
            impulsive: 0.0,
            impulsive_sigma: IMPULSIVE_SIGMA,
            isotropic: false,
            seed: 0,
            sensor: None,
        }
    }
}

/// Spec §6: σ of the impulsive displacement, × ē.
pub const IMPULSIVE_SIGMA: f32 = 0.5;

/// Largest magnitude a spec string may ask for (× ē).
pub const MAX_SIGMA: f32 = 5.0;

// The sensor-like constants below (and the field's construction) are part of generation 3's
// training data: a resumed run regenerates its noisy meshes from the spec strings.

/// Default correlation length of the sensor-like fields (× ē): bumps a few faces wide, as
/// on the depth scans in `shared/data/scans`.
pub const CORR_LENGTH: f32 = 3.0;

/// Range of a correlation length (× ē): shorter is per-vertex noise, longer a bend of the
/// whole part.
pub const CORR_LENGTH_RANGE: (f32, f32) = (0.5, 50.0);

/// Depth model: the quantisation step as a share of the local σ.
pub const DEPTH_STEP: f32 = 0.5;
/// Depth model: the stripes' amplitude as a share of the local σ.
pub const DEPTH_STRIPE: f32 = 0.3;
/// Depth model: the stripes' period (× ē).
pub const DEPTH_STRIPE_PERIOD: f32 = 8.0;
/// Depth model: the camera's distance from the mesh's centre, × its bounding radius.
pub const DEPTH_CAMERA_DISTANCE: f32 = 2.5;

/// Random Fourier features in one smooth field: enough that the field looks Gaussian.
const FIELD_FEATURES: usize = 128;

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
            let sensor = match kind.trim() {
                "corr" | "correlated" => Some(SensorKind::Normal),
                "view" => Some(SensorKind::View),
                "depth" => Some(SensorKind::Depth),
                _ => None,
            };
            if let Some(kind) = sensor {
                if !(x > 0.0 && x <= MAX_SIGMA) {
                    return bad(&format!("a sensor σ must be within (0, {MAX_SIGMA}]"));
                }
                if spec.sensor.is_some() {
                    return bad("only one sensor-like term (corr, view, depth)");
                }
                let (lo, hi) = CORR_LENGTH_RANGE;
                let length = match sigma {
                    None => CORR_LENGTH,
                    Some(l) => match l.trim().parse::<f32>() {
                        Ok(v) if (lo..=hi).contains(&v) => v,
                        _ => {
                            return bad(&format!(
                                "correlation length '{l}' is not within [{lo}, {hi}]"
                            ))
                        }
                    },
                };
                spec.sensor = Some(Sensor {
                    kind,
                    sigma: x,
                    length,
                });
                continue;
            }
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
        if let Some(t) = &self.sensor {
            let mut term = format!("{}:{}", t.kind.name(), t.sigma);
            if t.length != CORR_LENGTH {
                term.push_str(&format!("@{}", t.length));
            }
            terms.push(term);
        }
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
    if let Some(t) = &spec.sensor {
        // Its own stream, so that the per-vertex terms are the same with or without it.
        let mut rng = Rng::new(spec.seed ^ 0x5E25_0A11_D00D_F00D);
        add_sensor(clean, &normals, e, t, &mut rng, &mut out.positions);
    }
    out
}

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

/// Adds a sensor-like term to `pos` (the clean positions plus any per-vertex noise so far);
/// the field and the camera are evaluated at the clean positions.
fn add_sensor(clean: &Mesh, normals: &[Vec3], e: f32, t: &Sensor, rng: &mut Rng, pos: &mut [Vec3]) {
    let field = Field::new(rng, t.length * e);
    let s = t.sigma * e;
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

    #[test]
    fn a_sensor_term_leaves_the_per_vertex_stream_alone() {
        let clean = procedural::sphere(3);
        let mix = add_noise(
            &clean,
            &"corr:0.2+normal:0.1"
                .parse::<NoiseSpec>()
                .unwrap()
                .with_seed(5),
        );
        let field = add_noise(
            &clean,
            &"corr:0.2".parse::<NoiseSpec>().unwrap().with_seed(5),
        );
        let iid = add_noise(
            &clean,
            &"normal:0.1".parse::<NoiseSpec>().unwrap().with_seed(5),
        );
        for v in 0..clean.num_vertices() {
            let want = iid.positions[v] + (field.positions[v] - clean.positions[v]);
            assert!((mix.positions[v] - want).length() < 1e-5, "vertex {v}");
        }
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
            ("corr:0.3", "corr:0.3"),
            ("corr:0.3@3", "corr:0.3"),
            ("corr:0.3@5", "corr:0.3@5"),
            ("view:0.2", "view:0.2"),
            ("depth:0.3@4", "depth:0.3@4"),
            ("normal:0.1+depth:0.3", "depth:0.3+normal:0.1"),
            ("depth:0.2+imp:0.1", "depth:0.2+imp:0.1"),
            ("corr:0.2+iso:0.1+imp:0.1", "corr:0.2+iso:0.1+imp:0.1"),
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
            "corr:0",
            "corr:0.3@0.1",
            "corr:0.3@NaN",
            "depth:inf",
            "corr:0.2+view:0.2",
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
