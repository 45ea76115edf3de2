//! Denoised glTF stays valid: the Khronos glTF validator (npm `gltf-validator`) checks
//! procedural scenes before and after a rewrite, and every JSON value the tool does not own
//! must keep its exact text.
//!
//! Needs `node` and the validator package: `.ci/run` installs it into
//! `${XDG_CACHE_HOME:-~/.cache}/fcl-gpu/validator`; `FCL_GLTF_VALIDATOR` may name another
//! `node_modules/gltf-validator` folder. Without them the test skips loudly, and fails when
//! `FCL_REQUIRE_VALIDATOR=1`.

mod common;

use common::gltf_doc::{bounds, Doc, ARRAY_BUFFER, FLOAT, U32};
use fcl_gpu::{io, noise, procedural};
use glam::Vec3;
use serde_json::{json, Value};
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

fn validator() -> Option<PathBuf> {
    let dir = std::env::var_os("FCL_GLTF_VALIDATOR")
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            let cache = std::env::var_os("XDG_CACHE_HOME")
                .map(PathBuf::from)
                .unwrap_or_else(|| {
                    PathBuf::from(std::env::var_os("HOME").unwrap_or_default()).join(".cache")
                });
            cache.join("fcl-gpu/validator/node_modules/gltf-validator")
        });
    let node = std::process::Command::new("node").arg("--version").output();
    if dir.join("package.json").exists() && node.is_ok_and(|o| o.status.success()) {
        return Some(dir);
    }
    let msg = format!(
        "node or the glTF validator ({}) is missing: `npm install --prefix ~/.cache/fcl-gpu/validator gltf-validator`",
        dir.display()
    );
    assert!(
        std::env::var("FCL_REQUIRE_VALIDATOR").as_deref() != Ok("1"),
        "{msg}"
    );
    common::skip(&msg);
    None
}

const RUNNER: &str = r#"
const v = require(process.argv[2]);
const fs = require('fs');
const path = require('path');
const f = process.argv[3];
v.validateBytes(new Uint8Array(fs.readFileSync(f)), {
  uri: path.basename(f),
  maxIssues: 0,
  externalResourceFunction: (uri) => new Promise((ok, fail) => {
    try { ok(new Uint8Array(fs.readFileSync(path.join(path.dirname(f), decodeURIComponent(uri))))); }
    catch (e) { fail(e.toString()); }
  }),
}).then((r) => {
  const errors = r.issues.messages.filter((m) => m.severity === 0).map((m) => m.code + ' ' + (m.pointer || ''));
  console.log(JSON.stringify(errors));
}).catch((e) => { console.error(String(e)); process.exit(2); });
"#;

