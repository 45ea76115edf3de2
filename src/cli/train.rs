//! `fcl-gpu train`: progress and messages around `crate::train::trainer`.

use super::common::*;
use super::{TrainArgs, TrainBackend};
use crate::net::{Config, Precision};
use crate::noise::NoiseSpec;
use crate::train::{checkpoint, data, trainer};
use crate::{io, Error, Result};
use indicatif::ProgressBar;
use std::path::Path;
use std::time::Instant;

/// Runs `fcl-gpu train`.
pub fn run(a: TrainArgs, quiet: bool) -> Result<()> {
    let (ckpt, csv) = checkpoint::side_paths(&a.out);
    check_train_outputs(&a, &ckpt, &csv)?;
    let mut state = start_or_resume(&a, &ckpt, &csv, quiet)?;
    let levels = noise_levels(&a, &mut state, quiet)?;
    let cfg = state.model.config.clone();
    let (inst, val, what) = training_data(&a, &levels, &state, quiet)?;
    let mut engine = engine(&a, &state, quiet)?;
    say(
        quiet,
        &format!(
            "training '{}' on {what} ({} levels), validating on {} meshes; checkpoint {}, log {}",
            cfg.name,
            levels.len(),
            val.len(),
            ckpt.display(),
            csv.display()
        ),
    );
    if a.resume.is_none() || !csv.exists() {
        io::write_atomic(&csv, format!("{}\n", checkpoint::CSV_HEADER).as_bytes())?;
    }
    let t0 = Instant::now();
    let pb = std::cell::RefCell::new(ProgressBar::hidden());
    let mut rows = io::read_text_file(&csv)?;
    let bsz = state.train.batch.max(1);
    let on_batch = |stage: usize, i: usize, n: usize, l: &crate::net::Losses| {
        let p = pb.borrow();
        if i == 1 {
            drop(p);
            let nb = bar(quiet, n);
            nb.set_prefix(format!("stage {}", stage + 1));
            *pb.borrow_mut() = nb;
            return;
        }
        p.set_position(i as u64);
        // Batches after the first, over the time since the bar started (at batch 1).
        let rate = ((i - 1) * bsz) as f64 / p.elapsed().as_secs_f64().max(1e-9);
        p.set_message(format!(
            "stage {} loss {:.5}, {rate:.0} samples/s",
            stage + 1,
            l.total
        ));
    };
    let mut last = None;
    let mut on_epoch = |l: &trainer::EpochLog| {
        pb.borrow().finish_and_clear();
        let val = if l.val_e_a.is_finite() {
            format!(", val E_a {:.3}°", l.val_e_a)
        } else {
            String::new()
        };
        say(quiet, &format!("stage {} epoch {}: loss {:.5} (mn {:.5}, cls {:.5}, normal {:.5}){val}, {:.0} samples/s", l.stage, l.epoch, l.losses.total, l.losses.mn, l.losses.cls, l.losses.normal, l.samples_per_s));
        rows.push_str(&checkpoint::csv_row(l));
        rows.push('\n');
        let _ = io::write_atomic(&csv, rows.as_bytes());
        last = Some(l.clone());
    };
    state = trainer::train(
        &mut engine,
        state,
        &*inst,
        &val,
        Some(&ckpt),
        trainer::Stop {
            epochs: None,
            deadline: a
                .time_limit
                .map(|m| t0 + std::time::Duration::from_secs_f64(m * 60.0)),
        },
        &on_batch,
        &mut on_epoch,
    )?;
    state.model.save(&a.out, Precision::F32)?;
    let secs = t0.elapsed().as_secs_f64();
    if !state.finished() {
        // Also when the limit came before this call's first epoch: the message names it.
        checkpoint::save_checkpoint(&state, &ckpt)?;
        // What the checkpoint does not hold (the data folder, validation) goes on the line.
        let val = if a.no_val {
            " --no-val".to_string()
        } else {
            format!(" --val-max-faces {}", a.val_max_faces)
        };
        say(
            quiet,
            &format!(
                "stopped at the time limit after {secs:.0} s (stage {}, {} epochs of {} done): \
                 the model so far -> {}; continue with `fcl-gpu train --resume {} --data {}{val} \
                 --out {} --force`",
                state.stage + 1,
                state.epoch,
                state.train.epochs[state.stage],
                a.out.display(),
                ckpt.display(),
                data_arg(&a.data),
                a.out.display()
            ),
        );
        return Ok(());
    }
    match last {
        Some(l) => say(
            quiet,
            &format!(
                "done in {secs:.0} s: final loss {:.5}{} -> {}",
                l.losses.total,
                if l.val_e_a.is_finite() {
                    format!(", validation E_a {:.3}°", l.val_e_a)
                } else {
                    String::new()
                },
                a.out.display()
            ),
        ),
        None => say(
            quiet,
            &format!("nothing left to train -> {}", a.out.display()),
        ),
    }
    Ok(())
}

