//! glTF 2.0 (`.glb` and `.gltf`).
//!
//! The `gltf` crate validates the document; positions are then read from and written back
//! into the raw buffers in place, so every byte that is not a position (or a normal) — images,
//! UVs, skins, animations, other attributes — and every JSON field apart from the POSITION
//! bounds comes out exactly as it went in. Vertices weld only within one glTF mesh, since
//! different meshes live in different node spaces.

use super::{split_vertex_normals, LoadedMesh, RawMesh};
use crate::{mesh::Mesh, Error, Result};
use base64::Engine;
use glam::Vec3;
use serde_json::{json, Value};
use std::path::{Path, PathBuf};

#[derive(Clone, Debug)]
struct PositionAccessor {
    accessor: usize,
    /// First file vertex of this accessor.
    first: usize,
    count: usize,
    /// (buffer, byte offset, stride).
    loc: (usize, usize, usize),
}

#[derive(Clone, Debug)]
struct NormalAccessor {
    /// Index into `positions` of the accessor these normals belong to.
    position: usize,
    loc: (usize, usize, usize),
}

#[derive(Clone, Debug)]
pub struct GltfSource {
    json: Value,
    buffers: Vec<Vec<u8>>,
    /// Whether buffer 0 is the GLB binary chunk.
    has_bin_chunk: bool,
    positions: Vec<PositionAccessor>,
    normals: Vec<NormalAccessor>,
    /// Old normal of every file vertex (zero where the file stores none).
    old_normals: Vec<Vec3>,
}

fn parse_glb_json(bytes: &[u8]) -> Result<Value> {
    if bytes.len() < 20 {
        return Err(Error::Format("truncated GLB header".into()));
    }
    let len = u32::from_le_bytes(bytes[12..16].try_into().unwrap()) as usize;
    if 20 + len > bytes.len() {
        return Err(Error::Format("truncated GLB JSON chunk".into()));
    }
    serde_json::from_slice(&bytes[20..20 + len])
        .map_err(|e| Error::Format(format!("bad glTF JSON: {e}")))
}

pub fn read(
    bytes: &[u8],
    base: Option<&Path>,
    warnings: &mut Vec<String>,
) -> Result<(RawMesh, GltfSource)> {
    let g =
        gltf::Gltf::from_slice(bytes).map_err(|e| Error::Format(format!("invalid glTF: {e}")))?;
    let is_glb = bytes.starts_with(b"glTF");
    let json: Value = if is_glb {
        parse_glb_json(bytes)?
    } else {
        serde_json::from_slice(bytes).map_err(|e| Error::Format(format!("bad glTF JSON: {e}")))?
    };
    let mut has_bin_chunk = false;
    let mut buffers = Vec::new();
    for b in g.document.buffers() {
        let data = match b.source() {
            gltf::buffer::Source::Bin => {
                has_bin_chunk = true;
                g.blob
                    .clone()
                    .ok_or_else(|| Error::Format("GLB has no binary chunk".into()))?
            }
            gltf::buffer::Source::Uri(uri) => load_uri(uri, base)?,
        };
        if data.len() < b.length() {
            return Err(Error::Format(format!(
                "truncated: buffer {} holds {} bytes, the document says {}",
                b.index(),
                data.len(),
                b.length()
            )));
        }
        buffers.push(data);
    }
    let mut positions: Vec<PositionAccessor> = Vec::new();
    let mut normals: Vec<NormalAccessor> = Vec::new();
    let mut file_pos = Vec::new();
    let mut groups = Vec::new();
    let mut old_normals = Vec::new();
    let mut faces = Vec::new();
    let mut skipped = 0;
    for mesh in g.document.meshes() {
        for prim in mesh.primitives() {
            let Some(pa) = prim.get(&gltf::Semantic::Positions) else {
                continue;
            };
            let pi = match positions.iter().position(|p| p.accessor == pa.index()) {
                Some(i) => i,
                None => {
                    let loc = f32x3_location(&pa, "POSITION")?;
                    let first = file_pos.len();
                    for k in 0..pa.count() {
                        file_pos.push(read_vec3(&buffers, loc, k)?);
                        groups.push(mesh.index() as u32);
                        old_normals.push(Vec3::ZERO);
                    }
                    positions.push(PositionAccessor {
                        accessor: pa.index(),
                        first,
                        count: pa.count(),
                        loc,
                    });
                    positions.len() - 1
                }
            };
            let first = positions[pi].first;
            let count = positions[pi].count;
            let indices: Vec<u32> = match prim.indices() {
                Some(ia) => read_indices(&buffers, &ia)?,
                None => (0..count as u32).collect(),
            };
            if let Some(&bad) = indices.iter().find(|&&i| i as usize >= count) {
                return Err(Error::Invalid(format!(
                    "mesh {} uses vertex index {bad} but its POSITION accessor has {count} entries",
                    mesh.index()
                )));
            }
            use gltf::mesh::Mode;
            let before = faces.len();
            let off = |i: u32| first as u32 + i;
            match prim.mode() {
                Mode::Triangles => {
                    for t in indices.chunks_exact(3) {
                        faces.push([off(t[0]), off(t[1]), off(t[2])]);
                    }
                }
                Mode::TriangleStrip => {
                    for i in 0..indices.len().saturating_sub(2) {
                        let (a, b) = if i % 2 == 0 { (i, i + 1) } else { (i + 1, i) };
                        faces.push([off(indices[a]), off(indices[b]), off(indices[i + 2])]);
                    }
                }
                Mode::TriangleFan => {
                    for i in 1..indices.len().saturating_sub(1) {
                        faces.push([off(indices[0]), off(indices[i]), off(indices[i + 1])]);
                    }
                }
                _ => skipped += 1,
            }
            if faces.len() > before {
                if let Some(na) = prim.get(&gltf::Semantic::Normals) {
                    match f32x3_location(&na, "NORMAL") {
                        Ok(loc) if na.count() == count => {
                            for k in 0..count {
                                old_normals[first + k] = read_vec3(&buffers, loc, k)?;
                            }
                            if !normals.iter().any(|n| n.loc == loc) {
                                normals.push(NormalAccessor { position: pi, loc });
                            }
                        }
                        _ => warnings.push(format!(
                            "mesh {}: NORMAL accessor is not plain float VEC3: left unchanged",
                            mesh.index()
                        )),
                    }
                }
            }
        }
    }
    if skipped > 0 {
        warnings.push(format!(
            "{skipped} point/line primitives are not triangles: kept in the output, not denoised"
        ));
    }
    Ok((
        RawMesh {
            positions: file_pos,
            faces,
            groups: Some(groups),
        },
        GltfSource {
            json,
            buffers,
            has_bin_chunk,
            positions,
            normals,
            old_normals,
        },
    ))
}

