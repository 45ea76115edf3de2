//! Stanford PLY, ASCII and binary little-endian, any extra properties and elements.
//! Writing overwrites only x, y, z of each vertex record, so colours, normals, custom
//! properties and other elements come out byte-for-byte (binary) or token-for-token (ASCII).

use super::{check_alloc, text, RawMesh};
use crate::{mesh::Mesh, Error, Result};
use glam::Vec3;

#[derive(Clone, Copy, Debug, PartialEq)]
enum Scalar {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    F32,
    F64,
}

impl Scalar {
    fn parse(s: &str) -> Result<Self> {
        Ok(match s {
            "char" | "int8" => Scalar::I8,
            "uchar" | "uint8" => Scalar::U8,
            "short" | "int16" => Scalar::I16,
            "ushort" | "uint16" => Scalar::U16,
            "int" | "int32" => Scalar::I32,
            "uint" | "uint32" => Scalar::U32,
            "float" | "float32" => Scalar::F32,
            "double" | "float64" => Scalar::F64,
            _ => return Err(Error::Format(format!("unknown PLY property type '{s}'"))),
        })
    }
    fn size(self) -> usize {
        match self {
            Scalar::I8 | Scalar::U8 => 1,
            Scalar::I16 | Scalar::U16 => 2,
            Scalar::I32 | Scalar::U32 | Scalar::F32 => 4,
            Scalar::F64 => 8,
        }
    }
    fn read(self, b: &[u8]) -> f64 {
        match self {
            Scalar::I8 => b[0] as i8 as f64,
            Scalar::U8 => b[0] as f64,
            Scalar::I16 => i16::from_le_bytes([b[0], b[1]]) as f64,
            Scalar::U16 => u16::from_le_bytes([b[0], b[1]]) as f64,
            Scalar::I32 => i32::from_le_bytes(b[..4].try_into().unwrap()) as f64,
            Scalar::U32 => u32::from_le_bytes(b[..4].try_into().unwrap()) as f64,
            Scalar::F32 => f32::from_le_bytes(b[..4].try_into().unwrap()) as f64,
            Scalar::F64 => f64::from_le_bytes(b[..8].try_into().unwrap()),
        }
    }
    fn write(self, v: f32, b: &mut [u8]) {
        let r = v.round() as f64;
        match self {
            Scalar::I8 => b[0] = r as i8 as u8,
            Scalar::U8 => b[0] = r as u8,
            Scalar::I16 => b[..2].copy_from_slice(&(r as i16).to_le_bytes()),
            Scalar::U16 => b[..2].copy_from_slice(&(r as u16).to_le_bytes()),
            Scalar::I32 => b[..4].copy_from_slice(&(r as i32).to_le_bytes()),
            Scalar::U32 => b[..4].copy_from_slice(&(r as u32).to_le_bytes()),
            Scalar::F32 => b[..4].copy_from_slice(&v.to_le_bytes()),
            Scalar::F64 => b[..8].copy_from_slice(&(v as f64).to_le_bytes()),
        }
    }
}

#[derive(Clone, Debug)]
struct Property {
    name: String,
    /// `Some(count type)` for a list property.
    list: Option<Scalar>,
    ty: Scalar,
}

#[derive(Clone, Debug)]
struct Element {
    name: String,
    count: u64,
    props: Vec<Property>,
}

#[derive(Clone, Debug)]
pub struct PlySource {
    bytes: Vec<u8>,
    binary: bool,
    /// Binary: byte offset of x, y, z of each vertex. ASCII: (line, token) of x, y, z.
    slots: Vec<[(usize, usize); 3]>,
    xyz_types: [Scalar; 3],
}