/// The output rule for training: the model, checkpoint and CSV may not be any file the run
/// reads (a training mesh, the config file, the checkpoint resumed from — except the
/// checkpoint beside `--out` itself, which a resumed run goes on updating).
fn check_train_outputs(a: &TrainArgs, ckpt: &Path, csv: &Path) -> Result<()> {
    if a.out.extension().and_then(|e| e.to_str()) != Some("safetensors") {
        return Err(Error::Usage(format!(
            "--out {}: a model file ends in .safetensors",
            a.out.display()
        )));
    }
    let mut reads: Vec<std::path::PathBuf> = Vec::new();
    for d in a.data.iter().filter(|d| d.is_dir()) {
        reads.extend(list_meshes(d)?);
    }
    let config = Path::new(&a.config);
    if config.is_file() {
        reads.push(config.to_path_buf());
    }
    for i in [init_file(a), a.cascade.as_deref().and_then(model_file)]
        .into_iter()
        .flatten()
    {
        reads.push(i.to_path_buf());
    }
    if let Some(r) = &a.resume {
        if io::real_path(r) != io::real_path(ckpt) {
            reads.push(r.clone());
        }
    }
    let reads: Vec<&Path> = reads.iter().map(|p| p.as_path()).collect();
    for out in [a.out.as_path(), ckpt, csv] {
        // Existing outputs are checked with the resume rules below.
        check_output(out, &reads, true)?;
    }
    Ok(())
}

/// The model file `--init` names (`None` for none or for `builtin`, the built-in model).
fn init_file(a: &TrainArgs) -> Option<&Path> {
    a.init.as_deref().and_then(model_file)
}

/// A fresh training state from the flags, or the checkpoint `--resume` names.
fn start_or_resume(
    a: &TrainArgs,
    ckpt: &Path,
    csv: &Path,
    quiet: bool,
) -> Result<trainer::TrainState> {
    let freeze: Vec<_> = a.freeze.iter().map(|m| m.module()).collect();
    Ok(match &a.resume {
        Some(p) => {
            let s = checkpoint::load_checkpoint(p)?;
            if !freeze.is_empty() && freeze != s.train.freeze {
                say(
                    quiet,
                    &format!(
                        "note: --freeze is ignored on a resume: the run keeps what it froze ({:?})",
                        s.train.freeze
                    ),
                );
            }
            say(
                quiet,
                &format!(
                    "resuming {} at stage {}, epoch {} (its settings: {:?})",
                    p.display(),
                    s.stage + 1,
                    s.epoch,
                    s.train
                ),
            );
            s
        }
        None => {
            for p in [a.out.as_path(), ckpt, csv] {
                if p.exists() && !a.force {
                    return Err(Error::Invalid(format!(
                        "{} already exists (use --force, or --resume {})",
                        p.display(),
                        ckpt.display()
                    )));
                }
            }
            if a.epochs.len() != 3 {
                return Err(Error::Usage(
                    "--epochs takes three numbers: stage 1, 2, 3".into(),
                ));
            }
            let tc = trainer::TrainConfig {
                epochs: [a.epochs[0], a.epochs[1], a.epochs[2]],
                batch: a.batch.max(1),
                lr: a.lr,
                halve_at: a.halve_at.clone(),
                warmup: a.warmup,
                samples_per_mesh: a.samples.max(1),
                seed: a.seed,
                levels: Vec::new(),
                freeze,
                per_epoch: a.per_epoch,
                cascade: a.cascade.clone(),
            };
            match a.init.as_deref() {
                None => trainer::start(Config::from_name_or_file(&a.config)?, tc)?,
                Some(init) => {
                    let model = load_model(init_file(a))?;
                    say(
                        quiet,
                        &format!(
                            "starting from {init} ('{}'; --config is not used)",
                            model.config.name
                        ),
                    );
                    trainer::start_from(model, tc)?
                }
            }
        }
    })
}

/// The noise levels to train on: the flags' for a new run, the recorded ones on a resume.
fn noise_levels(
    a: &TrainArgs,
    state: &mut trainer::TrainState,
    quiet: bool,
) -> Result<Vec<NoiseSpec>> {
    let mut levels: Vec<NoiseSpec> = a.levels.clone();
    levels.extend(a.impulsive.iter().map(|&p| NoiseSpec {
        gaussian: 0.0,
        impulsive: p,
        ..Default::default()
    }));
    if state.train.levels.is_empty() {
        if a.resume.is_some() {
            say(quiet, "note: this checkpoint does not record its noise levels (written before they were stored): training on --levels/--impulsive as given");
        }
        state.train.levels = levels.iter().map(|l| l.to_string()).collect();
    } else {
        // A resume trains on the noise the run started with, whatever the flags say.
        levels = state
            .train
            .levels
            .iter()
            .map(|l| l.parse::<NoiseSpec>().map_err(Error::Invalid))
            .collect::<Result<_>>()?;
    }
    Ok(levels)
}

