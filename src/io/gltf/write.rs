//! Writing a glTF source back: positions (and stated normals) rewritten in place in their
//! buffers, the JSON spliced, side files named and copied; and plain glTF/GLB of a bare mesh.

use super::uri::percent_encode;
use super::*;

impl GltfSource {
    /// Side files a `.gltf` output at `path` would create: one `.bin` per rewritten binary
    /// buffer, and copies of referenced files when the output goes to another folder.
    pub fn side_files(&self, path: &Path, glb: bool) -> Vec<PathBuf> {
        let mut v: Vec<PathBuf> = if glb {
            Vec::new()
        } else {
            self.written_buffers(false)
                .into_iter()
                .filter(|&b| !self.is_data_uri(b))
                .map(|b| self.side_file(path, b))
                .collect()
        };
        v.extend(self.copies(path, glb).into_iter().map(|(to, _)| to));
        v
    }

    /// The files the document references (for the check that an output never replaces one).
    pub fn referenced_files(&self) -> impl Iterator<Item = &Path> {
        self.externals.iter().map(|e| e.path.as_path())
    }

    /// Buffers the output must carry anew: those holding positions or normals, and for a
    /// `.gltf` written from a `.glb` the binary chunk, which needs a file of its own.
    fn written_buffers(&self, glb: bool) -> Vec<usize> {
        let mut v = self.data_buffers.clone();
        if self.has_bin_chunk && !glb && !v.contains(&0) {
            v.insert(0, 0);
        }
        v
    }

    /// External files the output keeps referencing, to copy when it goes to another folder:
    /// (destination, source).
    fn copies(&self, path: &Path, glb: bool) -> Vec<(PathBuf, PathBuf)> {
        let out_dir = path.parent().filter(|d| !d.as_os_str().is_empty());
        let out_dir = out_dir.unwrap_or(Path::new("."));
        let in_dir = self.base.as_deref().unwrap_or(Path::new("."));
        let same = match (out_dir.canonicalize(), in_dir.canonicalize()) {
            (Ok(a), Ok(b)) => a == b,
            _ => out_dir == in_dir,
        };
        if same {
            return Vec::new();
        }
        let written = self.written_buffers(glb);
        self.externals
            .iter()
            .filter(|e| {
                e.buffer
                    .is_none_or(|b| !(written.contains(&b) || glb && b == 0))
            })
            .map(|e| (out_dir.join(&e.rel), e.path.clone()))
            .collect()
    }

    fn is_data_uri(&self, b: usize) -> bool {
        self.json["buffers"][b]["uri"]
            .as_str()
            .is_some_and(|u| u.starts_with("data:"))
    }

    fn side_file(&self, path: &Path, b: usize) -> PathBuf {
        // The output's stem byte for byte: two outputs never share a buffer file.
        let mut name = path
            .file_stem()
            .unwrap_or(std::ffi::OsStr::new("out"))
            .to_os_string();
        if self.written_buffers(false).len() == 1 {
            name.push(".bin");
        } else {
            name.push(format!(".{b}.bin"));
        }
        path.with_file_name(name)
    }

