//! Hostile and unusual input (issue 12): every item has a test here that builds its file in
//! code. None may panic, hang, allocate without bound, read outside the asset, or change
//! data the tool does not own.

mod common;

use common::gltf_doc::{self, glb_bytes, glb_chunks, octa_doc, Doc, FLOAT, U32};
use fcl_gpu::{io, procedural, Error};
use glam::Vec3;
use serde_json::{json, Value};
use std::path::Path;
use std::time::{Duration, Instant};

fn write(p: &Path, b: &[u8]) {
    std::fs::write(p, b).unwrap();
}

/// Reads with a time limit: a reader that hangs fails the test instead of stalling it.
fn read_within(path: &Path, limit: Duration) -> fcl_gpu::Result<io::LoadedMesh> {
    let p = path.to_path_buf();
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(io::read(&p));
    });
    rx.recv_timeout(limit)
        .unwrap_or_else(|_| panic!("reading {} took over {limit:?}", path.display()))
}

fn err_text(r: fcl_gpu::Result<io::LoadedMesh>) -> String {
    match r {
        Ok(_) => panic!("expected an error"),
        Err(e) => e.to_string(),
    }
}

// 1. URIs must stay inside the asset's folder.
#[test]
fn gltf_uris_outside_the_folder_are_refused() {
    let dir = common::tempdir();
    let asset = dir.path().join("asset");
    std::fs::create_dir_all(&asset).unwrap();
    let (doc, _) = octa_doc();
    let secret = dir.path().join("secret.bin");
    write(&secret, &doc.bin); // a readable file outside the asset folder
    let abs = secret.to_str().unwrap().to_string();
    #[cfg(unix)]
    std::os::unix::fs::symlink(&secret, asset.join("link.bin")).unwrap();
    for uri in [
        abs.as_str(),
        "../secret.bin",
        "sub/../../secret.bin",
        "..%2Fsecret.bin",
        "file:///etc/hostname",
        "link.bin",
    ] {
        let path = asset.join("scene.gltf");
        write(&path, &doc.gltf_external(uri));
        let e = err_text(io::read(&path));
        assert!(e.contains("refusing the URI"), "{uri}: {e}");
    }
    // An image URI is held to the same rule (it would be copied beside an output).
    let mut d = octa_doc().0;
    d.json["images"] = json!([{ "uri": "../secret.png" }]);
    let path = asset.join("img.gltf");
    write(&path, &d.gltf_embedded());
    assert!(err_text(io::read(&path)).contains("refusing the URI"));
    // Inside the folder is fine, also percent-encoded.
    write(&asset.join("my buffer.bin"), &doc.bin);
    write(
        &asset.join("ok.gltf"),
        &doc.gltf_external("my%20buffer.bin"),
    );
    io::read(&asset.join("ok.gltf")).unwrap();
}

// 2. OFF with an absurd face size.
#[test]
fn off_face_size_overflow_is_an_error() {
    let dir = common::tempdir();
    let p = dir.path().join("a.off");
    write(
        &p,
        b"OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n18446744073709551615 0 1 2\n",
    );
    assert!(err_text(read_within(&p, Duration::from_secs(1))).contains("fewer than"));
}

/// A GLB of one triangle whose index accessor claims `count` entries.
fn glb_with_index_count(count: u64) -> Vec<u8> {
    let mut d = Doc::new();
    let pos = d.vec3(&[Vec3::ZERO, Vec3::X, Vec3::Y], None);
    let idx = d.indices(&[0, 1, 2]);
    d.json["accessors"][idx]["count"] = json!(count);
    d.mesh(vec![
        json!({ "attributes": { "POSITION": pos }, "indices": idx }),
    ]);
    d.glb()
}

// 3. Counts are checked against the bytes behind them before allocating.
#[test]
fn glb_index_counts_beyond_the_buffer_are_errors() {
    let dir = common::tempdir();
    for count in [1u64 << 31, 1 << 40, 1 << 62] {
        let p = dir.path().join(format!("c{count}.glb"));
        write(&p, &glb_with_index_count(count));
        let e = err_text(read_within(&p, Duration::from_secs(1)));
        assert!(!e.is_empty(), "{count}");
    }
    // A POSITION accessor lying the same way.
    let mut d = Doc::new();
    let pos = d.vec3(&[Vec3::ZERO, Vec3::X, Vec3::Y], None);
    d.json["accessors"][pos]["count"] = json!(1u64 << 40);
    d.mesh(vec![json!({ "attributes": { "POSITION": pos } })]);
    let p = dir.path().join("pos.glb");
    write(&p, &d.glb());
    err_text(read_within(&p, Duration::from_secs(1)));
}

