//! Reading and writing mesh files, chosen by extension.
//!
//! A file is read into a [`LoadedMesh`]: the welded [`Mesh`] the algorithms see, the map from
//! each vertex *as the file stores it* to its welded vertex, and whatever the writer needs to
//! put the file back together. Writing to the input's own format rewrites only positions (and
//! normals where the file has them); everything else — materials, UVs, node trees, extra
//! properties, polygon faces — comes out as it went in. Writing to another format writes the
//! plain geometry.

mod gltf;
mod json_splice;

pub use gltf::glb_bytes;
mod obj;
mod off;
mod ply;
mod stl;
mod text;

use crate::{mesh::Mesh, Error, Result};
use glam::Vec3;
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// A mesh file format.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    /// Binary glTF 2.0.
    Glb,
    /// JSON glTF 2.0 with external or embedded buffers.
    Gltf,
    /// Wavefront OBJ.
    Obj,
    /// Stanford PLY, ASCII or binary little-endian.
    Ply,
    /// Object File Format.
    Off,
    /// STL, ASCII or binary.
    Stl,
}

impl Format {
    /// The format named by a path's extension.
    pub fn from_path(path: &Path) -> Result<Self> {
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(|e| e.to_ascii_lowercase())
            .unwrap_or_default();
        Ok(match ext.as_str() {
            "glb" => Format::Glb,
            "gltf" => Format::Gltf,
            "obj" => Format::Obj,
            "ply" => Format::Ply,
            "off" => Format::Off,
            "stl" => Format::Stl,
            _ => {
                return Err(Error::Unsupported(format!(
                "{}: unknown mesh extension '{}' (expected .glb, .gltf, .obj, .ply, .off or .stl)",
                path.display(),
                ext
            )))
            }
        })
    }
}

/// A mesh as read from a file, with what is needed to write it back faithfully.
#[derive(Clone, Debug)]
pub struct LoadedMesh {
    /// The welded mesh (split copies of one position merged), in file order.
    pub mesh: Mesh,
    /// For every vertex as the file stores it, its vertex in [`Self::mesh`].
    pub file_to_mesh: Vec<u32>,
    /// The format it was read as.
    pub format: Format,
    /// Things the user should know (non-triangle primitives kept as they were, ...).
    pub warnings: Vec<String>,
    /// Every file reading it touched or references (the file itself, a glTF's buffers and
    /// images): an output may never replace one of them.
    pub inputs: Vec<PathBuf>,
    source: Source,
}

#[derive(Clone, Debug)]
enum Source {
    Gltf(Box<gltf::GltfSource>),
    Obj(obj::ObjSource),
    Ply(ply::PlySource),
    Off(off::OffSource),
    Stl(stl::StlSource),
}

/// What a reader hands back before welding: file vertices, triangles over them, and the group
/// each file vertex belongs to (vertices weld only within a group).
pub(crate) struct RawMesh {
    pub positions: Vec<Vec3>,
    pub faces: Vec<[u32; 3]>,
    pub groups: Option<Vec<u32>>,
}

/// Reads a mesh file, format chosen by extension.
pub fn read(path: &Path) -> Result<LoadedMesh> {
    let format = Format::from_path(path)?;
    let bytes = read_file(path)?;
    if bytes.is_empty() {
        return Err(Error::Format(format!(
            "{}: the file is empty",
            path.display()
        )));
    }
    let base = path.parent().filter(|d| !d.as_os_str().is_empty());
    let mut loaded = read_bytes(&bytes, format, Some(base.unwrap_or(Path::new("."))))
        .map_err(|e| prefix(path, e))?;
    loaded.inputs.insert(0, path.to_path_buf());
    Ok(loaded)
}

/// Reads a whole regular file, refusing devices, pipes and folders (which could be endless)
/// and files larger than the memory available; reads at most the size known up front.
pub fn read_file(path: &Path) -> Result<Vec<u8>> {
    read_file_within(path, u64::MAX)
}