fn load_uri(uri: &str, base: Option<&Path>) -> Result<Vec<u8>> {
    if let Some(rest) = uri.strip_prefix("data:") {
        let (_, data) = rest
            .split_once(";base64,")
            .ok_or_else(|| Error::Unsupported("a data: URI that is not base64".into()))?;
        return base64::engine::general_purpose::STANDARD
            .decode(data)
            .map_err(|e| Error::Format(format!("bad base64 buffer: {e}")));
    }
    let path = base.unwrap_or(Path::new(".")).join(uri);
    std::fs::read(&path).map_err(|e| Error::io(&path, e))
}

fn f32x3_location(a: &gltf::Accessor, what: &str) -> Result<(usize, usize, usize)> {
    if a.sparse().is_some() {
        return Err(Error::Unsupported(format!(
            "sparse {what} accessor {}",
            a.index()
        )));
    }
    if a.data_type() != gltf::accessor::DataType::F32
        || a.dimensions() != gltf::accessor::Dimensions::Vec3
    {
        return Err(Error::Unsupported(format!(
            "{what} accessor {} is not float VEC3 (quantized positions are not supported)",
            a.index()
        )));
    }
    let view = a.view().ok_or_else(|| {
        Error::Unsupported(format!("{what} accessor {} has no buffer view", a.index()))
    })?;
    let stride = view.stride().unwrap_or(12);
    Ok((view.buffer().index(), view.offset() + a.offset(), stride))
}

fn read_vec3(buffers: &[Vec<u8>], (b, o, s): (usize, usize, usize), k: usize) -> Result<Vec3> {
    let at = o + k * s;
    let bytes = buffers[b]
        .get(at..at + 12)
        .ok_or_else(|| Error::Format("truncated: accessor reads past its buffer".into()))?;
    let f = |i: usize| f32::from_le_bytes(bytes[i..i + 4].try_into().unwrap());
    Ok(Vec3::new(f(0), f(4), f(8)))
}

fn read_indices(buffers: &[Vec<u8>], a: &gltf::Accessor) -> Result<Vec<u32>> {
    use gltf::accessor::DataType;
    let view = a
        .view()
        .ok_or_else(|| Error::Unsupported("index accessor without a buffer view".into()))?;
    if a.sparse().is_some() {
        return Err(Error::Unsupported("sparse index accessor".into()));
    }
    let size = a.data_type().size();
    let stride = view.stride().unwrap_or(size);
    let base = view.offset() + a.offset();
    let buf = &buffers[view.buffer().index()];
    let mut out = Vec::with_capacity(a.count());
    for k in 0..a.count() {
        let at = base + k * stride;
        let b = buf.get(at..at + size).ok_or_else(|| {
            Error::Format("truncated: index accessor reads past its buffer".into())
        })?;
        out.push(match a.data_type() {
            DataType::U8 => b[0] as u32,
            DataType::U16 => u16::from_le_bytes([b[0], b[1]]) as u32,
            DataType::U32 => u32::from_le_bytes(b.try_into().unwrap()),
            t => return Err(Error::Format(format!("index accessor of type {t:?}"))),
        });
    }
    Ok(out)
}