// 4. A binary PLY element of no properties and a huge count.
#[test]
fn ply_empty_element_with_a_huge_count_does_not_spin() {
    let dir = common::tempdir();
    let mut b = b"ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement junk 1000000000000000\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n".to_vec();
    for v in [[0f32, 0., 0.], [1., 0., 0.], [0., 1., 0.]] {
        b.extend_from_slice(bytemuck::cast_slice(&v));
    }
    b.push(3);
    for i in [0i32, 1, 2] {
        b.extend_from_slice(&i.to_le_bytes());
    }
    let p = dir.path().join("junk.ply");
    write(&p, &b);
    let m = read_within(&p, Duration::from_secs(1)).unwrap();
    assert_eq!(m.mesh.num_faces(), 1);
}

// 5. Devices, pipes and folders are not read.
#[cfg(unix)]
#[test]
fn non_regular_files_are_refused() {
    let dir = common::tempdir();
    let zero = dir.path().join("zero.obj");
    std::os::unix::fs::symlink("/dev/zero", &zero).unwrap();
    assert!(err_text(read_within(&zero, Duration::from_secs(1))).contains("not a regular file"));
    let folder = dir.path().join("folder.obj");
    std::fs::create_dir(&folder).unwrap();
    assert!(err_text(read_within(&folder, Duration::from_secs(1))).contains("not a regular file"));
    let fifo = dir.path().join("pipe.obj");
    if std::process::Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .is_ok_and(|s| s.success())
    {
        assert!(err_text(read_within(&fifo, Duration::from_secs(1))).contains("not a regular"));
    }
    // A .gltf buffer inside the folder that is a device (a link to one is refused as a link
    // leading out; a device node itself is not a regular file).
    let (doc, _) = octa_doc();
    let asset = dir.path().join("scene.gltf");
    write(&asset, &doc.gltf_external("dev.bin"));
    std::os::unix::fs::symlink("/dev/zero", dir.path().join("dev.bin")).unwrap();
    assert!(!err_text(read_within(&asset, Duration::from_secs(1))).is_empty());
}

/// A model file whose embedded config has `key` set to the JSON text `value`.
fn model_with(key: &str, value: &str) -> Vec<u8> {
    use fcl_gpu::net::{Config, Model, Precision};
    let bytes = Model::init(Config::tiny(), 0)
        .unwrap()
        .to_safetensors(Precision::F32)
        .unwrap();
    let n = u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize;
    let mut header: Value = serde_json::from_slice(&bytes[8..8 + n]).unwrap();
    let mut cfg: Value =
        serde_json::from_str(header["__metadata__"]["fcl_config"].as_str().unwrap()).unwrap();
    cfg[key] = serde_json::from_str(value).unwrap();
    header["__metadata__"]["fcl_config"] = json!(cfg.to_string());
    let h = serde_json::to_vec(&header).unwrap();
    let mut out = (h.len() as u64).to_le_bytes().to_vec();
    out.extend_from_slice(&h);
    out.extend_from_slice(&bytes[8 + n..]);
    out
}

// 6. Model configs are checked against sane ranges at load.
#[test]
fn absurd_model_configs_are_refused_at_load() {
    use fcl_gpu::net::Model;
    assert!(Model::from_safetensors(&model_with("name", "\"x\"")).is_ok());
    for (k, v) in [
        ("mean_iters", "4000000000"),
        ("n", "100000"),
        ("r", "50"),
        ("mn_mlp", "[16, 16, 1000000000]"),
        (
            "sim_fc",
            "[16,16,16,16,16,16,16,16,16,16,16,16,16,16,16,16,16]",
        ),
    ] {
        let e = Model::from_safetensors(&model_with(k, v)).unwrap_err();
        assert!(matches!(e, Error::Invalid(_)), "{k}: {e}");
    }
}

