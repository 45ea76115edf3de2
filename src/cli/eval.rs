//! `fcl-gpu eval`: scores of denoised meshes against clean ones, or the synthetic-noise
//! comparison of every method (the tables themselves are `crate::eval`'s).

use super::common::*;
use super::EvalArgs;
use crate::eval::{self, EvalMethod};
use crate::io;
use crate::metrics;
use crate::net::{DenoiseOptions, Model};
use crate::noise::NoiseSpec;
use crate::{Error, Result};
use std::path::{Path, PathBuf};

/// Runs `fcl-gpu eval`.
pub fn run(a: EvalArgs, quiet: bool) -> Result<()> {
    let EvalArgs {
        denoised,
        clean,
        noise,
        methods,
        impulsive,
        only,
        seed,
        model,
        no_fcl,
        passes,
        relax,
        tangential,
        vertex_iters,
        pictures,
        force,
        noise_stats: stats_only,
    } = a;
    if stats_only {
        let mut specs: Vec<NoiseSpec> = noise.into_iter().map(|n| n.with_seed(seed)).collect();
        if let Some(p) = impulsive {
            specs.push(NoiseSpec {
                gaussian: 0.0,
                impulsive: p,
                seed,
                ..Default::default()
            });
        }
        return noise_stats(denoised.as_deref(), &clean, &specs, &only);
    }
    if let Some(d) = denoised {
        let [clean] = clean.as_slice() else {
            return Err(Error::Usage(
                "pairs mode (--denoised) takes one --clean mesh or folder".into(),
            ));
        };
        return eval_pairs(&d, clean, quiet);
    }
    if let Some(dir) = &pictures {
        if dir.exists() && !dir.is_dir() {
            return Err(Error::Usage(format!(
                "--pictures {}: a folder for the contact sheets",
                dir.display()
            )));
        }
    }
    let no_fcl = no_fcl || !methods.contains(&EvalMethod::Fcl);
    let fcl = if no_fcl {
        None
    } else {
        // What `denoise` runs with the same flags: with the built-in default, a mesh made
        // largely of long thin triangles gets the built-in model trained on such parts.
        let slivers = names_builtin(model.as_deref()).then(Model::builtin_slivers);
        let model = load_model(model.as_deref())?;
        let opts = DenoiseOptions {
            tangential,
            ..DenoiseOptions::from_counts(passes, relax, Some(vertex_iters))
        };
        Some((model, slivers, opts))
    };
    let mut specs: Vec<NoiseSpec> = noise.into_iter().map(|n| n.with_seed(seed)).collect();
    if let Some(p) = impulsive {
        specs.push(NoiseSpec {
            gaussian: 0.0,
            impulsive: p,
            seed,
            ..Default::default()
        });
    }
    eval_synth(
        &clean,
        &specs,
        &methods,
        &only,
        fcl.as_ref(),
        pictures.as_deref().map(|d| (d, force)),
        quiet,
    )
}

fn eval_pairs(denoised: &Path, clean: &Path, quiet: bool) -> Result<()> {
    let pairs: Vec<(PathBuf, PathBuf)> = if denoised.is_dir() && clean.is_dir() {
        let den = list_meshes(denoised)?;
        let cleans = list_meshes(clean)?;
        let pairs = pair_by_name(&den, &cleans);
        for c in &cleans {
            if !pairs.iter().any(|(_, pc)| pc == c) {
                say(quiet, &format!("warning: no denoised mesh in {} for the clean mesh {} (none is named {s}.* or {s}-*.*)", denoised.display(), c.display(), s = stem(c)));
            }
        }
        for d in &den {
            if !pairs.iter().any(|(pd, _)| pd == d) {
                say(
                    quiet,
                    &format!(
                        "warning: {} is named after no clean mesh in {}",
                        d.display(),
                        clean.display()
                    ),
                );
            }
        }
        if pairs.is_empty() {
            return Err(Error::Invalid(format!(
                "no denoised mesh in {} is named after a clean mesh in {}",
                denoised.display(),
                clean.display()
            )));
        }
        pairs
    } else if denoised.is_dir() || clean.is_dir() {
        return Err(Error::Usage(
            "--denoised and --clean must both be files or both be folders".into(),
        ));
    } else {
        vec![(denoised.to_path_buf(), clean.to_path_buf())]
    };
    let pb = bar(quiet, pairs.len());
    let mut rows = Vec::new();
    for (d, c) in &pairs {
        pb.set_message(stem(d));
        let dm = io::read(d)?.mesh;
        let cm = io::read(c)?.mesh;
        let s = metrics::evaluate(&dm, &cm)
            .map_err(|e| Error::Invalid(format!("{} vs {}: {e}", d.display(), c.display())))?;
        rows.push((stem(d), stem(c), s));
        pb.inc(1);
    }
    pb.finish_and_clear();
    println!("| denoised | clean | E_a (°) | E_v (×1e-3) | E_s (×1e-3) | skipped faces |");
    println!("|---|---|---|---|---|---|");
    for (d, c, s) in rows {
        println!(
            "| {d} | {c} | {:.3} | {:.4} | {:.4} | {} |",
            s.e_a,
            s.e_v * 1e3,
            s.e_s * 1e3,
            s.skipped_faces
        );
    }
    Ok(())
}

