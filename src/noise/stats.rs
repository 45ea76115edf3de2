//! What noise a noisy/clean pair shows, in the terms that tell scanners apart: how large the
//! displacement is (× the clean mesh's mean edge ē), how much of it lies along the normals,
//! how much along one direction of space (a depth sensor's viewing axis), and how far it
//! stays correlated across the surface (the correlation of the normal displacement of
//! vertices k rings apart). `fcl-gpu eval --noise-stats` prints it, for a user's own scan
//! against its ground truth or for any synthetic kind, so a spec string can be matched to a
//! scanner.

use crate::rng::Rng;
use crate::{Error, Mesh, Result};
use glam::{DMat3, DVec3};

/// Rings at which [`NoiseStats::ring_correlation`] is measured by default.
pub const RINGS: [usize; 4] = [1, 2, 4, 8];

/// Vertices whose rings are walked for the correlations (a seeded sample: the cost stays
/// bounded on large meshes).
const SAMPLE: usize = 4000;

/// The statistics of one pair.
#[derive(Clone, Debug, PartialEq)]
pub struct NoiseStats {
    /// RMS displacement, × ē.
    pub rms: f64,
    /// RMS of its part along the clean vertex normals, × ē.
    pub rms_normal: f64,
    /// RMS of its part in the tangent planes, × ē.
    pub rms_tangential: f64,
    /// Share of the squared displacement along its main direction (1: all along one axis;
    /// a third: no preferred direction).
    pub axis_share: f64,
    /// That direction.
    pub axis: DVec3,
    /// (k, correlation of the normal displacement of vertices exactly k rings apart).
    pub ring_correlation: Vec<(usize, f64)>,
}

/// The statistics of `noisy` against `clean` (the same vertices, in the same order).
pub fn noise_stats(clean: &Mesh, noisy: &Mesh, rings: &[usize]) -> Result<NoiseStats> {
    let n = clean.num_vertices();
    if noisy.num_vertices() != n {
        return Err(Error::Invalid(format!(
            "the noisy mesh has {} vertices, the clean one {n}: the pair must share its vertices",
            noisy.num_vertices()
        )));
    }
    let e = clean.mean_edge_length() as f64;
    if e.is_nan() || e <= 0.0 {
        return Err(Error::Invalid("the clean mesh has no edge length".into()));
    }
    let normals = clean.vertex_normals();
    let d: Vec<DVec3> = (0..n)
        .map(|v| (noisy.positions[v] - clean.positions[v]).as_dvec3() / e)
        .collect();
    let s: Vec<f64> = (0..n).map(|v| d[v].dot(normals[v].as_dvec3())).collect();
    let mean_sq = |f: &dyn Fn(usize) -> f64| ((0..n).map(f).sum::<f64>() / n.max(1) as f64).sqrt();
    let rms = mean_sq(&|v| d[v].length_squared());
    let rms_normal = mean_sq(&|v| s[v] * s[v]);
    let rms_tangential = mean_sq(&|v| (d[v] - normals[v].as_dvec3() * s[v]).length_squared());
    // The second moment of the displacement; its largest eigenvector is the main direction.
    let mut m = DMat3::ZERO;
    for x in &d {
        m += DMat3::from_cols(*x * x.x, *x * x.y, *x * x.z);
    }
    let (axis, top) = top_eigen(&m);
    let trace = m.x_axis.x + m.y_axis.y + m.z_axis.z;
    let axis_share = if trace > 0.0 { top / trace } else { 0.0 };
    Ok(NoiseStats {
        rms,
        rms_normal,
        rms_tangential,
        axis_share,
        axis,
        ring_correlation: ring_correlations(clean, &s, rings),
    })
}

/// The largest eigenvalue of a symmetric positive semi-definite matrix and its unit
/// eigenvector, by power iteration from a start no eigenvector is orthogonal to in practice.
fn top_eigen(m: &DMat3) -> (DVec3, f64) {
    let mut v = DVec3::new(0.577_350_3, 0.577_350_2, 0.577_350_4);
    for _ in 0..200 {
        let w = *m * v;
        let l = w.length();
        if l == 0.0 {
            return (DVec3::Z, 0.0);
        }
        v = w / l;
    }
    (v, v.dot(*m * v))
}