    pub fn write(
        &self,
        loaded: &LoadedMesh,
        new_mesh: &Mesh,
        path: &Path,
        glb: bool,
    ) -> Result<Vec<(PathBuf, Vec<u8>)>> {
        use crate::io::json_splice::{Edit, Seg};
        let mut buffers = self.buffers.clone();
        let mut edits = Vec::new();
        let file_pos = loaded.scatter(&new_mesh.positions);
        let bounds = |vals: &mut dyn Iterator<Item = Vec3>| {
            let (mut lo, mut hi) = (Vec3::splat(f32::MAX), Vec3::splat(f32::MIN));
            for p in vals {
                lo = lo.min(p);
                hi = hi.max(p);
            }
            (lo, hi)
        };
        let mut set_bounds = |accessor: usize, (lo, hi): (Vec3, Vec3)| {
            let at = vec![Seg::Key("accessors"), Seg::Index(accessor)];
            edits.push(Edit::Set(at.clone(), "min", json_vec3(lo)));
            edits.push(Edit::Set(at, "max", json_vec3(hi)));
        };
        for pa in &self.positions {
            for (k, &slot) in pa.slots.iter().enumerate() {
                write_vec3(&mut buffers, slot, file_pos[pa.first + k]);
            }
            set_bounds(
                pa.accessor,
                bounds(&mut (0..pa.slots.len()).map(|k| file_pos[pa.first + k])),
            );
        }
        if !self.normals.is_empty() {
            let n = split_vertex_normals(loaded, new_mesh, &self.old_normals);
            for na in &self.normals {
                let first = self.positions[na.position].first;
                for (k, &slot) in na.slots.iter().enumerate() {
                    write_vec3(&mut buffers, slot, n[first + k]);
                }
                if na.has_bounds {
                    set_bounds(
                        na.accessor,
                        bounds(&mut (0..na.slots.len()).map(|k| n[first + k])),
                    );
                }
            }
        }
        let mut files = Vec::new();
        for b in self.written_buffers(glb) {
            if glb && b == 0 {
                continue; // goes into the GLB binary chunk
            }
            let at = vec![Seg::Key("buffers"), Seg::Index(b)];
            let uri = if self.is_data_uri(b) || glb {
                let data = base64::engine::general_purpose::STANDARD.encode(&buffers[b]);
                format!("data:application/octet-stream;base64,{data}")
            } else {
                let side = self.side_file(path, b);
                let name = percent_encode(side.file_name().unwrap().as_encoded_bytes());
                files.push((side, buffers[b].clone()));
                name
            };
            edits.push(Edit::Set(at, "uri", serde_json::to_string(&uri).unwrap()));
        }
        if glb && !buffers.is_empty() && !self.has_bin_chunk {
            // Buffer 0 becomes the binary chunk.
            edits.push(Edit::Remove(
                vec![Seg::Key("buffers"), Seg::Index(0)],
                "uri",
            ));
        }
        for (to, from) in self.copies(path, glb) {
            files.push((to, crate::io::read_file(&from)?));
        }
        let json = crate::io::json_splice::apply(&self.json_text, &edits)
            .ok_or_else(|| Error::Format("could not locate the glTF fields to rewrite".into()))?;
        let main = if glb {
            let bin = buffers.first().cloned().unwrap_or_default();
            glb_bytes(json, if buffers.is_empty() { None } else { Some(&bin) })
        } else {
            json
        };
        files.insert(0, (path.to_path_buf(), main));
        Ok(files)
    }
}

/// A GLB container around JSON text and an optional binary chunk (each padded to 4 bytes).
pub fn glb_bytes(mut j: Vec<u8>, bin: Option<&[u8]>) -> Vec<u8> {
    while !j.len().is_multiple_of(4) {
        j.push(b' ');
    }
    let mut b = bin.map(<[u8]>::to_vec);
    if let Some(b) = &mut b {
        while !b.len().is_multiple_of(4) {
            b.push(0);
        }
    }
    let total = 12 + 8 + j.len() + b.as_ref().map_or(0, |b| 8 + b.len());
    let mut out = Vec::with_capacity(total);
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&(total as u32).to_le_bytes());
    out.extend_from_slice(&(j.len() as u32).to_le_bytes());
    out.extend_from_slice(b"JSON");
    out.extend_from_slice(&j);
    if let Some(b) = b {
        out.extend_from_slice(&(b.len() as u32).to_le_bytes());
        out.extend_from_slice(b"BIN\0");
        out.extend_from_slice(&b);
    }
    out
}

/// A minimal glTF of one mesh (positions + u32 indices); `.gltf` embeds its buffer as a data URI.
pub fn write_plain(mesh: &Mesh, glb: bool) -> Vec<u8> {
    let mut bin: Vec<u8> = bytemuck::cast_slice(&mesh.positions).to_vec();
    let pos_len = bin.len();
    bin.extend_from_slice(bytemuck::cast_slice(&mesh.faces));
    let (lo, hi) = mesh.bbox();
    let mut buffer = json!({ "byteLength": bin.len() });
    if !glb {
        let data = base64::engine::general_purpose::STANDARD.encode(&bin);
        buffer["uri"] = json!(format!("data:application/octet-stream;base64,{data}"));
    }
    let doc = json!({
        "asset": { "version": "2.0", "generator": "fcl-gpu" },
        "scene": 0,
        "scenes": [{ "nodes": [0] }],
        "nodes": [{ "mesh": 0 }],
        "meshes": [{ "primitives": [{ "attributes": { "POSITION": 0 }, "indices": 1 }] }],
        "buffers": [buffer],
        "bufferViews": [
            { "buffer": 0, "byteOffset": 0, "byteLength": pos_len, "target": 34962 },
            { "buffer": 0, "byteOffset": pos_len, "byteLength": bin.len() - pos_len, "target": 34963 }
        ],
        "accessors": [
            { "bufferView": 0, "componentType": 5126, "count": mesh.num_vertices(), "type": "VEC3",
              "min": lo.to_array(), "max": hi.to_array() },
            { "bufferView": 1, "componentType": 5125, "count": mesh.num_faces() * 3, "type": "SCALAR" }
        ]
    });
    if glb {
        glb_bytes(
            serde_json::to_vec(&doc).expect("JSON values serialize"),
            Some(&bin),
        )
    } else {
        serde_json::to_vec_pretty(&doc).expect("JSON values serialize")
    }
}
