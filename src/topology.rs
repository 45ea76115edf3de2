//! Adjacency of a triangle mesh, packed as CSR arrays that can be uploaded to the GPU unchanged.

use crate::mesh::Mesh;
use glam::Vec3;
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

/// Most faces one face takes as neighbours through one vertex: around a vertex with more
/// faces than this plus itself, each face keeps only the nearest this many in the fan's
/// angular order (half on either side), so a fan of N faces costs N · this, not N². No
/// vertex of the nine validation meshes has more than 23 faces (docs/method.md, "The
/// topology bound").
pub const VERTEX_FAN_CAP: usize = 32;

/// Most faces one face takes as neighbours across one edge: around an edge with more faces
/// than this plus itself, each face keeps the nearest this many in the order of their
/// pages around the edge (half on either side).
pub const EDGE_FAN_CAP: usize = 4;

/// Adjacency and counts of one mesh.
///
/// Non-manifold edges and vertices keep their faces adjacent up to [`EDGE_FAN_CAP`] and
/// [`VERTEX_FAN_CAP`] faces each, so the adjacency's size is linear in the face count for
/// any topology. A face with the same three vertices as an earlier one (in any order) is a
/// duplicate: it gets the earlier face's neighbours but is nobody's neighbour and no
/// vertex's face, so it changes no other face's patch and no vertex update. Degenerate faces
/// and isolated vertices are kept too, so indices always match the mesh.
#[derive(Clone, Debug, Default)]
pub struct Topology {
    /// Faces around each vertex, in ascending face order (duplicates left out).
    pub vertex_faces: Csr,
    /// Faces sharing an edge with each face, ascending, the face itself excluded (at most
    /// [`EDGE_FAN_CAP`] per edge).
    pub face_edge_neighbors: Csr,
    /// Faces sharing at least one vertex with each face, ascending, the face itself excluded
    /// (at most [`VERTEX_FAN_CAP`] per vertex).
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
    /// Number of faces with the same vertices as an earlier face (see the type's docs).
    pub duplicate_faces: usize,
    /// Number of vertices and edges whose faces' neighbours were cut to the caps.
    pub capped_fans: usize,
}