// 7. NORMAL bounds follow the rewritten normals.
#[test]
fn rewritten_normals_get_matching_bounds() {
    let dir = common::tempdir();
    let (doc, _) = octa_doc();
    let p = dir.path().join("n.glb");
    write(&p, &doc.glb());
    let loaded = io::read(&p).unwrap();
    // A turn of 30° about z: the normals' bounds move off ±1 (the octahedron's vertices lie
    // every 45° around z).
    let turn = glam::Quat::from_rotation_z(30f32.to_radians());
    let moved: Vec<Vec3> = loaded.mesh.positions.iter().map(|v| turn * *v).collect();
    let out = dir.path().join("out.glb");
    loaded.write(&moved, &out).unwrap();
    let (j, bin) = glb_chunks(&std::fs::read(&out).unwrap());
    let j: Value = serde_json::from_slice(&j).unwrap();
    let view = &j["bufferViews"][1];
    let o = view["byteOffset"].as_u64().unwrap() as usize;
    let n: &[f32] =
        bytemuck::cast_slice(&bin[o..o + view["byteLength"].as_u64().unwrap() as usize]);
    for axis in 0..3 {
        let vals = n.iter().skip(axis).step_by(3);
        let lo = vals.clone().copied().fold(f32::MAX, f32::min);
        let hi = vals.copied().fold(f32::MIN, f32::max);
        assert_eq!(j["accessors"][1]["min"][axis].as_f64().unwrap() as f32, lo);
        assert_eq!(j["accessors"][1]["max"][axis].as_f64().unwrap() as f32, hi);
    }
}

// 8. JSON values the tool never touches keep their exact text.
#[test]
fn untouched_json_numbers_keep_their_text() {
    let dir = common::tempdir();
    let (mut doc, _) = octa_doc();
    doc.json["nodes"][0]["matrix"] = json!("MATRIX");
    let raw = "[ -0.42520490288734436, 1E+0, 0.10000000000000001, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1 ]";
    let text = String::from_utf8(doc.gltf_embedded())
        .unwrap()
        .replace("\"MATRIX\"", raw);
    let p = dir.path().join("m.gltf");
    write(&p, text.as_bytes());
    let loaded = io::read(&p).unwrap();
    let out = dir.path().join("o.gltf");
    loaded.write(&loaded.mesh.positions, &out).unwrap();
    let back = std::fs::read_to_string(&out).unwrap();
    assert!(back.contains(raw), "{back}");
}

/// A `.gltf` with an external buffer and an external image in `dir`.
fn scene_with_image(dir: &Path) -> std::path::PathBuf {
    let (mut doc, _) = octa_doc();
    doc.json["images"] = json!([{ "uri": "tex/wood.png" }]);
    doc.json["textures"] = json!([{ "source": 0 }]);
    std::fs::create_dir_all(dir.join("tex")).unwrap();
    write(&dir.join("tex/wood.png"), b"\x89PNG not really");
    write(&dir.join("scene.bin"), &doc.bin);
    let p = dir.join("scene.gltf");
    write(&p, &doc.gltf_external("scene.bin"));
    p
}

// 9. A .gltf written to another folder brings the files it references.
#[test]
fn gltf_output_elsewhere_copies_its_images() {
    let dir = common::tempdir();
    let src = dir.path().join("in");
    let p = scene_with_image(&src);
    let loaded = io::read(&p).unwrap();
    for name in ["o.gltf", "o.glb"] {
        let out = dir.path().join("out").join(name);
        std::fs::create_dir_all(out.parent().unwrap()).unwrap();
        assert!(loaded
            .outputs_for(&out)
            .contains(&dir.path().join("out/tex/wood.png")));
        let written = loaded.write(&loaded.mesh.positions, &out).unwrap();
        assert!(
            written.contains(&dir.path().join("out/tex/wood.png")),
            "{written:?}"
        );
        assert_eq!(
            std::fs::read(dir.path().join("out/tex/wood.png")).unwrap(),
            b"\x89PNG not really"
        );
        std::fs::remove_dir_all(dir.path().join("out/tex")).unwrap();
    }
}

// 10. All files of one output commit together or not at all.
#[test]
fn multi_file_gltf_output_is_all_or_nothing() {
    let dir = common::tempdir();
    let src = dir.path().join("in");
    let p = scene_with_image(&src);
    let loaded = io::read(&p).unwrap();
    let out = dir.path().join("o.gltf");
    write(&out, b"previous output");
    // The image copy's folder cannot be made (a file sits there): the last of the three
    // files fails after the first two went to temporary files.
    let blocker = dir.path().join("tex");
    write(&blocker, b"in the way");
    assert!(loaded.write(&loaded.mesh.positions, &out).is_err());
    assert_eq!(std::fs::read(&out).unwrap(), b"previous output");
    assert!(!dir.path().join("o.bin").exists());
    let names: Vec<String> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert!(names.iter().all(|n| !n.ends_with(".tmp")), "{names:?}");
    std::fs::remove_file(&blocker).unwrap();
    loaded.write(&loaded.mesh.positions, &out).unwrap();
    assert!(dir.path().join("o.bin").exists());
}

