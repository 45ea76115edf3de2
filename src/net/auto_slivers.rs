//! The auto rules' guard for nearly clean parts made of long thin triangles. `--passes auto`
//! and `--relax auto` decide from the network's reading of the noise, and on a CAD export
//! whose faces are mostly slivers that reading is wrong: the mean filter behind the
//! network's a^M input bends such a part crease to crease, so a clean one reads as heavy
//! noise (docs/method.md, "Long thin triangles and the auto rules"). The rules then add
//! passes and relax vertices along the surface, which wrecks what was nearly clean. The guard
//! looks at the input itself instead: when more than [`SLIVER_WARN_SHARE`] of the faces are
//! slivers and at least [`GUARD_FLAT_SHARE`] of the edge-adjacent face pairs are already flat
//! (normals within [`FLAT_PAIR_DEG`](super::FLAT_PAIR_DEG)) — which no per-vertex noise of
//! 0.1 ē or more leaves on such a part — the run is one plain pass. Both backends call
//! [`guard_slivers`] on the host before anything else.

use super::{flat_pair_counts, flat_share, DenoiseOptions};
use crate::mesh::SLIVER_WARN_SHARE;
use crate::{Mesh, Topology};

/// The share of the input's edge-adjacent face pairs already flat (within
/// [`FLAT_PAIR_DEG`](super::FLAT_PAIR_DEG)) at or above which a sliver-made input counts as
/// nearly clean. On the 14 sliver-made validation parts it is 0.36–0.94 clean and 0.29–0.92
/// under the smooth `view` kinds, against at most 0.10 under every Gaussian, isotropic and
/// mixed kind from 0.1 ē and under `imp:0.5` (docs/method.md).
pub const GUARD_FLAT_SHARE: f64 = 0.2;

/// Whether `mesh` gets the built-in model for long thin triangles
/// ([`Model::builtin_slivers`](super::Model::builtin_slivers)) when no model is named: more
/// than [`SLIVER_WARN_SHARE`] of its faces are slivers, the warning's bound. On the 38
/// validation meshes that model is closer to the clean mesh on each of the 14 such parts
/// (0.57–0.97× the default model's E_a over the 19 noise kinds) and farther on the classic
/// CAD meshes (1.31–1.34×), which have none (docs/evaluation.md).
pub fn wants_slivers_model(mesh: &Mesh) -> bool {
    mesh.sliver_share() > SLIVER_WARN_SHARE
}

/// What the guard measured and decided.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SliverGuard {
    /// The input's share of long thin faces ([`Mesh::sliver_share`]).
    pub sliver_share: f32,
    /// The input's share of flat edge-adjacent face pairs; computed only when the sliver
    /// share is over [`SLIVER_WARN_SHARE`] (0 otherwise).
    pub flat_share: f64,
    /// Whether the auto rules gave way to one plain pass.
    pub fired: bool,
}

/// The options a run goes on with, and what the guard saw. Without either auto rule the
/// options are returned as given and nothing is measured (`None`). When the guard fires,
/// the auto rules asked for become one plain pass: one pass (with `auto_passes`), no
/// relaxation and no pre-smoothing (with `auto_relax`); fixed settings stay as given.
/// `topo` is called only when the sliver share is over the bound (the GPU builds its host
/// topology lazily).
pub fn guard_slivers<'a>(
    mesh: &Mesh,
    topo: impl FnOnce() -> &'a Topology,
    opts: &DenoiseOptions,
) -> (DenoiseOptions, Option<SliverGuard>) {
    if !opts.auto_passes && !opts.auto_relax {
        return (opts.clone(), None);
    }
    let sliver_share = mesh.sliver_share();
    let made_of_slivers = sliver_share > SLIVER_WARN_SHARE;
    let flat_share = if made_of_slivers {
        let (flat, pairs) = flat_pair_counts(&mesh.face_normals(), topo());
        flat_share(flat, pairs)
    } else {
        0.0
    };
    let fired = made_of_slivers && flat_share >= GUARD_FLAT_SHARE;
    let mut out = opts.clone();
    if fired {
        if out.auto_passes {
            out.auto_passes = false;
            out.passes = 1;
        }
        if out.auto_relax {
            out.auto_relax = false;
            out.relax = 0;
            out.presmooth = 0;
        }
    }
    let guard = SliverGuard {
        sliver_share,
        flat_share,
        fired,
    };
    (out, Some(guard))
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec3;

    /// A flat strip of `n` quads, each split into two triangles `height` tall on a unit
    /// base: slivers when `height` is under a tenth.
    fn strip(n: usize, height: f32) -> Mesh {
        let mut positions = Vec::new();
        for i in 0..=n {
            positions.push(Vec3::new(i as f32, 0.0, 0.0));
            positions.push(Vec3::new(i as f32, height, 0.0));
        }
        let mut faces = Vec::new();
        for i in 0..n as u32 {
            let (a, b, c, d) = (2 * i, 2 * i + 1, 2 * i + 2, 2 * i + 3);
            faces.push([a, c, b]);
            faces.push([b, c, d]);
        }
        Mesh::new(positions, faces).unwrap()
    }

    #[test]
    fn a_flat_sliver_strip_gets_one_plain_pass_and_fixed_settings_stay() {
        let m = strip(20, 0.02);
        let topo = Topology::new(&m);
        let auto = DenoiseOptions::default();
        assert!(auto.auto_passes && auto.auto_relax && auto.passes > 1);
        let (out, g) = guard_slivers(&m, || &topo, &auto);
        let g = g.unwrap();
        assert!(
            g.fired && g.sliver_share > 0.9 && g.flat_share > 0.99,
            "{g:?}"
        );
        assert_eq!((out.passes, out.auto_passes), (1, false));
        assert_eq!((out.relax, out.presmooth, out.auto_relax), (0, 0, false));
        // Fixed settings are the user's: nothing measured, nothing changed.
        let fixed = DenoiseOptions {
            passes: 3,
            ..DenoiseOptions::plain()
        };
        let (same, none) = guard_slivers(&m, || unreachable!(), &fixed);
        assert_eq!((same.passes, none), (3, None));
    }

    #[test]
    fn well_shaped_or_rough_inputs_keep_the_auto_rules() {
        let auto = DenoiseOptions::default();
        // Well-shaped and flat: not made of slivers.
        let fine = strip(20, 1.0);
        let (out, g) = guard_slivers(&fine, || unreachable!(), &auto);
        assert!(!g.unwrap().fired);
        assert_eq!(out, auto);
        // Slivers, but bent from face to face (a sphere stretched forty-fold): not flat.
        let mut bent = crate::procedural::sphere(2);
        for p in bent.positions.iter_mut() {
            p.x *= 40.0;
        }
        let topo = Topology::new(&bent);
        let (out, g) = guard_slivers(&bent, || &topo, &auto);
        let g = g.unwrap();
        assert!(
            !g.fired && g.sliver_share > 0.5 && g.flat_share < GUARD_FLAT_SHARE,
            "{g:?}"
        );
        assert!(out.auto_passes);
    }
}