/// Pairs each denoised file with the clean mesh whose whole stem it carries (`X.*` or
/// `X-*.*`), the longest such stem when several fit: `part-lp-denoised` belongs to
/// `part-lp`, not `part`. Each denoised file pairs at most once; in clean-mesh order.
fn pair_by_name(den: &[PathBuf], cleans: &[PathBuf]) -> Vec<(PathBuf, PathBuf)> {
    let mut pairs: Vec<(PathBuf, PathBuf)> = Vec::new();
    for d in den {
        let ds = stem(d);
        let best = cleans
            .iter()
            .filter(|c| {
                let s = stem(c);
                !s.is_empty() && (ds == s || ds.starts_with(&format!("{s}-")))
            })
            .max_by_key(|c| stem(c).len());
        if let Some(c) = best {
            pairs.push((d.clone(), c.clone()));
        }
    }
    pairs.sort_by_key(|(d, c)| (cleans.iter().position(|x| x == c), d.clone()));
    pairs
}

/// The clean meshes synthesis mode reads: the files and folders `clean` names, `only` those
/// named in `only` (each must exist), no two of one name.
fn clean_files(clean: &[PathBuf], only: &[String]) -> Result<Vec<PathBuf>> {
    let mut files = Vec::new();
    for c in clean {
        let found = if c.is_dir() {
            list_meshes(c)?
        } else {
            vec![c.to_path_buf()]
        };
        if found.is_empty() {
            return Err(Error::Invalid(format!("no meshes in {}", c.display())));
        }
        files.extend(found);
    }
    let names = || {
        clean
            .iter()
            .map(|c| c.display().to_string())
            .collect::<Vec<_>>()
            .join(", ")
    };
    if !only.is_empty() {
        for o in only {
            if !files.iter().any(|m| &stem(m) == o) {
                return Err(Error::Invalid(format!(
                    "no mesh named '{o}' in {}",
                    names()
                )));
            }
        }
        files.retain(|m| only.contains(&stem(m)));
    }
    // Rows and groups are keyed by name: two meshes of one name would mix.
    for (i, f) in files.iter().enumerate() {
        if let Some(same) = files[..i].iter().find(|g| stem(g) == stem(f)) {
            return Err(Error::Invalid(format!(
                "two clean meshes are named '{}': {} and {} (evaluate the folders in separate runs, or rename one)",
                stem(f),
                same.display(),
                f.display()
            )));
        }
    }
    Ok(files)
}

/// `--noise-stats`: the statistics of each pair (pairs mode: `--denoised` as the noisy
/// mesh), or of each synthetic kind on each clean mesh, as one table on stdout.
fn noise_stats(
    noisy: Option<&Path>,
    clean: &[PathBuf],
    specs: &[NoiseSpec],
    only: &[String],
) -> Result<()> {
    use crate::noise::stats::{markdown_header, markdown_row, noise_stats as stats, RINGS};
    let mut rows = Vec::new();
    match noisy {
        Some(n) => {
            let [c] = clean else {
                return Err(Error::Usage(
                    "--noise-stats with --denoised takes one --clean mesh".into(),
                ));
            };
            let (nm, cm) = (io::read(n)?.mesh, io::read(c)?.mesh);
            let st = stats(&cm, &nm, &RINGS)
                .map_err(|e| Error::Invalid(format!("{} vs {}: {e}", n.display(), c.display())))?;
            rows.push(markdown_row(&format!("{} vs {}", stem(n), stem(c)), &st));
        }
        None => {
            if specs.is_empty() {
                return Err(Error::Usage(
                    "--noise-stats needs --denoised NOISY (a pair) or --noise SPECS".into(),
                ));
            }
            for f in clean_files(clean, only)? {
                let cm = io::read(&f)?.mesh;
                for spec in specs {
                    let nm = crate::noise::add_noise(&cm, spec);
                    rows.push(markdown_row(
                        &format!("{} {spec}", stem(&f)),
                        &stats(&cm, &nm, &RINGS)?,
                    ));
                }
            }
        }
    }
    println!("{}", markdown_header(&RINGS));
    for r in rows {
        println!("{r}");
    }
    Ok(())
}

