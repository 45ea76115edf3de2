//! Every format keeps vertex and face order through a read/write round trip, and a
//! faithful rewrite keeps what is not geometry.

mod common;

use fcl_gpu::io::{self, Format};
use fcl_gpu::{noise, procedural, Mesh};
use glam::Vec3;
use std::path::Path;

fn noisy_sphere() -> Mesh {
    let m = procedural::sphere(2);
    noise::add_noise(
        &m,
        &noise::NoiseSpec {
            gaussian: 0.3,
            seed: 9,
            ..Default::default()
        },
    )
}

fn corners(m: &Mesh) -> Vec<[Vec3; 3]> {
    (0..m.num_faces()).map(|f| m.corners(f)).collect()
}

#[test]
fn plain_write_then_read_keeps_order_in_every_format() {
    let dir = common::tempdir();
    let m = noisy_sphere();
    for ext in ["obj", "ply", "off", "stl", "glb", "gltf"] {
        let p = dir.path().join(format!("m.{ext}"));
        io::write_mesh(&m, &p).unwrap();
        let back = io::read(&p).unwrap();
        if ext == "stl" {
            // STL stores corners, not shared vertices: the faces' corners must match in order.
            assert_eq!(corners(&back.mesh), corners(&m), "{ext}");
            assert_eq!(back.mesh.num_vertices(), m.num_vertices(), "{ext}: welded");
        } else {
            assert_eq!(back.mesh, m, "{ext}: vertex and face order");
        }
    }
}

/// Reads `text`, writes it back with every welded vertex moved, and re-reads.
fn rewrite(name: &str, bytes: &[u8]) -> (io::LoadedMesh, Vec<Vec3>, Vec<u8>, io::LoadedMesh) {
    let dir = common::tempdir();
    let p = dir.path().join(name);
    std::fs::write(&p, bytes).unwrap();
    let loaded = io::read(&p).unwrap();
    let moved: Vec<Vec3> = loaded
        .mesh
        .positions
        .iter()
        .enumerate()
        .map(|(i, p)| *p + Vec3::new(0.125, -0.25, i as f32 * 0.0625))
        .collect();
    let out = dir.path().join(format!("out-{name}"));
    loaded.write(&moved, &out).unwrap();
    let out_bytes = std::fs::read(&out).unwrap();
    let back = io::read(&out).unwrap();
    (loaded, moved, out_bytes, back)
}

#[test]
fn obj_rewrite_keeps_everything_but_positions() {
    let src = "# a quad and a triangle\nmtllib m.mtl\no thing\nv 0 0 0\nv 1 0 0 0.5 0.5 0.5\nv 1 1 0\nv 0 1 0\nv 2 0 0\nvt 0 0\nvt 1 0\nvt 1 1\nvn 0 0 1\nusemtl red\nf 1/1/1 2/2/1 3/3/1 4/1/1\nf 2/1/1 5/2/1 3/3/1\nl 1 5\n";
    let (loaded, moved, out, back) = rewrite("q.obj", src.as_bytes());
    assert_eq!(loaded.mesh.num_faces(), 3, "quad fan-triangulated");
    assert_eq!(back.mesh.positions, moved);
    assert_eq!(back.mesh.faces, loaded.mesh.faces);
    let out = String::from_utf8(out).unwrap();
    for keep in [
        "mtllib m.mtl",
        "o thing",
        "vt 1 1",
        "usemtl red",
        "f 1/1/1 2/2/1 3/3/1 4/1/1",
        "l 1 5",
        "# a quad",
    ] {
        assert!(out.contains(keep), "lost line '{keep}'");
    }
    assert!(out.contains(" 0.5 0.5 0.5"), "vertex colour kept");
    assert!(!loaded.warnings.is_empty(), "the line element is reported");
}

