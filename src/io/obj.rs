//! Wavefront OBJ.
//!
//! Parsed here rather than with `tobj`: tobj renumbers vertices per object in first-use
//! order, which would break the promise that a file's vertex order survives a round trip.
//! Writing rewrites the `v` and `vn` lines and copies every other line as it was.

use super::{text, LoadedMesh, RawMesh};
use crate::{mesh::Mesh, Error, Result};
use glam::Vec3;

#[derive(Clone, Debug)]
pub struct ObjSource {
    lines: Vec<String>,
    /// Line index of each `v` line.
    v_lines: Vec<usize>,
    /// Line index of each `vn` line.
    vn_lines: Vec<usize>,
    /// (triangle, vn index) for each triangle corner that names a normal.
    corner_normals: Vec<(u32, u32)>,
}

pub fn read(bytes: &[u8], warnings: &mut Vec<String>) -> Result<(RawMesh, ObjSource)> {
    let text = text::as_text(bytes, "OBJ")?;
    let lines: Vec<String> = text.lines().map(str::to_owned).collect();
    let mut positions = Vec::new();
    let mut faces = Vec::new();
    let mut v_lines = Vec::new();
    let mut vn_lines = Vec::new();
    let mut corner_normals = Vec::new();
    let mut poly = Vec::new();
    let mut poly_n = Vec::new();
    let mut other_elements = 0usize;
    for (li, line) in lines.iter().enumerate() {
        let mut it = line.split_whitespace();
        match it.next() {
            Some("v") => {
                let x = text::float(it.next(), li + 1)?;
                let y = text::float(it.next(), li + 1)?;
                let z = text::float(it.next(), li + 1)?;
                positions.push(Vec3::new(x, y, z));
                v_lines.push(li);
            }
            Some("vn") => vn_lines.push(li),
            Some("f") => {
                poly.clear();
                poly_n.clear();
                for tok in it {
                    let mut parts = tok.split('/');
                    let v = index(parts.next(), positions.len(), li + 1, "vertex")?;
                    poly.push(v);
                    let n = parts.nth(1).filter(|s| !s.is_empty());
                    poly_n.push(match n {
                        Some(s) => Some(index(Some(s), vn_lines.len(), li + 1, "normal")?),
                        None => None,
                    });
                }
                if poly.len() < 3 {
                    return Err(Error::Format(format!(
                        "line {}: a face needs at least 3 vertices",
                        li + 1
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
            Some("l") | Some("p") => other_elements += 1,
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
            lines,
            v_lines,
            vn_lines,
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
    let resolved = if i < 0 { len as i64 + i } else { i - 1 };
    if resolved < 0 || resolved >= len as i64 {
        return Err(Error::Invalid(format!(
            "line {line}: {what} index {i} is out of range (only {len} defined so far)"
        )));
    }
    Ok(resolved as u32)
}

impl ObjSource {
    pub fn write(&self, loaded: &LoadedMesh, new_mesh: &Mesh) -> Vec<u8> {
        let mut lines = self.lines.clone();
        for (k, &li) in self.v_lines.iter().enumerate() {
            let p = new_mesh.positions[loaded.file_to_mesh[k] as usize];
            lines[li] = replace_xyz(&lines[li], "v", p);
        }
        if !self.vn_lines.is_empty() {
            // Each stored normal becomes the area-weighted normal of the corners that use it.
            let mut acc = vec![Vec3::ZERO; self.vn_lines.len()];
            for &(t, n) in &self.corner_normals {
                let [a, b, c] = new_mesh.corners(t as usize);
                acc[n as usize] += (b - a).cross(c - a);
            }
            for (k, &li) in self.vn_lines.iter().enumerate() {
                let n = acc[k].normalize_or_zero();
                if n != Vec3::ZERO {
                    lines[li] = replace_xyz(&lines[li], "vn", n);
                }
            }
        }
        let mut out = lines.join("\n");
        out.push('\n');
        out.into_bytes()
    }
}

/// Replaces the three numbers after `tag` on a line, keeping anything after them (colours).
fn replace_xyz(line: &str, tag: &str, p: Vec3) -> String {
    let rest: Vec<&str> = line.split_whitespace().skip(4).collect();
    let mut s = format!("{tag} {} {} {}", p.x, p.y, p.z);
    for r in rest {
        s.push(' ');
        s.push_str(r);
    }
    s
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
