//! glTF: a textured, UV-mapped, seam-split cube keeps every non-position byte and every JSON
//! field but the position bounds, and denoises as one closed 8-vertex surface.

mod common;

use fcl_gpu::{filter, io, noise, Topology};
use glam::Vec3;
use serde_json::{json, Value};

/// A unit cube stored the way exporters store it: 4 vertices per side (24), with normals and
/// UVs, an embedded PNG texture, a material, a two-node tree and extras.
fn textured_cube_glb() -> Vec<u8> {
    let sides: [(Vec3, Vec3, Vec3); 6] = [
        (Vec3::X, Vec3::Y, Vec3::Z),
        (-Vec3::X, Vec3::Z, Vec3::Y),
        (Vec3::Y, Vec3::Z, Vec3::X),
        (-Vec3::Y, Vec3::X, Vec3::Z),
        (Vec3::Z, Vec3::X, Vec3::Y),
        (-Vec3::Z, Vec3::Y, Vec3::X),
    ];
    let (mut pos, mut nrm, mut uv, mut idx) = (vec![], vec![], vec![], vec![]);
    for (n, u, v) in sides {
        let base = pos.len() as u16 / 3;
        for (a, b) in [(-1.0f32, -1.0f32), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)] {
            let p = n + u * a + v * b;
            pos.extend(p.to_array());
            nrm.extend(n.to_array());
            uv.extend([(a + 1.0) / 2.0, (b + 1.0) / 2.0]);
        }
        idx.extend([base, base + 1, base + 2, base, base + 2, base + 3]);
    }
    let png: Vec<u8> = [137u8, 80, 78, 71, 13, 10, 26, 10]
        .iter()
        .copied()
        .chain((0..40).map(|i| i as u8))
        .collect();
    let mut bin = Vec::new();
    let mut views = Vec::new();
    let mut push = |bytes: &[u8], target: Option<u32>, bin: &mut Vec<u8>| {
        while !bin.len().is_multiple_of(4) {
            bin.push(0);
        }
        let mut v = json!({ "buffer": 0, "byteOffset": bin.len(), "byteLength": bytes.len() });
        if let Some(t) = target {
            v["target"] = json!(t);
        }
        bin.extend_from_slice(bytes);
        views.push(v);
        views.len() - 1
    };
    let vp = push(bytemuck::cast_slice(&pos), Some(34962), &mut bin);
    let vn = push(bytemuck::cast_slice(&nrm), Some(34962), &mut bin);
    let vt = push(bytemuck::cast_slice(&uv), Some(34962), &mut bin);
    let vi = push(bytemuck::cast_slice(&idx), Some(34963), &mut bin);
    let vimg = push(&png, None, &mut bin);
    while !bin.len().is_multiple_of(4) {
        bin.push(0);
    }
    let doc = json!({
        "asset": { "version": "2.0", "generator": "fcl-gpu test" },
        "extras": { "note": "keep me" },
        "scene": 0,
        "scenes": [{ "nodes": [0] }],
        "nodes": [
            { "name": "root", "children": [1], "translation": [1.0, 2.0, 3.0] },
            { "name": "cube", "mesh": 0, "extras": { "id": 42 } }
        ],
        "meshes": [{ "name": "cube", "primitives": [{
            "attributes": { "POSITION": 0, "NORMAL": 1, "TEXCOORD_0": 2 },
            "indices": 3, "material": 0 }] }],
        "materials": [{ "name": "painted", "pbrMetallicRoughness": { "baseColorTexture": { "index": 0 } } }],
        "textures": [{ "source": 0, "sampler": 0 }],
        "samplers": [{ "magFilter": 9729 }],
        "images": [{ "bufferView": vimg, "mimeType": "image/png" }],
        "buffers": [{ "byteLength": bin.len() }],
        "bufferViews": views,
        "accessors": [
            { "bufferView": vp, "componentType": 5126, "count": 24, "type": "VEC3",
              "min": [-1.0, -1.0, -1.0], "max": [1.0, 1.0, 1.0] },
            { "bufferView": vn, "componentType": 5126, "count": 24, "type": "VEC3" },
            { "bufferView": vt, "componentType": 5126, "count": 24, "type": "VEC2" },
            { "bufferView": vi, "componentType": 5123, "count": 36, "type": "SCALAR" }
        ]
    });
    let mut j = serde_json::to_vec(&doc).unwrap();
    while !j.len().is_multiple_of(4) {
        j.push(b' ');
    }
    let mut out = b"glTF".to_vec();
    out.extend(2u32.to_le_bytes());
    out.extend(((12 + 8 + j.len() + 8 + bin.len()) as u32).to_le_bytes());
    out.extend((j.len() as u32).to_le_bytes());
    out.extend(b"JSON");
    out.extend(&j);
    out.extend((bin.len() as u32).to_le_bytes());
    out.extend(b"BIN\0");
    out.extend(&bin);
    out
}

fn chunks(glb: &[u8]) -> (Value, Vec<u8>) {
    let jl = u32::from_le_bytes(glb[12..16].try_into().unwrap()) as usize;
    let json = serde_json::from_slice(&glb[20..20 + jl]).unwrap();
    let bl = u32::from_le_bytes(glb[20 + jl..24 + jl].try_into().unwrap()) as usize;
    (json, glb[28 + jl..28 + jl + bl].to_vec())
}