#[test]
fn ply_ascii_and_binary_rewrite_keep_other_properties() {
    let ascii = "ply\nformat ascii 1.0\ncomment hello\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\nproperty uchar red\nelement face 2\nproperty list uchar int vertex_indices\nproperty uchar flag\nend_header\n0 0 0 255\n1 0 0 128\n1 1 0 7\n0 1 0 9\n3 0 1 2 1\n3 0 2 3 2\n";
    let (loaded, moved, out, back) = rewrite("a.ply", ascii.as_bytes());
    assert_eq!(back.mesh.positions, moved);
    assert_eq!(back.mesh.faces, loaded.mesh.faces);
    let out = String::from_utf8(out).unwrap();
    assert!(out.starts_with("ply\nformat ascii 1.0\ncomment hello\n"));
    assert!(out.contains(" 128\n") && out.contains("3 0 2 3 2"));

    // Binary: x y z double, an int property between them, a face with an extra property.
    let mut bin = b"ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty double x\nproperty int id\nproperty double y\nproperty double z\nelement face 1\nproperty list uchar uint vertex_indices\nproperty float q\nend_header\n".to_vec();
    for (i, p) in [[0.0f64, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]
        .iter()
        .enumerate()
    {
        bin.extend_from_slice(&p[0].to_le_bytes());
        bin.extend_from_slice(&(100 + i as i32).to_le_bytes());
        bin.extend_from_slice(&p[1].to_le_bytes());
        bin.extend_from_slice(&p[2].to_le_bytes());
    }
    bin.push(3);
    for i in 0u32..3 {
        bin.extend_from_slice(&i.to_le_bytes());
    }
    bin.extend_from_slice(&1.5f32.to_le_bytes());
    let (_, moved, out, back) = rewrite("b.ply", &bin);
    assert_eq!(back.mesh.positions, moved);
    assert_eq!(out.len(), bin.len());
    // The id property and the face record are byte-identical.
    let header_len = bin.windows(11).position(|w| w == b"end_header\n").unwrap() + 11;
    for i in 0..3 {
        let o = header_len + i * 28 + 8;
        assert_eq!(out[o..o + 4], bin[o..o + 4]);
    }
    assert_eq!(out[header_len + 84..], bin[header_len + 84..]);
}

#[test]
fn off_and_stl_rewrite() {
    let off = "OFF\n# comment\n4 2 0\n0 0 0 1 0 0\n1 0 0 0 1 0\n1 1 0 0 0 1\n0 1 0 1 1 1\n4 0 1 2 3\n3 0 2 3\n";
    let (loaded, moved, out, back) = rewrite("c.off", off.as_bytes());
    assert_eq!(loaded.mesh.num_faces(), 3);
    assert_eq!(back.mesh.positions, moved);
    assert!(String::from_utf8(out).unwrap().contains("4 0 1 2 3"));

    let m = noisy_sphere();
    let bytes = io::write_plain(&m, Format::Stl).unwrap();
    let (loaded, moved, out, back) = rewrite("d.stl", &bytes);
    assert_eq!(back.mesh.positions, moved);
    assert_eq!(out[..80], bytes[..80], "binary header kept");
    assert_eq!(loaded.mesh.num_faces(), m.num_faces());

    let ascii = "solid part\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\nendloop\nendfacet\nfacet normal 0 0 1\nouter loop\nvertex 1 0 0\nvertex 1 1 0\nvertex 0 1 0\nendloop\nendfacet\nendsolid part\n";
    let (loaded, moved, out, back) = rewrite("e.stl", ascii.as_bytes());
    assert_eq!(loaded.mesh.num_vertices(), 4, "corners welded");
    assert_eq!(back.mesh.positions, moved);
    assert!(String::from_utf8(out).unwrap().starts_with("solid part"));
}

#[test]
fn cross_format_write_is_plain_geometry() {
    let dir = common::tempdir();
    let m = noisy_sphere();
    let src = dir.path().join("m.ply");
    io::write_mesh(&m, &src).unwrap();
    let loaded = io::read(&src).unwrap();
    let out = dir.path().join("m.obj");
    loaded.write(&loaded.mesh.positions, &out).unwrap();
    assert_eq!(io::read(&out).unwrap().mesh, m);
    assert!(Path::new(&out).exists());
}
