//! `--relax auto`: whether the run also moves vertices along the surface. Noise in a random
//! 3-D direction slides vertices along the surface, which no filtered normal can see; one
//! Taubin step on the input and one tangential relaxation round per pass
//! (`filter::relax_tangential`, then the vertex update again) undo much of it, but on an
//! irregular mesh with noise along the normals only they move vertices away from where they
//! belong. The signal tells the two apart on the input,
//! from two things: the **tangential ratio** of the input — the energy of the ring offsets
//! (vertex → mean of its ring) within the tangent plane over the energy along the vertex
//! normal; normal-direction noise adds only to the denominator, 3-D noise twice as much to the
//! numerator as to the denominator — and what the network makes of the input ([`PassSignals`]
//! of a plain first pass). Those are estimated before the first pass by a **probe**: the
//! network on [`PROBE_FACES`] sampled faces and one edge neighbour of each ([`probe_sample`],
//! [`probe_signals`]), so deciding costs a few percent of a pass instead of a pass thrown
//! away. When [`relax_fires`], the run starts from the input after one Taubin step, relaxing
//! every pass (both backends, the same functions). Thresholds chosen on the validation split
//! and training meshes (docs/method.md).

use super::{flat_pair_cos, predicted_noise_deg, shift_angle, PassSignals};
use super::{normal_shift_deg, DenoiseOptions};
use crate::{Mesh, Topology};
use glam::Vec3;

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
    /// The probe's estimate of a plain first pass's signals ([`probe_signals`]); `None`
    /// when the ratio alone ruled relaxation out (below [`AUTO_RELAX_RATIO`]: no probe ran).
    pub probe: Option<PassSignals>,
    /// Whether [`relax_fires`] fired (the run then started from the pre-smoothed input,
    /// relaxing every pass).
    pub relaxed: bool,
}

/// The tangential plan both backends run `opts` with, and with
/// [`DenoiseOptions::auto_relax`] what decided it. Without `auto_relax` it is the plan asked
/// for. With it, `ratio` is called first; when it reaches [`AUTO_RELAX_RATIO`], `probe`
/// estimates a plain first pass's signals, and the plan asked for runs when [`relax_fires`],
/// a plain one otherwise.
pub fn plan_tangential<E>(
    opts: &DenoiseOptions,
    ratio: impl FnOnce() -> f64,
    probe: impl FnOnce() -> Result<PassSignals, E>,
) -> Result<(TangentialPlan, Option<TangentialDecision>), E> {
    let asked = TangentialPlan {
        relax: opts.relax,
        presmooth: opts.presmooth,
    };
    if !opts.auto_relax {
        return Ok((asked, None));
    }
    let ratio = ratio();
    let probe = if ratio >= AUTO_RELAX_RATIO {
        Some(probe()?)
    } else {
        None
    };
    let relaxed = probe.is_some_and(|s| relax_fires(ratio, s));
    let plan = if relaxed {
        asked
    } else {
        TangentialPlan::default()
    };
    let decision = TangentialDecision {
        ratio,
        probe,
        relaxed,
    };
    Ok((plan, Some(decision)))
}

/// Faces the probe samples: enough that its estimates are close to a whole pass's (the flat
/// share of as many pairs has a standard error of at most 1.1 points; the predicted noise, a
/// mean over as many faces, is within about half a degree on the validation meshes), and a
/// few percent of a pass's work on a 100k-face mesh (at most twice as many patches).
pub const PROBE_FACES: usize = 2048;

/// The probe's sample. Faces are drawn uniformly, and each pairs with one of its
/// edge neighbours: drawing pairs instead would favour faces with many neighbours (those
/// along non-manifold edges, where the network sees more noise: armor-cat read 3–5° high).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ProbeSample {
    /// The sampled faces, ascending: the predicted noise and the normal shift are their
    /// means.
    pub faces: Vec<u32>,
    /// Partners of the sampled faces that are not sampled themselves, ascending: run for
    /// their filtered normals only.
    pub partners: Vec<u32>,
    /// Edge-adjacent pairs (f, g), f < g, whose filtered normals give the flat share.
    pub pairs: Vec<(u32, u32)>,
}

