//! Object File Format (OFF, with optional colour columns, one record a line).
//! Writing rewrites the coordinates of each vertex line; faces, colours and comments stay.

use super::{check_alloc, text, RawMesh};
use crate::{mesh::Mesh, Error, Result};
use glam::Vec3;

#[derive(Clone, Debug)]
pub struct OffSource {
    lines: Vec<String>,
    v_lines: Vec<usize>,
}

pub fn read(bytes: &[u8]) -> Result<(RawMesh, OffSource)> {
    let text = text::as_text(bytes, "OFF")?;
    let lines: Vec<String> = text.lines().map(str::to_owned).collect();
    // Records: (line index, tokens) of non-empty, comment-stripped lines.
    let mut records = lines.iter().enumerate().filter_map(|(i, l)| {
        let l = l.split('#').next().unwrap_or("").trim();
        (!l.is_empty()).then(|| (i, l.split_whitespace().collect::<Vec<_>>()))
    });
    let (_, head) = records
        .next()
        .ok_or_else(|| Error::Format("no OFF header".into()))?;
    let mut counts: Vec<&str> = Vec::new();
    if head[0].ends_with("OFF") {
        if head[0] != "OFF" && head[0] != "COFF" && head[0] != "NOFF" && head[0] != "CNOFF" {
            return Err(Error::Unsupported(format!("OFF variant '{}'", head[0])));
        }
        counts.extend(&head[1..]);
    } else {
        return Err(Error::Format("missing the 'OFF' header line".into()));
    }
    if counts.is_empty() {
        let (_, c) = records
            .next()
            .ok_or_else(|| Error::Format("missing vertex/face counts".into()))?;
        counts = c;
    }
    let nv = text::count(counts.first().copied(), "vertex count")?;
    let nf = text::count(counts.get(1).copied(), "face count")?;
    check_alloc(nv, 12, "vertices")?;
    check_alloc(nf, 12, "faces")?;
    // Each record needs at least 6 bytes ("0 0 0\n"): more than the file can hold is truncation.
    if nv.saturating_add(nf).saturating_mul(6) > bytes.len() as u64 {
        return Err(Error::Format(format!(
            "truncated: the header promises {nv} vertices and {nf} faces but the file is only {} bytes",
            bytes.len()
        )));
    }
    let mut positions = Vec::with_capacity(nv as usize);
    let mut v_lines = Vec::with_capacity(nv as usize);
    for k in 0..nv {
        let (li, t) = records.next().ok_or_else(|| {
            Error::Format(format!("truncated: only {k} of {nv} vertices present"))
        })?;
        let mut it = t.into_iter();
        let x = text::float(it.next(), li + 1)?;
        let y = text::float(it.next(), li + 1)?;
        let z = text::float(it.next(), li + 1)?;
        positions.push(Vec3::new(x, y, z));
        v_lines.push(li);
    }
    let mut faces = Vec::new();
    let mut poly = Vec::new();
    for k in 0..nf {
        let (li, t) = records
            .next()
            .ok_or_else(|| Error::Format(format!("truncated: only {k} of {nf} faces present")))?;
        let n = text::count(t.first().copied(), "face size")? as usize;
        if t.len() < n + 1 {
            return Err(Error::Format(format!(
                "line {}: face lists fewer than {n} indices",
                li + 1
            )));
        }
        poly.clear();
        for tok in &t[1..=n] {
            let i = text::count(Some(tok), "vertex index")?;
            if i >= nv {
                return Err(Error::Invalid(format!(
                    "line {}: vertex index {i} is out of range ({nv} vertices)",
                    li + 1
                )));
            }
            poly.push(i as u32);
        }
        text::fan(&poly, &mut faces);
    }
    Ok((
        RawMesh {
            positions,
            faces,
            groups: None,
        },
        OffSource { lines, v_lines },
    ))
}

impl OffSource {
    pub fn write(&self, file_positions: &[Vec3]) -> Vec<u8> {
        let mut lines = self.lines.clone();
        for (&li, p) in self.v_lines.iter().zip(file_positions) {
            let rest: Vec<&str> = lines[li].split_whitespace().skip(3).collect();
            let mut s = format!("{} {} {}", p.x, p.y, p.z);
            for r in rest {
                s.push(' ');
                s.push_str(r);
            }
            lines[li] = s;
        }
        let mut out = lines.join("\n");
        out.push('\n');
        out.into_bytes()
    }
}

pub fn write_plain(mesh: &Mesh) -> Vec<u8> {
    use std::fmt::Write;
    let mut s = format!("OFF\n{} {} 0\n", mesh.num_vertices(), mesh.num_faces());
    for p in &mesh.positions {
        let _ = writeln!(s, "{} {} {}", p.x, p.y, p.z);
    }
    for f in &mesh.faces {
        let _ = writeln!(s, "3 {} {} {}", f[0], f[1], f[2]);
    }
    s.into_bytes()
}
