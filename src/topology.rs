//! Adjacency of a triangle mesh, packed as CSR arrays that can be uploaded to the GPU unchanged.

use crate::mesh::Mesh;
use std::collections::HashMap;

/// Compressed sparse rows: the items of row `i` are `items[offsets[i]..offsets[i + 1]]`.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Csr {
    /// `rows + 1` offsets into `items`.
    pub offsets: Vec<u32>,
    /// Row contents, concatenated.
    pub items: Vec<u32>,
}

impl Csr {
    /// Items of row `i`.
    #[inline]
    pub fn row(&self, i: usize) -> &[u32] {
        &self.items[self.offsets[i] as usize..self.offsets[i + 1] as usize]
    }

    /// Number of rows.
    pub fn rows(&self) -> usize {
        self.offsets.len().saturating_sub(1)
    }

    /// Builds a CSR from (row, item) pairs, keeping the order pairs come in within a row.
    fn from_pairs(rows: usize, pairs: impl Iterator<Item = (u32, u32)> + Clone) -> Self {
        let mut counts = vec![0u32; rows + 1];
        for (r, _) in pairs.clone() {
            counts[r as usize + 1] += 1;
        }
        for i in 0..rows {
            counts[i + 1] += counts[i];
        }
        let mut fill = counts.clone();
        let mut items = vec![0u32; counts[rows] as usize];
        for (r, it) in pairs {
            items[fill[r as usize] as usize] = it;
            fill[r as usize] += 1;
        }
        Self {
            offsets: counts,
            items,
        }
    }
}

/// Adjacency and counts of one mesh.
///
/// Non-manifold edges (more than two faces) keep every face pair adjacent; degenerate faces
/// and isolated vertices are kept too, so indices always match the mesh.
#[derive(Clone, Debug, Default)]
pub struct Topology {
    /// Faces around each vertex, in ascending face order.
    pub vertex_faces: Csr,
    /// Faces sharing an edge with each face, ascending, the face itself excluded.
    pub face_edge_neighbors: Csr,
    /// Faces sharing at least one vertex with each face, ascending, the face itself excluded.
    pub face_vertex_neighbors: Csr,
    /// Whether each vertex lies on a boundary edge (an edge used by exactly one face).
    pub boundary_vertex: Vec<bool>,
    /// Number of boundary edges.
    pub boundary_edges: usize,
    /// Number of edges used by more than two faces.
    pub non_manifold_edges: usize,
    /// Number of vertices whose faces form more than one fan (bow-tie vertices), boundary fans included.
    pub non_manifold_vertices: usize,
    /// Number of vertices no face uses.
    pub isolated_vertices: usize,
    /// Number of faces with repeated vertex indices (degenerate by construction).
    pub repeated_index_faces: usize,
}

impl Topology {
    /// Builds the adjacency of `mesh`.
    pub fn new(mesh: &Mesh) -> Self {
        let nv = mesh.num_vertices();
        let nf = mesh.num_faces();
        let vertex_faces = Csr::from_pairs(
            nv,
            mesh.faces
                .iter()
                .enumerate()
                .flat_map(|(f, vs)| vs.iter().map(move |&v| (v, f as u32))),
        );
        // A face that names one vertex twice must not appear twice in that vertex's row.
        let mut vertex_faces = vertex_faces;
        dedup_rows(&mut vertex_faces);

        let mut edges: HashMap<(u32, u32), Vec<u32>> = HashMap::with_capacity(nf * 3 / 2 + 1);
        let mut repeated_index_faces = 0;
        for (f, &[a, b, c]) in mesh.faces.iter().enumerate() {
            if a == b || b == c || c == a {
                repeated_index_faces += 1;
            }
            for (x, y) in [(a, b), (b, c), (c, a)] {
                if x != y {
                    edges
                        .entry((x.min(y), x.max(y)))
                        .or_default()
                        .push(f as u32);
                }
            }
        }
        let mut boundary_vertex = vec![false; nv];
        let mut boundary_edges = 0;
        let mut non_manifold_edges = 0;
        let mut pairs = Vec::new();
        for (&(x, y), fs) in &edges {
            match fs.len() {
                1 => {
                    boundary_edges += 1;
                    boundary_vertex[x as usize] = true;
                    boundary_vertex[y as usize] = true;
                }
                2 => {}
                _ => non_manifold_edges += 1,
            }
            for &f in fs {
                for &g in fs {
                    if f != g {
                        pairs.push((f, g));
                    }
                }
            }
        }
        pairs.sort_unstable();
        pairs.dedup();
        let face_edge_neighbors = Csr::from_pairs(nf, pairs.iter().copied());

        let mut fvn_pairs = Vec::new();
        let mut row = Vec::new();
        for (f, vs) in mesh.faces.iter().enumerate() {
            row.clear();
            for &v in vs {
                row.extend(
                    vertex_faces
                        .row(v as usize)
                        .iter()
                        .copied()
                        .filter(|&g| g as usize != f),
                );
            }
            row.sort_unstable();
            row.dedup();
            fvn_pairs.extend(row.iter().map(|&g| (f as u32, g)));
        }
        let face_vertex_neighbors = Csr::from_pairs(nf, fvn_pairs.into_iter());

        let isolated_vertices = (0..nv).filter(|&v| vertex_faces.row(v).is_empty()).count();
        let non_manifold_vertices = (0..nv)
            .filter(|&v| fan_count(mesh, &vertex_faces, &face_edge_neighbors, v) > 1)
            .count();

        Self {
            vertex_faces,
            face_edge_neighbors,
            face_vertex_neighbors,
            boundary_vertex,
            boundary_edges,
            non_manifold_edges,
            non_manifold_vertices,
            isolated_vertices,
            repeated_index_faces,
        }
    }