/// Largest config or CSV a command reads: far above any real one (a config is < 1 KB, a
/// training CSV a few hundred bytes an epoch).
pub const MAX_TEXT_FILE: u64 = 64 << 20;

/// [`read_file`] for a small text file (a model config, a training CSV): at most
/// [`MAX_TEXT_FILE`] bytes, UTF-8.
pub fn read_text_file(path: &Path) -> Result<String> {
    let bytes = read_file_within(path, MAX_TEXT_FILE)?;
    String::from_utf8(bytes)
        .map_err(|_| Error::Format(format!("{}: not UTF-8 text", path.display())))
}

/// [`read_file`], refusing files over `max` bytes.
pub fn read_file_within(path: &Path, max: u64) -> Result<Vec<u8>> {
    use std::io::Read;
    let not_regular = |meta: &std::fs::Metadata| !meta.is_file();
    // Checked before opening too: opening a named pipe would block until a writer comes.
    let meta = std::fs::metadata(path).map_err(|e| Error::io(path, e))?;
    let file = if not_regular(&meta) {
        None
    } else {
        Some(std::fs::File::open(path).map_err(|e| Error::io(path, e))?)
    };
    let meta = match &file {
        Some(f) => f.metadata().map_err(|e| Error::io(path, e))?,
        None => meta,
    };
    let (Some(file), false) = (file, not_regular(&meta)) else {
        return Err(Error::Invalid(format!(
            "{}: not a regular file (a device, pipe or folder cannot be read)",
            path.display()
        )));
    };
    if meta.len() > max {
        return Err(Error::TooLarge(format!(
            "{}: {} bytes, more than the {max} this file may have",
            path.display(),
            meta.len()
        )));
    }
    check_alloc(meta.len(), 1, "bytes of file").map_err(|e| prefix(path, e))?;
    let mut bytes = Vec::with_capacity(meta.len() as usize);
    file.take(meta.len())
        .read_to_end(&mut bytes)
        .map_err(|e| Error::io(path, e))?;
    Ok(bytes)
}

/// Reads mesh bytes of a known format; `base` is the folder external glTF buffers live in.
pub fn read_bytes(bytes: &[u8], format: Format, base: Option<&Path>) -> Result<LoadedMesh> {
    let mut warnings = Vec::new();
    let mut inputs = Vec::new();
    let (raw, source) = match format {
        Format::Glb | Format::Gltf => {
            let (raw, src) = gltf::read(bytes, base, &mut warnings)?;
            inputs.extend(src.referenced_files().map(Path::to_path_buf));
            (raw, Source::Gltf(Box::new(src)))
        }
        Format::Obj => {
            let (raw, src) = obj::read(bytes, &mut warnings)?;
            (raw, Source::Obj(src))
        }
        Format::Ply => {
            let (raw, src) = ply::read(bytes, &mut warnings)?;
            (raw, Source::Ply(src))
        }
        Format::Off => {
            let (raw, src) = off::read(bytes)?;
            (raw, Source::Off(src))
        }
        Format::Stl => {
            let (raw, src) = stl::read(bytes, &mut warnings)?;
            (raw, Source::Stl(src))
        }
    };
    check_raw(&raw)?;
    let (mesh, file_to_mesh) = weld(&raw);
    check_welded(&mesh, "the file holds")?;
    Ok(LoadedMesh {
        mesh,
        file_to_mesh,
        format,
        warnings,
        inputs,
        source,
    })
}

/// A mesh from plain arrays (a Python caller's vertices and faces), checked and welded as a
/// file's would be: the welded mesh and, per given vertex, its welded index (so a result
/// scatters back to the caller's vertex order).
pub fn from_arrays(positions: Vec<Vec3>, faces: Vec<[u32; 3]>) -> Result<(Mesh, Vec<u32>)> {
    let raw = RawMesh {
        positions,
        faces,
        groups: None,
    };
    check_raw(&raw).map_err(|e| match e {
        Error::Invalid(m) => Error::Invalid(m.replace("the file holds", "the mesh has")),
        e => e,
    })?;
    let (mesh, map) = weld(&raw);
    check_welded(&mesh, "the mesh has")?;
    Ok((mesh, map))
}

