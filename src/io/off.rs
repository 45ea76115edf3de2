//! Object File Format (OFF, COFF, NOFF, CNOFF).
//!
//! Usually one record a line (extra colour or normal columns ignored); a file whose records
//! do not each sit on their own line (all tokens on one line, say) is read as a token stream.
//! Writing splices the new coordinates into their spans; faces, colours and comments stay.

use super::{check_alloc, text, RawMesh};
use crate::{mesh::Mesh, Error, Result};
use glam::Vec3;
use std::ops::Range;

#[derive(Clone, Debug)]
pub struct OffSource {
    bytes: Vec<u8>,
    spans: Vec<[Range<usize>; 3]>,
}

/// Tokens of one non-empty (comment-stripped) line.
type Record<'a> = (usize, Vec<text::Token<'a>>);

pub fn read(bytes: &[u8]) -> Result<(RawMesh, OffSource)> {
    let records: Vec<Record> = text::lines(bytes, text::bom_len(bytes))
        .map(|l| (l.no, l.tokens(true).collect::<Vec<_>>()))
        .filter(|(_, t)| !t.is_empty())
        .collect();
    let (_, head) = records
        .first()
        .ok_or_else(|| Error::Format("no OFF header".into()))?;
    let variant = text::str_of(head[0].text);
    if !variant.ends_with("OFF") {
        return Err(Error::Format("missing the 'OFF' header line".into()));
    }
    let per_vertex = match variant {
        "OFF" => Some(3),
        "NOFF" => Some(6),
        "COFF" | "CNOFF" => None, // colours take 3 or 4 tokens: one record a line only
        _ => return Err(Error::Unsupported(format!("OFF variant '{variant}'"))),
    };
    // Counts follow on the header line or on the next record.
    let (counts, data) = if head.len() > 1 {
        (&head[1..], 1)
    } else {
        let (_, c) = records
            .get(1)
            .ok_or_else(|| Error::Format("missing vertex/face counts".into()))?;
        (&c[..], 2)
    };
    let nv = text::count(counts.first().map(|t| t.text), "vertex count")?;
    let nf = text::count(counts.get(1).map(|t| t.text), "face count")?;
    check_alloc(nv, 12, "vertices")?;
    check_alloc(nf, 12, "faces")?;
    // Each record needs at least 6 bytes ("0 0 0\n"): more than the file can hold is truncation.
    if nv.saturating_add(nf).saturating_mul(6) > bytes.len() as u64 {
        return Err(Error::Format(format!(
            "truncated: the header promises {nv} vertices and {nf} faces but the file is only {} bytes",
            bytes.len()
        )));
    }
    let line_mode = counts.len() <= 3 && (records.len() - data) as u64 >= nv + nf;
    let mut stream: Box<dyn Iterator<Item = Record>> = if line_mode {
        Box::new(records[data..].iter().cloned())
    } else {
        let Some(pv) = per_vertex else {
            return Err(Error::Unsupported(format!(
                "{variant} with several records on one line (write one vertex or face a line)"
            )));
        };
        // Token stream: the counts are nv nf ne, then pv tokens a vertex, 1 + n a face.
        let skip = if head.len() > 1 { 4 } else { 1 };
        let mut toks = records
            .iter()
            .flat_map(|(no, t)| t.iter().map(move |t| (*no, t.clone())))
            .skip(skip)
            .peekable();
        if head.len() <= 1 {
            // Counts were a record of their own: drop its tokens too.
            let n = records[1].1.len();
            for _ in 0..n {
                toks.next();
            }
        }
        let mut left = nv;
        Box::new(std::iter::from_fn(move || {
            let (no, _) = *toks.peek()?;
            let take = if left > 0 {
                left -= 1;
                pv
            } else {
                let n = text::count(Some(toks.peek()?.1.text), "face size").ok()?;
                1 + usize::try_from(n).ok()?.min(bytes.len())
            };
            Some((no, toks.by_ref().take(take).map(|(_, t)| t).collect()))
        }))
    };
    let (positions, spans) = read_vertices(&mut stream, nv)?;
    let faces = read_faces(&mut stream, nf, nv)?;
    Ok((
        RawMesh {
            positions,
            faces,
            groups: None,
        },
        OffSource {
            bytes: bytes.to_vec(),
            spans,
        },
    ))
}

/// `nv` vertex records: positions and the byte spans of their coordinates.
#[allow(clippy::type_complexity)]
fn read_vertices<'a>(
    stream: &mut dyn Iterator<Item = Record<'a>>,
    nv: u64,
) -> Result<(Vec<Vec3>, Vec<[Range<usize>; 3]>)> {
    let mut positions = Vec::with_capacity(nv as usize);
    let mut spans = Vec::with_capacity(nv as usize);
    for k in 0..nv {
        let (li, t) = stream.next().ok_or_else(|| {
            Error::Format(format!("truncated: only {k} of {nv} vertices present"))
        })?;
        let mut v = [0f32; 3];
        for (c, x) in v.iter_mut().enumerate() {
            *x = text::float(t.get(c).map(|t| t.text), li)?;
        }
        positions.push(Vec3::from_array(v));
        spans.push([0, 1, 2].map(|c| t[c].span.clone()));
    }
    Ok((positions, spans))
}

/// `nf` face records, fanned into triangles, indices checked against `nv`.
fn read_faces<'a>(
    stream: &mut dyn Iterator<Item = Record<'a>>,
    nf: u64,
    nv: u64,
) -> Result<Vec<[u32; 3]>> {
    let mut faces = Vec::new();
    let mut poly = Vec::new();
    for k in 0..nf {
        let (li, t) = stream
            .next()
            .ok_or_else(|| Error::Format(format!("truncated: only {k} of {nf} faces present")))?;
        let n = text::count(t.first().map(|t| t.text), "face size")?;
        if n >= t.len() as u64 {
            return Err(Error::Format(format!(
                "line {li}: face lists fewer than {n} indices"
            )));
        }
        poly.clear();
        for tok in &t[1..=n as usize] {
            let i = text::count(Some(tok.text), "vertex index")?;
            if i >= nv {
                return Err(Error::Invalid(format!(
                    "line {li}: vertex index {i} is out of range ({nv} vertices)"
                )));
            }
            poly.push(i as u32);
        }
        text::fan(&poly, &mut faces);
    }
    Ok(faces)
}

impl OffSource {
    pub fn write(&self, file_positions: &[Vec3]) -> Vec<u8> {
        let edits = self
            .spans
            .iter()
            .zip(file_positions)
            .flat_map(|(s, p)| {
                s.iter()
                    .zip(p.to_array())
                    .map(|(s, x)| (s.clone(), format!("{x}")))
            })
            .collect();
        text::splice(&self.bytes, edits)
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
