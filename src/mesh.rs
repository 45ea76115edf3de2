//! The in-memory triangle mesh every stage works on, and its per-face geometry.

use glam::{DVec3, Vec3};

/// A welded triangle mesh: positions plus triangles indexing them.
///
/// Vertex and face order are those of the file it came from (see [`crate::io`]), so
/// two meshes read from a clean/noisy pair stay comparable index by index.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Mesh {
    /// Vertex positions.
    pub positions: Vec<Vec3>,
    /// Triangles as three vertex indices, counter-clockwise seen from outside.
    pub faces: Vec<[u32; 3]>,
}

impl Mesh {
    /// Builds a mesh, checking that every index is in range.
    pub fn new(positions: Vec<Vec3>, faces: Vec<[u32; 3]>) -> crate::Result<Self> {
        let n = positions.len();
        if let Some((fi, f)) = faces
            .iter()
            .enumerate()
            .find(|(_, f)| f.iter().any(|&v| v as usize >= n))
        {
            return Err(crate::Error::Invalid(format!(
                "face {fi} uses vertex index {} but the mesh has {n} vertices",
                f.iter().max().unwrap()
            )));
        }
        Ok(Self { positions, faces })
    }

    /// Number of vertices.
    pub fn num_vertices(&self) -> usize {
        self.positions.len()
    }

    /// Number of faces.
    pub fn num_faces(&self) -> usize {
        self.faces.len()
    }

    /// The three corner positions of face `f`.
    #[inline]
    pub fn corners(&self, f: usize) -> [Vec3; 3] {
        let [a, b, c] = self.faces[f];
        [
            self.positions[a as usize],
            self.positions[b as usize],
            self.positions[c as usize],
        ]
    }

    /// Unit normal of every face (right-hand rule); zero for degenerate faces.
    pub fn face_normals(&self) -> Vec<Vec3> {
        face_normals(&self.positions, &self.faces)
    }

    /// Centroid of every face.
    pub fn face_centroids(&self) -> Vec<Vec3> {
        face_centroids(&self.positions, &self.faces)
    }

    /// Area of every face.
    pub fn face_areas(&self) -> Vec<f32> {
        self.faces
            .iter()
            .map(|&f| 0.5 * cross(&self.positions, f).length())
            .collect()
    }

    /// Mean length over all face edges (an interior edge counts once per face using it).
    pub fn mean_edge_length(&self) -> f32 {
        if self.faces.is_empty() {
            return 0.0;
        }
        let mut sum = 0.0f64;
        for &[a, b, c] in &self.faces {
            let p = |i: u32| self.positions[i as usize].as_dvec3();
            sum += (p(a) - p(b)).length() + (p(b) - p(c)).length() + (p(c) - p(a)).length();
        }
        (sum / (3.0 * self.faces.len() as f64)) as f32
    }

    /// Share of the faces with area that are slivers: longest edge over the height on it above
    /// [`SLIVER_ASPECT`] (degenerate faces count neither way). CAD exports made mostly of such
    /// faces are where FCL is weakest (docs/evaluation.md, "The 38 validation meshes").
    pub fn sliver_share(&self) -> f32 {
        let (mut slivers, mut counted) = (0usize, 0usize);
        for &f in &self.faces {
            let [a, b, c] = f.map(|i| self.positions[i as usize].as_dvec3());
            let twice_area = (b - a).cross(c - a).length();
            if twice_area <= 0.0 {
                continue;
            }
            let longest = (a - b)
                .length_squared()
                .max((b - c).length_squared())
                .max((c - a).length_squared());
            counted += 1;
            // longest / height = longest² / (2 × area)
            if longest / twice_area > SLIVER_ASPECT as f64 {
                slivers += 1;
            }
        }
        if counted == 0 {
            0.0
        } else {
            slivers as f32 / counted as f32
        }
    }

    /// The warning given before FCL (command line, Python, Blender) when more than
    /// [`SLIVER_WARN_SHARE`] of the faces are slivers; `None` otherwise.
    pub fn sliver_warning(&self) -> Option<String> {
        let share = self.sliver_share();
        (share > SLIVER_WARN_SHARE).then(|| {
            format!(
                "{:.0}% of the faces are long thin triangles (longest edge over {}× their \
                 height); FCL can distort such meshes, so compare with the BNF method",
                100.0 * share,
                SLIVER_ASPECT
            )
        })
    }

