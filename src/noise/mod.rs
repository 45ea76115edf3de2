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
//! | `axis:0.3` | Gaussian σ = 0.3 ē per vertex along one viewing direction: the axis of the mix's `view` or `depth` term, else a seeded one |
//! | `normal:0.2+imp:0.2` | mixed: Gaussian on every vertex plus impulses on 20% |
//! | `corr:0.3` | spatially correlated: a smooth random field of σ = 0.3 ē, correlation length 3 ē, along the vertex normals |
//! | `corr:0.3@5` | the same with a correlation length of 5 ē |
//! | `view:0.3` | the correlated field along one viewing direction (seeded) instead of the normals |
//! | `depth:0.3` | a depth sensor: σ = 0.3 ē at the mean depth, growing with the squared depth, along the camera rays; half correlated, half per vertex, depth quantised, with stripes |
//! | `depth:0.3+normal:0.1` | sensor-like kinds mix with the per-vertex ones |
//! | `view:0.5@10+axis:0.4` | a depth scan's mix: a wide part and a per-vertex part, both along the viewing axis |
//!
//! In a mix the impulses follow the Gaussian term's direction (`iso:0.2+imp:0.2` moves both
//! in random directions, `axis:0.2+imp:0.2` along the viewing axis). A mix holds at most one sensor-like term (`corr`, `view`, `depth`);
//! it draws from a random stream of its own, so `corr:0.3+normal:0.1` holds exactly the
//! displacement of `normal:0.1` (same seed) plus the field.
//!
//! Why these: real depth scans (Kinect-like sensors) have noise that is bumps several faces
//! wide, mostly along the viewing direction, growing with the squared distance, with the
//! depth quantised into steps — none of which independent per-vertex noise shows.

mod per_vertex;
mod sensor;
mod spec;
pub mod stats;

use crate::{mesh::Mesh, rng::Rng};
use glam::Vec3;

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
    /// Move along the viewing axis instead of the vertex normal (`axis:`): the axis of the
    /// mix's `view` or `depth` term, or a seeded one. Wins over `isotropic`.
    pub along_view: bool,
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

impl Default for NoiseSpec {
    fn default() -> Self {
        Self {
            gaussian: 0.2,
            impulsive: 0.0,
            impulsive_sigma: IMPULSIVE_SIGMA,
            isotropic: false,
            along_view: false,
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
    let mut out = clean.clone();
    let axis = spec.along_view.then(|| view_axis(spec));
    per_vertex::add(spec, &normals, axis, e, &mut out.positions);
    if let Some(t) = &spec.sensor {
        let mut rng = Rng::new(spec.seed ^ SENSOR_STREAM);
        sensor::add(clean, &normals, e, t, &mut rng, &mut out.positions);
    }
    out
}

/// The sensor term's random stream is its own, so that the per-vertex terms are the same
/// with or without it.
const SENSOR_STREAM: u64 = 0x5E25_0A11_D00D_F00D;

/// The stream of an `axis:` term's own axis (no `view` or `depth` term in the mix).
const AXIS_STREAM: u64 = 0xA815_0F0F_A815_0F0F;

/// The viewing axis an `axis:` term moves along: the one the mix's `view` or `depth` term
/// draws (its stream replayed up to that draw), else one from a stream of its own.
fn view_axis(spec: &NoiseSpec) -> Vec3 {
    match &spec.sensor {
        Some(t) if t.kind != SensorKind::Normal => {
            sensor::axis(t, &mut Rng::new(spec.seed ^ SENSOR_STREAM))
        }
        _ => random_unit(&mut Rng::new(spec.seed ^ AXIS_STREAM)),
    }
}

/// A uniformly random unit direction.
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
}
