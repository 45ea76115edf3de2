//! Helpers every command shares: default output names, progress bars, messages, loading
//! with warnings, and the checks that nothing is overwritten unasked.

use crate::io::{self, LoadedMesh};
use crate::net::Model;
use crate::{Error, Result};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::{Path, PathBuf};
use std::time::Duration;

/// What a model argument says to name the built-in model.
const BUILTIN: &str = "builtin";

/// The file a model argument names: `None` for `builtin`, the built-in model.
pub(super) fn model_file(name: &str) -> Option<&Path> {
    (name != BUILTIN).then(|| Path::new(name))
}

/// Whether a model argument names the built-in model (none given, or `builtin`).
pub(super) fn names_builtin(file: Option<&Path>) -> bool {
    file.is_none_or(|f| f == Path::new(BUILTIN))
}

/// The model in `file`, or the built-in model without one or for `builtin`.
pub(super) fn load_model(file: Option<&Path>) -> Result<Model> {
    match file.filter(|_| !names_builtin(file)) {
        Some(f) => Model::load(f),
        None => Ok(Model::builtin()),
    }
}

pub(super) fn spinner(quiet: bool, msg: impl Into<String>) -> ProgressBar {
    if quiet {
        return ProgressBar::hidden();
    }
    let pb = ProgressBar::new_spinner();
    pb.set_style(ProgressStyle::with_template("{spinner} {msg} [{elapsed}]").unwrap());
    pb.set_message(msg.into());
    pb.enable_steady_tick(Duration::from_millis(120));
    pb
}

pub(super) fn say(quiet: bool, msg: &str) {
    if !quiet {
        eprintln!("{msg}");
    }
}

pub(super) fn load(path: &Path, quiet: bool) -> Result<LoadedMesh> {
    let pb = spinner(quiet, format!("reading {}", path.display()));
    let loaded = io::read(path);
    pb.finish_and_clear();
    let loaded = loaded?;
    for w in &loaded.warnings {
        say(quiet, &format!("warning: {w}"));
    }
    Ok(loaded)
}

pub(super) fn check_outputs(loaded: &LoadedMesh, out: &Path, force: bool) -> Result<()> {
    io::Format::from_path(out)?;
    for p in loaded.outputs_for(out) {
        // Covers the input file itself and every file it references.
        loaded.check_not_input(&p)?;
        refuse_existing(&p, force)?;
    }
    Ok(())
}

pub(super) fn list_meshes(dir: &Path) -> Result<Vec<PathBuf>> {
    crate::batch::list_meshes(dir)
}

pub(super) fn stem(p: &Path) -> String {
    p.file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("")
        .to_string()
}

/// The output rule every command shares: `out` may not be a file the command reads (`reads`,
/// compared once folders are resolved, even folders still to be created), even with `force`;
/// an existing `out` is replaced only with `force`.
pub(super) fn check_output(out: &Path, reads: &[&Path], force: bool) -> Result<()> {
    let real = io::real_path(out);
    if let Some(r) = reads.iter().find(|r| io::real_path(r) == real) {
        return Err(Error::Invalid(format!(
            "{} is {}, which this command reads: choose another output",
            out.display(),
            r.display()
        )));
    }
    refuse_existing(out, force)
}

/// Refuses to replace `out` unless `force`.
pub(super) fn refuse_existing(out: &Path, force: bool) -> Result<()> {
    if out.exists() && !force {
        return Err(Error::Invalid(format!(
            "{} already exists (use --force to overwrite)",
            out.display()
        )));
    }
    Ok(())
}

pub(super) fn bar(quiet: bool, n: usize) -> ProgressBar {
    if quiet {
        return ProgressBar::hidden();
    }
    let pb = ProgressBar::new(n as u64);
    pb.set_style(
        ProgressStyle::with_template("{bar:30} {pos}/{len} {msg} [{elapsed}, eta {eta}]").unwrap(),
    );
    pb.enable_steady_tick(Duration::from_millis(200));
    pb
}