/// Refuses a welded mesh whose every face is degenerate (a repeated vertex, or no area):
/// nothing in it has a normal to filter, so it gets the error an empty mesh gets.
fn check_welded(mesh: &Mesh, holds: &str) -> Result<()> {
    let has_area = |&[a, b, c]: &[u32; 3]| {
        let [pa, pb, pc] = [a, b, c].map(|i| mesh.positions[i as usize].as_dvec3());
        a != b && b != c && c != a && (pb - pa).cross(pc - pa) != glam::DVec3::ZERO
    };
    if !mesh.faces.iter().any(has_area) {
        return Err(Error::Invalid(format!(
            "{holds} no triangles: all {} faces are degenerate (a repeated vertex or no area)",
            mesh.faces.len()
        )));
    }
    Ok(())
}

fn prefix(path: &Path, e: Error) -> Error {
    match e {
        Error::Format(m) => Error::Format(format!("{}: {m}", path.display())),
        Error::Invalid(m) => Error::Invalid(format!("{}: {m}", path.display())),
        Error::Unsupported(m) => Error::Unsupported(format!("{}: {m}", path.display())),
        Error::TooLarge(m) => Error::TooLarge(format!("{}: {m}", path.display())),
        other => other,
    }
}

fn check_raw(raw: &RawMesh) -> Result<()> {
    if let Some((i, p)) = raw
        .positions
        .iter()
        .enumerate()
        .find(|(_, p)| !p.is_finite())
    {
        return Err(Error::Invalid(format!(
            "vertex {i} (0-based) has a non-finite coordinate ({}, {}, {})",
            p.x, p.y, p.z
        )));
    }
    let n = raw.positions.len();
    if let Some((fi, f)) = raw
        .faces
        .iter()
        .enumerate()
        .find(|(_, f)| f.iter().any(|&v| v as usize >= n))
    {
        return Err(Error::Invalid(format!(
            "face {fi} (0-based) uses vertex {} but there are only {n} vertices",
            f.iter().max().unwrap()
        )));
    }
    if raw.faces.is_empty() {
        return Err(Error::Invalid("the file holds no triangles".into()));
    }
    Ok(())
}

/// Merges file vertices with bit-identical positions (after -0 → +0) within a group.
///
/// Welded vertices are numbered by first occurrence, so a file without split copies keeps
/// its vertex numbering exactly.
fn weld(raw: &RawMesh) -> (Mesh, Vec<u32>) {
    let key = |i: usize, p: Vec3| {
        let g = raw.groups.as_ref().map_or(0, |g| g[i]);
        let b = |x: f32| if x == 0.0 { 0u32 } else { x.to_bits() };
        (g, b(p.x), b(p.y), b(p.z))
    };
    let mut map: HashMap<(u32, u32, u32, u32), u32> = HashMap::with_capacity(raw.positions.len());
    let mut positions = Vec::with_capacity(raw.positions.len());
    let file_to_mesh = raw
        .positions
        .iter()
        .enumerate()
        .map(|(i, &p)| {
            *map.entry(key(i, p)).or_insert_with(|| {
                positions.push(p);
                positions.len() as u32 - 1
            })
        })
        .collect::<Vec<u32>>();
    let faces = raw
        .faces
        .iter()
        .map(|f| f.map(|v| file_to_mesh[v as usize]))
        .collect();
    (Mesh { positions, faces }, file_to_mesh)
}

impl LoadedMesh {
    /// Positions of every file vertex for welded positions `welded` (split copies get the same value).
    pub fn scatter(&self, welded: &[Vec3]) -> Vec<Vec3> {
        self.file_to_mesh
            .iter()
            .map(|&i| welded[i as usize])
            .collect()
    }