/// The probe's sample of a mesh of `faces` faces. Up to 2 × [`PROBE_FACES`] faces: every
/// face and every edge-adjacent pair once (then the probe's signals are a whole pass's).
/// Otherwise one face at a random place in each of [`PROBE_FACES`] equal runs of the face
/// order (stratified, so spread over the mesh; random within its run, so a regular face order
/// cannot alias with the stride), paired with a random one of its edge neighbours (none for a
/// face without any); a fixed seed, so the same on every run and backend.
pub fn probe_sample(topo: &Topology, faces: usize) -> ProbeSample {
    let row = |f: usize| topo.face_edge_neighbors.row(f);
    if faces <= 2 * PROBE_FACES {
        let pairs = (0..faces)
            .flat_map(|f| {
                row(f)
                    .iter()
                    .filter(move |&&g| g as usize > f)
                    .map(move |&g| (f as u32, g))
            })
            .collect();
        return ProbeSample {
            faces: (0..faces as u32).collect(),
            partners: Vec::new(),
            pairs,
        };
    }
    let mut rng = crate::rng::Rng::new(0x5eed_9e0b);
    let run = faces as f64 / PROBE_FACES as f64;
    let mut sampled = Vec::with_capacity(PROBE_FACES);
    let mut pairs = Vec::with_capacity(PROBE_FACES);
    for k in 0..PROBE_FACES {
        let f = (((k as f64 + rng.uniform()) * run) as usize).min(faces - 1);
        sampled.push(f as u32);
        let nb = row(f);
        if !nb.is_empty() {
            let g = nb[rng.below(nb.len())];
            let f = f as u32;
            pairs.push((f.min(g), f.max(g)));
        }
    }
    // Runs are at least two faces long, so the sampled faces are distinct and ascending.
    let mut partners: Vec<u32> = pairs
        .iter()
        .flat_map(|&(f, g)| [f, g])
        .filter(|x| sampled.binary_search(x).is_err())
        .collect();
    partners.sort_unstable();
    partners.dedup();
    ProbeSample {
        faces: sampled,
        partners,
        pairs,
    }
}

