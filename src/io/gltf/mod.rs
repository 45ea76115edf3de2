//! glTF 2.0 (`.glb` and `.gltf`).
//!
//! The `gltf` crate validates the document; positions are then read from and written back
//! into the raw buffers in place (sparse accessors included), so every byte that is not a
//! position (or a normal) — images, UVs, skins, animations, other attributes — comes out
//! exactly as it went in. The JSON is spliced, not re-printed: only the POSITION (and stated
//! NORMAL) bounds and rewritten buffer URIs change, every other byte of the text stays.
//! Vertices weld only within one glTF mesh, since different meshes live in different node
//! spaces.
//!
//! Every count is checked against the bytes behind it before anything is allocated, and
//! external URIs must stay inside the asset's folder.

use super::{split_vertex_normals, LoadedMesh, RawMesh};
use crate::{mesh::Mesh, Error, Result};
use base64::Engine;
use glam::Vec3;
use serde_json::{json, Value};
use std::path::{Path, PathBuf};
use uri::{data_uri, resolve_uri};

mod uri;
mod write;

pub use write::{glb_bytes, write_plain};

/// Where each element of an accessor lives: (buffer, byte offset).
type Slots = Vec<(usize, usize)>;

#[derive(Clone, Debug)]
struct PositionAccessor {
    accessor: usize,
    /// First file vertex of this accessor.
    first: usize,
    slots: Slots,
}

#[derive(Clone, Debug)]
struct NormalAccessor {
    accessor: usize,
    /// Index into `positions` of the accessor these normals belong to.
    position: usize,
    slots: Slots,
    /// Whether the document states its `min`/`max` (which must then follow the new values).
    has_bounds: bool,
}

/// A file the document references by URI (an image, or a buffer the rewrite leaves alone).
#[derive(Clone, Debug)]
struct External {
    /// The buffer it is, or `None` for an image.
    buffer: Option<usize>,
    /// The decoded relative path, as the output's own reference will resolve it.
    rel: PathBuf,
    /// Where it is on disk (inside the asset's folder).
    path: PathBuf,
}

#[derive(Clone, Debug)]
pub struct GltfSource {
    /// The JSON text as the file has it (a byte-order mark dropped), spliced on write.
    json_text: Vec<u8>,
    json: Value,
    buffers: Vec<Vec<u8>>,
    /// Whether buffer 0 is the GLB binary chunk.
    has_bin_chunk: bool,
    positions: Vec<PositionAccessor>,
    normals: Vec<NormalAccessor>,
    /// Old normal of every file vertex (zero where the file stores none).
    old_normals: Vec<Vec3>,
    /// The buffers holding positions or normals (sorted): the ones a rewrite changes.
    data_buffers: Vec<usize>,
    /// External files the document references.
    externals: Vec<External>,
    /// The folder those references resolve against.
    base: Option<PathBuf>,
}

fn parse_glb_json(bytes: &[u8]) -> Result<&[u8]> {
    if bytes.len() < 20 {
        return Err(Error::Format("truncated GLB header".into()));
    }
    let total = u32::from_le_bytes(bytes[8..12].try_into().unwrap()) as usize;
    if total < 20 {
        // (The gltf crate would subtract its header size from this and overflow.)
        return Err(Error::Format(format!(
            "GLB header states a length of {total} bytes"
        )));
    }
    let len = u32::from_le_bytes(bytes[12..16].try_into().unwrap()) as usize;
    if 20 + len > bytes.len() {
        return Err(Error::Format("truncated GLB JSON chunk".into()));
    }
    Ok(&bytes[20..20 + len])
}

/// Extensions whose meshes cannot be read without decoding we do not have.
fn check_extensions(json: &Value) -> Result<()> {
    let required = json["extensionsRequired"].as_array().into_iter().flatten();
    for ext in required.filter_map(Value::as_str) {
        let why = match ext {
            "KHR_draco_mesh_compression" => "Draco-compressed meshes are not supported",
            "EXT_meshopt_compression" => "meshopt-compressed buffers are not supported",
            "KHR_mesh_quantization" => "quantized (integer) vertex positions are not supported",
            _ => continue,
        };
        return Err(Error::Unsupported(format!(
            "{why} ({ext}); decompress first, e.g. `npx @gltf-transform/cli copy IN OUT` after \
             removing the compression, or re-export without it"
        )));
    }
    Ok(())
}

