//! Folders of meshes: which files a batch covers (directories walked recursively, in a fixed
//! order), where each result goes, and a deterministic split into shards so that an existing
//! job engine (Slurm arrays, Kubernetes indexed jobs, GNU parallel) can fan a batch out.

use crate::{io, Error, Result};
use std::path::{Path, PathBuf};

/// One mesh of a batch.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Item {
    /// The file.
    pub input: PathBuf,
    /// Its path relative to the folder it was found in (its file name when given directly):
    /// what an output folder keeps.
    pub rel: PathBuf,
    /// Why the walk could not read this entry (a folder or file it could not list or
    /// stat): the batch reports it as failed and goes on with the rest.
    pub unreadable: Option<String>,
}

/// Whether `p`'s name marks it as an output of `tag` (`x-denoised.obj` for `denoised`), so a
/// second run over the same folder does not take its own results for inputs.
pub fn is_tagged_output(p: &Path, tag: &str) -> bool {
    p.file_stem()
        .is_some_and(|s| s.as_encoded_bytes().ends_with(format!("-{tag}").as_bytes()))
}

/// The meshes `inputs` name: files as given, folders walked recursively (files with a mesh
/// extension), sorted by path within each folder, each file once however often it is named
/// (`in` and `in/../in` are one folder). Files inside `skip` (an output folder) and, when
/// `tag` is given, files named like outputs of that tag are left out. An entry the walk
/// cannot read becomes an item with [`Item::unreadable`] set instead of failing the walk.
pub fn collect(inputs: &[PathBuf], skip: Option<&Path>, tag: Option<&str>) -> Vec<Item> {
    let skip = skip.and_then(|s| s.canonicalize().ok());
    let mut items: Vec<Item> = Vec::new();
    for input in inputs {
        if input.is_dir() {
            let mut found = Vec::new();
            walk(input, skip.as_deref(), &mut found);
            found.sort_by(|a, b| a.0.cmp(&b.0));
            for (f, unreadable) in found {
                let rel = f.strip_prefix(input).unwrap_or(&f).to_path_buf();
                items.push(Item {
                    input: f,
                    rel,
                    unreadable,
                });
            }
        } else {
            // A file given by name is taken as it is; one that cannot be looked at (missing,
            // or behind a folder the user may not enter) is its row's error.
            let rel = PathBuf::from(input.file_name().unwrap_or(input.as_os_str()));
            items.push(Item {
                input: input.clone(),
                rel,
                unreadable: Error::check_input(input).err().map(|e| e.to_string()),
            });
        }
    }
    if let Some(tag) = tag {
        items.retain(|i| !is_tagged_output(&i.input, tag));
    }
    let mut seen = std::collections::HashSet::new();
    items.retain(|i| seen.insert(i.input.canonicalize().unwrap_or_else(|_| i.input.clone())));
    items
}

fn walk(dir: &Path, skip: Option<&Path>, out: &mut Vec<(PathBuf, Option<String>)>) {
    if skip.is_some_and(|s| dir.canonicalize().is_ok_and(|d| d == s)) {
        return;
    }
    let entries = match std::fs::read_dir(dir) {
        Ok(e) => e,
        Err(e) => {
            out.push((
                dir.to_path_buf(),
                Some(format!("cannot read this folder: {e}")),
            ));
            return;
        }
    };
    for e in entries {
        let p = match e {
            Ok(e) => e.path(),
            Err(e) => {
                out.push((
                    dir.to_path_buf(),
                    Some(format!("cannot list this folder: {e}")),
                ));
                return;
            }
        };
        // Symlinked folders are not followed: a loop cannot make the walk endless.
        match std::fs::symlink_metadata(&p) {
            Ok(meta) if meta.is_dir() => walk(&p, skip, out),
            Ok(_) if is_mesh_file(&p) => out.push((p, None)),
            Ok(_) => {}
            Err(e) => out.push((p, Some(format!("cannot read: {e}")))),
        }
    }
}

