//! `fcl-gpu denoise` on several files or folders: one progress bar over the meshes, outputs
//! that exist skipped unless `--force`, a failure reported in one line while the rest go on,
//! meshes in parallel when the work runs on the CPU, and a summary table at the end.

use super::common::*;
use super::denoise::{make, GpuSlot, Job};
use super::one_line;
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
    /// Its output is complete and current (made by this tool from this input with these
    /// settings), and `--force` was not given.
    Skipped,
    /// The one-line reason.
    Failed(String),
}

/// Runs a batch: `inputs` (files and folders) into `outdir` (relative paths kept) or beside
/// each input, the `shard` part only (docs/batch.md: the batch contract).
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
            return Err(Error::Usage(format!(
                "{}: with several inputs or a folder, -o names an output folder",
                d.display()
            )));
        }
    }
    // Without an output folder results sit beside their inputs: never take them for inputs.
    let tag = outdir.is_none().then_some("denoised");
    let all = batch::collect(inputs, outdir, tag);
    let total = all.len();
    // Every output decided, and collisions refused, before any work: over the whole list,
    // so that two shards can never write one file either.
    let all_outs = batch::plan_outputs(&all, outdir, "denoised")?;
    let (items, outs): (Vec<Item>, Vec<std::path::PathBuf>) = match shard {
        Some(s) => s
            .select(all.into_iter().zip(all_outs).collect())
            .into_iter()
            .unzip(),
        None => (all, all_outs),
    };
    if items.is_empty() {
        let what = match shard {
            Some(s) => format!(
                "shard {}/{} holds none of the {total} meshes found",
                s.index, s.count
            ),
            None => "no meshes found".into(),
        };
        if shard.is_some() {
            say(quiet, &format!("nothing to do: {what}"));
            return Ok(());
        }
        return Err(Error::Invalid(format!("no meshes to denoise ({what})")));
    }
    let settings = job.settings();
    let pb = bar(quiet, items.len());
    pb.set_message("meshes");
    let faces_done = std::sync::atomic::AtomicUsize::new(0);
    let gpu = job.gpu(quiet)?;
    let fail = |msg: String| {
        let msg = one_line(&msg);
        pb.suspend(|| eprintln!("error: {msg}"));
        Outcome::Failed(msg)
    };
    let one = |k: usize, gpu: &mut GpuSlot| {
        let (item, out) = (&items[k], &outs[k]);
        let r = match (&item.unreadable, mesh_status(item, out, &settings, force)) {
            (Some(why), _) => fail(format!("{}: {why}", item.input.display())),
            (None, batch::Status::Done) => Outcome::Skipped,
            (None, batch::Status::Foreign(why)) => {
                fail(format!("{why} (use --force to replace it)"))
            }
            (None, first) => {
                let t = Instant::now();
                match make_one(item, out, job, gpu, &settings, &first, force) {
                    Ok(Some(faces)) => {
                        let all = faces_done.fetch_add(faces, std::sync::atomic::Ordering::Relaxed);
                        pb.set_message(format!("meshes, {} faces denoised", all + faces));
                        Outcome::Done(faces, t.elapsed().as_secs_f64())
                    }
                    // Another worker finished it meanwhile.
                    Ok(None) => Outcome::Skipped,
                    Err(e) => {
                        // Most errors already name their file.
                        let (msg, name) = (e.to_string(), item.input.display().to_string());
                        fail(if msg.contains(&name) {
                            msg
                        } else {
                            format!("{name}: {msg}")
                        })
                    }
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
            (0..items.len()).map(|k| one(k, &mut slot)).collect()
        }
        None => {
            let slots: Vec<Mutex<Option<Outcome>>> =
                items.iter().map(|_| Mutex::new(None)).collect();
            slots.par_iter().enumerate().for_each(|(k, s)| {
                *s.lock().unwrap() = Some(one(k, &mut GpuSlot::ready(None)));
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

/// What a batch may do with `item`'s output: with `--force` always make it again.
fn mesh_status(item: &Item, out: &Path, settings: &str, force: bool) -> batch::Status {
    if force || item.unreadable.is_some() {
        batch::Status::Missing
    } else {
        batch::status(out, &item.input, settings)
    }
}

/// Denoises `item` and commits its output: its record first, then the files, so an output
/// that exists always has a record that tells whether it is complete. `first` is the
/// output's status before the work; `None` when, without `--force`, another worker
/// committed a complete output meanwhile.
fn make_one(
    item: &Item,
    out: &Path,
    job: &Job,
    gpu: &mut GpuSlot,
    settings: &str,
    first: &batch::Status,
    force: bool,
) -> Result<Option<usize>> {
    let made = make(&item.input, out, job, gpu, true, &|loaded| {
        for p in loaded.outputs_for(out) {
            loaded.check_not_input(&p)?;
            // A side file (a glTF's buffer, a copied image) this tool did not write.
            if p != out && p.exists() && *first == batch::Status::Missing && !force {
                return Err(Error::Invalid(format!(
                    "{} exists and was not written by a batch of this tool (use --force to replace it)",
                    p.display()
                )));
            }
        }
        Ok(())
    })?;
    if !force && out.exists() {
        match batch::status(out, &item.input, settings) {
            batch::Status::Done => return Ok(None),
            batch::Status::Foreign(why) => {
                return Err(Error::Invalid(format!(
                    "{why}, written while this mesh was being denoised (use --force to replace it)"
                )))
            }
            _ => {}
        }
    }
    batch::Record::new(&item.input, settings, &made.files)?.write(out)?;
    crate::io::write_all_atomic(&made.files)?;
    Ok(Some(made.faces))
}

/// Prints the table and fails when any mesh failed.
fn summary(items: &[Item], outcomes: &[Outcome], quiet: bool) -> Result<()> {
    let (mut done, mut skipped, mut failed) = (0, 0, 0);
    let mut table = String::from("| mesh | faces | seconds | result |\n|---|---|---|---|\n");
    for (i, o) in items.iter().zip(outcomes) {
        let name = one_line(&i.rel.display().to_string());
        let row = match o {
            Outcome::Done(f, s) => {
                done += 1;
                format!("| {name} | {f} | {s:.2} | denoised |")
            }
            Outcome::Skipped => {
                skipped += 1;
                format!("| {name} | | | skipped (done before: same input, same settings; --force redoes it) |")
            }
            Outcome::Failed(e) => {
                failed += 1;
                format!("| {name} | | | failed: {e} |")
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