// 11. An output never replaces a file the input reads.
#[test]
fn output_side_files_never_replace_input_files() {
    let dir = common::tempdir();
    let p = scene_with_image(dir.path());
    let before = std::fs::read(dir.path().join("scene.bin")).unwrap();
    let loaded = io::read(&p).unwrap();
    // scene.gltf → its side file is scene.bin: the input's own buffer.
    let e = loaded
        .write(&loaded.mesh.positions, &dir.path().join("scene.gltf"))
        .unwrap_err();
    assert!(e.to_string().contains("choose another output"), "{e}");
    let e = loaded
        .write(&loaded.mesh.positions, &dir.path().join("tex/../scene.bin"))
        .unwrap_err();
    assert!(e.to_string().contains("a file the input reads"), "{e}");
    assert_eq!(std::fs::read(dir.path().join("scene.bin")).unwrap(), before);
    // The command line says the same, --force or not.
    let r = common::bin()
        .args(["denoise", "--method", "bnf", "--force", "-q"])
        .arg(&p)
        .arg("-o")
        .arg(dir.path().join("scene.gltf"))
        .output()
        .unwrap();
    assert_eq!(r.status.code(), Some(1));
    assert_eq!(std::fs::read(dir.path().join("scene.bin")).unwrap(), before);
}

// 12. A byte-order mark is skipped in every text format, and kept on write.
#[test]
fn byte_order_marks_are_skipped() {
    let dir = common::tempdir();
    let bom = "\u{FEFF}";
    let files = [
        ("a.obj", format!("{bom}v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")),
        ("a.off", format!("{bom}OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n")),
        (
            "a.ply",
            format!("{bom}ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n"),
        ),
        (
            "a.stl",
            format!("{bom}solid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\nendloop\nendfacet\nendsolid t\n"),
        ),
    ];
    for (name, text) in files {
        let p = dir.path().join(name);
        write(&p, text.as_bytes());
        let m = io::read(&p).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(m.mesh.num_vertices(), 3, "{name}");
        assert_eq!(m.mesh.positions[0], Vec3::ZERO, "{name}");
        assert_eq!(m.mesh.positions[1], Vec3::X, "{name}");
        if name != "a.stl" {
            let out = dir.path().join(format!("o-{name}"));
            m.write(&m.mesh.positions, &out).unwrap();
            assert!(
                std::fs::read(&out).unwrap().starts_with(bom.as_bytes()),
                "{name}"
            );
        }
    }
}