/// Pearson correlation of `s` over pairs of vertices exactly k rings apart, for each k,
/// from a seeded sample of start vertices (breadth-first over the mesh's edges).
fn ring_correlations(mesh: &Mesh, s: &[f64], rings: &[usize]) -> Vec<(usize, f64)> {
    let n = mesh.num_vertices();
    let mut adj: Vec<Vec<u32>> = vec![Vec::new(); n];
    for f in &mesh.faces {
        for k in 0..3 {
            let (a, b) = (f[k], f[(k + 1) % 3]);
            if a != b {
                adj[a as usize].push(b);
                adj[b as usize].push(a);
            }
        }
    }
    for a in &mut adj {
        a.sort_unstable();
        a.dedup();
    }
    let mean = s.iter().sum::<f64>() / n.max(1) as f64;
    let var = s.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n.max(1) as f64;
    let far = rings.iter().copied().max().unwrap_or(0);
    let mut starts: Vec<usize> = (0..n).collect();
    if n > SAMPLE {
        let mut rng = Rng::new(0x5747_5354);
        for i in 0..SAMPLE {
            let j = i + rng.below(n - i);
            starts.swap(i, j);
        }
        starts.truncate(SAMPLE);
    }
    let mut sum = vec![0.0f64; far + 1];
    let mut count = vec![0usize; far + 1];
    let mut ring_of = vec![usize::MAX; n];
    let mut touched = Vec::new();
    for &v in &starts {
        let mut frontier = vec![v as u32];
        ring_of[v] = 0;
        touched.push(v);
        for k in 1..=far {
            let mut next = Vec::new();
            for &u in &frontier {
                for &w in &adj[u as usize] {
                    if ring_of[w as usize] == usize::MAX {
                        ring_of[w as usize] = k;
                        touched.push(w as usize);
                        next.push(w);
                    }
                }
            }
            for &w in &next {
                sum[k] += (s[v] - mean) * (s[w as usize] - mean);
                count[k] += 1;
            }
            frontier = next;
        }
        for t in touched.drain(..) {
            ring_of[t] = usize::MAX;
        }
    }
    rings
        .iter()
        .map(|&k| {
            let c = if count[k] > 0 && var > 0.0 {
                sum[k] / count[k] as f64 / var
            } else {
                f64::NAN
            };
            (k, c)
        })
        .collect()
}

/// The header of [`markdown_row`]'s table.
pub fn markdown_header(rings: &[usize]) -> String {
    let ks: Vec<String> = rings.iter().map(|k| k.to_string()).collect();
    format!(
        "| pair | displacement RMS / ē | along the normals | tangential | share along one axis | correlation {} rings apart |\n|---|---|---|---|---|---|",
        ks.join(" / ")
    )
}

/// One table row: `name` and the statistics, as in issue 42's table.
pub fn markdown_row(name: &str, st: &NoiseStats) -> String {
    let c: Vec<String> = st
        .ring_correlation
        .iter()
        .map(|(_, c)| format!("{c:.2}"))
        .collect();
    format!(
        "| {name} | {:.2} | {:.2} | {:.2} | {:.2} | {} |",
        st.rms,
        st.rms_normal,
        st.rms_tangential,
        st.axis_share,
        c.join(" / ")
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::noise::{add_noise, NoiseSpec};
    use crate::procedural;

    fn stats(spec: &str) -> NoiseStats {
        let clean = procedural::sphere(5);
        let noisy = add_noise(&clean, &spec.parse::<NoiseSpec>().unwrap().with_seed(3));
        noise_stats(&clean, &noisy, &RINGS).unwrap()
    }

    #[test]
    fn each_kind_shows_its_size_direction_and_reach() {
        let iid = stats("normal:0.3");
        assert!(
            (iid.rms - 0.3).abs() < 0.03 && iid.rms_tangential < 1e-6,
            "{iid:?}"
        );
        assert!(
            iid.ring_correlation.iter().all(|(_, c)| c.abs() < 0.1),
            "{iid:?}"
        );
        let iso = stats("iso:0.3");
        assert!(iso.rms_tangential > iso.rms_normal, "{iso:?}");
        assert!(iso.axis_share < 0.45, "{iso:?}");
        let view = stats("view:0.3@5");
        assert!(view.axis_share > 0.99, "{view:?}");
        let near = stats("corr:0.3@3");
        let wide = stats("corr:0.3@10");
        for i in 0..RINGS.len() {
            assert!(
                wide.ring_correlation[i].1 > near.ring_correlation[i].1,
                "{near:?} {wide:?}"
            );
        }
        assert!(
            near.ring_correlation[0].1 > 0.7 && wide.ring_correlation[3].1 > 0.3,
            "{wide:?}"
        );
    }

    #[test]
    fn a_pair_must_share_its_vertices() {
        let a = procedural::sphere(2);
        let b = procedural::sphere(3);
        assert!(noise_stats(&a, &b, &RINGS).is_err());
        let s = noise_stats(&a, &a, &RINGS).unwrap();
        assert_eq!(s.rms, 0.0);
    }
}
