//! Builds glTF documents in code for the tests (no binary fixtures).
#![allow(dead_code)]

use glam::Vec3;
use serde_json::{json, Value};

/// A glTF document under construction: JSON plus one binary buffer.
pub struct Doc {
    pub json: Value,
    pub bin: Vec<u8>,
}

pub const FLOAT: u32 = 5126;
pub const U16: u32 = 5123;
pub const U32: u32 = 5125;
pub const ARRAY_BUFFER: u32 = 34962;
pub const ELEMENT_ARRAY_BUFFER: u32 = 34963;

impl Default for Doc {
    fn default() -> Self {
        Self::new()
    }
}

impl Doc {
    pub fn new() -> Self {
        Doc {
            json: json!({
                "asset": { "version": "2.0", "generator": "fcl-gpu tests" },
                "scene": 0,
                "scenes": [{ "nodes": [] }],
                "nodes": [],
                "meshes": [],
                "accessors": [],
                "bufferViews": [],
                "buffers": [{ "byteLength": 0 }]
            }),
            bin: Vec::new(),
        }
    }

    fn push(&mut self, key: &str, v: Value) -> usize {
        let a = self.json[key].as_array_mut().unwrap();
        a.push(v);
        a.len() - 1
    }

    /// A buffer view over `bytes` appended to the binary buffer (4-byte aligned).
    pub fn view(&mut self, bytes: &[u8], stride: Option<usize>, target: Option<u32>) -> usize {
        while !self.bin.len().is_multiple_of(4) {
            self.bin.push(0);
        }
        let mut v = json!({ "buffer": 0, "byteOffset": self.bin.len(), "byteLength": bytes.len() });
        if let Some(s) = stride {
            v["byteStride"] = json!(s);
        }
        if let Some(t) = target {
            v["target"] = json!(t);
        }
        self.bin.extend_from_slice(bytes);
        let n = self.bin.len();
        self.json["buffers"][0]["byteLength"] = json!(n);
        self.push("bufferViews", v)
    }

    /// An accessor; `bounds` adds min/max (required for POSITION).
    pub fn accessor(
        &mut self,
        view: Option<usize>,
        offset: usize,
        component: u32,
        count: usize,
        ty: &str,
        bounds: Option<(Vec3, Vec3)>,
    ) -> usize {
        let mut a = json!({ "componentType": component, "count": count, "type": ty });
        if let Some(v) = view {
            a["bufferView"] = json!(v);
            if offset > 0 {
                a["byteOffset"] = json!(offset);
            }
        }
        if let Some((lo, hi)) = bounds {
            a["min"] = json!(lo.to_array());
            a["max"] = json!(hi.to_array());
        }
        self.push("accessors", a)
    }

    /// A tightly packed float VEC3 accessor with its own view and bounds.
    pub fn vec3(&mut self, v: &[Vec3], target: Option<u32>) -> usize {
        let view = self.view(bytemuck::cast_slice(v), None, target);
        self.accessor(Some(view), 0, FLOAT, v.len(), "VEC3", Some(bounds(v)))
    }

    /// A u32 index accessor with its own view.
    pub fn indices(&mut self, idx: &[u32]) -> usize {
        let view = self.view(bytemuck::cast_slice(idx), None, Some(ELEMENT_ARRAY_BUFFER));
        self.accessor(Some(view), 0, U32, idx.len(), "SCALAR", None)
    }

    /// A mesh of the given primitives, and a node showing it.
    pub fn mesh(&mut self, primitives: Vec<Value>) -> usize {
        let m = self.push("meshes", json!({ "primitives": primitives }));
        let n = self.push("nodes", json!({ "mesh": m }));
        self.json["scenes"][0]["nodes"]
            .as_array_mut()
            .unwrap()
            .push(json!(n));
        m
    }

    /// The document as GLB bytes (buffer 0 is the binary chunk).
    pub fn glb(&self) -> Vec<u8> {
        glb_bytes(&serde_json::to_vec(&self.json).unwrap(), Some(&self.bin))
    }

    /// The document as `.gltf` text with buffer 0 as a data URI.
    pub fn gltf_embedded(&self) -> Vec<u8> {
        use base64::Engine;
        let mut j = self.json.clone();
        let data = base64::engine::general_purpose::STANDARD.encode(&self.bin);
        j["buffers"][0]["uri"] = json!(format!("data:application/octet-stream;base64,{data}"));
        serde_json::to_vec_pretty(&j).unwrap()
    }

    /// The document as `.gltf` text whose buffer 0 is the file `uri`.
    pub fn gltf_external(&self, uri: &str) -> Vec<u8> {
        let mut j = self.json.clone();
        j["buffers"][0]["uri"] = json!(uri);
        serde_json::to_vec_pretty(&j).unwrap()
    }
}

pub fn bounds(v: &[Vec3]) -> (Vec3, Vec3) {
    v.iter().fold(
        (Vec3::splat(f32::MAX), Vec3::splat(f32::MIN)),
        |(lo, hi), &p| (lo.min(p), hi.max(p)),
    )
}

/// A GLB container around JSON text and an optional binary chunk (the library's own).
pub fn glb_bytes(json: &[u8], bin: Option<&[u8]>) -> Vec<u8> {
    fcl_gpu::io::glb_bytes(json.to_vec(), bin)
}

/// The JSON chunk and binary chunk of GLB bytes.
pub fn glb_chunks(b: &[u8]) -> (Vec<u8>, Vec<u8>) {
    let jl = u32::from_le_bytes(b[12..16].try_into().unwrap()) as usize;
    let json = b[20..20 + jl].to_vec();
    let bin = if b.len() > 28 + jl {
        let bl = u32::from_le_bytes(b[20 + jl..24 + jl].try_into().unwrap()) as usize;
        b[28 + jl..28 + jl + bl].to_vec()
    } else {
        Vec::new()
    };
    (json, bin)
}

/// A small closed mesh as one primitive with normals: (doc, primitive JSON).
pub fn octa_doc() -> (Doc, Vec<Vec3>) {
    let m = fcl_gpu::procedural::octahedron(1, true);
    let mut d = Doc::new();
    let pos = d.vec3(&m.positions, Some(ARRAY_BUFFER));
    let normals: Vec<Vec3> = m.vertex_normals();
    let nrm = d.vec3(&normals, Some(ARRAY_BUFFER));
    let flat: Vec<u32> = m.faces.iter().flatten().copied().collect();
    let idx = d.indices(&flat);
    d.mesh(vec![
        json!({ "attributes": { "POSITION": pos, "NORMAL": nrm }, "indices": idx }),
    ]);
    (d, m.positions)
}