// 13. PLY normals are rewritten.
#[test]
fn ply_normals_follow_the_new_surface() {
    let dir = common::tempdir();
    let mut text = String::from("ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\nproperty float nx\nproperty float ny\nproperty float nz\nproperty uchar red\nelement face 2\nproperty list uchar int vertex_indices\nend_header\n");
    for v in ["0 0 0", "1 0 0", "1 1 0", "0 1 0"] {
        text.push_str(&format!("{v} 0 0 1 200\n"));
    }
    text.push_str("3 0 1 2\n3 0 2 3\n");
    let mut bin = b"ply\nformat binary_little_endian 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\nproperty float nx\nproperty float ny\nproperty float nz\nelement face 2\nproperty list uchar int vertex_indices\nend_header\n".to_vec();
    for v in [[0f32, 0., 0.], [1., 0., 0.], [1., 1., 0.], [0., 1., 0.]] {
        bin.extend_from_slice(bytemuck::cast_slice(&v));
        bin.extend_from_slice(bytemuck::cast_slice(&[0f32, 0., 1.]));
    }
    for f in [[0i32, 1, 2], [0, 2, 3]] {
        bin.push(3);
        bin.extend_from_slice(bytemuck::cast_slice(&f));
    }
    for (name, bytes) in [("t.ply", text.into_bytes()), ("b.ply", bin)] {
        let p = dir.path().join(name);
        write(&p, &bytes);
        let m = io::read(&p).unwrap();
        // Tilt the square about the y axis: its normal turns towards -x.
        let tilted: Vec<Vec3> = m
            .mesh
            .positions
            .iter()
            .map(|v| Vec3::new(v.x, v.y, v.x))
            .collect();
        let out = dir.path().join(format!("o-{name}"));
        m.write(&tilted, &out).unwrap();
        let want = Vec3::new(-1.0, 0.0, 1.0).normalize();
        let back = std::fs::read(&out).unwrap();
        let normals: Vec<Vec3> = if name == "t.ply" {
            let s = String::from_utf8(back).unwrap();
            let body = s.split("end_header\n").nth(1).unwrap();
            body.lines()
                .take(4)
                .map(|l| {
                    let t: Vec<f32> = l.split(' ').map(|x| x.parse().unwrap()).collect();
                    assert_eq!(t[6], 200.0, "colour kept");
                    Vec3::new(t[3], t[4], t[5])
                })
                .collect()
        } else {
            let at = back.len() - 2 * 13 - 4 * 24;
            (0..4)
                .map(|i| {
                    let f = |k: usize| {
                        let o = at + 24 * i + 12 + 4 * k;
                        f32::from_le_bytes(back[o..o + 4].try_into().unwrap())
                    };
                    Vec3::new(f(0), f(1), f(2))
                })
                .collect()
        };
        for n in normals {
            assert!((n - want).length() < 1e-5, "{name}: {n}");
        }
    }
}

// 14. Stale temporary files of ours are cleaned on the next write.
#[test]
fn stale_temporary_files_are_removed() {
    let dir = common::tempdir();
    let out = dir.path().join("o.obj");
    let stale = dir.path().join(".o.obj.fcl-999999999.tmp"); // above any pid_max
    let live = dir.path().join(".o.obj.fcl-1.tmp"); // pid 1 is alive
    let foreign = dir.path().join(".o.obj.1234.tmp"); // not our naming
    for p in [&stale, &live, &foreign] {
        write(p, b"x");
    }
    io::write_mesh(&procedural::cube(1), &out).unwrap();
    assert!(!stale.exists());
    assert!(foreign.exists());
    if cfg!(target_os = "linux") {
        assert!(live.exists());
    }
}

/// A GLB whose POSITION accessor is sparse: base view of zeros... replaced at two vertices.
fn sparse_glb() -> (Vec<u8>, Vec<Vec3>) {
    let m = procedural::octahedron(0, false);
    let mut pos = m.positions.clone();
    let mut d = Doc::new();
    let mut base = pos.clone();
    base[1] = Vec3::splat(9.0); // wrong in the base view, put right by the sparse values
    base[4] = Vec3::splat(-9.0);
    let view = d.view(
        bytemuck::cast_slice(&base),
        None,
        Some(gltf_doc::ARRAY_BUFFER),
    );
    let idx_view = d.view(bytemuck::cast_slice(&[1u32, 4]), None, None);
    let val_view = d.view(bytemuck::cast_slice(&[pos[1], pos[4]]), None, None);
    let a = d.accessor(
        Some(view),
        0,
        FLOAT,
        pos.len(),
        "VEC3",
        Some(gltf_doc::bounds(&pos)),
    );
    d.json["accessors"][a]["sparse"] = json!({
        "count": 2,
        "indices": { "bufferView": idx_view, "componentType": U32 },
        "values": { "bufferView": val_view }
    });
    let flat: Vec<u32> = m.faces.iter().flatten().copied().collect();
    let idx = d.indices(&flat);
    d.mesh(vec![
        json!({ "attributes": { "POSITION": a }, "indices": idx }),
    ]);
    pos.truncate(m.positions.len());
    (d.glb(), pos)
}