impl Topology {
    /// Builds the adjacency of `mesh`, in time O(F log F) and memory O(F) for F faces
    /// whatever the topology.
    pub fn new(mesh: &Mesh) -> Self {
        let nv = mesh.num_vertices();
        let nf = mesh.num_faces();
        // The first face with each vertex set stands for its duplicates.
        let mut first: HashMap<[u32; 3], u32> = HashMap::with_capacity(nf);
        let original: Vec<u32> = mesh
            .faces
            .iter()
            .enumerate()
            .map(|(f, vs)| {
                let mut key = *vs;
                key.sort_unstable();
                *first.entry(key).or_insert(f as u32)
            })
            .collect();
        drop(first);
        let kept = |f: usize| original[f] as usize == f;
        let duplicate_faces = (0..nf).filter(|&f| !kept(f)).count();
        let repeated_index_faces = mesh
            .faces
            .iter()
            .filter(|&&[a, b, c]| a == b || b == c || c == a)
            .count();

        // Pairs arrive in face order, so a face naming one vertex twice is adjacent to itself
        // in that vertex's row.
        let mut vertex_faces = Csr::from_pairs(
            nv,
            mesh.faces
                .iter()
                .enumerate()
                .filter(|&(f, _)| kept(f))
                .flat_map(|(f, vs)| vs.iter().map(move |&v| (v, f as u32))),
        );
        dedup_sorted_rows(&mut vertex_faces);

        let mut capped_fans = 0;
        let (face_edge_neighbors, edge_counts) = edge_neighbours(mesh, &kept);
        let mut boundary_vertex = vec![false; nv];
        let mut boundary_edges = 0;
        let mut non_manifold_edges = 0;
        for &((x, y), k) in &edge_counts {
            match k {
                1 => {
                    boundary_edges += 1;
                    boundary_vertex[x as usize] = true;
                    boundary_vertex[y as usize] = true;
                }
                2 => {}
                _ => non_manifold_edges += 1,
            }
            if k > EDGE_FAN_CAP + 1 {
                capped_fans += 1;
            }
        }

        // Around a vertex with too many faces, each face's place in the fan's angular order.
        let centroids = mesh.face_centroids();
        let fan_place = fan_places(mesh, &vertex_faces, &centroids);
        capped_fans += fan_place.iter().filter(|p| p.is_some()).count();
        // Rows come in face order: written straight into the CSR (no list of pairs).
        let mut fvn = Csr {
            offsets: Vec::with_capacity(nf + 1),
            items: Vec::new(),
        };
        fvn.offsets.push(0);
        let mut row = Vec::new();
        for (f, vs) in mesh.faces.iter().enumerate() {
            row.clear();
            if !kept(f) {
                fvn.offsets.push(fvn.items.len() as u32);
                continue;
            }
            for &v in vs {
                let faces = vertex_faces.row(v as usize);
                match &fan_place[v as usize] {
                    None => row.extend(faces.iter().copied()),
                    Some(order) => {
                        // `order` lists the row's faces by angle; take the window around f.
                        let at = faces.binary_search(&(f as u32)).expect("f is in its rows");
                        let i = order.place[at] as usize;
                        let half = VERTEX_FAN_CAP / 2;
                        let window = i.saturating_sub(half)..(i + half + 1).min(faces.len());
                        row.extend_from_slice(&order.faces[window]);
                    }
                }
            }
            row.sort_unstable();
            row.dedup();
            fvn.items
                .extend(row.iter().filter(|&&g| g as usize != f).copied());
            fvn.offsets.push(fvn.items.len() as u32);
        }
        let face_vertex_neighbors = with_duplicates(fvn, &original);
        let face_edge_neighbors = with_duplicates(face_edge_neighbors, &original);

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
            duplicate_faces,
            capped_fans,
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
        if self.duplicate_faces > 0 {
            parts.push(format!(
                "{} duplicate faces (each denoised as its first copy)",
                self.duplicate_faces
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

/// Removes repeated items from rows whose repeats are adjacent (rows built in item order).
fn dedup_sorted_rows(csr: &mut Csr) {
    let mut items = Vec::with_capacity(csr.items.len());
    let mut offsets = Vec::with_capacity(csr.offsets.len());
    offsets.push(0);
    for r in 0..csr.rows() {
        let start = items.len();
        for &x in csr.row(r) {
            if items.len() == start || items[items.len() - 1] != x {
                items.push(x);
            }
        }
        offsets.push(items.len() as u32);
    }
    *csr = Csr { offsets, items };
}

/// A duplicate face's rows are its first copy's; nobody lists a duplicate.
fn with_duplicates(csr: Csr, original: &[u32]) -> Csr {
    if original.iter().enumerate().all(|(f, &o)| o as usize == f) {
        return csr;
    }
    Csr::from_pairs(
        original.len(),
        (0..original.len()).flat_map(|f| {
            csr.row(original[f] as usize)
                .iter()
                .filter(move |&&g| g as usize != f)
                .map(move |&g| (f as u32, g))
        }),
    )
}

/// The faces of one vertex with too many of them, by angle around the vertex: `faces[i]` in
/// that order, and `place[k]` the place of the vertex row's `k`-th face.
struct FanOrder {
    faces: Vec<u32>,
    place: Vec<u32>,
}

/// Per vertex with more than [`VERTEX_FAN_CAP`] + 1 faces, its faces ordered by the angle of
/// their centroids around the vertex normal (ties by face index); `None` for the others.
fn fan_places(mesh: &Mesh, vf: &Csr, centroids: &[Vec3]) -> Vec<Option<FanOrder>> {
    (0..vf.rows())
        .map(|v| {
            let faces = vf.row(v);
            if faces.len() <= VERTEX_FAN_CAP + 1 {
                return None;
            }
            let p = mesh.positions[v];
            let n: Vec3 = faces
                .iter()
                .map(|&f| {
                    let [a, b, c] = mesh.corners(f as usize);
                    (b - a).cross(c - a)
                })
                .sum();
            let (a, b) = n.normalize_or(Vec3::Z).any_orthonormal_pair();
            let mut keyed: Vec<(f32, u32)> = faces
                .iter()
                .map(|&f| {
                    let c = centroids[f as usize] - p;
                    (c.dot(b).atan2(c.dot(a)), f)
                })
                .collect();
            let order = open_fan(&mut keyed);
            let mut place = vec![0u32; faces.len()];
            for (i, f) in order.iter().enumerate() {
                let k = faces.binary_search(f).expect("a face of the row");
                place[k] = i as u32;
            }
            Some(FanOrder {
                faces: order,
                place,
            })
        })
        .collect()
}

/// Faces keyed by their angle around a vertex or an edge, in the order a window of nearest
/// faces walks: by angle (ties by face index), starting after the widest angular gap, so an
/// open fan (a boundary, a half-disc) is not closed across its opening.
fn open_fan(keyed: &mut [(f32, u32)]) -> Vec<u32> {
    keyed.sort_unstable_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)));
    let n = keyed.len();
    let gap = |i: usize| {
        let next = keyed[(i + 1) % n].0
            + if i + 1 == n {
                std::f32::consts::TAU
            } else {
                0.0
            };
        next - keyed[i].0
    };
    let widest = (0..n)
        .max_by(|&i, &j| gap(i).total_cmp(&gap(j)).then(j.cmp(&i)))
        .unwrap_or(0);
    (0..n).map(|k| keyed[(widest + 1 + k) % n].1).collect()
}

/// Edge adjacency of the kept faces (each face takes at most [`EDGE_FAN_CAP`] others per
/// edge, the nearest around it) and every edge with its face count.
/// An edge (its vertices, ascending) and the number of faces on it.
type EdgeCount = ((u32, u32), usize);

fn edge_neighbours(mesh: &Mesh, kept: &dyn Fn(usize) -> bool) -> (Csr, Vec<EdgeCount>) {
    let nf = mesh.num_faces();
    // (edge, face) for every edge of every kept face, sorted: each edge's faces in a run.
    let mut incid: Vec<((u32, u32), u32)> = Vec::with_capacity(3 * nf);
    for (f, &[a, b, c]) in mesh.faces.iter().enumerate() {
        if !kept(f) {
            continue;
        }
        for (x, y) in [(a, b), (b, c), (c, a)] {
            if x != y {
                incid.push(((x.min(y), x.max(y)), f as u32));
            }
        }
    }
    incid.sort_unstable();
    incid.dedup();
    let mut counts = Vec::new();
    let mut pairs: Vec<(u32, u32)> = Vec::new();
    let mut run: Vec<(f32, u32)> = Vec::new();
    for group in incid.chunk_by(|a, b| a.0 == b.0) {
        let (x, y) = group[0].0;
        counts.push(((x, y), group.len()));
        if group.len() <= EDGE_FAN_CAP + 1 {
            for &(_, f) in group {
                for &(_, g) in group {
                    if f != g {
                        pairs.push((f, g));
                    }
                }
            }
            continue;
        }
        // The pages around the edge by the angle of each face's third vertex.
        let (px, py) = (mesh.positions[x as usize], mesh.positions[y as usize]);
        let t = (py - px).normalize_or(Vec3::X);
        let (a, b) = t.any_orthonormal_pair();
        run.clear();
        run.extend(group.iter().map(|&(_, f)| {
            let z = mesh.faces[f as usize]
                .into_iter()
                .find(|&v| v != x && v != y)
                .unwrap_or(x);
            let w = mesh.positions[z as usize] - px;
            (w.dot(b).atan2(w.dot(a)), f)
        }));
        let order = open_fan(&mut run);
        let half = EDGE_FAN_CAP / 2;
        for (i, &f) in order.iter().enumerate() {
            for &g in &order[i.saturating_sub(half)..(i + half + 1).min(order.len())] {
                if f != g {
                    pairs.push((f, g));
                }
            }
        }
    }
    pairs.sort_unstable();
    pairs.dedup();
    (Csr::from_pairs(nf, pairs.into_iter()), counts)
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
                if let Ok(j) = faces.binary_search(&g) {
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

    /// Every face sharing a vertex with each face, the uncapped rule the caps must agree
    /// with wherever a mesh stays under them.
    fn all_vertex_neighbours(m: &Mesh) -> Vec<Vec<u32>> {
        (0..m.num_faces())
            .map(|f| {
                let mut row: Vec<u32> = (0..m.num_faces() as u32)
                    .filter(|&g| {
                        g as usize != f
                            && m.faces[g as usize].iter().any(|v| m.faces[f].contains(v))
                    })
                    .collect();
                row.dedup();
                row
            })
            .collect()
    }

    /// A flat fan of `n` faces around vertex 0, over `turn` radians (τ: a closed disc).
    fn fan(n: usize, turn: f32) -> Mesh {
        let closed = (turn - std::f32::consts::TAU).abs() < 1e-6;
        let rim = if closed { n } else { n + 1 };
        let mut p = vec![Vec3::ZERO];
        p.extend((0..rim).map(|k| {
            let a = turn * k as f32 / n as f32;
            Vec3::new(a.cos(), a.sin(), 0.0)
        }));
        let faces = (0..n as u32)
            .map(|k| [0, 1 + k, 1 + (k + 1) % rim as u32])
            .collect();
        Mesh::new(p, faces).unwrap()
    }

    #[test]
    fn under_the_caps_every_vertex_neighbour_is_kept() {
        for m in [
            tetra(),
            crate::procedural::sphere(3),
            crate::procedural::cube(4),
            fan(VERTEX_FAN_CAP + 1, 6.0),
        ] {
            let t = Topology::new(&m);
            assert_eq!(t.capped_fans, 0);
            for (f, want) in all_vertex_neighbours(&m).iter().enumerate() {
                assert_eq!(t.face_vertex_neighbors.row(f), want.as_slice(), "face {f}");
            }
        }
    }

    #[test]
    fn a_wide_fan_keeps_the_nearest_faces_around_its_centre() {
        let n = 2000;
        let m = fan(n, std::f32::consts::PI);
        let t = Topology::new(&m);
        assert_eq!(t.capped_fans, 1);
        let half = VERTEX_FAN_CAP / 2;
        for f in 0..n {
            let row = t.face_vertex_neighbors.row(f);
            // Angular order is face order here: the window is f ± half, the opening not closed.
            let want: Vec<u32> = (f.saturating_sub(half)..(f + half + 1).min(n))
                .filter(|&g| g != f)
                .map(|g| g as u32)
                .collect();
            assert_eq!(row, want.as_slice(), "face {f}");
        }
        assert_eq!(
            t.face_vertex_neighbors.items.len(),
            (0..n)
                .map(|f| t.face_vertex_neighbors.row(f).len())
                .sum::<usize>()
        );
        // Symmetric.
        for f in 0..n {
            for &g in t.face_vertex_neighbors.row(f) {
                assert!(t
                    .face_vertex_neighbors
                    .row(g as usize)
                    .contains(&(f as u32)));
            }
        }
        // A closed disc: every face has the full window.
        let t = Topology::new(&fan(n, std::f32::consts::TAU));
        let lens: Vec<usize> = (0..n)
            .map(|f| t.face_vertex_neighbors.row(f).len())
            .collect();
        assert!(
            lens.iter().all(|&l| l <= VERTEX_FAN_CAP),
            "{:?}",
            lens.iter().max()
        );
        assert!(lens.iter().filter(|&&l| l == VERTEX_FAN_CAP).count() >= n - 2 * half);
    }

    #[test]
    fn a_book_of_pages_on_one_edge_keeps_the_nearest_pages() {
        let pages = 50;
        let mut p = vec![Vec3::ZERO, Vec3::Z];
        let mut faces = Vec::new();
        for k in 0..pages {
            let a = std::f32::consts::TAU * k as f32 / pages as f32;
            p.push(Vec3::new(a.cos(), a.sin(), 0.5));
            faces.push([0, 1, 2 + k as u32]);
        }
        let t = Topology::new(&Mesh::new(p, faces).unwrap());
        assert_eq!(t.non_manifold_edges, 1);
        for f in 0..pages {
            let row = t.face_edge_neighbors.row(f);
            assert!(
                row.len() <= EDGE_FAN_CAP && row.len() >= EDGE_FAN_CAP / 2,
                "face {f}: {row:?}"
            );
            // The nearest pages (the angular order is face order).
            for &g in row {
                let d = (g as isize - f as isize).rem_euclid(pages as isize);
                assert!(
                    d.min(pages as isize - d) <= (EDGE_FAN_CAP / 2) as isize + 1,
                    "face {f}: {row:?}"
                );
            }
        }
    }

    #[test]
    fn duplicate_faces_take_their_first_copys_neighbours_and_are_nobodys() {
        let mut m = crate::procedural::sphere(2);
        let nf = m.num_faces();
        let [a, b, c] = m.faces[5];
        m.faces.push([b, c, a]);
        m.faces.push([c, b, a]);
        m.faces.push(m.faces[5]);
        let t = Topology::new(&m);
        assert_eq!(t.duplicate_faces, 3);
        assert!(t.warning().unwrap().contains("3 duplicate faces"));
        for d in nf..nf + 3 {
            assert_eq!(
                t.face_vertex_neighbors.row(d),
                t.face_vertex_neighbors.row(5)
            );
            assert_eq!(t.face_edge_neighbors.row(d), t.face_edge_neighbors.row(5));
        }
        let plain = Topology::new(&crate::procedural::sphere(2));
        for f in 0..nf {
            assert_eq!(
                t.face_vertex_neighbors.row(f),
                plain.face_vertex_neighbors.row(f)
            );
            assert_eq!(
                t.face_edge_neighbors.row(f),
                plain.face_edge_neighbors.row(f)
            );
        }
        assert_eq!(t.vertex_faces, plain.vertex_faces);
        assert_eq!(t.non_manifold_edges, 0);

        // One triangle 20 000 times: the adjacency of one triangle, 20 000 rows.
        let p = vec![Vec3::ZERO, Vec3::X, Vec3::Y];
        let t = Topology::new(&Mesh::new(p, vec![[0, 1, 2]; 20_000]).unwrap());
        assert_eq!(t.duplicate_faces, 19_999);
        assert!(t.face_vertex_neighbors.items.is_empty() && t.face_edge_neighbors.items.is_empty());
        assert_eq!(t.vertex_faces.items, vec![0, 0, 0]);
        assert_eq!(t.boundary_edges, 3);
    }
}