    /// Writes `positions` (one per welded vertex) to `path`, atomically.
    ///
    /// The same format as the input gets a faithful rewrite; another format gets the plain
    /// geometry. Returns the paths written (a `.gltf` may bring a `.bin` beside it, and
    /// copies of the files it references when written to another folder). All of them are
    /// written to temporary files first and renamed only when every one is complete, the
    /// main file last; none may be a file the input was read from.
    pub fn write(&self, positions: &[Vec3], path: &Path) -> Result<Vec<PathBuf>> {
        let files = self.encode(positions, path)?;
        write_all_atomic(&files)?;
        Ok(files.into_iter().map(|(p, _)| p).collect())
    }

    /// What [`Self::write`] would write, without writing it: every file and its bytes, the
    /// main file first (a batch records them before it commits them).
    pub fn encode(&self, positions: &[Vec3], path: &Path) -> Result<Vec<(PathBuf, Vec<u8>)>> {
        assert_eq!(positions.len(), self.mesh.num_vertices());
        if let Some((i, _)) = positions.iter().enumerate().find(|(_, p)| !p.is_finite()) {
            return Err(Error::Invalid(format!(
                "refusing to write: vertex {i} became non-finite"
            )));
        }
        for p in self.outputs_for(path) {
            self.check_not_input(&p)?;
        }
        let format = Format::from_path(path)?;
        let new_mesh = Mesh {
            positions: positions.to_vec(),
            faces: self.mesh.faces.clone(),
        };
        let files: Vec<(PathBuf, Vec<u8>)> = match (&self.source, format) {
            (Source::Gltf(src), Format::Glb | Format::Gltf) => {
                src.write(self, &new_mesh, path, format == Format::Glb)?
            }
            (Source::Obj(src), Format::Obj) => vec![(path.into(), src.write(self, &new_mesh))],
            (Source::Ply(src), Format::Ply) => vec![(path.into(), src.write(self, &new_mesh))],
            (Source::Off(src), Format::Off) => {
                vec![(path.into(), src.write(&self.scatter(positions)))]
            }
            (Source::Stl(src), Format::Stl) => {
                vec![(path.into(), src.write(&self.scatter(positions)))]
            }
            (_, f) => vec![(path.into(), write_plain(&new_mesh, f)?)],
        };
        Ok(files)
    }

    /// Every file that writing to `path` would create (for overwrite checks before work starts).
    pub fn outputs_for(&self, path: &Path) -> Vec<PathBuf> {
        let mut v = vec![path.to_path_buf()];
        if let (Source::Gltf(src), Ok(f @ (Format::Gltf | Format::Glb))) =
            (&self.source, Format::from_path(path))
        {
            v.extend(src.side_files(path, f == Format::Glb));
        }
        v
    }

    /// An error when `out` is one of the files the input was read from (or references).
    pub fn check_not_input(&self, out: &Path) -> Result<()> {
        let out_real = real_path(out);
        match self.inputs.iter().find(|i| real_path(i) == out_real) {
            Some(i) => Err(Error::Invalid(format!(
                "{} is {}: choose another output",
                out.display(),
                if Some(i) == self.inputs.first() {
                    "the input file".to_string()
                } else {
                    format!("a file the input reads ({})", i.display())
                }
            ))),
            None => Ok(()),
        }
    }
}

/// A path with every folder that exists resolved (symlinks, `..`) and the rest, which does
/// not exist yet, normalised by its names: what the path will mean once missing folders are
/// created (`./sub/../in.obj` is `./in.obj` even before `sub/` exists).
pub fn real_path(p: &Path) -> PathBuf {
    if let Ok(r) = p.canonicalize() {
        return r;
    }
    let abs = if p.is_absolute() {
        p.to_path_buf()
    } else {
        std::env::current_dir()
            .map(|d| d.join(p))
            .unwrap_or_else(|_| p.to_path_buf())
    };
    // The longest prefix that exists, resolved; the rest appended name by name.
    let comps: Vec<std::path::Component> = abs.components().collect();
    for k in (0..comps.len()).rev() {
        let head: PathBuf = comps[..k].iter().collect();
        if let Ok(mut r) = head.canonicalize() {
            for c in &comps[k..] {
                match c {
                    std::path::Component::ParentDir => {
                        r.pop();
                    }
                    std::path::Component::CurDir => {}
                    c => r.push(c),
                }
            }
            return r;
        }
    }
    abs
}