pub fn read(bytes: &[u8]) -> Result<(RawMesh, PlySource)> {
    let end = find(bytes, b"end_header")
        .ok_or_else(|| Error::Format("not a PLY file (no end_header)".into()))?;
    let header = std::str::from_utf8(&bytes[..end])
        .map_err(|_| Error::Format("PLY header is not text".into()))?;
    let mut lines = header.lines();
    if lines.next().map(str::trim) != Some("ply") {
        return Err(Error::Format(
            "not a PLY file (first line is not 'ply')".into(),
        ));
    }
    let mut format = None;
    let mut elements: Vec<Element> = Vec::new();
    for line in lines {
        let t: Vec<&str> = line.split_whitespace().collect();
        match t.first().copied() {
            Some("format") => format = t.get(1).map(|s| s.to_string()),
            Some("element") => {
                let count = text::count(t.get(2).copied(), "PLY element count")?;
                elements.push(Element {
                    name: t.get(1).unwrap_or(&"").to_string(),
                    count,
                    props: Vec::new(),
                });
            }
            Some("property") => {
                let el = elements
                    .last_mut()
                    .ok_or_else(|| Error::Format("PLY property before any element".into()))?;
                let p = if t.get(1) == Some(&"list") {
                    if t.len() < 5 {
                        return Err(Error::Format(format!("bad PLY list property '{line}'")));
                    }
                    Property {
                        name: t[4].into(),
                        list: Some(Scalar::parse(t[2])?),
                        ty: Scalar::parse(t[3])?,
                    }
                } else {
                    if t.len() < 3 {
                        return Err(Error::Format(format!("bad PLY property '{line}'")));
                    }
                    Property {
                        name: t[2].into(),
                        list: None,
                        ty: Scalar::parse(t[1])?,
                    }
                };
                el.props.push(p);
            }
            _ => {}
        }
    }
    let binary = match format.as_deref() {
        Some("ascii") => false,
        Some("binary_little_endian") => true,
        Some(f) => {
            return Err(Error::Unsupported(format!(
                "PLY format '{f}' (ascii and binary_little_endian are)"
            )))
        }
        None => return Err(Error::Format("PLY header has no format line".into())),
    };
    let mut body = end + b"end_header".len();
    // The header ends at the newline after end_header (\n or \r\n).
    while body < bytes.len() && bytes[body] != b'\n' {
        body += 1;
    }
    body += 1;
    let vi = elements
        .iter()
        .position(|e| e.name == "vertex")
        .ok_or_else(|| Error::Format("PLY has no vertex element".into()))?;
    let xyz = ["x", "y", "z"].map(|n| {
        elements[vi]
            .props
            .iter()
            .position(|p| p.name == n && p.list.is_none())
    });
    let xyz = [xyz[0], xyz[1], xyz[2]];
    if xyz.iter().any(Option::is_none) {
        return Err(Error::Format("PLY vertex element lacks x, y or z".into()));
    }
    let xyz = xyz.map(Option::unwrap);
    let xyz_types = xyz.map(|i| elements[vi].props[i].ty);
    let nv = elements[vi].count;
    check_alloc(nv, 12 + 24, "vertices")?;
    if let Some(f) = elements.iter().find(|e| e.name == "face") {
        check_alloc(f.count, 12, "faces")?;
    }
    let min_bytes: u64 = elements
        .iter()
        .map(|e| {
            e.count.saturating_mul(if binary {
                e.props
                    .iter()
                    .map(|p| p.list.map_or(p.ty.size(), |c| c.size()))
                    .sum::<usize>() as u64
            } else {
                2
            })
        })
        .sum();
    if min_bytes > (bytes.len() - body.min(bytes.len())) as u64 {
        return Err(Error::Format(format!(
            "truncated: the header promises {min_bytes} or more bytes of data but the file has {}",
            bytes.len().saturating_sub(body)
        )));
    }
    let mut positions = Vec::with_capacity(nv as usize);
    let mut faces = Vec::new();
    let mut slots = Vec::with_capacity(nv as usize);
    let mut poly = Vec::new();
    let mut face_records = 0u64;
    if binary {
        let mut o = body;
        let need = |o: usize, n: usize| {
            if o + n > bytes.len() {
                Err(Error::Format("truncated PLY data".into()))
            } else {
                Ok(())
            }
        };
        for (ei, el) in elements.iter().enumerate() {
            for _ in 0..el.count {
                let mut rec = [(0usize, 0usize); 3];
                let mut vals = [0f64; 3];
                poly.clear();
                for (pi, p) in el.props.iter().enumerate() {
                    match p.list {
                        None => {
                            need(o, p.ty.size())?;
                            if ei == vi {
                                if let Some(k) = xyz.iter().position(|&x| x == pi) {
                                    rec[k] = (o, 0);
                                    vals[k] = p.ty.read(&bytes[o..]);
                                }
                            }
                            o += p.ty.size();
                        }
                        Some(ct) => {
                            need(o, ct.size())?;
                            let n = ct.read(&bytes[o..]) as usize;
                            o += ct.size();
                            need(o, n * p.ty.size())?;
                            if el.name == "face" && is_index_list(&p.name) {
                                for k in 0..n {
                                    poly.push(index(p.ty.read(&bytes[o + k * p.ty.size()..]), nv)?);
                                }
                            }
                            o += n * p.ty.size();
                        }
                    }
                }
                if ei == vi {
                    positions.push(Vec3::new(vals[0] as f32, vals[1] as f32, vals[2] as f32));
                    slots.push(rec);
                } else if el.name == "face" {
                    face_records += 1;
                    text::fan(&poly, &mut faces);
                }
            }
        }
    } else {
        let text = std::str::from_utf8(&bytes[body.min(bytes.len())..])
            .map_err(|_| Error::Format("PLY ASCII data is not text".into()))?;
        let mut recs = text
            .lines()
            .enumerate()
            .filter(|(_, l)| !l.trim().is_empty());
        for (ei, el) in elements.iter().enumerate() {
            for k in 0..el.count {
                let (li, line) = recs.next().ok_or_else(|| {
                    Error::Format(format!(
                        "truncated: only {k} of {} '{}' records",
                        el.count, el.name
                    ))
                })?;
                let toks: Vec<&str> = line.split_whitespace().collect();
                let mut ti = 0;
                let tok = |ti: usize| {
                    toks.get(ti)
                        .ok_or_else(|| {
                            Error::Format(format!("PLY data line {}: too few values", li + 1))
                        })
                        .and_then(|t| {
                            t.parse::<f64>().map_err(|_| {
                                Error::Format(format!(
                                    "PLY data line {}: '{t}' is not a number",
                                    li + 1
                                ))
                            })
                        })
                };
                let mut rec = [(0usize, 0usize); 3];
                let mut vals = [0f64; 3];
                poly.clear();
                for (pi, p) in el.props.iter().enumerate() {
                    match p.list {
                        None => {
                            let v = tok(ti)?;
                            if ei == vi {
                                if let Some(k) = xyz.iter().position(|&x| x == pi) {
                                    rec[k] = (li, ti);
                                    vals[k] = v;
                                }
                            }
                            ti += 1;
                        }
                        Some(_) => {
                            let n = tok(ti)? as usize;
                            ti += 1;
                            if el.name == "face" && is_index_list(&p.name) {
                                for k in 0..n {
                                    poly.push(index(tok(ti + k)?, nv)?);
                                }
                            }
                            ti += n;
                        }
                    }
                }
                if ei == vi {
                    positions.push(Vec3::new(vals[0] as f32, vals[1] as f32, vals[2] as f32));
                    slots.push(rec);
                } else if el.name == "face" {
                    face_records += 1;
                    text::fan(&poly, &mut faces);
                }
            }
        }
    }
    let _ = face_records;
    Ok((
        RawMesh {
            positions,
            faces,
            groups: None,
        },
        PlySource {
            bytes: bytes.to_vec(),
            binary,
            slots,
            xyz_types,
        },
    ))
}

