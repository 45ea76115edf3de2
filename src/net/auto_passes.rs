//! `--passes auto`: what each pass measures ([`PassSignals`]) and the one rule both backends
//! apply to it ([`auto_continue`]). The thresholds were chosen on the validation split and
//! training meshes (`studies/src/passes_study.rs`, docs/method.md).

use crate::Topology;
use glam::Vec3;

/// Another pass follows one whose input the network judged at least this noisy (mean
/// predicted noise angle of the centre faces, degrees): heavy noise on any surface.
pub const AUTO_THRESHOLD_DEG: f64 = 90.0;

/// Two edge-adjacent faces count as coplanar when their filtered normals lie within this
/// angle (degrees).
pub const FLAT_PAIR_DEG: f32 = 2.0;

/// Another pass follows one whose filtered normals have at least
/// `AUTO_FLAT_SHARE − AUTO_FLAT_SHARE_PER_DEG × noise_deg` coplanar adjacent pairs: a
/// piecewise-flat surface (CAD parts, also finely tessellated organic ones), where further
/// passes lower the error. Heavier predicted noise leaves fewer pairs flat after one pass on
/// the same surface, hence the slope.
pub const AUTO_FLAT_SHARE: f64 = 0.54;

/// The flat-share bound's slope per degree of predicted input noise (see [`AUTO_FLAT_SHARE`]).
pub const AUTO_FLAT_SHARE_PER_DEG: f64 = 0.003;

/// `--passes auto`: the most passes.
pub const AUTO_MAX_PASSES: usize = 4;

/// After this many passes, another one runs only while the normals settle: the last pass
/// moved them by less than [`AUTO_SHIFT_DEG`], or by less than [`AUTO_SHIFT_RATIO`] of what
/// the first pass moved them.
pub const AUTO_SHIFT_AFTER: usize = 3;

/// The normal shift (mean angle between each face's filtered normal and its normal at the
/// pass's input, degrees) below which a pass past the [`AUTO_SHIFT_AFTER`]th still follows:
/// piecewise-flat parts converge (their filtered normals settle onto the faces they come
/// from), while on curved surfaces the filter keeps bending the mesh towards planes it does
/// not follow (docs/method.md).
pub const AUTO_SHIFT_DEG: f64 = 0.9;

/// A pass past the [`AUTO_SHIFT_AFTER`]th also follows when the last pass moved the normals
/// by less than this share of the first pass's shift: the scale-free form of "the normals
/// settle", for heavier noise, where the first pass moves the normals by 20–47° and a third
/// pass that still moves them by 1–1.7° is converging: on the CAD meshes with a share of
/// 0.025–0.081 a fourth pass lowers E_a by 1–15%, while on the curved or finely tessellated
/// surfaces it makes worse the share is 0.090–0.17 (an exception each way; docs/method.md,
/// "Re-fitted with the shipped model").
pub const AUTO_SHIFT_RATIO: f64 = 0.085;

/// The cosine the flatness test compares with (the GPU's `FLAT_PAIR_COS`).
pub fn flat_pair_cos() -> f32 {
    FLAT_PAIR_DEG.to_radians().cos()
}

/// What one pass measured, the signals `--passes auto` decides by.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PassSignals {
    /// The network's predicted mean noise angle of the pass's input, degrees
    /// ([`predicted_noise_deg`]).
    pub noise_deg: f64,
    /// Share of edge-adjacent face pairs whose filtered normals lie within
    /// [`FLAT_PAIR_DEG`] of each other ([`flat_share`]).
    pub flat_share: f64,
    /// Mean angle between each face's filtered normal and its normal at the pass's input,
    /// degrees ([`normal_shift_deg`]).
    pub shift_deg: f64,
}

/// The angle between a filtered normal and the input normal of its face, radians, as
/// atan2(|a × b|, a · b) (accurate for small angles, where acos is not); 0 where either is
/// not a unit vector (degenerate faces). The GPU computes the same in
/// `shaders/normal_shift.wgsl`.
pub fn shift_angle(a: Vec3, b: Vec3) -> f32 {
    if a.length_squared() < 0.25 || b.length_squared() < 0.25 {
        0.0
    } else {
        a.cross(b).length().atan2(a.dot(b))
    }
}

/// Σ over faces of [`shift_angle`] between `filtered` and `input` normals, radians.
pub fn normal_shift_sum(filtered: &[Vec3], input: &[Vec3]) -> f64 {
    filtered
        .iter()
        .zip(input)
        .map(|(&a, &b)| shift_angle(a, b) as f64)
        .sum()
}

/// The mean normal shift in degrees from its sum over `faces` faces (radians).
pub fn normal_shift_deg(sum_rad: f64, faces: usize) -> f64 {
    if faces == 0 {
        0.0
    } else {
        (sum_rad / faces as f64).to_degrees()
    }
}

/// Predicted mean noise angle, in degrees, from the sum over centre faces of 1 − W^n
/// (W^n's target is 1 − angle/π, spec §6).
pub fn predicted_noise_deg(sum_one_minus_wn: f64, faces: usize) -> f64 {
    if faces == 0 {
        0.0
    } else {
        sum_one_minus_wn / faces as f64 * 180.0
    }
}

/// Over edge-adjacent face pairs (each counted once): how many have normals within
/// [`FLAT_PAIR_DEG`], and how many there are. The GPU counts the same pairs
/// (`shaders/flat_pairs.wgsl`).
pub fn flat_pair_counts(normals: &[Vec3], topo: &Topology) -> (u64, u64) {
    flat_pair_counts_within(normals, topo, flat_pair_cos())
}

