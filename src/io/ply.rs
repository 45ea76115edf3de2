//! Stanford PLY, ASCII and binary little-endian, any extra properties and elements.
//! Writing overwrites only x, y, z (and nx, ny, nz where the file stores float normals) of
//! each vertex record, so colours, custom properties and other elements come out
//! byte-for-byte, in the binary and the ASCII form alike.

use super::{check_alloc, split_vertex_normals, text, LoadedMesh, RawMesh};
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

/// Where one vertex value lives: binary, its byte offset; ASCII, its token's span.
type Slot = std::ops::Range<usize>;

#[derive(Clone, Debug)]
pub struct PlySource {
    bytes: Vec<u8>,
    binary: bool,
    /// x, y, z of each vertex.
    slots: Vec<[Slot; 3]>,
    xyz_types: [Scalar; 3],
    /// nx, ny, nz of each vertex, where the file stores float normals.
    normal_slots: Vec<[Slot; 3]>,
    normal_types: [Scalar; 3],
    /// The normals as read (for the hard-edge test of the rewrite).
    old_normals: Vec<Vec3>,
}

/// What the header says: the elements, binary or ASCII, where the data starts.
struct Header {
    elements: Vec<Element>,
    binary: bool,
    body: usize,
}

/// Where the vertex element keeps what the reader needs.
struct VertexProps {
    /// Index of the vertex element.
    vi: usize,
    /// Property indices of x, y, z.
    xyz: [usize; 3],
    /// Property indices of float nx, ny, nz, when present.
    nxyz: Option<[usize; 3]>,
    /// Number of vertices.
    nv: u64,
}

/// What the data records hold.
struct Records {
    verts: Vertices,
    faces: Vec<[u32; 3]>,
}

/// Reads a PLY file (ASCII or binary little-endian): positions, faces (fanned), and where
/// every coordinate and normal lives for the byte-preserving rewrite.
pub fn read(bytes: &[u8], warnings: &mut Vec<String>) -> Result<(RawMesh, PlySource)> {
    let Header {
        elements,
        binary,
        body,
    } = header(bytes)?;
    let vp = vertex_props(&elements, warnings)?;
    check_sizes(bytes, &elements, &vp, binary, body)?;
    let el = &elements[vp.vi];
    let xyz_types = vp.xyz.map(|i| el.props[i].ty);
    let normal_types = vp
        .nxyz
        .map_or([Scalar::F32; 3], |n| n.map(|i| el.props[i].ty));
    let Records { verts, faces } = if binary {
        read_binary(bytes, body, &elements, &vp)?
    } else {
        read_ascii(bytes, body, &elements, &vp)?
    };
    Ok((
        RawMesh {
            positions: verts.positions,
            faces,
            groups: None,
        },
        PlySource {
            bytes: bytes.to_vec(),
            binary,
            slots: verts.slots,
            xyz_types,
            normal_slots: verts.normal_slots,
            normal_types,
            old_normals: verts.old_normals,
        },
    ))
}

fn header(bytes: &[u8]) -> Result<Header> {
    let start = text::bom_len(bytes);
    let end = find(bytes, b"end_header")
        .ok_or_else(|| Error::Format("not a PLY file (no end_header)".into()))?;
    let header = std::str::from_utf8(&bytes[start..end.max(start)])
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
                let count = text::count(t.get(2).map(|s| s.as_bytes()), "PLY element count")?;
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
    Ok(Header {
        elements,
        binary,
        body,
    })
}

fn vertex_props(elements: &[Element], warnings: &mut Vec<String>) -> Result<VertexProps> {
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
    let nxyz = ["nx", "ny", "nz"].map(|n| {
        elements[vi]
            .props
            .iter()
            .position(|p| p.name == n && p.list.is_none())
    });
    let nxyz = match nxyz {
        [Some(a), Some(b), Some(c)] => {
            let float = |i: usize| matches!(elements[vi].props[i].ty, Scalar::F32 | Scalar::F64);
            if float(a) && float(b) && float(c) {
                Some([a, b, c])
            } else {
                warnings.push("PLY normals are not floats: left unchanged".into());
                None
            }
        }
        _ => None,
    };
    Ok(VertexProps {
        vi,
        xyz,
        nxyz,
        nv: elements[vi].count,
    })
}

