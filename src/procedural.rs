//! Procedural meshes for tests, examples and the bundled sample: no files needed.

use crate::mesh::Mesh;
use glam::Vec3;
use std::collections::HashMap;

/// A flat `nx × ny` grid of unit squares in the z = 0 plane, two triangles each.
pub fn grid(nx: usize, ny: usize) -> Mesh {
    let mut p = Vec::new();
    for j in 0..=ny {
        for i in 0..=nx {
            p.push(Vec3::new(i as f32, j as f32, 0.0));
        }
    }
    let id = |i: usize, j: usize| (j * (nx + 1) + i) as u32;
    let mut f = Vec::new();
    for j in 0..ny {
        for i in 0..nx {
            f.push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
            f.push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
        }
    }
    Mesh {
        positions: p,
        faces: f,
    }
}

/// The octahedron with each face split `level` times into 4 (on the unit sphere if `spherical`).
pub fn octahedron(level: u32, spherical: bool) -> Mesh {
    let p = vec![Vec3::X, Vec3::Y, Vec3::Z, -Vec3::X, -Vec3::Y, -Vec3::Z];
    let f = vec![
        [0, 1, 2],
        [1, 3, 2],
        [3, 4, 2],
        [4, 0, 2],
        [1, 0, 5],
        [3, 1, 5],
        [4, 3, 5],
        [0, 4, 5],
    ];
    subdivide(
        Mesh {
            positions: p,
            faces: f,
        },
        level,
        spherical,
    )
}

/// An icosphere-like sphere of radius 1 (octahedron subdivided `level` times and projected).
pub fn sphere(level: u32) -> Mesh {
    octahedron(level, true)
}

/// A closed axis-aligned cube of side 2 centred at the origin, each side an `n × n` grid:
/// sharp edges and corners, the classic CAD test shape.
pub fn cube(n: usize) -> Mesh {
    let mut positions = Vec::new();
    let mut faces = Vec::new();
    let mut index: HashMap<[i64; 3], u32> = HashMap::new();
    let mut vid = |p: Vec3, positions: &mut Vec<Vec3>| {
        let k = (p * n as f32 * 2.0).round().as_i64vec3().to_array();
        *index.entry(k).or_insert_with(|| {
            positions.push(p);
            positions.len() as u32 - 1
        })
    };
    // Each side: origin corner, two edge vectors whose cross product points outwards.
    let sides = [
        (Vec3::new(1.0, -1.0, -1.0), Vec3::Y, Vec3::Z),
        (Vec3::new(-1.0, -1.0, -1.0), Vec3::Z, Vec3::Y),
        (Vec3::new(-1.0, 1.0, -1.0), Vec3::Z, Vec3::X),
        (Vec3::new(-1.0, -1.0, -1.0), Vec3::X, Vec3::Z),
        (Vec3::new(-1.0, -1.0, 1.0), Vec3::X, Vec3::Y),
        (Vec3::new(-1.0, -1.0, -1.0), Vec3::Y, Vec3::X),
    ];
    let h = 2.0 / n as f32;
    for (o, u, v) in sides {
        for j in 0..n {
            for i in 0..n {
                let q = |a: usize, b: usize| o + u * (a as f32 * h) + v * (b as f32 * h);
                let a = vid(q(i, j), &mut positions);
                let b = vid(q(i + 1, j), &mut positions);
                let c = vid(q(i + 1, j + 1), &mut positions);
                let d = vid(q(i, j + 1), &mut positions);
                faces.push([a, b, c]);
                faces.push([a, c, d]);
            }
        }
    }
    Mesh { positions, faces }
}

/// Loop-style midpoint subdivision (no smoothing), optionally projected to the unit sphere.
fn subdivide(mut m: Mesh, level: u32, spherical: bool) -> Mesh {
    for _ in 0..level {
        let mut mid: HashMap<(u32, u32), u32> = HashMap::new();
        let mut faces = Vec::with_capacity(m.faces.len() * 4);
        let mut pos = m.positions.clone();
        let mut midpoint = |a: u32, b: u32, pos: &mut Vec<Vec3>| {
            *mid.entry((a.min(b), a.max(b))).or_insert_with(|| {
                pos.push((pos[a as usize] + pos[b as usize]) * 0.5);
                pos.len() as u32 - 1
            })
        };
        for &[a, b, c] in &m.faces {
            let ab = midpoint(a, b, &mut pos);
            let bc = midpoint(b, c, &mut pos);
            let ca = midpoint(c, a, &mut pos);
            faces.extend([[a, ab, ca], [ab, b, bc], [ca, bc, c], [ab, bc, ca]]);
        }
        m = Mesh {
            positions: pos,
            faces,
        };
    }
    if spherical {
        for p in &mut m.positions {
            *p = p.normalize();
        }
    }
    m
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::topology::Topology;

    #[test]
    fn shapes_are_closed_and_outward() {
        for m in [cube(4), sphere(2), octahedron(1, false)] {
            let t = Topology::new(&m);
            assert_eq!(t.boundary_edges, 0);
            assert_eq!(t.non_manifold_edges, 0);
            // Outward: every normal points away from the origin.
            let c = m.face_centroids();
            for (n, c) in m.face_normals().iter().zip(&c) {
                assert!(n.dot(*c) > 0.0);
            }
            assert_eq!(
                m.num_vertices() + m.num_faces() - m.num_faces() * 3 / 2,
                2,
                "Euler"
            );
        }
        assert_eq!(cube(4).num_faces(), 6 * 32);
    }
}