fn is_index_list(name: &str) -> bool {
    name == "vertex_indices" || name == "vertex_index"
}

fn index(v: f64, nv: u64) -> Result<u32> {
    if v < 0.0 || v >= nv as f64 {
        return Err(Error::Invalid(format!(
            "face uses vertex index {v} but there are only {nv} vertices"
        )));
    }
    Ok(v as u32)
}

fn find(hay: &[u8], needle: &[u8]) -> Option<usize> {
    hay.windows(needle.len()).position(|w| w == needle)
}

impl PlySource {
    pub fn write(&self, file_positions: &[Vec3]) -> Vec<u8> {
        if self.binary {
            let mut out = self.bytes.clone();
            for (rec, p) in self.slots.iter().zip(file_positions) {
                for k in 0..3 {
                    self.xyz_types[k].write(p[k], &mut out[rec[k].0..]);
                }
            }
            return out;
        }
        // ASCII: rebuild the data lines that hold vertices, token by token.
        let end = find(&self.bytes, b"end_header").unwrap();
        let mut body = end;
        while self.bytes[body] != b'\n' {
            body += 1;
        }
        body += 1;
        let text = String::from_utf8_lossy(&self.bytes[body..]);
        let mut lines: Vec<String> = text.lines().map(str::to_owned).collect();
        for (rec, p) in self.slots.iter().zip(file_positions) {
            let li = rec[0].0;
            let mut toks: Vec<String> = lines[li].split_whitespace().map(str::to_owned).collect();
            for k in 0..3 {
                toks[rec[k].1] = if matches!(self.xyz_types[k], Scalar::F32 | Scalar::F64) {
                    format!("{}", p[k])
                } else {
                    format!("{}", p[k].round())
                };
            }
            lines[li] = toks.join(" ");
        }
        let mut out = self.bytes[..body].to_vec();
        for l in lines {
            out.extend_from_slice(l.as_bytes());
            out.push(b'\n');
        }
        out
    }
}

pub fn write_plain(mesh: &Mesh) -> Vec<u8> {
    let mut out = format!(
        "ply\nformat binary_little_endian 1.0\ncomment written by fcl-gpu\nelement vertex {}\nproperty float x\nproperty float y\nproperty float z\nelement face {}\nproperty list uchar int vertex_indices\nend_header\n",
        mesh.num_vertices(),
        mesh.num_faces()
    )
    .into_bytes();
    for p in &mesh.positions {
        out.extend_from_slice(bytemuck::cast_slice(&p.to_array()));
    }
    for f in &mesh.faces {
        out.push(3);
        for &i in f {
            out.extend_from_slice(&(i as i32).to_le_bytes());
        }
    }
    out
}