fn eval_synth(
    clean: &[PathBuf],
    specs: &[NoiseSpec],
    methods: &[EvalMethod],
    only: &[String],
    fcl: Option<&(Model, Option<Model>, DenoiseOptions)>,
    pictures: Option<(&Path, bool)>,
    quiet: bool,
) -> Result<()> {
    // The contact sheets' folder, and whether existing sheets may be replaced.
    let (pictures, force) = match pictures {
        Some((d, f)) => (Some(d), f),
        None => (None, false),
    };
    let files = clean_files(clean, only)?;
    if specs.is_empty() {
        return Err(Error::Usage("synthesis mode needs --noise SPECS or --impulsive P (or give --denoised for pairs mode)".into()));
    }
    let meshes = files
        .iter()
        .map(|f| Ok((stem(f), io::read(f)?.mesh)))
        .collect::<Result<Vec<_>>>()?;
    if let Some(dir) = pictures {
        // Every contact sheet's name is known now: refuse before any work.
        for (mesh, _) in &meshes {
            for spec in specs {
                refuse_existing(&sheet_path(dir, mesh, &spec.to_string()), force)?;
            }
        }
    }
    let pb = bar(quiet, meshes.len() * specs.len());
    let ctx = pictures
        .map(|_| crate::gpu::GpuContext::new())
        .transpose()?;
    let mut sheet = |(mesh, noise, clean, results): eval::PairResults| -> Result<()> {
        let (Some(dir), Some(ctx)) = (pictures, ctx.as_ref()) else {
            return Ok(());
        };
        let meshes: Vec<&crate::Mesh> = results.iter().map(|(_, m)| m).collect();
        let view = "iso".parse().expect("a preset");
        let img =
            crate::render::contact_sheet(&ctx.device, &ctx.queue, clean, &meshes, 320, view, 30.0)?;
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
        io::write_atomic(
            &sheet_path(dir, mesh, noise),
            &super::render::png_bytes(&img)?,
        )
    };
    // The per-mesh rows go out as each pair is scored (a long run can be watched, and what
    // it printed survives an interrupt); the summary needs them all.
    print!("{}", eval::PER_MESH_HEADER);
    let rows = eval::synthetic_with(
        &meshes,
        specs,
        methods,
        fcl.map(|(model, slivers, opts)| eval::FclRun {
            model,
            slivers: slivers.as_ref(),
            opts,
        }),
        &|mesh, noise| {
            pb.set_message(format!("{mesh} {noise}"));
            pb.inc(1);
        },
        &mut |done| {
            pb.suspend(|| {
                for r in done {
                    println!("{}", eval::per_mesh_row(r));
                }
            })
        },
        pictures
            .is_some()
            .then_some(&mut sheet as &mut dyn FnMut(eval::PairResults) -> Result<()>),
    )?;
    if let Some(dir) = pictures {
        say(
            quiet,
            &format!(
                "contact sheets in {} (columns: {} then clean; heat maps below, 0–30°)",
                dir.display(),
                methods
                    .iter()
                    .map(|m| m.label())
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        );
    }
    pb.finish_and_clear();
    // Each folder's kinds; with several, a later folder's table adds to an earlier one's.
    let mut kinds = std::collections::HashMap::new();
    for c in clean.iter().filter(|c| c.is_dir()) {
        kinds.extend(eval::mesh_kinds(c));
    }
    println!();
    if meshes.len() > 1 || specs.len() > 1 {
        println!("{}", eval::summary_table(&rows, &kinds));
    }
    Ok(())
}

/// The contact sheet of `mesh` under `noise` in `dir`: `<mesh>-<noise>.png`, characters other
/// than letters, digits, `.` and `-` as `_`.
fn sheet_path(dir: &Path, mesh: &str, noise: &str) -> PathBuf {
    let name: String = format!("{mesh}-{noise}")
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '.' || c == '-' {
                c
            } else {
                '_'
            }
        })
        .collect();
    dir.join(format!("{name}.png"))
}