/// Every accessor a mesh primitive names must exist (the gltf crate's validation indexes
/// the POSITION accessor before checking it, and panics).
fn check_mesh_references(json: &Value) -> Result<()> {
    let n = json["accessors"].as_array().map_or(0, Vec::len) as u64;
    let meshes = json["meshes"].as_array().into_iter().flatten();
    for (mi, m) in meshes.enumerate() {
        for p in m["primitives"].as_array().into_iter().flatten() {
            let attrs = p["attributes"].as_object().into_iter().flatten();
            let targets = p["targets"].as_array().into_iter().flatten();
            let targets = targets.flat_map(|t| t.as_object().into_iter().flatten());
            let refs = attrs.chain(targets).map(|(_, v)| v).chain(p.get("indices"));
            for r in refs {
                if r.as_u64().is_none_or(|i| i >= n) {
                    return Err(Error::Format(format!(
                        "invalid glTF: mesh {mi} names accessor {r}, but there are {n}"
                    )));
                }
            }
        }
    }
    Ok(())
}

pub fn read(
    bytes: &[u8],
    base: Option<&Path>,
    warnings: &mut Vec<String>,
) -> Result<(RawMesh, GltfSource)> {
    let is_glb = bytes.starts_with(b"glTF");
    let json_text = if is_glb {
        parse_glb_json(bytes)?
    } else {
        &bytes[super::text::bom_len(bytes)..]
    };
    let json: Value = serde_json::from_slice(json_text)
        .map_err(|e| Error::Format(format!("bad glTF JSON: {e}")))?;
    check_extensions(&json)?;
    check_mesh_references(&json)?;
    let doc_bytes = if is_glb { bytes } else { json_text };
    // The gltf crate has panicked on crafted documents (found by tests/fuzz_readers.rs, and
    // checked for above); should another slip through, it is a format error, not a crash.
    let parsed = std::panic::catch_unwind(|| gltf::Gltf::from_slice(doc_bytes))
        .map_err(|_| Error::Format("invalid glTF: the document could not be parsed".into()))?;
    let g = parsed.map_err(|e| {
        let m = e.to_string();
        Error::Format(if m.starts_with("invalid glTF") {
            m
        } else {
            format!("invalid glTF: {m}")
        })
    })?;
    let (buffers, externals, has_bin_chunk) = load_buffers(&g, base)?;
    let geo = read_primitives(&g.document, &buffers, warnings)?;
    if geo.skipped > 0 {
        warnings.push(format!(
            "{} point/line primitives are not triangles: kept in the output, not denoised",
            geo.skipped
        ));
    }
    // Every slot's buffer, once: the set a rewrite changes.
    let mut data_buffers: Vec<usize> = geo
        .positions
        .iter()
        .flat_map(|p| &p.slots)
        .chain(geo.normals.iter().flat_map(|n| &n.slots))
        .map(|s| s.0)
        .collect();
    data_buffers.sort_unstable();
    data_buffers.dedup();
    Ok((
        RawMesh {
            positions: geo.file_pos,
            faces: geo.faces,
            groups: Some(geo.groups),
        },
        GltfSource {
            json_text: json_text.to_vec(),
            json,
            buffers,
            has_bin_chunk,
            positions: geo.positions,
            normals: geo.normals,
            old_normals: geo.old_normals,
            data_buffers,
            externals,
            base: base.map(Path::to_path_buf),
        },
    ))
}