/// Whether `p` is a regular file with a mesh extension.
pub fn is_mesh_file(p: &Path) -> bool {
    p.is_file() && io::Format::from_path(p).is_ok()
}

/// The mesh files directly in `dir` ([`is_mesh_file`]), sorted: what `train --data` and
/// `eval --clean` read from a folder.
pub fn list_meshes(dir: &Path) -> Result<Vec<PathBuf>> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|e| Error::io(dir, e))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| is_mesh_file(p))
        .collect();
    v.sort();
    Ok(v)
}

/// `<stem>-<tag>.<ext>` beside `input` (a command's default output), byte for byte whatever
/// the name's encoding.
pub fn default_output(input: &Path, tag: &str) -> PathBuf {
    let mut name = input
        .file_stem()
        .unwrap_or(std::ffi::OsStr::new("mesh"))
        .to_os_string();
    name.push(format!("-{tag}."));
    name.push(input.extension().unwrap_or(std::ffi::OsStr::new("obj")));
    input.with_file_name(name)
}

/// Where the result of `item` goes: `outdir/rel` when an output folder is given (same file
/// name, same sub-folders), else [`default_output`] beside the input.
pub fn output_path(item: &Item, outdir: Option<&Path>, tag: &str) -> PathBuf {
    match outdir {
        Some(d) => d.join(&item.rel),
        None => default_output(&item.input, tag),
    }
}

/// Every item's output, decided before any work: an error naming both inputs when two
/// would write one file (compared after resolving folders, so `out/x/../a.obj` is
/// `out/a.obj`). Unreadable items get no output.
pub fn plan_outputs(items: &[Item], outdir: Option<&Path>, tag: &str) -> Result<Vec<PathBuf>> {
    let mut by_real: std::collections::HashMap<PathBuf, usize> = Default::default();
    let mut outs = Vec::with_capacity(items.len());
    for (k, item) in items.iter().enumerate() {
        let out = output_path(item, outdir, tag);
        if item.unreadable.is_none() {
            if let Some(&j) = by_real.get(&io::real_path(&out)) {
                return Err(Error::Usage(format!(
                    "{} and {} would both be written to {}: give them different output folders or rename one",
                    items[j].input.display(),
                    item.input.display(),
                    out.display()
                )));
            }
            by_real.insert(io::real_path(&out), k);
        }
        outs.push(out);
    }
    Ok(outs)
}

/// The record a batch writes beside each output (`.NAME.fcl-done`, before the output
/// itself): which input, in which state, with which settings it was made from, and the
/// length and hash of every file written. A later run skips an output only when its record
/// still holds, so a killed, clashing or foreign file is never trusted.
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Record {
    /// The tool and its version.
    pub tool: String,
    /// The input's resolved path (hex of its bytes: any name, UTF-8 or not).
    pub input: String,
    /// The input's length in bytes when it was read.
    pub input_len: u64,
    /// The input's modification time then (ns since the epoch).
    pub input_mtime_ns: u128,
    /// What was run (method and every option that changes the result).
    pub settings: String,
    /// Every file written: (path relative to the output's folder as hex, length, FNV-1a 64
    /// hash as hex).
    pub files: Vec<(String, u64, String)>,
}

