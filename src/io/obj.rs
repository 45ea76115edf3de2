//! Wavefront OBJ.
//!
//! Parsed here rather than with `tobj`: tobj renumbers vertices per object in first-use
//! order, which would break the promise that a file's vertex order survives a round trip.
//! Parsing works on bytes (a comment in Latin-1 is no error) after an optional byte-order
//! mark. Writing splices new numbers into the `v` and `vn` coordinate spans and copies every
//! other byte as it was, line endings included.

use super::{text, LoadedMesh, RawMesh};
use crate::{mesh::Mesh, Error, Result};
use glam::Vec3;
use std::ops::Range;

#[derive(Clone, Debug)]
pub struct ObjSource {
    bytes: Vec<u8>,
    /// Spans of x, y, z of each `v` line.
    v_spans: Vec<[Range<usize>; 3]>,
    /// Spans of x, y, z of each `vn` line (`None` where a `vn` line is malformed).
    vn_spans: Vec<Option<[Range<usize>; 3]>>,
    /// (triangle, vn index) for each triangle corner that names a normal.
    corner_normals: Vec<(u32, u32)>,
}

/// The spans of the three numbers after a tag, checked to parse.
fn xyz_spans<'a>(
    it: &mut impl Iterator<Item = text::Token<'a>>,
    line: usize,
) -> Result<(Vec3, [Range<usize>; 3])> {
    let mut v = [0f32; 3];
    let mut spans = [0..0, 0..0, 0..0];
    for k in 0..3 {
        let t = it.next();
        v[k] = text::float(t.as_ref().map(|t| t.text), line)?;
        spans[k] = t.map(|t| t.span).unwrap_or_default();
    }
    Ok((Vec3::from_array(v), spans))
}

pub fn read(bytes: &[u8], warnings: &mut Vec<String>) -> Result<(RawMesh, ObjSource)> {
    let mut positions = Vec::new();
    let mut faces = Vec::new();
    let mut v_spans = Vec::new();
    let mut vn_spans = Vec::new();
    let mut corner_normals = Vec::new();
    let mut poly = Vec::new();
    let mut poly_n = Vec::new();
    let mut other_elements = 0usize;
    for line in text::lines(bytes, text::bom_len(bytes)) {
        let li = line.no;
        let mut it = line.tokens(false);
        let Some(tag) = it.next() else { continue };
        match tag.text {
            b"v" => {
                let (p, spans) = xyz_spans(&mut it, li)?;
                positions.push(p);
                v_spans.push(spans);
            }
            b"vn" => vn_spans.push(xyz_spans(&mut it, li).ok().map(|(_, s)| s)),
            b"f" => {
                poly.clear();
                poly_n.clear();
                for tok in it {
                    let tok = text::str_of(tok.text);
                    let mut parts = tok.split('/');
                    let v = index(parts.next(), positions.len(), li, "vertex")?;
                    poly.push(v);
                    let n = parts.nth(1).filter(|s| !s.is_empty());
                    poly_n.push(match n {
                        Some(s) => Some(index(Some(s), vn_spans.len(), li, "normal")?),
                        None => None,
                    });
                }
                if poly.len() < 3 {
                    return Err(Error::Format(format!(
                        "line {li}: a face needs at least 3 vertices"
                    )));
                }
                let first = faces.len();
                text::fan(&poly, &mut faces);
                for (t, k) in (first..faces.len()).zip(1..) {
                    for c in [0, k, k + 1] {
                        if let Some(n) = poly_n[c] {
                            corner_normals.push((t as u32, n));
                        }
                    }
                }
            }
            b"l" | b"p" => other_elements += 1,
            _ => {}
        }
    }
    if other_elements > 0 {
        warnings.push(format!(
            "{other_elements} line/point elements are not triangles: kept in the output, not denoised"
        ));
    }
    Ok((
        RawMesh {
            positions,
            faces,
            groups: None,
        },
        ObjSource {
            bytes: bytes.to_vec(),
            v_spans,
            vn_spans,
            corner_normals,
        },
    ))
}

/// Resolves a 1-based (or negative, relative) OBJ index.
fn index(tok: Option<&str>, len: usize, line: usize, what: &str) -> Result<u32> {
    let t = tok.unwrap_or("");
    let i: i64 = t
        .parse()
        .map_err(|_| Error::Format(format!("line {line}: bad {what} index '{t}'")))?;
    let resolved = if i < 0 {
        (len as i64).checked_add(i)
    } else {
        i.checked_sub(1)
    };
    match resolved {
        Some(r) if r >= 0 && r < len as i64 => Ok(r as u32),
        _ => Err(Error::Invalid(format!(
            "line {line}: {what} index {i} is out of range (only {len} defined so far)"
        ))),
    }
}

impl ObjSource {
    pub fn write(&self, loaded: &LoadedMesh, new_mesh: &Mesh) -> Vec<u8> {
        let mut edits = Vec::with_capacity(3 * (self.v_spans.len() + self.vn_spans.len()));
        let mut put = |spans: &[Range<usize>; 3], v: Vec3| {
            for (s, x) in spans.iter().zip(v.to_array()) {
                edits.push((s.clone(), format!("{x}")));
            }
        };
        for (k, spans) in self.v_spans.iter().enumerate() {
            put(spans, new_mesh.positions[loaded.file_to_mesh[k] as usize]);
        }
        if !self.vn_spans.is_empty() {
            // Each stored normal becomes the area-weighted normal of the corners that use it.
            let mut acc = vec![Vec3::ZERO; self.vn_spans.len()];
            for &(t, n) in &self.corner_normals {
                let [a, b, c] = new_mesh.corners(t as usize);
                acc[n as usize] += (b - a).cross(c - a);
            }
            for (spans, a) in self.vn_spans.iter().zip(acc) {
                let n = a.normalize_or_zero();
                if let (Some(spans), true) = (spans, n != Vec3::ZERO) {
                    put(spans, n);
                }
            }
        }
        text::splice(&self.bytes, edits)
    }
}

pub fn write_plain(mesh: &Mesh) -> Vec<u8> {
    use std::fmt::Write;
    let mut s = String::with_capacity(mesh.num_vertices() * 40 + mesh.num_faces() * 24);
    for p in &mesh.positions {
        let _ = writeln!(s, "v {} {} {}", p.x, p.y, p.z);
    }
    for f in &mesh.faces {
        let _ = writeln!(s, "f {} {} {}", f[0] + 1, f[1] + 1, f[2] + 1);
    }
    s.into_bytes()
}