/// The validator's errors for a file, as "CODE /pointer".
fn errors(validator: &Path, file: &Path) -> Vec<String> {
    let runner = file.with_file_name("run-validator.js");
    std::fs::write(&runner, RUNNER).unwrap();
    let out = std::process::Command::new("node")
        .arg(&runner)
        .arg(validator)
        .arg(file)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "validator: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

/// Every scalar of a JSON text with its path and its exact text.
fn scalars(text: &[u8]) -> BTreeMap<String, String> {
    fn ws(s: &[u8], i: &mut usize) {
        while *i < s.len() && s[*i].is_ascii_whitespace() {
            *i += 1;
        }
    }
    fn string(s: &[u8], i: &mut usize) -> String {
        let start = *i;
        *i += 1;
        while s[*i] != b'"' {
            *i += if s[*i] == b'\\' { 2 } else { 1 };
        }
        *i += 1;
        String::from_utf8(s[start..*i].to_vec()).unwrap()
    }
    fn value(s: &[u8], i: &mut usize, path: String, out: &mut BTreeMap<String, String>) {
        ws(s, i);
        match s[*i] {
            b'{' => {
                *i += 1;
                loop {
                    ws(s, i);
                    if s[*i] == b'}' {
                        *i += 1;
                        return;
                    }
                    let k: String = serde_json::from_str(&string(s, i)).unwrap();
                    ws(s, i);
                    *i += 1; // ':'
                    value(s, i, format!("{path}/{k}"), out);
                    ws(s, i);
                    if s[*i] == b',' {
                        *i += 1;
                    }
                }
            }
            b'[' => {
                *i += 1;
                let mut n = 0;
                loop {
                    ws(s, i);
                    if s[*i] == b']' {
                        *i += 1;
                        return;
                    }
                    value(s, i, format!("{path}/{n}"), out);
                    n += 1;
                    ws(s, i);
                    if s[*i] == b',' {
                        *i += 1;
                    }
                }
            }
            b'"' => {
                let v = string(s, i);
                out.insert(path, v);
            }
            _ => {
                let start = *i;
                while *i < s.len() && !b",]} \t\r\n".contains(&s[*i]) {
                    *i += 1;
                }
                out.insert(path, String::from_utf8(s[start..*i].to_vec()).unwrap());
            }
        }
    }
    let mut out = BTreeMap::new();
    value(text, &mut 0, String::new(), &mut out);
    out
}

fn json_text(file: &Path) -> Vec<u8> {
    let b = std::fs::read(file).unwrap();
    if b.starts_with(b"glTF") {
        common::gltf_doc::glb_chunks(&b).0
    } else {
        b
    }
}

/// Paths a rewrite may change: bounds of the POSITION and NORMAL accessors of primitives,
/// and buffer URIs.
fn owned(path: &str, json: &Value) -> bool {
    let mut acc = BTreeSet::new();
    for m in json["meshes"].as_array().into_iter().flatten() {
        for p in m["primitives"].as_array().into_iter().flatten() {
            for k in ["POSITION", "NORMAL"] {
                if let Some(a) = p["attributes"][k].as_u64() {
                    acc.insert(a);
                }
            }
        }
    }
    let parts: Vec<&str> = path.split('/').collect();
    match parts.as_slice() {
        ["", "accessors", a, "min" | "max", ..] => acc.contains(&a.parse().unwrap()),
        ["", "buffers", _, "uri"] => true,
        _ => false,
    }
}

fn png(w: u32, h: u32) -> Vec<u8> {
    let mut out = Vec::new();
    let mut e = png::Encoder::new(&mut out, w, h);
    e.set_color(png::ColorType::Rgba);
    e.set_depth(png::BitDepth::Eight);
    let mut wr = e.write_header().unwrap();
    wr.write_image_data(&vec![200u8; (w * h * 4) as usize])
        .unwrap();
    drop(wr);
    out
}

/// One scene covering interleaved attributes, two meshes (one with two primitives), a skin,
/// a morph target with a sparse accessor, a sparse POSITION accessor, an embedded and an
/// external image, and normals with stated bounds.
fn scene() -> Doc {
    let mut d = Doc::new();
    let sphere = procedural::sphere(2);
    // Mesh 0: positions, normals and UVs interleaved in one view (stride 32), with a skin and
    // a morph target.
    let normals = sphere.vertex_normals();
    let mut inter: Vec<f32> = Vec::new();
    for (p, n) in sphere.positions.iter().zip(&normals) {
        inter.extend(p.to_array());
        inter.extend(n.to_array());
        inter.extend([p.x * 0.5 + 0.5, p.y * 0.5 + 0.5]);
    }
    let nv = sphere.positions.len();
    let view = d.view(bytemuck::cast_slice(&inter), Some(32), Some(ARRAY_BUFFER));
    let pos = d.accessor(
        Some(view),
        0,
        FLOAT,
        nv,
        "VEC3",
        Some(bounds(&sphere.positions)),
    );
    let nrm = d.accessor(Some(view), 12, FLOAT, nv, "VEC3", Some(bounds(&normals)));
    let uv = d.accessor(Some(view), 24, FLOAT, nv, "VEC2", None);
    let joints: Vec<u16> = (0..nv).flat_map(|i| [(i % 2) as u16, 0, 0, 0]).collect();
    let jv = d.view(bytemuck::cast_slice(&joints), None, Some(ARRAY_BUFFER));
    let ja = d.accessor(Some(jv), 0, 5123, nv, "VEC4", None);
    let weights: Vec<f32> = (0..nv).flat_map(|_| [1.0f32, 0.0, 0.0, 0.0]).collect();
    let wv = d.view(bytemuck::cast_slice(&weights), None, Some(ARRAY_BUFFER));
    let wa = d.accessor(Some(wv), 0, FLOAT, nv, "VEC4", None);
    let ibm: Vec<f32> = (0..2)
        .flat_map(|_| glam::Mat4::IDENTITY.to_cols_array())
        .collect();
    let iv = d.view(bytemuck::cast_slice(&ibm), None, None);
    let ia = d.accessor(Some(iv), 0, FLOAT, 2, "MAT4", None);
    // Morph target: a sparse accessor without a buffer view (zeros but for two vertices).
    let delta = [Vec3::new(0.0, 0.0, 0.1), Vec3::new(0.0, 0.1, 0.0)];
    let mi = d.view(bytemuck::cast_slice(&[3u32, 7]), None, None);
    let mv = d.view(bytemuck::cast_slice(&delta), None, None);
    let mut lo_hi = bounds(&delta);
    lo_hi.0 = lo_hi.0.min(Vec3::ZERO);
    lo_hi.1 = lo_hi.1.max(Vec3::ZERO);
    let morph = d.accessor(None, 0, FLOAT, nv, "VEC3", Some(lo_hi));
    d.json["accessors"][morph]["sparse"] = json!({
        "count": 2, "indices": { "bufferView": mi, "componentType": U32 }, "values": { "bufferView": mv }
    });
    let flat: Vec<u32> = sphere.faces.iter().flatten().copied().collect();
    let idx = d.indices(&flat);
    let m0 = d.mesh(vec![json!({
        "attributes": { "POSITION": pos, "NORMAL": nrm, "TEXCOORD_0": uv, "JOINTS_0": ja, "WEIGHTS_0": wa },
        "indices": idx, "material": 0, "targets": [{ "POSITION": morph }]
    })]);
    d.json["meshes"][m0]["weights"] = json!([0.5]);
    let skinned = d.json["nodes"].as_array().unwrap().len() - 1;
    d.json["nodes"][skinned]["skin"] = json!(0);
    let root = d.json["nodes"].as_array().unwrap().len();
    d.json["nodes"].as_array_mut().unwrap().extend([
        json!({ "children": [root + 1] }),
        json!({ "translation": [0.0, 1.0, 0.0] }),
    ]);
    d.json["scenes"][0]["nodes"]
        .as_array_mut()
        .unwrap()
        .push(json!(root));
    d.json["skins"] = json!([{ "inverseBindMatrices": ia, "joints": [root, root + 1] }]);
    // Mesh 1: two primitives — a cube, and an octahedron whose POSITION accessor is sparse.
    let cube = procedural::cube(3);
    let cp = d.vec3(&cube.positions, Some(ARRAY_BUFFER));
    let flat: Vec<u32> = cube.faces.iter().flatten().copied().collect();
    let ci = d.indices(&flat);
    let oct = procedural::octahedron(1, false);
    let mut base = oct.positions.clone();
    base[2] = Vec3::splat(3.0);
    let ov = d.view(bytemuck::cast_slice(&base), None, Some(ARRAY_BUFFER));
    let si = d.view(bytemuck::cast_slice(&[2u32]), None, None);
    let sv = d.view(bytemuck::cast_slice(&[oct.positions[2]]), None, None);
    let op = d.accessor(
        Some(ov),
        0,
        FLOAT,
        oct.positions.len(),
        "VEC3",
        Some(bounds(&oct.positions)),
    );
    d.json["accessors"][op]["sparse"] = json!({
        "count": 1, "indices": { "bufferView": si, "componentType": U32 }, "values": { "bufferView": sv }
    });
    let flat: Vec<u32> = oct.faces.iter().flatten().copied().collect();
    let oi = d.indices(&flat);
    d.mesh(vec![
        json!({ "attributes": { "POSITION": cp }, "indices": ci, "material": 1 }),
        json!({ "attributes": { "POSITION": op }, "indices": oi }),
    ]);
    let n1 = d.json["nodes"].as_array().unwrap().len() - 1;
    d.json["nodes"][n1]["matrix"] = json!("MATRIX");
    // Images: one in the binary buffer, one external file.
    let img = d.view(&png(2, 2), None, None);
    d.json["images"] = json!([
        { "bufferView": img, "mimeType": "image/png" },
        { "uri": "tex/wood%20grain.png" }
    ]);
    d.json["samplers"] = json!([{}]);
    d.json["textures"] = json!([{ "source": 0, "sampler": 0 }, { "source": 1 }]);
    d.json["materials"] = json!([
        { "pbrMetallicRoughness": { "baseColorTexture": { "index": 0 } }, "emissiveTexture": { "index": 1 } },
        { "pbrMetallicRoughness": { "metallicFactor": 0.30000001192092896 } }
    ]);
    d
}

/// A number the printer would not produce itself, to catch a re-printed document.
const MATRIX: &str =
    "[1.0, 0, 0, 0, 0, 1E0, 0, 0, 0, 0, 1.00000000000000000, 0, 0.1, -0.42520490288734436, 0, 1]";

/// Noisy positions for a loaded scene.
fn noisy(loaded: &io::LoadedMesh) -> Vec<Vec3> {
    noise::add_noise(
        &loaded.mesh,
        &noise::NoiseSpec {
            gaussian: 0.3,
            seed: 5,
            ..Default::default()
        },
    )
    .positions
}

#[test]
fn denoised_gltf_stays_valid_and_keeps_untouched_json() {
    let Some(validator) = validator() else {
        return;
    };
    let dir = common::tempdir();
    let src = dir.path().join("in");
    std::fs::create_dir_all(src.join("tex")).unwrap();
    std::fs::write(src.join("tex/wood grain.png"), png(4, 4)).unwrap();
    let doc = scene();
    let fix = |b: Vec<u8>| {
        String::from_utf8(b)
            .unwrap()
            .replace("\"MATRIX\"", MATRIX)
            .into_bytes()
    };
    let mut inputs = Vec::new();
    // GLB (images: one in the BIN chunk, one external).
    let glb_json = fix(serde_json::to_vec(&doc.json).unwrap());
    let p = src.join("scene.glb");
    std::fs::write(&p, common::gltf_doc::glb_bytes(&glb_json, Some(&doc.bin))).unwrap();
    inputs.push(p);
    // .gltf with an external buffer, and with a data URI.
    std::fs::write(src.join("scene.bin"), &doc.bin).unwrap();
    let p = src.join("external.gltf");
    std::fs::write(&p, fix(doc.gltf_external("scene.bin"))).unwrap();
    inputs.push(p);
    let p = src.join("embedded.gltf");
    std::fs::write(&p, fix(doc.gltf_embedded())).unwrap();
    inputs.push(p);
    let out_dir = dir.path().join("out");
    std::fs::create_dir_all(&out_dir).unwrap();
    let mut checked = 0;
    for input in &inputs {
        let before = errors(&validator, input);
        assert!(
            before.is_empty(),
            "the test scene itself is invalid: {before:?}"
        );
        let loaded = io::read(input).unwrap();
        assert!(loaded.mesh.num_faces() > 200, "{}", loaded.mesh.num_faces());
        let positions = noisy(&loaded);
        let stem = input.file_stem().unwrap().to_str().unwrap();
        for out in [
            src.join(format!("{stem}-out.glb")),
            src.join(format!("{stem}-out.gltf")),
            out_dir.join(format!("{stem}.glb")),
            out_dir.join(format!("{stem}.gltf")),
        ] {
            loaded.write(&positions, &out).unwrap();
            let after = errors(&validator, &out);
            assert!(
                after.is_empty(),
                "{} → {}: new validator errors {after:?}",
                input.display(),
                out.display()
            );
            let (a, b) = (json_text(input), json_text(&out));
            let parsed: Value = serde_json::from_slice(&a).unwrap();
            let (sa, sb) = (scalars(&a), scalars(&b));
            for (path, text) in &sa {
                if owned(path, &parsed) {
                    continue;
                }
                assert_eq!(
                    sb.get(path),
                    Some(text),
                    "{} → {}: {path} changed",
                    input.display(),
                    out.display()
                );
            }
            assert!(String::from_utf8_lossy(&b).contains(MATRIX));
            checked += 1;
        }
    }
    eprintln!("{checked} denoised glTF outputs validated with no errors");
}