// 15. Legal files that were refused.
#[test]
fn legal_files_are_read() {
    let dir = common::tempdir();
    // Sparse POSITION accessor: read with the substitutions, written back through them.
    let (glb, pos) = sparse_glb();
    let p = dir.path().join("s.glb");
    write(&p, &glb);
    let m = io::read(&p).unwrap();
    assert_eq!(m.mesh.positions, pos);
    let moved: Vec<Vec3> = pos.iter().map(|v| *v * 2.0).collect();
    let out = dir.path().join("s-out.glb");
    m.write(&moved, &out).unwrap();
    assert_eq!(io::read(&out).unwrap().mesh.positions, moved);
    // OBJ with a Latin-1 byte in a comment: read, and the byte kept.
    let mut obj = b"# caf\xe9\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n".to_vec();
    let p = dir.path().join("l.obj");
    write(&p, &obj);
    let m = io::read(&p).unwrap();
    let out = dir.path().join("l-out.obj");
    m.write(&m.mesh.positions, &out).unwrap();
    obj.truncate(6);
    assert!(std::fs::read(&out).unwrap().starts_with(&obj));
    // OFF with every token on one line.
    let p = dir.path().join("one.off");
    write(&p, b"OFF 4 2 0 0 0 0 1 0 0 1 1 0 0 1 0 3 0 1 2 3 0 2 3");
    let m = io::read(&p).unwrap();
    assert_eq!(m.mesh.num_faces(), 2);
    assert_eq!(m.mesh.positions[2], Vec3::new(1.0, 1.0, 0.0));
    let out = dir.path().join("one-out.off");
    let moved: Vec<Vec3> = m.mesh.positions.iter().map(|v| *v + Vec3::Z).collect();
    m.write(&moved, &out).unwrap();
    assert_eq!(io::read(&out).unwrap().mesh.positions, moved);
    // Binary STL with a few bytes after the last triangle.
    let mut stl = io::write_plain(&procedural::cube(1), io::Format::Stl).unwrap();
    stl.extend_from_slice(b"\0\0\n");
    let p = dir.path().join("t.stl");
    write(&p, &stl);
    let m = io::read(&p).unwrap();
    assert_eq!(m.mesh.num_faces(), 12);
    assert!(!m.warnings.is_empty());
    let out = dir.path().join("t-out.stl");
    m.write(&m.mesh.positions, &out).unwrap();
    assert_eq!(std::fs::read(&out).unwrap(), stl);
}

// 16. Messages say what is wrong.
#[test]
fn messages_name_the_real_problem() {
    let dir = common::tempdir();
    // OBJ text named .stl.
    let p = dir.path().join("text.stl");
    let mut obj = String::new();
    for i in 0..40 {
        obj.push_str(&format!("v {i} 0 0\n"));
    }
    write(&p, obj.as_bytes());
    let e = err_text(io::read(&p));
    assert!(e.contains("text") && !e.contains("too large"), "{e}");
    // Draco-compressed glTF.
    let (mut doc, _) = octa_doc();
    doc.json["extensionsUsed"] = json!(["KHR_draco_mesh_compression"]);
    doc.json["extensionsRequired"] = json!(["KHR_draco_mesh_compression"]);
    let p = dir.path().join("d.glb");
    write(&p, &doc.glb());
    let e = err_text(io::read(&p));
    assert!(
        e.contains("Draco-compressed meshes are not supported"),
        "{e}"
    );
    assert!(e.contains("decompress first"), "{e}");
    // A glTF the crate rejects says "invalid glTF" once.
    let mut doc = octa_doc().0;
    doc.json["accessors"][0]["bufferView"] = json!(99);
    let p = dir.path().join("bad.glb");
    write(&p, &doc.glb());
    let e = err_text(io::read(&p));
    assert_eq!(e.matches("invalid glTF").count(), 1, "{e}");
}

