//! `--relax auto`: whether the run also moves vertices along the surface. Noise in a random
//! 3-D direction slides vertices along the surface, which no filtered normal can see; one
//! Taubin step on the input and one tangential relaxation round per pass
//! (`filter::relax_tangential`, then the vertex update again) undo much of it, but on an
//! irregular mesh with noise along the normals only they move vertices away from where they
//! belong. The signal tells the two apart on the input,
//! from two things: the **tangential ratio** of the input — the energy of the ring offsets
//! (vertex → mean of its ring) within the tangent plane over the energy along the vertex
//! normal; normal-direction noise adds only to the denominator, 3-D noise twice as much to the
//! numerator as to the denominator — and the first pass's [`PassSignals`]. The first pass runs
//! plain and is the probe: when [`relax_fires`], the run starts again from the input after
//! one Taubin step, relaxing every pass (both backends, the same functions). Thresholds
//! chosen on the validation split and training meshes (docs/method.md).

use super::{DenoiseOptions, PassSignals};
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

/// Relax only when the first pass's predicted input noise is at least this (°) …
pub const AUTO_RELAX_NOISE_DEG: f64 = 60.0;

/// … or its flat share at least this (a piecewise-flat part, where relaxing along the
/// facets costs little) …
pub const AUTO_RELAX_FLAT_SHARE: f64 = 0.3;

/// … with a predicted input noise of at least this (°): below it, even on a flat-faceted
/// part the ratio comes from an irregular triangulation rather than from noise.
pub const AUTO_RELAX_FLAT_NOISE_DEG: f64 = 35.0;

/// The rule: the input's tangential ratio shows noise along the surface, and the first
/// (plain) pass shows noise heavy enough or a flat-faceted part. Light noise on an irregular
/// mesh has a high ratio from its own triangulation alone; relaxing there would only move
/// vertices away from where they belong.
pub fn relax_fires(ratio: f64, first: PassSignals) -> bool {
    let faceted =
        first.flat_share >= AUTO_RELAX_FLAT_SHARE && first.noise_deg >= AUTO_RELAX_FLAT_NOISE_DEG;
    ratio >= AUTO_RELAX_RATIO && (first.noise_deg >= AUTO_RELAX_NOISE_DEG || faceted)
}

/// What a run does against noise along the surface.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct TangentialPlan {
    /// Relaxation rounds per pass.
    pub relax: usize,
    /// Taubin steps on the input before the first pass.
    pub presmooth: usize,
}

/// What `--relax auto` measured and decided.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TangentialDecision {
    /// The input's [`tangential_ratio`].
    pub ratio: f64,
    /// Whether [`relax_fires`] fired after the first pass (the run then started again from
    /// the pre-smoothed input, relaxing every pass).
    pub relaxed: bool,
}

/// How both backends run `opts`'s tangential plan: `passes(plan, probe)` runs the passes
/// from the input with `plan` and returns `None` only when given a probe (the input's
/// tangential ratio) and [`relax_fires`] after its first pass. Without
/// [`DenoiseOptions::auto_relax`] that is one run with the plan asked for; with it, a plain
/// run probing first and, when it fires, a second run with the plan asked for (`ratio` is
/// called once, then).
pub fn run_probed<T, E>(
    opts: &DenoiseOptions,
    ratio: impl FnOnce() -> f64,
    mut passes: impl FnMut(TangentialPlan, Option<f64>) -> Result<Option<T>, E>,
) -> Result<(T, Option<TangentialDecision>), E> {
    let asked = TangentialPlan {
        relax: opts.relax,
        presmooth: opts.presmooth,
    };
    let restart = "a run without a probe never asks to start again";
    if !opts.auto_relax {
        return Ok((passes(asked, None)?.expect(restart), None));
    }
    let ratio = ratio();
    let (out, relaxed) = match passes(TangentialPlan::default(), Some(ratio))? {
        Some(out) => (out, false),
        None => (passes(asked, None)?.expect(restart), true),
    };
    Ok((out, Some(TangentialDecision { ratio, relaxed })))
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
    fn a_probe_that_fires_reruns_with_the_plan_asked_for() {
        let auto = crate::net::RelaxCount::Auto.apply(DenoiseOptions::plain());
        for fires in [false, true] {
            let mut calls = Vec::new();
            let (out, d) = run_probed(
                &auto,
                || 2.0,
                |plan, probe| {
                    calls.push((plan, probe));
                    Ok::<_, ()>((!(fires && probe.is_some())).then_some(plan))
                },
            )
            .unwrap();
            let asked = TangentialPlan {
                relax: 1,
                presmooth: 1,
            };
            let probe = (TangentialPlan::default(), Some(2.0));
            let want = if fires {
                vec![probe, (asked, None)]
            } else {
                vec![probe]
            };
            assert_eq!(calls, want);
            assert_eq!(
                out,
                if fires {
                    asked
                } else {
                    TangentialPlan::default()
                }
            );
            assert_eq!(
                d,
                Some(TangentialDecision {
                    ratio: 2.0,
                    relaxed: fires
                })
            );
        }
        // A fixed plan: one run, no ratio.
        let fixed = crate::net::RelaxCount::Fixed(2).apply(DenoiseOptions::plain());
        let (out, d) = run_probed(
            &fixed,
            || unreachable!(),
            |plan, probe| {
                assert_eq!(probe, None);
                Ok::<_, ()>(Some(plan))
            },
        )
        .unwrap();
        assert_eq!((out.relax, d), (2, None));
    }

    #[test]
    fn relaxes_only_on_both_signals() {
        let sig = |noise_deg, flat_share| PassSignals {
            noise_deg,
            flat_share,
            ..Default::default()
        };
        let r = AUTO_RELAX_RATIO;
        // Tangential evidence and heavy enough noise, or a flat-faceted part.
        assert!(relax_fires(r, sig(AUTO_RELAX_NOISE_DEG, 0.0)));
        assert!(relax_fires(
            r + 1.0,
            sig(AUTO_RELAX_FLAT_NOISE_DEG, AUTO_RELAX_FLAT_SHARE)
        ));
        // A flat-faceted part at light noise: an irregular triangulation, not noise.
        assert!(!relax_fires(
            r + 1.0,
            sig(AUTO_RELAX_FLAT_NOISE_DEG - 1.0, 0.9)
        ));
        // Light noise on a curved mesh: its own triangulation explains the ratio.
        assert!(!relax_fires(r + 1.0, sig(AUTO_RELAX_NOISE_DEG - 1.0, 0.1)));
        // No tangential evidence: never.
        assert!(!relax_fires(r - 0.01, sig(120.0, 0.9)));
    }
}