/// Writes a mesh with no source file to keep (new data, or another format than the input).
pub fn write_plain(mesh: &Mesh, format: Format) -> Result<Vec<u8>> {
    Ok(match format {
        Format::Obj => obj::write_plain(mesh),
        Format::Ply => ply::write_plain(mesh),
        Format::Off => off::write_plain(mesh),
        Format::Stl => stl::write_plain(mesh),
        Format::Glb => gltf::write_plain(mesh, true),
        Format::Gltf => gltf::write_plain(mesh, false),
    })
}

/// Writes `mesh` to `path` as plain geometry in the format the extension names.
pub fn write_mesh(mesh: &Mesh, path: &Path) -> Result<()> {
    let bytes = write_plain(mesh, Format::from_path(path)?)?;
    write_atomic(path, &bytes)
}

/// Writes to a temporary file beside `path`, then renames it: a crash never leaves half a file.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    write_all_atomic(&[(path.to_path_buf(), bytes.to_vec())])
}

/// Marks our temporary files: `.NAME.fcl-PID-SEQ.tmp`, NAME the output's own name byte for
/// byte (any name, UTF-8 or not), SEQ a counter: no two writes share one, in any process.
const TMP_TAG: &[u8] = b".fcl-";

fn tmp_path(path: &Path) -> PathBuf {
    use std::sync::atomic::{AtomicU64, Ordering};
    static SEQ: AtomicU64 = AtomicU64::new(0);
    let seq = SEQ.fetch_add(1, Ordering::Relaxed);
    let mut name = std::ffi::OsString::from(".");
    name.push(path.file_name().unwrap_or(std::ffi::OsStr::new("out")));
    name.push(format!(".fcl-{}-{seq}.tmp", std::process::id()));
    path.with_file_name(name)
}

/// Removes temporary files of ours beside `path` that a killed run left behind (their
/// process is gone), so a crash costs nothing visible after the next run.
fn clean_stale_tmp(path: &Path) {
    let Some(name) = path.file_name() else {
        return;
    };
    let dir = path.parent().filter(|d| !d.as_os_str().is_empty());
    let Ok(entries) = std::fs::read_dir(dir.unwrap_or(Path::new("."))) else {
        return;
    };
    let prefix = [b".", name.as_encoded_bytes(), TMP_TAG].concat();
    for e in entries.flatten() {
        let f = e.file_name();
        let Some(pid) = f
            .as_encoded_bytes()
            .strip_prefix(prefix.as_slice())
            .and_then(|r| r.strip_suffix(b".tmp"))
            .and_then(|r| std::str::from_utf8(r).ok())
            .and_then(|r| r.split('-').next())
            .and_then(|p| p.parse::<u32>().ok())
        else {
            continue;
        };
        if pid != std::process::id() && !process_alive(pid) {
            let _ = std::fs::remove_file(e.path());
        }
    }
}

fn process_alive(pid: u32) -> bool {
    if cfg!(target_os = "linux") {
        Path::new(&format!("/proc/{pid}")).exists()
    } else {
        true // without /proc, never remove another run's file
    }
}

