//! `--relax auto`: whether the run also moves vertices along the surface. Noise in a random
//! 3-D direction slides vertices along the surface, which no filtered normal can see; one
//! Taubin step on the input and one tangential relaxation round per pass
//! (`filter::relax_tangential`, then the vertex update again) undo much of it, but on an
//! irregular mesh with noise along the normals only they move vertices away from where they
//! belong. The signal tells the two apart on the input,
//! before any pass, so both backends decide alike with no read-back: the **tangential ratio**,
//! the energy of the ring offsets (vertex → mean of its ring) within the tangent plane over
//! the energy along the vertex normal. Normal-direction noise adds only to the denominator,
//! 3-D noise twice as much to the numerator as to the denominator. The threshold was chosen
//! on the validation split and training meshes (docs/method.md).

use super::{DenoiseOptions, DenoiseStats};
use crate::{Mesh, Topology};

/// Relax when the input's tangential ratio is at least this.
pub const AUTO_RELAX_RATIO: f64 = 1.5;

/// The input's tangential ratio: Σ |offset within the tangent plane|² / Σ (offset · normal)²
/// over the vertices [`relax_tangential`](crate::filter::relax_tangential) moves (0 when no
/// vertex has a normal offset).
pub fn tangential_ratio(mesh: &Mesh, topo: &Topology) -> f64 {
    let (mut t, mut n) = (0.0f64, 0.0f64);
    for v in 0..mesh.num_vertices() {
        if let Some((nv, d)) = crate::filter::ring_offset(&mesh.positions, &mesh.faces, topo, v) {
            let along = nv.dot(d) as f64;
            t += (d.length_squared() as f64 - along * along).max(0.0);
            n += along * along;
        }
    }
    if n > 0.0 {
        t / n
    } else {
        0.0
    }
}

/// What a run does against noise along the surface.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct TangentialPlan {
    /// Relaxation rounds per pass.
    pub relax: usize,
    /// Taubin steps on the input before the first pass.
    pub presmooth: usize,
}

/// The plan of a run: `opts.relax` and `opts.presmooth`, or with `opts.auto_relax` those
/// when the input's [`tangential_ratio`] reaches [`AUTO_RELAX_RATIO`] and nothing otherwise
/// (the ratio is recorded in `stats`). Both backends call this.
pub fn tangential_plan(
    mesh: &Mesh,
    topo: &Topology,
    opts: &DenoiseOptions,
    stats: &mut DenoiseStats,
) -> TangentialPlan {
    let asked = TangentialPlan {
        relax: opts.relax,
        presmooth: opts.presmooth,
    };
    if !opts.auto_relax {
        return asked;
    }
    let ratio = tangential_ratio(mesh, topo);
    stats.tangential_ratio = Some(ratio);
    if ratio >= AUTO_RELAX_RATIO {
        asked
    } else {
        TangentialPlan::default()
    }
}

/// `mesh` after `steps` Taubin steps (λ 0.5, μ −0.53: MeshLab's), or `None` for 0 steps.
pub fn presmoothed(mesh: &Mesh, steps: usize) -> Option<Mesh> {
    (steps > 0).then(|| {
        crate::filter::taubin(
            mesh,
            &crate::filter::TaubinParams {
                steps,
                ..Default::default()
            },
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{noise, procedural};

    fn noisy(spec: &str) -> Mesh {
        let spec: noise::NoiseSpec = spec.parse().unwrap();
        noise::add_noise(&procedural::sphere(4), &spec.with_seed(2))
    }

    #[test]
    fn the_ratio_tells_noise_along_the_surface_from_noise_along_the_normals() {
        let clean = procedural::sphere(4);
        let topo = Topology::new(&clean);
        let r = |m: &Mesh| tangential_ratio(m, &topo);
        // The octahedral sphere's rings are uneven near its six valence-4 vertices, so even
        // the clean mesh has some tangential energy; noise along the normals only dilutes it.
        let base = r(&clean);
        assert!(base < 1.0, "{base}");
        for s in ["normal:0.1", "normal:0.3", "normal:0.7"] {
            let x = r(&noisy(s));
            assert!(x < base.min(AUTO_RELAX_RATIO), "{s}: {x} vs clean {base}");
        }
        // 3-D noise puts twice its normal energy into the tangent plane.
        for s in ["iso:0.2", "iso:0.3", "iso:0.7"] {
            let x = r(&noisy(s));
            assert!((AUTO_RELAX_RATIO..3.0).contains(&x), "{s}: {x}");
        }
    }

    #[test]
    fn auto_relaxes_only_past_the_threshold() {
        let m = noisy("iso:0.3");
        let topo = Topology::new(&m);
        let auto = crate::net::RelaxCount::Auto.apply(DenoiseOptions::default());
        let mut stats = DenoiseStats::default();
        let plan = tangential_plan(&m, &topo, &auto, &mut stats);
        assert_eq!(
            plan,
            TangentialPlan {
                relax: 1,
                presmooth: 1
            }
        );
        assert!(stats.tangential_ratio.unwrap() >= AUTO_RELAX_RATIO);
        let m = noisy("normal:0.3");
        let plan = tangential_plan(&m, &topo, &auto, &mut stats);
        assert_eq!(plan, TangentialPlan::default());
        // A fixed count ignores the signal and records none.
        let fixed = crate::net::RelaxCount::Fixed(2).apply(DenoiseOptions::default());
        let mut stats = DenoiseStats::default();
        let plan = tangential_plan(&m, &topo, &fixed, &mut stats);
        assert_eq!(
            plan,
            TangentialPlan {
                relax: 2,
                presmooth: 0
            }
        );
        assert_eq!(stats.tangential_ratio, None);
    }
}
