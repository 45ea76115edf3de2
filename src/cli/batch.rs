//! `fcl-gpu denoise` on several files or folders: one progress bar over the meshes, outputs
//! that exist skipped unless `--force`, a failure reported in one line while the rest go on,
//! meshes in parallel when the work runs on the CPU, and a summary table at the end.

use super::common::*;
use super::denoise::{denoise, GpuSlot, Job};
use crate::batch::{self, Item, Shard};
use crate::{Error, Result};
use rayon::prelude::*;
use std::path::Path;
use std::sync::Mutex;
use std::time::Instant;

/// What became of one mesh.
enum Outcome {
    /// Denoised: faces and seconds.
    Done(usize, f64),
    /// Its output exists and `--force` was not given.
    Skipped,
    /// The one-line reason.
    Failed(String),
}

/// Runs a batch: `inputs` (files and folders) into `outdir` (relative paths kept) or beside
/// each input, the `shard` part only.
pub fn run(
    inputs: &[std::path::PathBuf],
    outdir: Option<&Path>,
    shard: Option<Shard>,
    job: &Job,
    force: bool,
    quiet: bool,
) -> Result<()> {
    if let Some(d) = outdir {
        if d.exists() && !d.is_dir() {
            return Err(Error::Invalid(format!(
                "{}: with several inputs or a folder, -o names an output folder",
                d.display()
            )));
        }
    }
    // Without an output folder results sit beside their inputs: never take them for inputs.
    let tag = outdir.is_none().then_some("denoised");
    let mut items = batch::collect(inputs, outdir, tag)?;
    if let Some(s) = shard {
        items = s.select(items);
    }
    if items.is_empty() {
        return Err(Error::Invalid("no meshes to denoise".into()));
    }
    let pb = bar(quiet, items.len());
    pb.set_message("meshes");
    let faces_done = std::sync::atomic::AtomicUsize::new(0);
    let gpu = job.gpu(quiet)?;
    let one = |item: &Item, gpu: &mut GpuSlot| {
        let out = batch::output_path(item, outdir, "denoised");
        let r = if out.exists() && !force {
            Outcome::Skipped
        } else {
            let t = Instant::now();
            let made = out
                .parent()
                .filter(|p| !p.as_os_str().is_empty())
                .map_or(Ok(()), |p| {
                    std::fs::create_dir_all(p).map_err(|e| Error::io(p, e))
                });
            match made.and_then(|_| denoise(&item.input, &out, job, gpu, force, true)) {
                Ok((faces, _)) => {
                    let all = faces_done.fetch_add(faces, std::sync::atomic::Ordering::Relaxed);
                    pb.set_message(format!("meshes, {} faces denoised", all + faces));
                    Outcome::Done(faces, t.elapsed().as_secs_f64())
                }
                Err(e) => {
                    // Most errors already name their file.
                    let (msg, name) = (e.to_string(), item.input.display().to_string());
                    let msg = if msg.contains(&name) {
                        msg
                    } else {
                        format!("{name}: {msg}")
                    };
                    pb.suspend(|| eprintln!("error: {msg}"));
                    Outcome::Failed(msg)
                }
            }
        };
        pb.inc(1);
        r
    };
    let outcomes: Vec<Outcome> = match gpu {
        // One device: meshes in turn.
        Some(g) => {
            let mut slot = GpuSlot::ready(Some(g));
            items.iter().map(|i| one(i, &mut slot)).collect()
        }
        None => {
            let slots: Vec<Mutex<Option<Outcome>>> =
                items.iter().map(|_| Mutex::new(None)).collect();
            items.par_iter().zip(&slots).for_each(|(i, s)| {
                *s.lock().unwrap() = Some(one(i, &mut GpuSlot::ready(None)));
            });
            slots
                .into_iter()
                .map(|s| s.into_inner().unwrap().expect("every mesh ran"))
                .collect()
        }
    };
    pb.finish_and_clear();
    summary(&items, &outcomes, quiet)
}

/// Prints the table and fails when any mesh failed.
fn summary(items: &[Item], outcomes: &[Outcome], quiet: bool) -> Result<()> {
    let (mut done, mut skipped, mut failed) = (0, 0, 0);
    let mut table = String::from("| mesh | faces | seconds | result |\n|---|---|---|---|\n");
    for (i, o) in items.iter().zip(outcomes) {
        let row = match o {
            Outcome::Done(f, s) => {
                done += 1;
                format!("| {} | {f} | {s:.2} | denoised |", i.rel.display())
            }
            Outcome::Skipped => {
                skipped += 1;
                format!(
                    "| {} | | | skipped (output exists; --force) |",
                    i.rel.display()
                )
            }
            Outcome::Failed(e) => {
                failed += 1;
                format!("| {} | | | failed: {e} |", i.rel.display())
            }
        };
        table.push_str(&row);
        table.push('\n');
    }
    say(quiet, &table);
    say(
        quiet,
        &format!("{done} denoised, {skipped} skipped, {failed} failed"),
    );
    if failed > 0 {
        return Err(Error::Invalid(format!(
            "{failed} of {} meshes failed",
            items.len()
        )));
    }
    Ok(())
}