/// Writes several files as one commit: every one to a temporary file, then the renames,
/// the first file (the one that references the others) last. A failed write removes every
/// temporary file and leaves no output changed.
pub fn write_all_atomic(files: &[(PathBuf, Vec<u8>)]) -> Result<()> {
    let mut tmps: Vec<PathBuf> = Vec::new();
    let cleanup = |tmps: &[PathBuf]| {
        for t in tmps {
            let _ = std::fs::remove_file(t);
        }
    };
    // A rename would replace a device, pipe or folder's entry with a regular file (as root,
    // `-o /dev/null` would lose the device): only regular files (or links) are replaced.
    for (path, _) in files {
        if let Ok(meta) = std::fs::symlink_metadata(path) {
            if !meta.is_file() && !meta.file_type().is_symlink() {
                return Err(Error::Invalid(format!(
                    "{}: not a regular file (a device, pipe or folder is never replaced by an output)",
                    path.display()
                )));
            }
        }
    }
    for (path, bytes) in files {
        clean_stale_tmp(path);
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            if let Err(e) = std::fs::create_dir_all(dir) {
                cleanup(&tmps);
                return Err(Error::io(dir, e));
            }
        }
        let tmp = tmp_path(path);
        tmps.push(tmp.clone());
        if let Err(e) = std::fs::write(&tmp, bytes) {
            cleanup(&tmps);
            return Err(Error::io(path, e));
        }
    }
    for (i, (path, _)) in files.iter().enumerate().rev() {
        if let Err(e) = std::fs::rename(&tmps[i], path) {
            cleanup(&tmps[..=i]);
            return Err(Error::io(path, e));
        }
    }
    Ok(())
}

/// Refuses an allocation of `count` items of `size` bytes that could not fit in memory.
pub(crate) fn check_alloc(count: u64, size: u64, what: &str) -> Result<()> {
    let bytes = count.saturating_mul(size);
    let avail = available_memory();
    if count > u32::MAX as u64 || bytes > avail {
        return Err(Error::TooLarge(format!(
            "{count} {what} would need {:.1} GiB, more than the {:.1} GiB of memory available",
            bytes as f64 / (1u64 << 30) as f64,
            avail as f64 / (1u64 << 30) as f64
        )));
    }
    Ok(())
}

fn available_memory() -> u64 {
    std::fs::read_to_string("/proc/meminfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("MemAvailable:"))
                .and_then(|l| l.split_whitespace().nth(1)?.parse::<u64>().ok())
        })
        .map(|kb| kb * 1024)
        .unwrap_or(u64::MAX / 4)
}

/// Area-weighted normal of every file vertex, for files that store normals.
///
/// A split copy only takes the faces whose old normal lies within 60° of its old vertex
/// normal, so hard edges (flat-shaded copies) stay hard and smooth seams stay smooth.
pub(crate) fn split_vertex_normals(
    loaded: &LoadedMesh,
    new_mesh: &Mesh,
    old_normals: &[Vec3],
) -> Vec<Vec3> {
    let old_fn = loaded.mesh.face_normals();
    let new_area: Vec<Vec3> = new_mesh
        .faces
        .iter()
        .map(|&[a, b, c]| {
            let p = |i: u32| new_mesh.positions[i as usize];
            (p(b) - p(a)).cross(p(c) - p(a))
        })
        .collect();
    let vf = crate::topology::Topology::new(&loaded.mesh).vertex_faces;
    let smooth = new_mesh.vertex_normals();
    loaded
        .file_to_mesh
        .iter()
        .zip(old_normals)
        .map(|(&w, &old)| {
            let mut acc = Vec3::ZERO;
            for &f in vf.row(w as usize) {
                if old_fn[f as usize].dot(old) > 0.5 {
                    acc += new_area[f as usize];
                }
            }
            let n = acc.normalize_or_zero();
            if n == Vec3::ZERO {
                smooth[w as usize]
            } else {
                n
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn weld_by_group_and_order() {
        let raw = RawMesh {
            positions: vec![
                Vec3::ZERO,
                Vec3::X,
                Vec3::new(-0.0, 0.0, 0.0),
                Vec3::Y,
                Vec3::X,
            ],
            faces: vec![[0, 1, 3], [2, 4, 3]],
            groups: Some(vec![0, 0, 0, 0, 1]),
        };
        let (m, map) = weld(&raw);
        assert_eq!(map, vec![0, 1, 0, 2, 3]);
        assert_eq!(m.faces, vec![[0, 1, 2], [0, 3, 2]]);
    }

    #[test]
    fn unknown_extension() {
        assert!(Format::from_path(Path::new("a.xyz")).is_err());
        assert_eq!(Format::from_path(Path::new("A.GLB")).unwrap(), Format::Glb);
    }
}