#[test]
fn train_without_validation_prints_no_nan() {
    let dir = common::tempdir();
    let data = dir.path().join("data");
    std::fs::create_dir_all(&data).unwrap();
    io::write_mesh(&procedural::cube(4), &data.join("box.obj")).unwrap();
    let r = common::bin()
        .args([
            "train",
            "--config",
            "tiny",
            "--epochs",
            "1,1,1",
            "--samples",
            "8",
        ])
        .args(["--batch", "8", "--no-val", "--data"])
        .arg(&data)
        .arg("--out")
        .arg(dir.path().join("m.safetensors"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(r.status.success(), "{err}");
    assert!(err.contains("epoch"), "{err}");
    assert!(!err.contains("NaN"), "{err}");
}

// 17. OBJ CRLF line endings stay; untouched lines are byte-identical.
#[test]
fn obj_crlf_lines_stay_byte_identical() {
    let dir = common::tempdir();
    let src = b"# made on Windows\r\nmtllib a.mtl\r\nv 0 0 0 0.5 0.5 0.5\r\nv 1 0 0\r\nv 0 1 0\r\nvn 0 0 1\r\nusemtl m\r\nf 1//1 2//1 3//1\r\n";
    let p = dir.path().join("w.obj");
    write(&p, src);
    let m = io::read(&p).unwrap();
    let moved: Vec<Vec3> = m.mesh.positions.iter().map(|v| *v * 2.0).collect();
    let out = dir.path().join("w-out.obj");
    m.write(&moved, &out).unwrap();
    let back = String::from_utf8(std::fs::read(&out).unwrap()).unwrap();
    let lines: Vec<&str> = back.split("\r\n").collect();
    assert_eq!(lines.len(), 9, "{back:?}");
    assert_eq!(lines[0], "# made on Windows");
    assert_eq!(lines[2], "v 0 0 0 0.5 0.5 0.5");
    assert_eq!(lines[3], "v 2 0 0");
    assert_eq!(lines[6], "usemtl m");
    assert_eq!(lines[7], "f 1//1 2//1 3//1");
}

/// Every format with a header that promises more than the file holds: an error, fast.
#[test]
fn lying_headers_fail_within_a_second() {
    let dir = common::tempdir();
    let big = u32::MAX;
    let mut stl = vec![0u8; 80];
    stl.extend_from_slice(&big.to_le_bytes());
    stl.extend_from_slice(&[0u8; 100]);
    let mut glb_json_len = glb_bytes(b"{}", None);
    glb_json_len[12..16].copy_from_slice(&big.to_le_bytes());
    let cases: Vec<(&str, Vec<u8>)> = vec![
        ("v.off", b"OFF\n4294967295 4294967295 0\n0 0 0\n".to_vec()),
        ("v.ply", b"ply\nformat ascii 1.0\nelement vertex 4294967295\nproperty float x\nproperty float y\nproperty float z\nend_header\n0 0 0\n".to_vec()),
        ("b.ply", b"ply\nformat binary_little_endian 1.0\nelement vertex 4000000000\nproperty float x\nproperty float y\nproperty float z\nelement face 4000000000\nproperty list uint int vertex_indices\nend_header\n\0\0\0\0".to_vec()),
        ("l.ply", b"ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uint int vertex_indices\nend_header\n\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\xff\xff\xff\xff".to_vec()),
        ("a.ply", b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n1e300 0 1 2\n".to_vec()),
        ("c.stl", stl),
        ("j.glb", glb_json_len),
        ("i.glb", glb_with_index_count(1 << 40)),
    ];
    for (name, bytes) in cases {
        let p = dir.path().join(name);
        write(&p, &bytes);
        let t = Instant::now();
        let r = read_within(&p, Duration::from_secs(1));
        assert!(r.is_err(), "{name} was accepted");
        assert!(t.elapsed() < Duration::from_secs(1), "{name}");
    }
    let t = Instant::now();
    let mut model = model_with("n", "1");
    model[8..16].copy_from_slice(&u64::MAX.to_le_bytes());
    assert!(fcl_gpu::net::Model::from_safetensors(&model).is_err());
    let mut model = model_with("n", "1");
    model[..8].copy_from_slice(&(u64::MAX / 2).to_le_bytes());
    assert!(fcl_gpu::net::Model::from_safetensors(&model).is_err());
    assert!(t.elapsed() < Duration::from_secs(1));
}

/// Crashes the fuzzer found in the gltf crate, guarded before it is called.
#[test]
fn gltf_crate_panics_found_by_fuzzing_are_errors() {
    let dir = common::tempdir();
    // A GLB header whose total length is below the header's own size.
    let mut glb = octa_doc().0.glb();
    glb[8..12].copy_from_slice(&3u32.to_le_bytes());
    // A primitive naming a POSITION accessor that does not exist.
    let mut d = octa_doc().0;
    d.json["meshes"][0]["primitives"][0]["attributes"]["POSITION"] = json!(99);
    let mut e = octa_doc().0;
    e.json["meshes"][0]["primitives"][0]["targets"] = json!([{ "POSITION": 77 }]);
    for (name, bytes) in [
        ("len.glb", glb),
        ("pos.glb", d.glb()),
        ("pos.gltf", d.gltf_embedded()),
        ("target.glb", e.glb()),
    ] {
        let p = dir.path().join(name);
        write(&p, &bytes);
        let e = err_text(read_within(&p, Duration::from_secs(1)));
        assert!(
            e.contains("GLB header") || e.contains("names accessor"),
            "{name}: {e}"
        );
    }
}