/// What a batch may do with an output that may exist.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Status {
    /// No output yet (or our record says a part is missing): make it.
    Missing,
    /// Made by this tool from this input in its current state with these settings, every
    /// file intact: skip it.
    Done,
    /// Ours, but the input changed since or a file is not what was written (a killed or
    /// clashing run): make it again.
    Stale(String),
    /// A file this tool's batch did not write, or wrote from another input or with other
    /// settings: leave it unless `--force`. The reason, in words.
    Foreign(String),
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// FNV-1a, 64 bits: a cheap fingerprint of written bytes (not a defence against forgery,
/// only against a file that is not what was written).
pub fn fnv1a(bytes: impl IntoIterator<Item = u8>) -> u64 {
    bytes.into_iter().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

fn fnv1a_hex(bytes: &[u8]) -> String {
    format!("{:016x}", fnv1a(bytes.iter().copied()))
}

/// `.NAME.fcl-done` beside `out`.
pub fn record_path(out: &Path) -> PathBuf {
    let mut name = std::ffi::OsString::from(".");
    name.push(out.file_name().unwrap_or(std::ffi::OsStr::new("out")));
    name.push(".fcl-done");
    out.with_file_name(name)
}

fn input_state(input: &Path) -> Result<(String, u64, u128)> {
    let meta = std::fs::metadata(input).map_err(|e| Error::io(input, e))?;
    let mtime = meta
        .modified()
        .ok()
        .and_then(|t| t.duration_since(std::time::UNIX_EPOCH).ok())
        .map_or(0, |d| d.as_nanos());
    let real = input.canonicalize().unwrap_or_else(|_| input.to_path_buf());
    Ok((hex(real.as_os_str().as_encoded_bytes()), meta.len(), mtime))
}

impl Record {
    /// The record of `files` (the main output first; every path relative to its folder
    /// is kept) made from `input` with `settings`.
    pub fn new(input: &Path, settings: &str, files: &[(PathBuf, Vec<u8>)]) -> Result<Self> {
        let (input, input_len, input_mtime_ns) = input_state(input)?;
        let dir = files
            .first()
            .and_then(|(p, _)| p.parent())
            .unwrap_or(Path::new(""));
        Ok(Self {
            tool: format!("fcl-gpu {}", env!("CARGO_PKG_VERSION")),
            input,
            input_len,
            input_mtime_ns,
            settings: settings.to_string(),
            files: files
                .iter()
                .map(|(p, b)| {
                    let rel = p.strip_prefix(dir).unwrap_or(p);
                    (
                        hex(rel.as_os_str().as_encoded_bytes()),
                        b.len() as u64,
                        fnv1a_hex(b),
                    )
                })
                .collect(),
        })
    }

    /// Writes the record for the output `out` (atomically).
    pub fn write(&self, out: &Path) -> Result<()> {
        let text = serde_json::to_string_pretty(self).expect("a record serialises");
        io::write_atomic(&record_path(out), text.as_bytes())
    }

    /// Whether the files this record names beside `out` are still what was written.
    fn intact(&self, out: &Path) -> Option<String> {
        let dir = out.parent().unwrap_or(Path::new(""));
        for (name, len, hash) in &self.files {
            let path = dir.join(unhex(name));
            match io::read_file(&path) {
                Ok(b) if b.len() as u64 == *len && &fnv1a_hex(&b) == hash => {}
                Ok(_) => return Some(format!("{} is not what was written", path.display())),
                Err(_) => return Some(format!("{} is missing", path.display())),
            }
        }
        None
    }
}

/// A path from the hex of its bytes ([`Record`]).
fn unhex(h: &str) -> PathBuf {
    let bytes: Vec<u8> = (0..h.len() / 2)
        .filter_map(|i| u8::from_str_radix(h.get(2 * i..2 * i + 2)?, 16).ok())
        .collect();
    #[cfg(unix)]
    {
        use std::os::unix::ffi::OsStringExt;
        PathBuf::from(std::ffi::OsString::from_vec(bytes))
    }
    #[cfg(not(unix))]
    {
        PathBuf::from(String::from_utf8_lossy(&bytes).into_owned())
    }
}

/// What state the output `out` of `input` is in, for a batch run with `settings`.
pub fn status(out: &Path, input: &Path, settings: &str) -> Status {
    // The output first, then its record: a record is committed before its output, so an
    // output seen here has its record in place by the time it is read (another worker may
    // be committing the same output at this moment).
    let exists = out.exists();
    let record = io::read_text_file(&record_path(out))
        .ok()
        .and_then(|t| serde_json::from_str::<Record>(&t).ok());
    let Some(record) = record else {
        return if exists {
            Status::Foreign(format!(
                "{} exists and was not written by a batch of this tool",
                out.display()
            ))
        } else {
            Status::Missing
        };
    };
    let Ok((real, len, mtime)) = input_state(input) else {
        return Status::Stale("the input cannot be read".into());
    };
    if record.input != real {
        return Status::Foreign(format!(
            "{} holds the result of another input",
            out.display()
        ));
    }
    if record.settings != settings {
        return Status::Foreign(format!(
            "{} was made with other settings ({})",
            out.display(),
            record.settings
        ));
    }
    if !exists {
        return Status::Missing;
    }
    if record.input_len != len || record.input_mtime_ns != mtime {
        return Status::Stale("the input changed since".into());
    }
    match record.intact(out) {
        Some(why) => Status::Stale(why),
        None => Status::Done,
    }
}

/// Shard `index` of `count` (`--shard i/n`, 0 ≤ i < n): item k of the sorted list belongs to
/// shard k mod n, so the shards partition every list exactly and stay balanced.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    /// Which shard, from 0.
    pub index: usize,
    /// How many shards.
    pub count: usize,
}