/// `--data`'s folders as the flag takes them.
fn data_arg(dirs: &[std::path::PathBuf]) -> String {
    dirs.iter()
        .map(|d| d.display().to_string())
        .collect::<Vec<_>>()
        .join(",")
}

/// The training data of every mesh not held out (every noisy copy kept, or drawn per epoch
/// with `--per-epoch`), the held-out validation pairs, and a phrase saying which.
#[allow(clippy::type_complexity)]
fn training_data(
    a: &TrainArgs,
    levels: &[NoiseSpec],
    state: &trainer::TrainState,
    quiet: bool,
) -> Result<(
    Box<dyn data::EpochData>,
    Vec<(crate::Mesh, crate::Mesh)>,
    String,
)> {
    let cfg = state.model.config.clone();
    let mut files = Vec::new();
    for d in &a.data {
        files.extend(list_meshes(d)?);
    }
    if files.is_empty() {
        return Err(Error::Invalid(format!(
            "no meshes in {}",
            data_arg(&a.data)
        )));
    }
    let mut seen = std::collections::BTreeMap::new();
    for f in &files {
        if let Some(other) = seen.insert(stem(f), f.clone()) {
            return Err(Error::Usage(format!(
                "two training meshes named '{}': {} and {}",
                stem(f),
                other.display(),
                f.display()
            )));
        }
    }
    files.retain(|f| a.only.is_empty() || a.only.contains(&stem(f)));
    if levels.is_empty() {
        return Err(Error::Usage(
            "no noise levels (--levels / --impulsive)".into(),
        ));
    }
    let seed = state.train.seed;
    let per_epoch = state.train.per_epoch;
    // A cascade's first model (recorded in the run, so a resume loads it again).
    let first = match state.train.cascade.as_deref() {
        Some(m) => {
            let model = load_model(model_file(m))?;
            say(
                quiet,
                &format!(
                    "cascade: every copy first denoised by one pass of {m} ('{}')",
                    model.config.name
                ),
            );
            Some(std::sync::Arc::new(model))
        }
        None => None,
    };
    let pb = bar(quiet, files.len());
    let mut inst = Vec::new();
    let mut clean_kept = Vec::new();
    let mut val = Vec::new();
    for (i, f) in files.iter().enumerate() {
        let name = stem(f);
        pb.set_message(format!("preparing {name}"));
        let clean = io::read(f)?.mesh;
        if a.holdout.contains(&name) {
            if a.no_val {
            } else if clean.num_faces() > a.val_max_faces {
                say(
                    quiet,
                    &format!(
                        "note: validation skips {name} ({} faces > --val-max-faces {})",
                        clean.num_faces(),
                        a.val_max_faces
                    ),
                );
            } else {
                val.push(data::validation_pair_after(clean, seed, first.as_deref()));
            }
        } else if per_epoch.is_some() {
            clean_kept.push((name, i, clean));
        } else {
            inst.extend(data::instances_after(
                &name,
                i,
                &clean,
                levels,
                seed,
                &cfg,
                first.as_deref(),
            ));
        }
        pb.inc(1);
    }
    pb.finish_and_clear();
    if inst.is_empty() && clean_kept.is_empty() {
        return Err(Error::Invalid(
            "no training meshes left after --holdout/--only".into(),
        ));
    }
    Ok(match per_epoch {
        Some(k) => {
            let meshes = clean_kept.len();
            let s = data::Streamed::new(clean_kept, levels, k, seed, &cfg).after(first);
            (
                Box::new(s),
                val,
                format!("{k} noisy copies per epoch drawn from {meshes} meshes"),
            )
        }
        None => {
            let what = format!("{} noisy meshes", inst.len());
            (Box::new(inst), val, what)
        }
    })
}

/// The engine `--backend` asks for.
fn engine(a: &TrainArgs, state: &trainer::TrainState, quiet: bool) -> Result<trainer::Engine> {
    Ok(match a.backend {
        TrainBackend::Cpu => trainer::Engine::Cpu,
        TrainBackend::Gpu => {
            let ctx = crate::gpu::GpuContext::new()?;
            if ctx.info.device_type == wgpu::DeviceType::Cpu {
                say(
                    quiet,
                    &format!(
                        "note: training on a software GPU ({}); the CPU backend is faster there",
                        ctx.info.name
                    ),
                );
            } else {
                say(quiet, &format!("training on {}", ctx.describe()));
            }
            trainer::Engine::gpu(ctx, state)?
        }
    })
}