    /// Length of the diagonal of the axis-aligned bounding box of the referenced vertices.
    pub fn bbox_diagonal(&self) -> f32 {
        let (lo, hi) = self.bbox();
        (hi - lo).length()
    }

    /// Axis-aligned bounding box of all vertices (`(MAX, MIN)` for an empty mesh).
    pub fn bbox(&self) -> (Vec3, Vec3) {
        self.positions.iter().fold(
            (Vec3::splat(f32::MAX), Vec3::splat(f32::MIN)),
            |(lo, hi), &p| (lo.min(p), hi.max(p)),
        )
    }

    /// Area-weighted vertex normals (unit, or zero where no face with area touches the vertex).
    pub fn vertex_normals(&self) -> Vec<Vec3> {
        vertex_normals(&self.positions, &self.faces)
    }
}

/// A face whose longest edge is more than this many times its height on that edge is a
/// sliver ([`Mesh::sliver_share`]).
pub const SLIVER_ASPECT: f32 = 10.0;

/// Above this share of slivers `fcl-gpu denoise` warns that FCL may distort the mesh: on the
/// validation meshes every CAD part past a tenth of slivers came out of FCL 10–78° from its
/// clean normals when it went in at 2–5° (`view:0.6@10`; the organic meshes at 3–12°).
pub const SLIVER_WARN_SHARE: f32 = 0.10;

/// Area-weighted vertex normals of `positions` under `faces` (see [`Mesh::vertex_normals`]).
pub fn vertex_normals(positions: &[Vec3], faces: &[[u32; 3]]) -> Vec<Vec3> {
    let mut acc = vec![DVec3::ZERO; positions.len()];
    for &f in faces {
        // The cross product's length is twice the area: this is the area weighting.
        let n = cross(positions, f).as_dvec3();
        for v in f {
            acc[v as usize] += n;
        }
    }
    acc.into_iter()
        .map(|n| n.normalize_or_zero().as_vec3())
        .collect()
}

#[inline]
fn cross(p: &[Vec3], [a, b, c]: [u32; 3]) -> Vec3 {
    let (a, b, c) = (p[a as usize], p[b as usize], p[c as usize]);
    (b - a).cross(c - a)
}

/// Unit face normals for `faces` over `positions`; zero for degenerate faces.
pub fn face_normals(positions: &[Vec3], faces: &[[u32; 3]]) -> Vec<Vec3> {
    faces
        .iter()
        .map(|&f| {
            // f64 keeps tiny but valid triangles from collapsing to zero.
            let [a, b, c] = f.map(|i| positions[i as usize].as_dvec3());
            (b - a).cross(c - a).normalize_or_zero().as_vec3()
        })
        .collect()
}

/// Face centroids for `faces` over `positions`.
pub fn face_centroids(positions: &[Vec3], faces: &[[u32; 3]]) -> Vec<Vec3> {
    faces
        .iter()
        .map(|&[a, b, c]| {
            (positions[a as usize] + positions[b as usize] + positions[c as usize]) / 3.0
        })
        .collect()
}

#[cfg(test)]
mod sliver_tests {
    use super::*;

    #[test]
    fn sliver_share_counts_long_thin_faces_and_skips_degenerate_ones() {
        let positions = vec![
            Vec3::ZERO,
            Vec3::X,
            Vec3::new(0.5, 0.8, 0.0), // a well-shaped face with the first two
            Vec3::new(0.5, 0.05, 0.0), // a sliver with them: height 0.05 on an edge of 1
            Vec3::new(2.0, 0.0, 0.0), // on the line through the first two: no area
        ];
        let mesh = Mesh::new(positions, vec![[0, 1, 2], [0, 1, 3], [0, 1, 4]]).unwrap();
        assert!((mesh.sliver_share() - 0.5).abs() < 1e-6);
        let square = Mesh::new(
            vec![Vec3::ZERO, Vec3::X, Vec3::new(1.0, 1.0, 0.0), Vec3::Y],
            vec![[0, 1, 2], [0, 2, 3]],
        )
        .unwrap();
        assert_eq!(square.sliver_share(), 0.0);
    }
}
