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