/// Refuses counts the file cannot hold before anything is allocated for them.
fn check_sizes(
    bytes: &[u8],
    elements: &[Element],
    vp: &VertexProps,
    binary: bool,
    body: usize,
) -> Result<()> {
    let nv = vp.nv;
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
        .fold(0u64, u64::saturating_add);
    if min_bytes > (bytes.len() - body.min(bytes.len())) as u64 {
        return Err(Error::Format(format!(
            "truncated: the header promises {min_bytes} or more bytes of data but the file has {}",
            bytes.len().saturating_sub(body)
        )));
    }
    Ok(())
}

fn read_binary(
    bytes: &[u8],
    body: usize,
    elements: &[Element],
    vp: &VertexProps,
) -> Result<Records> {
    let VertexProps { vi, xyz, nxyz, nv } = *vp;
    let mut verts = Vertices::with_capacity(nv as usize);
    let mut faces = Vec::new();
    let mut poly = Vec::new();
    let mut o = body;
    let need = |o: usize, n: usize| {
        if o.checked_add(n).is_none_or(|e| e > bytes.len()) {
            Err(Error::Format("truncated PLY data".into()))
        } else {
            Ok(())
        }
    };
    for (ei, el) in elements.iter().enumerate() {
        if el.props.is_empty() {
            continue; // records of no bytes: nothing to read, however many
        }
        for _ in 0..el.count {
            let mut rec = [0..0, 0..0, 0..0];
            let mut vals = [0f64; 3];
            let mut nrec = [0..0, 0..0, 0..0];
            let mut nvals = [0f64; 3];
            poly.clear();
            for (pi, p) in el.props.iter().enumerate() {
                match p.list {
                    None => {
                        need(o, p.ty.size())?;
                        if ei == vi {
                            if let Some(k) = xyz.iter().position(|&x| x == pi) {
                                rec[k] = o..o + p.ty.size();
                                vals[k] = p.ty.read(&bytes[o..]);
                            }
                            if let Some(k) = nxyz.and_then(|n| n.iter().position(|&x| x == pi)) {
                                nrec[k] = o..o + p.ty.size();
                                nvals[k] = p.ty.read(&bytes[o..]);
                            }
                        }
                        o += p.ty.size();
                    }
                    Some(ct) => {
                        need(o, ct.size())?;
                        let n = ct.read(&bytes[o..]).max(0.0) as usize;
                        o += ct.size();
                        need(o, n.saturating_mul(p.ty.size()))?;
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
                let normal = nxyz.is_some().then_some((nrec, nvals));
                verts.push((rec, vals), normal);
            } else if el.name == "face" {
                text::fan(&poly, &mut faces);
            }
        }
    }
    Ok(Records { verts, faces })
}

fn read_ascii(
    bytes: &[u8],
    body: usize,
    elements: &[Element],
    vp: &VertexProps,
) -> Result<Records> {
    let VertexProps { vi, xyz, nxyz, nv } = *vp;
    let mut verts = Vertices::with_capacity(nv as usize);
    let mut faces = Vec::new();
    let mut poly = Vec::new();
    let mut recs = text::lines(bytes, body.min(bytes.len()))
        .filter(|l| !l.text.iter().all(u8::is_ascii_whitespace));
    for (ei, el) in elements.iter().enumerate() {
        for k in 0..el.count {
            let line = recs.next().ok_or_else(|| {
                Error::Format(format!(
                    "truncated: only {k} of {} '{}' records",
                    el.count, el.name
                ))
            })?;
            let li = line.no;
            let toks: Vec<text::Token> = line.tokens(false).collect();
            let mut ti = 0;
            let tok = |ti: usize| {
                let t = toks
                    .get(ti)
                    .ok_or_else(|| Error::Format(format!("PLY data line {li}: too few values")))?;
                text::str_of(t.text).parse::<f64>().map_err(|_| {
                    Error::Format(format!(
                        "PLY data line {li}: '{}' is not a number",
                        text::str_of(t.text)
                    ))
                })
            };
            let mut rec = [0..0, 0..0, 0..0];
            let mut vals = [0f64; 3];
            let mut nrec = [0..0, 0..0, 0..0];
            let mut nvals = [0f64; 3];
            poly.clear();
            for (pi, p) in el.props.iter().enumerate() {
                match p.list {
                    None => {
                        let v = tok(ti)?;
                        if ei == vi {
                            if let Some(k) = xyz.iter().position(|&x| x == pi) {
                                rec[k] = toks[ti].span.clone();
                                vals[k] = v;
                            }
                            if let Some(k) = nxyz.and_then(|n| n.iter().position(|&x| x == pi)) {
                                nrec[k] = toks[ti].span.clone();
                                nvals[k] = v;
                            }
                        }
                        ti += 1;
                    }
                    Some(_) => {
                        let n = tok(ti)?;
                        ti += 1;
                        if !(n >= 0.0 && n <= (toks.len() - ti) as f64) {
                            return Err(Error::Format(format!(
                                "PLY data line {li}: a list of {n} values on a line of {} values",
                                toks.len()
                            )));
                        }
                        let n = n as usize;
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
                let normal = nxyz.is_some().then_some((nrec, nvals));
                verts.push((rec, vals), normal);
            } else if el.name == "face" {
                text::fan(&poly, &mut faces);
            }
        }
    }
    Ok(Records { verts, faces })
}

/// The vertex records read so far: positions and normals with where each value lives.
struct Vertices {
    positions: Vec<Vec3>,
    slots: Vec<[Slot; 3]>,
    normal_slots: Vec<[Slot; 3]>,
    old_normals: Vec<Vec3>,
}

impl Vertices {
    fn with_capacity(n: usize) -> Self {
        Self {
            positions: Vec::with_capacity(n),
            slots: Vec::with_capacity(n),
            normal_slots: Vec::new(),
            old_normals: Vec::new(),
        }
    }

    /// One vertex: x, y, z (where, values), and its normal when the file stores one.
    fn push(&mut self, (rec, v): ([Slot; 3], [f64; 3]), normal: Option<([Slot; 3], [f64; 3])>) {
        let f = |v: [f64; 3]| Vec3::new(v[0] as f32, v[1] as f32, v[2] as f32);
        self.positions.push(f(v));
        self.slots.push(rec);
        if let Some((nrec, n)) = normal {
            self.normal_slots.push(nrec);
            self.old_normals.push(f(n));
        }
    }
}

fn is_index_list(name: &str) -> bool {
    name == "vertex_indices" || name == "vertex_index"
}

fn index(v: f64, nv: u64) -> Result<u32> {
    if !(v >= 0.0 && v < nv as f64) {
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
    pub fn write(&self, loaded: &LoadedMesh, new_mesh: &Mesh) -> Vec<u8> {
        let positions = loaded.scatter(&new_mesh.positions);
        let normals = if self.normal_slots.is_empty() {
            Vec::new()
        } else {
            split_vertex_normals(loaded, new_mesh, &self.old_normals)
        };
        let values = self
            .slots
            .iter()
            .zip(&positions)
            .map(|(s, p)| (s, &self.xyz_types, p))
            .chain(
                self.normal_slots
                    .iter()
                    .zip(&normals)
                    .map(|(s, n)| (s, &self.normal_types, n)),
            );
        if self.binary {
            let mut out = self.bytes.clone();
            for (slots, types, v) in values {
                for k in 0..3 {
                    types[k].write(v[k], &mut out[slots[k].clone()]);
                }
            }
            return out;
        }
        let mut edits = Vec::with_capacity(3 * (self.slots.len() + self.normal_slots.len()));
        for (slots, types, v) in values {
            for k in 0..3 {
                let t = if matches!(types[k], Scalar::F32 | Scalar::F64) {
                    format!("{}", v[k])
                } else {
                    format!("{}", v[k].round())
                };
                edits.push((slots[k].clone(), t));
            }
        }
        text::splice(&self.bytes, edits)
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