/// [`flat_pair_counts`] for pairs whose normals' dot product is at least `cos` (studies of
/// other angles).
pub fn flat_pair_counts_within(normals: &[Vec3], topo: &Topology, cos: f32) -> (u64, u64) {
    let (mut flat, mut pairs) = (0u64, 0u64);
    for (f, n) in normals.iter().enumerate() {
        for &g in topo.face_edge_neighbors.row(f) {
            if g as usize > f {
                pairs += 1;
                flat += u64::from(n.dot(normals[g as usize]) >= cos);
            }
        }
    }
    (flat, pairs)
}

/// `flat` of `pairs` as a share (0 without pairs).
pub fn flat_share(flat: u64, pairs: u64) -> f64 {
    if pairs == 0 {
        0.0
    } else {
        flat as f64 / pairs as f64
    }
}

/// The share of flat pairs at or above which another pass follows one whose input had
/// `noise_deg` predicted noise.
pub fn flat_share_bound(noise_deg: f64) -> f64 {
    AUTO_FLAT_SHARE - AUTO_FLAT_SHARE_PER_DEG * noise_deg
}

/// Whether `--passes auto` runs another pass of at most `max` after the passes that measured
/// `passes` (in order): on heavy noise, or on a piecewise-flat surface; past the
/// [`AUTO_SHIFT_AFTER`]th pass only while the normals settle.
pub fn auto_continue(max: usize, passes: &[PassSignals]) -> bool {
    let (Some(first), Some(last)) = (passes.first(), passes.last()) else {
        return max > 0;
    };
    let done = passes.len();
    done < max
        && (last.noise_deg >= AUTO_THRESHOLD_DEG
            || last.flat_share >= flat_share_bound(last.noise_deg))
        && (done < AUTO_SHIFT_AFTER
            || last.shift_deg < AUTO_SHIFT_DEG
            || last.shift_deg < AUTO_SHIFT_RATIO * first.shift_deg)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::procedural;

    #[test]
    fn flat_pairs_of_a_cube_and_a_sphere() {
        // A cube's pairs are coplanar except across its 12 edges; a coarse sphere has none.
        let cube = procedural::cube(4);
        let topo = Topology::new(&cube);
        let (flat, pairs) = flat_pair_counts(&cube.face_normals(), &topo);
        let edges = topo.face_edge_neighbors.items.len() as u64 / 2;
        assert_eq!(pairs, edges);
        assert_eq!(pairs - flat, 12 * 4, "{flat} of {pairs}");
        let sphere = procedural::sphere(2);
        let topo = Topology::new(&sphere);
        let (flat, pairs) = flat_pair_counts(&sphere.face_normals(), &topo);
        assert!(pairs > 0);
        assert_eq!(flat, 0);
        assert_eq!(flat_share(0, 0), 0.0);
    }

    #[test]
    fn the_rule_reads_both_signals() {
        let s = |noise_deg, flat_share| PassSignals {
            noise_deg,
            flat_share,
            shift_deg: 2.0 * AUTO_SHIFT_DEG,
        };
        assert!(!auto_continue(3, &[s(10.0, 0.1)]));
        assert!(auto_continue(3, &[s(AUTO_THRESHOLD_DEG, 0.1)]));
        // Flatter than the bound at this noise: another pass; just under it: none.
        let bound = flat_share_bound(30.0);
        assert!(bound > 0.0 && bound < flat_share_bound(0.0));
        assert!(auto_continue(3, &[s(30.0, bound)]));
        assert!(!auto_continue(3, &[s(30.0, bound - 1e-3)]));
        assert!(!auto_continue(3, &[s(180.0, 1.0); 3]));
        assert!(auto_continue(3, &[]));
        // Past the AUTO_SHIFT_AFTERth pass the shift decides too (before it, it does not):
        // its absolute value, or its share of the first pass's shift.
        let flat = s(1.0, 1.0);
        let settled = PassSignals {
            shift_deg: AUTO_SHIFT_DEG - 0.01,
            ..flat
        };
        let moving = PassSignals {
            shift_deg: 1.5,
            ..flat
        };
        let first = |shift_deg| PassSignals { shift_deg, ..flat };
        // The first pass moved the normals just enough (or just not enough) for the last
        // one's 1.5° to be under AUTO_SHIFT_RATIO of it.
        let heavy = first(1.5 / AUTO_SHIFT_RATIO + 0.1);
        let light = first(1.5 / AUTO_SHIFT_RATIO - 0.1);
        let run = |first: PassSignals, then: PassSignals, n: usize| {
            let mut v = vec![first];
            v.resize(n, then);
            auto_continue(AUTO_MAX_PASSES, &v)
        };
        let n = AUTO_SHIFT_AFTER;
        assert!(run(light, moving, n - 1));
        assert!(!run(light, moving, n));
        assert!(run(light, settled, n));
        assert!(run(heavy, moving, n));
        assert!(!run(heavy, settled, AUTO_MAX_PASSES));
    }

    #[test]
    fn normal_shift_is_the_mean_angle() {
        let z = Vec3::Z;
        let tilt = |deg: f32| {
            let r = deg.to_radians();
            Vec3::new(r.sin(), 0.0, r.cos())
        };
        assert_eq!(shift_angle(z, z), 0.0);
        assert!((shift_angle(tilt(0.5), z).to_degrees() - 0.5).abs() < 1e-4);
        assert!((shift_angle(tilt(120.0), z).to_degrees() - 120.0).abs() < 1e-3);
        // A degenerate face (zero normal) counts as no shift, and still counts as a face.
        let filtered = [tilt(1.0), tilt(3.0), z];
        let input = [z, z, Vec3::ZERO];
        let mean = normal_shift_deg(normal_shift_sum(&filtered, &input), 3);
        assert!((mean - 4.0 / 3.0).abs() < 1e-4, "{mean}");
        assert_eq!(normal_shift_deg(0.0, 0), 0.0);
    }
}