/// A plain first pass's signals estimated from the probe: `sum_one_minus_wn` is Σ 1 − W^n
/// over the sample's faces (not the partners), `filtered` and `input` are per face (only the
/// sample's centres are read) the filtered normals and the input's face normals; the noise
/// estimate goes through `config`'s calibration
/// ([`rule_noise_deg`](super::Config::rule_noise_deg)), as every pass's does. Both backends
/// call this with what their network made of the sample.
pub fn probe_signals(
    config: &super::Config,
    sample: &ProbeSample,
    sum_one_minus_wn: f64,
    filtered: &[Vec3],
    input: &[Vec3],
) -> PassSignals {
    let cos = flat_pair_cos();
    let flat = sample
        .pairs
        .iter()
        .filter(|&&(f, g)| filtered[f as usize].dot(filtered[g as usize]) >= cos)
        .count();
    let shift: f64 = sample
        .faces
        .iter()
        .map(|&f| shift_angle(filtered[f as usize], input[f as usize]) as f64)
        .sum();
    let raw = predicted_noise_deg(sum_one_minus_wn, sample.faces.len());
    PassSignals {
        noise_deg: config.rule_noise_deg(raw),
        flat_share: super::flat_share(flat as u64, sample.pairs.len() as u64),
        shift_deg: normal_shift_deg(shift, sample.faces.len()),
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
    fn the_probe_decides_the_plan_before_any_pass() {
        let auto = crate::net::RelaxCount::Auto.apply(DenoiseOptions::plain());
        let asked = TangentialPlan {
            relax: 1,
            presmooth: 1,
        };
        let sig = |noise_deg| PassSignals {
            noise_deg,
            ..Default::default()
        };
        // (ratio, probe's noise) → (probe runs, plan run).
        let cases = [
            (2.0, 120.0, true, asked),
            (2.0, 10.0, true, TangentialPlan::default()),
            (1.0, 120.0, false, TangentialPlan::default()),
        ];
        for (ratio, noise, probed, plan) in cases {
            let mut probes = 0;
            let (out, d) = plan_tangential(
                &auto,
                || ratio,
                || {
                    probes += 1;
                    Ok::<_, ()>(sig(noise))
                },
            )
            .unwrap();
            assert_eq!((probes, out), (probed as usize, plan));
            assert_eq!(
                d,
                Some(TangentialDecision {
                    ratio,
                    probe: probed.then(|| sig(noise)),
                    relaxed: plan == asked,
                })
            );
        }
        // A fixed plan: one run, no ratio, no probe.
        let fixed = crate::net::RelaxCount::Fixed(2).apply(DenoiseOptions::plain());
        let (out, d) = plan_tangential(
            &fixed,
            || unreachable!(),
            || -> Result<PassSignals, ()> { unreachable!() },
        )
        .unwrap();
        assert_eq!((out.relax, d), (2, None));
    }

    #[test]
    fn a_small_mesh_probes_every_pair_and_face() {
        let m = procedural::sphere(2);
        let topo = Topology::new(&m);
        let s = probe_sample(&topo, m.num_faces());
        assert!(m.num_faces() <= 2 * PROBE_FACES);
        assert_eq!(s.faces, (0..m.num_faces() as u32).collect::<Vec<_>>());
        assert!(s.partners.is_empty());
        assert_eq!(s.pairs.len(), m.num_faces() * 3 / 2);
        // Then the signals are a whole pass's, computed the same way.
        let input = m.face_normals();
        let filtered: Vec<Vec3> = input
            .iter()
            .enumerate()
            .map(|(i, n)| {
                if i % 3 == 0 {
                    *n
                } else {
                    (*n + Vec3::X * 0.01).normalize()
                }
            })
            .collect();
        let got = probe_signals(&crate::net::Config::tiny(), &s, 7.5, &filtered, &input);
        let (flat, pairs) = crate::net::flat_pair_counts(&filtered, &topo);
        assert_eq!(got.flat_share, crate::net::flat_share(flat, pairs));
        assert_eq!(got.noise_deg, predicted_noise_deg(7.5, m.num_faces()));
        let shift = crate::net::normal_shift_sum(&filtered, &input);
        assert!((got.shift_deg - normal_shift_deg(shift, m.num_faces())).abs() < 1e-9);
    }

    #[test]
    fn a_large_mesh_probes_a_fixed_spread_sample_of_faces() {
        let m = procedural::sphere(6);
        let nf = m.num_faces();
        let topo = Topology::new(&m);
        assert!(nf > 8 * PROBE_FACES, "{nf}");
        let s = probe_sample(&topo, nf);
        // One face in each run of nf / PROBE_FACES faces, ascending.
        assert_eq!(s.faces.len(), PROBE_FACES);
        let run = nf / PROBE_FACES;
        for (k, &f) in s.faces.iter().enumerate() {
            assert!((k * run..(k + 1) * run).contains(&(f as usize)), "{k}: {f}");
        }
        // Each paired with one of its edge neighbours (a closed mesh: all of them).
        assert_eq!(s.pairs.len(), PROBE_FACES);
        for (&(f, g), &x) in s.pairs.iter().zip(&s.faces) {
            assert!(f < g && topo.face_edge_neighbors.row(f as usize).contains(&g));
            assert!(f == x || g == x);
        }
        // Partners: the pairs' other faces, sorted, none of them sampled.
        let mut want: Vec<u32> = s.pairs.iter().flat_map(|&(f, g)| [f, g]).collect();
        want.retain(|x| s.faces.binary_search(x).is_err());
        want.sort_unstable();
        want.dedup();
        assert_eq!(s.partners, want);
        assert!(s.faces.len() + s.partners.len() <= 2 * PROBE_FACES);
        // The same sample every time.
        assert_eq!(probe_sample(&topo, nf), s);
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