#[test]
fn glb_rewrite_preserves_everything_but_positions_and_normals() {
    let dir = common::tempdir();
    let src = dir.path().join("cube.glb");
    let original = textured_cube_glb();
    std::fs::write(&src, &original).unwrap();
    let loaded = io::read(&src).unwrap();
    let noisy = noise::add_noise(
        &loaded.mesh,
        &noise::NoiseSpec {
            gaussian: 0.1,
            seed: 3,
            ..Default::default()
        },
    );
    let out = dir.path().join("cube-out.glb");
    loaded.write(&noisy.positions, &out).unwrap();

    let (j0, b0) = chunks(&original);
    let (j1, b1) = chunks(&std::fs::read(&out).unwrap());
    assert_eq!(b0.len(), b1.len());
    // Byte-identical outside the POSITION and NORMAL views (views 0 and 1).
    let views = j0["bufferViews"].as_array().unwrap().clone();
    let range = |v: &Value| {
        let o = v["byteOffset"].as_u64().unwrap() as usize;
        o..o + v["byteLength"].as_u64().unwrap() as usize
    };
    let (rp, rn) = (range(&views[0]), range(&views[1]));
    for i in 0..b0.len() {
        if !rp.contains(&i) && !rn.contains(&i) {
            assert_eq!(b0[i], b1[i], "byte {i} outside positions/normals changed");
        }
    }
    assert_ne!(b0[rp.clone()], b1[rp], "positions were written");
    // JSON: identical once the POSITION bounds are set aside.
    let strip = |mut j: Value| {
        j["accessors"][0].as_object_mut().unwrap().remove("min");
        j["accessors"][0].as_object_mut().unwrap().remove("max");
        j
    };
    assert_eq!(strip(j0), strip(j1.clone()));
    // The new bounds are the bounds of the new positions.
    let back = io::read(&out).unwrap();
    let (lo, hi) = back.mesh.bbox();
    assert_eq!(j1["accessors"][0]["min"], json!(lo.to_array()));
    assert_eq!(j1["accessors"][0]["max"], json!(hi.to_array()));
    // Flat normals stayed flat: every stored normal is the normal of its side's faces.
    let nrm: &[f32] = bytemuck::cast_slice(&b1[range(&views[1])]);
    let pos: &[f32] = bytemuck::cast_slice(&b1[range(&views[0])]);
    let p = |i: usize| Vec3::new(pos[3 * i], pos[3 * i + 1], pos[3 * i + 2]);
    for side in 0..6 {
        let n = (p(4 * side + 1) - p(4 * side)).cross(p(4 * side + 2) - p(4 * side));
        let stored = Vec3::new(nrm[12 * side], nrm[12 * side + 1], nrm[12 * side + 2]);
        assert!(stored.dot(n.normalize()) > 0.9, "side {side}");
    }
}

#[test]
fn seam_split_cube_denoises_as_a_closed_eight_vertex_surface() {
    let dir = common::tempdir();
    let src = dir.path().join("cube.glb");
    std::fs::write(&src, textured_cube_glb()).unwrap();
    let loaded = io::read(&src).unwrap();
    assert_eq!(loaded.file_to_mesh.len(), 24);
    assert_eq!(loaded.mesh.num_vertices(), 8);
    assert_eq!(loaded.mesh.num_faces(), 12);
    let topo = Topology::new(&loaded.mesh);
    assert_eq!(topo.boundary_edges, 0, "closed once welded");
    let noisy = noise::add_noise(
        &loaded.mesh,
        &noise::NoiseSpec {
            gaussian: 0.05,
            seed: 1,
            ..Default::default()
        },
    );
    let den = filter::bnf(&noisy, &filter::BnfParams::default());
    let out = dir.path().join("cube-denoised.glb");
    loaded.write(&den.positions, &out).unwrap();
    let back = io::read(&out).unwrap();
    // Every split copy moved with its welded vertex: still 8 distinct positions, still closed.
    assert_eq!(back.mesh.num_vertices(), 8);
    assert_eq!(back.file_to_mesh, loaded.file_to_mesh);
    assert_eq!(Topology::new(&back.mesh).boundary_edges, 0);
    assert_eq!(back.mesh.positions, den.positions);
}

#[test]
fn gltf_with_external_buffer_writes_its_own_bin() {
    let dir = common::tempdir();
    let glb = textured_cube_glb();
    let (mut json, bin) = chunks(&glb);
    std::fs::write(dir.path().join("cube.bin"), &bin).unwrap();
    json["buffers"][0]["uri"] = json!("cube.bin");
    let src = dir.path().join("cube.gltf");
    std::fs::write(&src, serde_json::to_vec(&json).unwrap()).unwrap();
    let loaded = io::read(&src).unwrap();
    assert_eq!(loaded.mesh.num_vertices(), 8);
    let out = dir.path().join("cube-denoised.gltf");
    let moved: Vec<Vec3> = loaded.mesh.positions.iter().map(|p| *p * 1.5).collect();
    let written = loaded.write(&moved, &out).unwrap();
    assert_eq!(written.len(), 2, "{written:?}");
    assert_eq!(
        std::fs::read(dir.path().join("cube.bin")).unwrap(),
        bin,
        "input buffer untouched"
    );
    let back = io::read(&out).unwrap();
    assert_eq!(back.mesh.positions, moved);
}
