//! STL, ASCII and binary. Every triangle corner is a file vertex; welding rebuilds the
//! topology. Writing keeps the binary header and attribute words (or the ASCII solid name)
//! and recomputes the facet normals.

use super::{check_alloc, text, RawMesh};
use crate::{mesh::Mesh, Error, Result};
use glam::Vec3;

#[derive(Clone, Debug)]
pub enum StlSource {
    Binary {
        header: Vec<u8>,
        attributes: Vec<u16>,
        /// Bytes after the last triangle record (some exporters pad), written back as they were.
        trailing: Vec<u8>,
    },
    Ascii {
        name: String,
    },
}

pub fn read(bytes: &[u8], warnings: &mut Vec<String>) -> Result<(RawMesh, StlSource)> {
    let binary_len = |n: u64| 84 + 50 * n;
    let count =
        (bytes.len() >= 84).then(|| u32::from_le_bytes(bytes[80..84].try_into().unwrap()) as u64);
    if let Some(n) = count {
        if binary_len(n) == bytes.len() as u64 {
            return read_binary(bytes, n, warnings);
        }
    }
    let text = &bytes[text::bom_len(bytes)..];
    let looks_ascii = text.starts_with(b"solid") && std::str::from_utf8(text).is_ok();
    if looks_ascii {
        return read_ascii(bytes);
    }
    if let Some(n) = count {
        let extra = bytes.len() as u64 - binary_len(n).min(bytes.len() as u64);
        // Less than one record after the promised triangles is padding, not a lost triangle.
        if binary_len(n) < bytes.len() as u64 && extra < 50 {
            return read_binary(bytes, n, warnings);
        }
        if bytes[..84]
            .iter()
            .all(|b| b.is_ascii_graphic() || b.is_ascii_whitespace())
        {
            return Err(Error::Format(
                "not an STL file: it is text but does not start with 'solid' (an ASCII STL does)"
                    .into(),
            ));
        }
        return Err(Error::Format(format!(
            "binary STL of the wrong size: the header promises {n} triangles ({} bytes) but the file has {} bytes",
            binary_len(n),
            bytes.len()
        )));
    }
    Err(Error::Format("too short to be an STL file".into()))
}

fn read_binary(bytes: &[u8], n: u64, warnings: &mut Vec<String>) -> Result<(RawMesh, StlSource)> {
    check_alloc(n * 3, 12, "STL corners")?;
    let mut positions = Vec::with_capacity(n as usize * 3);
    let mut attributes = Vec::with_capacity(n as usize);
    let f = |o: usize| f32::from_le_bytes(bytes[o..o + 4].try_into().unwrap());
    for t in 0..n as usize {
        let o = 84 + 50 * t;
        for c in 0..3 {
            let p = o + 12 + 12 * c;
            positions.push(Vec3::new(f(p), f(p + 4), f(p + 8)));
        }
        attributes.push(u16::from_le_bytes([bytes[o + 48], bytes[o + 49]]));
    }
    let trailing = bytes[84 + 50 * n as usize..].to_vec();
    if !trailing.is_empty() {
        warnings.push(format!(
            "{} bytes after the last STL triangle: kept as they were",
            trailing.len()
        ));
    }
    let faces = (0..n as u32)
        .map(|t| [3 * t, 3 * t + 1, 3 * t + 2])
        .collect();
    Ok((
        RawMesh {
            positions,
            faces,
            groups: None,
        },
        StlSource::Binary {
            header: bytes[..80].to_vec(),
            attributes,
            trailing,
        },
    ))
}

fn read_ascii(bytes: &[u8]) -> Result<(RawMesh, StlSource)> {
    let text = std::str::from_utf8(&bytes[text::bom_len(bytes)..])
        .map_err(|e| Error::Format(format!("not a valid STL text file: {e}")))?;
    let name = text
        .lines()
        .next()
        .unwrap_or("solid")
        .trim()
        .strip_prefix("solid")
        .unwrap_or("")
        .trim()
        .to_string();
    let mut positions = Vec::new();
    for (li, line) in text.lines().enumerate() {
        let mut it = line.split_whitespace();
        if it.next() == Some("vertex") {
            let x = text::float(it.next().map(str::as_bytes), li + 1)?;
            let y = text::float(it.next().map(str::as_bytes), li + 1)?;
            let z = text::float(it.next().map(str::as_bytes), li + 1)?;
            positions.push(Vec3::new(x, y, z));
        }
    }
    if positions.len() % 3 != 0 {
        return Err(Error::Format(format!(
            "truncated ASCII STL: {} vertices is not a whole number of triangles",
            positions.len()
        )));
    }
    let faces = (0..positions.len() as u32 / 3)
        .map(|t| [3 * t, 3 * t + 1, 3 * t + 2])
        .collect();
    Ok((
        RawMesh {
            positions,
            faces,
            groups: None,
        },
        StlSource::Ascii { name },
    ))
}

impl StlSource {
    pub fn write(&self, file_positions: &[Vec3]) -> Vec<u8> {
        match self {
            StlSource::Binary {
                header,
                attributes,
                trailing,
            } => {
                let mut out = binary(header, file_positions, |t| attributes[t]);
                out.extend_from_slice(trailing);
                out
            }
            StlSource::Ascii { name } => ascii(name, file_positions),
        }
    }
}

fn binary(header: &[u8], corners: &[Vec3], attr: impl Fn(usize) -> u16) -> Vec<u8> {
    let n = corners.len() / 3;
    let mut out = Vec::with_capacity(84 + 50 * n);
    out.extend_from_slice(header);
    out.extend_from_slice(&(n as u32).to_le_bytes());
    for t in 0..n {
        let [a, b, c] = [corners[3 * t], corners[3 * t + 1], corners[3 * t + 2]];
        let nrm = (b - a).cross(c - a).normalize_or_zero();
        for v in [nrm, a, b, c] {
            for x in v.to_array() {
                out.extend_from_slice(&x.to_le_bytes());
            }
        }
        out.extend_from_slice(&attr(t).to_le_bytes());
    }
    out
}

fn ascii(name: &str, corners: &[Vec3]) -> Vec<u8> {
    use std::fmt::Write;
    let mut s = format!("solid {name}\n");
    for t in corners.chunks_exact(3) {
        let n = (t[1] - t[0]).cross(t[2] - t[0]).normalize_or_zero();
        let _ = writeln!(s, "  facet normal {} {} {}\n    outer loop", n.x, n.y, n.z);
        for v in t {
            let _ = writeln!(s, "      vertex {} {} {}", v.x, v.y, v.z);
        }
        s.push_str("    endloop\n  endfacet\n");
    }
    let _ = writeln!(s, "endsolid {name}");
    s.into_bytes()
}

pub fn write_plain(mesh: &Mesh) -> Vec<u8> {
    let corners: Vec<Vec3> = (0..mesh.num_faces())
        .flat_map(|f| mesh.corners(f))
        .collect();
    let mut header = vec![0u8; 80];
    header[..7].copy_from_slice(b"fcl-gpu");
    binary(&header, &corners, |_| 0)
}