impl std::str::FromStr for Shard {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let bad = || format!("shard '{s}': write i/n with 0 ≤ i < n (e.g. 0/4)");
        let (i, n) = s.split_once('/').ok_or_else(bad)?;
        let (index, count) = (
            i.trim().parse::<usize>().map_err(|_| bad())?,
            n.trim().parse::<usize>().map_err(|_| bad())?,
        );
        if count == 0 || index >= count {
            return Err(bad());
        }
        Ok(Self { index, count })
    }
}

impl Shard {
    /// The items of this shard, in order (every `count`th from `index`: the same part of any
    /// list in the same order, such as items zipped with their planned outputs).
    pub fn select<T>(&self, items: Vec<T>) -> Vec<T> {
        items
            .into_iter()
            .enumerate()
            .filter(|(k, _)| k % self.count == self.index)
            .map(|(_, i)| i)
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn items(n: usize) -> Vec<Item> {
        (0..n)
            .map(|k| Item {
                input: PathBuf::from(format!("m{k}.obj")),
                rel: PathBuf::from(format!("m{k}.obj")),
                unreadable: None,
            })
            .collect()
    }

    #[test]
    fn shards_partition_exactly() {
        for n in [1, 2, 3, 7] {
            let all = items(20);
            let mut union: Vec<Item> = Vec::new();
            for i in 0..n {
                let part = Shard { index: i, count: n }.select(all.clone());
                assert!(part.len() >= 20 / n && part.len() <= 20usize.div_ceil(n));
                union.extend(part);
            }
            union.sort_by(|a, b| a.input.cmp(&b.input));
            let mut want = all.clone();
            want.sort_by(|a, b| a.input.cmp(&b.input));
            assert_eq!(union, want, "{n} shards");
        }
        assert!("2/2".parse::<Shard>().is_err());
        assert!("1/0".parse::<Shard>().is_err());
        assert_eq!("1/3".parse::<Shard>(), Ok(Shard { index: 1, count: 3 }));
    }

    #[test]
    fn outputs_keep_relative_paths_or_sit_beside_the_input() {
        let it = Item {
            input: PathBuf::from("scans/a/b.ply"),
            rel: PathBuf::from("a/b.ply"),
            unreadable: None,
        };
        assert_eq!(
            output_path(&it, Some(Path::new("out")), "denoised"),
            PathBuf::from("out/a/b.ply")
        );
        assert_eq!(
            output_path(&it, None, "denoised"),
            PathBuf::from("scans/a/b-denoised.ply")
        );
        assert!(is_tagged_output(Path::new("x/b-denoised.ply"), "denoised"));
        assert!(!is_tagged_output(Path::new("x/b.ply"), "denoised"));
    }
}