fn write_vec3(buffers: &mut [Vec<u8>], (b, o, s): (usize, usize, usize), k: usize, v: Vec3) {
    let at = o + k * s;
    for (i, x) in v.to_array().into_iter().enumerate() {
        buffers[b][at + 4 * i..at + 4 * i + 4].copy_from_slice(&x.to_le_bytes());
    }
}

impl GltfSource {
    /// Side files a `.gltf` output at `path` would create (one `.bin` per rewritten binary buffer).
    pub fn side_files(&self, path: &Path) -> Vec<PathBuf> {
        self.written_buffers(false)
            .into_iter()
            .filter(|&b| !self.is_data_uri(b))
            .map(|b| self.side_file(path, b))
            .collect()
    }

    /// Buffers the output must carry anew: those holding positions or normals, and for a
    /// `.gltf` written from a `.glb` the binary chunk, which needs a file of its own.
    fn written_buffers(&self, glb: bool) -> Vec<usize> {
        let mut v: Vec<usize> = self
            .positions
            .iter()
            .map(|p| p.loc.0)
            .chain(self.normals.iter().map(|n| n.loc.0))
            .collect();
        if self.has_bin_chunk && !glb {
            v.push(0);
        }
        v.sort_unstable();
        v.dedup();
        v
    }

    fn is_data_uri(&self, b: usize) -> bool {
        self.json["buffers"][b]["uri"]
            .as_str()
            .is_some_and(|u| u.starts_with("data:"))
    }

    fn side_file(&self, path: &Path, b: usize) -> PathBuf {
        let stem = path.file_stem().and_then(|s| s.to_str()).unwrap_or("out");
        let name = if self.written_buffers(false).len() == 1 {
            format!("{stem}.bin")
        } else {
            format!("{stem}.{b}.bin")
        };
        path.with_file_name(name)
    }

    pub fn write(
        &self,
        loaded: &LoadedMesh,
        new_mesh: &Mesh,
        path: &Path,
        glb: bool,
    ) -> Result<Vec<(PathBuf, Vec<u8>)>> {
        let mut buffers = self.buffers.clone();
        let mut json = self.json.clone();
        let file_pos = loaded.scatter(&new_mesh.positions);
        for pa in &self.positions {
            let mut lo = Vec3::splat(f32::MAX);
            let mut hi = Vec3::splat(f32::MIN);
            for k in 0..pa.count {
                let p = file_pos[pa.first + k];
                lo = lo.min(p);
                hi = hi.max(p);
                write_vec3(&mut buffers, pa.loc, k, p);
            }
            let acc = &mut json["accessors"][pa.accessor];
            acc["min"] = json!(lo.to_array());
            acc["max"] = json!(hi.to_array());
        }
        if !self.normals.is_empty() {
            let n = split_vertex_normals(loaded, new_mesh, &self.old_normals);
            for na in &self.normals {
                let pa = &self.positions[na.position];
                for k in 0..pa.count {
                    write_vec3(&mut buffers, na.loc, k, n[pa.first + k]);
                }
            }
        }
        let mut files = Vec::new();
        for b in self.written_buffers(glb) {
            if glb && b == 0 {
                continue; // goes into the GLB binary chunk
            }
            if self.is_data_uri(b) || glb {
                let data = base64::engine::general_purpose::STANDARD.encode(&buffers[b]);
                json["buffers"][b]["uri"] =
                    json!(format!("data:application/octet-stream;base64,{data}"));
            } else {
                let side = self.side_file(path, b);
                json["buffers"][b]["uri"] = json!(side.file_name().unwrap().to_string_lossy());
                files.push((side, buffers[b].clone()));
            }
        }
        let main = if glb {
            if !buffers.is_empty() && !self.has_bin_chunk {
                // Buffer 0 becomes the binary chunk.
                if let Some(obj) = json["buffers"][0].as_object_mut() {
                    obj.remove("uri");
                }
            }
            let bin = buffers.first().cloned().unwrap_or_default();
            glb_bytes(&json, if buffers.is_empty() { None } else { Some(&bin) })
        } else {
            serde_json::to_vec_pretty(&json).expect("JSON values serialize")
        };
        files.insert(0, (path.to_path_buf(), main));
        Ok(files)
    }
}

/// A GLB container around a JSON document and an optional binary chunk.
fn glb_bytes(json: &Value, bin: Option<&[u8]>) -> Vec<u8> {
    let mut j = serde_json::to_vec(json).expect("JSON values serialize");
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
        glb_bytes(&doc, Some(&bin))
    } else {
        serde_json::to_vec_pretty(&doc).expect("JSON values serialize")
    }
}