    /// One line naming anything unusual in the topology, or `None` for a clean 2-manifold.
    pub fn warning(&self) -> Option<String> {
        let mut parts = Vec::new();
        if self.non_manifold_edges > 0 {
            parts.push(format!("{} non-manifold edges", self.non_manifold_edges));
        }
        if self.non_manifold_vertices > 0 {
            parts.push(format!(
                "{} non-manifold vertices",
                self.non_manifold_vertices
            ));
        }
        if self.repeated_index_faces > 0 {
            parts.push(format!(
                "{} faces with a repeated vertex",
                self.repeated_index_faces
            ));
        }
        if self.isolated_vertices > 0 {
            parts.push(format!(
                "{} isolated vertices (left alone)",
                self.isolated_vertices
            ));
        }
        (!parts.is_empty()).then(|| parts.join(", "))
    }
}

fn dedup_rows(csr: &mut Csr) {
    let mut items = Vec::with_capacity(csr.items.len());
    let mut offsets = Vec::with_capacity(csr.offsets.len());
    offsets.push(0);
    for r in 0..csr.rows() {
        let start = items.len();
        for &x in csr.row(r) {
            if !items[start..].contains(&x) {
                items.push(x);
            }
        }
        offsets.push(items.len() as u32);
    }
    *csr = Csr { offsets, items };
}

/// Number of edge-connected fans of faces around vertex `v`.
fn fan_count(mesh: &Mesh, vf: &Csr, fen: &Csr, v: usize) -> usize {
    let faces = vf.row(v);
    if faces.len() <= 1 {
        return faces.len();
    }
    let mut seen = vec![false; faces.len()];
    let mut fans = 0;
    let mut stack = Vec::new();
    for s in 0..faces.len() {
        if seen[s] {
            continue;
        }
        fans += 1;
        seen[s] = true;
        stack.push(s);
        while let Some(i) = stack.pop() {
            let f = faces[i];
            for &g in fen.row(f as usize) {
                // Only neighbours across an edge that contains v keep the fan connected.
                if let Some(j) = faces.iter().position(|&x| x == g) {
                    if !seen[j] && shares_edge_at(mesh, f, g, v as u32) {
                        seen[j] = true;
                        stack.push(j);
                    }
                }
            }
        }
    }
    fans
}

fn shares_edge_at(mesh: &Mesh, f: u32, g: u32, v: u32) -> bool {
    let a = mesh.faces[f as usize];
    let b = mesh.faces[g as usize];
    a.iter().any(|&x| x != v && b.contains(&x))
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec3;

    fn tetra() -> Mesh {
        let p = vec![
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(0.0, 1.0, 0.0),
            Vec3::new(0.0, 0.0, 1.0),
        ];
        Mesh::new(p, vec![[0, 2, 1], [0, 1, 3], [1, 2, 3], [0, 3, 2]]).unwrap()
    }

    #[test]
    fn closed_tetrahedron() {
        let t = Topology::new(&tetra());
        assert_eq!(t.boundary_edges, 0);
        assert_eq!(t.non_manifold_edges, 0);
        assert_eq!(t.non_manifold_vertices, 0);
        for f in 0..4 {
            assert_eq!(t.face_edge_neighbors.row(f).len(), 3);
            assert_eq!(t.face_vertex_neighbors.row(f).len(), 3);
        }
        assert_eq!(t.vertex_faces.row(0), &[0, 1, 3]);
        assert!(t.warning().is_none());
    }

    #[test]
    fn open_and_non_manifold() {
        let mut m = tetra();
        m.faces.pop(); // open: three boundary edges
        let t = Topology::new(&m);
        assert_eq!(t.boundary_edges, 3);
        assert!(t.boundary_vertex[0] && t.boundary_vertex[2] && t.boundary_vertex[3]);
        assert!(!t.boundary_vertex[1]);

        // A fin: a third face on edge (0,1), plus an isolated vertex.
        let mut m = tetra();
        m.positions.push(Vec3::new(0.5, -1.0, 0.0));
        m.positions.push(Vec3::new(9.0, 9.0, 9.0));
        m.faces.push([0, 1, 4]);
        let t = Topology::new(&m);
        assert_eq!(t.non_manifold_edges, 1);
        assert_eq!(t.isolated_vertices, 1);
        assert_eq!(t.face_edge_neighbors.row(4), &[0, 1]);
        assert!(t.warning().unwrap().contains("non-manifold edges"));
    }

    #[test]
    fn bowtie_vertex_and_components() {
        // Two triangles meeting at one vertex only.
        let p = vec![Vec3::ZERO, Vec3::X, Vec3::Y, -Vec3::X, -Vec3::Y];
        let m = Mesh::new(p, vec![[0, 1, 2], [0, 3, 4]]).unwrap();
        let t = Topology::new(&m);
        assert_eq!(t.non_manifold_vertices, 1);
        assert!(t.face_edge_neighbors.row(0).is_empty());
        assert_eq!(t.face_vertex_neighbors.row(0), &[1]);
    }
}
