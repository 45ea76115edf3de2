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
}

/// Whether `p`'s name marks it as an output of `tag` (`x-denoised.obj` for `denoised`), so a
/// second run over the same folder does not take its own results for inputs.
pub fn is_tagged_output(p: &Path, tag: &str) -> bool {
    p.file_stem()
        .and_then(|s| s.to_str())
        .is_some_and(|s| s.ends_with(&format!("-{tag}")))
}

/// The meshes `inputs` name: files as given, folders walked recursively (files with a mesh
/// extension), sorted by path within each folder, duplicates dropped. Files inside `skip`
/// (an output folder) and, when `tag` is given, files named like outputs of that tag are left
/// out.
pub fn collect(inputs: &[PathBuf], skip: Option<&Path>, tag: Option<&str>) -> Result<Vec<Item>> {
    let skip = skip.and_then(|s| s.canonicalize().ok());
    let mut items: Vec<Item> = Vec::new();
    for input in inputs {
        if input.is_dir() {
            let mut found = Vec::new();
            walk(input, skip.as_deref(), &mut found)?;
            found.sort();
            for f in found {
                let rel = f.strip_prefix(input).unwrap_or(&f).to_path_buf();
                items.push(Item { input: f, rel });
            }
        } else {
            // A file given by name is taken as it is (a missing one fails when it is read).
            let rel = PathBuf::from(input.file_name().unwrap_or(input.as_os_str()));
            items.push(Item {
                input: input.clone(),
                rel,
            });
        }
    }
    if let Some(tag) = tag {
        items.retain(|i| !is_tagged_output(&i.input, tag));
    }
    let mut seen = std::collections::HashSet::new();
    items.retain(|i| seen.insert(i.input.clone()));
    Ok(items)
}

fn walk(dir: &Path, skip: Option<&Path>, out: &mut Vec<PathBuf>) -> Result<()> {
    if skip.is_some_and(|s| dir.canonicalize().is_ok_and(|d| d == s)) {
        return Ok(());
    }
    for e in std::fs::read_dir(dir).map_err(|e| Error::io(dir, e))? {
        let p = e.map_err(|e| Error::io(dir, e))?.path();
        // Symlinked folders are not followed: a loop cannot make the walk endless.
        let meta = std::fs::symlink_metadata(&p).map_err(|e| Error::io(&p, e))?;
        if meta.is_dir() {
            walk(&p, skip, out)?;
        } else if is_mesh_file(&p) {
            out.push(p);
        }
    }
    Ok(())
}

/// Whether `p` is a regular file with a mesh extension.
pub fn is_mesh_file(p: &Path) -> bool {
    p.is_file() && io::Format::from_path(p).is_ok()
}

/// `<stem>-<tag>.<ext>` beside `input` (a command's default output).
pub fn default_output(input: &Path, tag: &str) -> PathBuf {
    let stem = input.file_stem().and_then(|s| s.to_str()).unwrap_or("mesh");
    let ext = input.extension().and_then(|s| s.to_str()).unwrap_or("obj");
    input.with_file_name(format!("{stem}-{tag}.{ext}"))
}

/// Where the result of `item` goes: `outdir/rel` when an output folder is given (same file
/// name, same sub-folders), else [`default_output`] beside the input.
pub fn output_path(item: &Item, outdir: Option<&Path>, tag: &str) -> PathBuf {
    match outdir {
        Some(d) => d.join(&item.rel),
        None => default_output(&item.input, tag),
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
    /// The items of this shard, in order.
    pub fn select(&self, items: Vec<Item>) -> Vec<Item> {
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