/// Every buffer's bytes (the GLB chunk, `data:` URIs, files inside the asset's folder) and
/// the external files referenced; whether buffer 0 is the GLB chunk.
fn load_buffers(
    g: &gltf::Gltf,
    base: Option<&Path>,
) -> Result<(Vec<Vec<u8>>, Vec<External>, bool)> {
    let mut has_bin_chunk = false;
    let mut buffers = Vec::new();
    let mut externals = Vec::new();
    for b in g.document.buffers() {
        let data = match b.source() {
            gltf::buffer::Source::Bin => {
                has_bin_chunk = true;
                g.blob
                    .clone()
                    .ok_or_else(|| Error::Format("GLB has no binary chunk".into()))?
            }
            gltf::buffer::Source::Uri(uri) => match data_uri(uri)? {
                Some(data) => data,
                None => {
                    let (rel, path) = resolve_uri(uri, base)?;
                    let data = super::read_file(&path)?;
                    externals.push(External {
                        buffer: Some(b.index()),
                        rel,
                        path,
                    });
                    data
                }
            },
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
    for img in g.document.images() {
        if let gltf::image::Source::Uri { uri, .. } = img.source() {
            if !uri.starts_with("data:") {
                let (rel, path) = resolve_uri(uri, base)?;
                externals.push(External {
                    buffer: None,
                    rel,
                    path,
                });
            }
        }
    }
    Ok((buffers, externals, has_bin_chunk))
}

/// Appends the triangles of a primitive drawn as `mode` (offset by `first`); false for
/// points and lines.
fn triangles(
    mode: gltf::mesh::Mode,
    indices: &[u32],
    first: u32,
    faces: &mut Vec<[u32; 3]>,
) -> bool {
    use gltf::mesh::Mode;
    let off = |i: u32| first + i;
    match mode {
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
        _ => return false,
    }
    true
}

/// The triangles of every mesh primitive, with the accessors they read.
struct Geometry {
    positions: Vec<PositionAccessor>,
    normals: Vec<NormalAccessor>,
    file_pos: Vec<Vec3>,
    groups: Vec<u32>,
    old_normals: Vec<Vec3>,
    faces: Vec<[u32; 3]>,
    skipped: usize,
}

fn read_primitives(
    doc: &gltf::Document,
    buffers: &[Vec<u8>],
    warnings: &mut Vec<String>,
) -> Result<Geometry> {
    let mut positions: Vec<PositionAccessor> = Vec::new();
    let mut normals: Vec<NormalAccessor> = Vec::new();
    let mut file_pos = Vec::new();
    let mut groups = Vec::new();
    let mut old_normals = Vec::new();
    let mut faces = Vec::new();
    let mut skipped = 0;
    for mesh in doc.meshes() {
        for prim in mesh.primitives() {
            let Some(pa) = prim.get(&gltf::Semantic::Positions) else {
                continue;
            };
            let pi = match positions.iter().position(|p| p.accessor == pa.index()) {
                Some(i) => i,
                None => {
                    let slots = vec3_slots(&pa, buffers, "POSITION")?;
                    let first = file_pos.len();
                    for &slot in &slots {
                        file_pos.push(read_vec3(buffers, slot));
                        groups.push(mesh.index() as u32);
                        old_normals.push(Vec3::ZERO);
                    }
                    positions.push(PositionAccessor {
                        accessor: pa.index(),
                        first,
                        slots,
                    });
                    positions.len() - 1
                }
            };
            let first = positions[pi].first;
            let count = positions[pi].slots.len();
            let indices: Vec<u32> = match prim.indices() {
                Some(ia) => read_indices(buffers, &ia)?,
                None => (0..count as u32).collect(),
            };
            if let Some(&bad) = indices.iter().find(|&&i| i as usize >= count) {
                return Err(Error::Invalid(format!(
                    "mesh {} uses vertex index {bad} but its POSITION accessor has {count} entries",
                    mesh.index()
                )));
            }
            let before = faces.len();
            if !triangles(prim.mode(), &indices, first as u32, &mut faces) {
                skipped += 1;
            }
            if faces.len() > before {
                if let Some(na) = prim.get(&gltf::Semantic::Normals) {
                    match vec3_slots(&na, buffers, "NORMAL") {
                        Ok(slots) if slots.len() == count => {
                            for (k, &slot) in slots.iter().enumerate() {
                                old_normals[first + k] = read_vec3(buffers, slot);
                            }
                            if !normals.iter().any(|n| n.accessor == na.index()) {
                                let has_bounds = na.min().is_some() || na.max().is_some();
                                normals.push(NormalAccessor {
                                    accessor: na.index(),
                                    position: pi,
                                    slots,
                                    has_bounds,
                                });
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
    Ok(Geometry {
        positions,
        normals,
        file_pos,
        groups,
        old_normals,
        faces,
        skipped,
    })
}

/// Checked span of `count` elements of `elem` bytes, `stride` apart, from byte `first`,
/// inside `end`: an error before anything that size is allocated.
fn check_span(first: usize, count: usize, stride: usize, elem: usize, end: usize) -> Result<()> {
    let last = if count == 0 {
        Some(first)
    } else {
        (count as u64 - 1)
            .checked_mul(stride as u64)
            .and_then(|x| x.checked_add(first as u64 + elem as u64))
            .and_then(|x| usize::try_from(x).ok())
    };
    match last {
        Some(l) if l <= end => Ok(()),
        _ => Err(Error::Format(format!(
            "truncated: an accessor claims {count} elements, more than its buffer view holds"
        ))),
    }
}

/// (buffer, first byte, end byte) of a view, checked against the loaded buffer.
fn view_span(view: &gltf::buffer::View, buffers: &[Vec<u8>]) -> Result<(usize, usize, usize)> {
    let b = view.buffer().index();
    let start = view.offset();
    let end = start.checked_add(view.length());
    match (buffers.get(b), end) {
        (Some(buf), Some(end)) if end <= buf.len() => Ok((b, start, end)),
        _ => Err(Error::Format(format!(
            "truncated: buffer view {} reaches past its buffer",
            view.index()
        ))),
    }
}

/// Where each of an accessor's `elem`-byte elements lives, sparse substitutions applied;
/// every count is checked against the bytes behind it first.
fn element_slots(a: &gltf::Accessor, buffers: &[Vec<u8>], elem: usize) -> Result<Slots> {
    let count = a.count();
    let mut sparse_slots = Vec::new();
    if let Some(sp) = a.sparse() {
        let n = sp.count();
        let (ib, istart, iend) = view_span(&sp.indices().view(), buffers)?;
        let isize = sp.indices().index_type().size();
        let ifirst = istart.saturating_add(sp.indices().offset());
        check_span(ifirst, n, isize, isize, iend)?;
        let (vb, vstart, vend) = view_span(&sp.values().view(), buffers)?;
        let vfirst = vstart.saturating_add(sp.values().offset());
        check_span(vfirst, n, elem, elem, vend)?;
        for j in 0..n {
            let at = ifirst + j * isize;
            let k = read_uint(&buffers[ib][at..at + isize]) as usize;
            if k >= count {
                return Err(Error::Format(format!(
                    "sparse index {k} of accessor {} is past its {count} elements",
                    a.index()
                )));
            }
            sparse_slots.push((k, (vb, vfirst + j * elem)));
        }
    }
    let mut slots = match a.view() {
        Some(view) => {
            let (b, start, end) = view_span(&view, buffers)?;
            let stride = view.stride().unwrap_or(elem);
            if stride < elem {
                return Err(Error::Format(format!(
                    "buffer view {} has a stride of {stride} bytes, less than its {elem}-byte elements",
                    view.index()
                )));
            }
            let first = start.saturating_add(a.offset());
            check_span(first, count, stride, elem, end)?;
            (0..count).map(|k| (b, first + k * stride)).collect()
        }
        None if sparse_slots.len() == count => vec![(0, 0); count],
        None => {
            return Err(Error::Unsupported(format!(
                "accessor {} has no buffer view and sparse values for only some elements",
                a.index()
            )))
        }
    };
    for (k, slot) in sparse_slots {
        slots[k] = slot;
    }
    Ok(slots)
}

fn vec3_slots(a: &gltf::Accessor, buffers: &[Vec<u8>], what: &str) -> Result<Slots> {
    if a.data_type() != gltf::accessor::DataType::F32
        || a.dimensions() != gltf::accessor::Dimensions::Vec3
    {
        return Err(Error::Unsupported(format!(
            "{what} accessor {} is not float VEC3 (quantized positions are not supported)",
            a.index()
        )));
    }
    element_slots(a, buffers, 12)
}

fn read_uint(b: &[u8]) -> u32 {
    match b.len() {
        1 => b[0] as u32,
        2 => u16::from_le_bytes([b[0], b[1]]) as u32,
        _ => u32::from_le_bytes([b[0], b[1], b[2], b[3]]),
    }
}

fn read_vec3(buffers: &[Vec<u8>], (b, at): (usize, usize)) -> Vec3 {
    let bytes = &buffers[b][at..at + 12];
    let f = |i: usize| f32::from_le_bytes(bytes[i..i + 4].try_into().unwrap());
    Vec3::new(f(0), f(4), f(8))
}

fn read_indices(buffers: &[Vec<u8>], a: &gltf::Accessor) -> Result<Vec<u32>> {
    use gltf::accessor::DataType;
    let size = match a.data_type() {
        DataType::U8 => 1,
        DataType::U16 => 2,
        DataType::U32 => 4,
        t => return Err(Error::Format(format!("index accessor of type {t:?}"))),
    };
    let slots = element_slots(a, buffers, size)?;
    Ok(slots
        .into_iter()
        .map(|(b, at)| read_uint(&buffers[b][at..at + size]))
        .collect())
}

fn write_vec3(buffers: &mut [Vec<u8>], (b, at): (usize, usize), v: Vec3) {
    for (i, x) in v.to_array().into_iter().enumerate() {
        buffers[b][at + 4 * i..at + 4 * i + 4].copy_from_slice(&x.to_le_bytes());
    }
}

/// `[x,y,z]` as JSON: each f32 printed as the double it widens to, so a reader comparing in
/// double precision (the Khronos validator) and one rounding to f32 both see the exact value.
fn json_vec3(v: Vec3) -> String {
    format!("[{},{},{}]", v.x as f64, v.y as f64, v.z as f64)
}
