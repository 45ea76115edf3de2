//! Does the shipped network know each face's noise? A linear probe, fitted by least squares on
//! the training meshes, from what M_n computes for a patch's centre face (its last hidden
//! layer, F_0 and the pooled g, with a^M) to the true angle between the face's noisy and
//! clean normal; then read on the nine validation meshes (one pass, seed 0): its correlation
//! with the truth, and E_a of the mesh after the K = 10 vertex update when each filtered
//! normal may turn at most κ × the probe's angle from the noisy one.
//!
//! With `--estimator E` the estimate is instead E's own W^n at the centre, read as the angle
//! its training target encodes, (1 − W^n) × π (E: a model trained on L_Mn alone, stage 1).
//!
//! ```sh
//! cargo run --release -p fcl-studies -- noise_probe [--data ../shared/data] [--model M] \
//!     [--train-noise normal:0.1,...] [--noise normal:0.1,...] [--per-mesh 1500] [--estimator E]
//! ```

use fcl_gpu::cpu;
use fcl_gpu::net::{shift_angle, Architecture, Model};
use fcl_gpu::patch::{self, FEAT};
use glam::Vec3;

use crate::validation;
use crate::validation::{correlation, turn_towards, updated_error, Table, MESHES};

const KAPPAS: [f32; 4] = [1.0, 1.5, 2.0, 3.0];

/// How many inputs the probe has: M_n's centre features, a^M, then 1.
fn probe_width(model: &Model) -> usize {
    cpu::forward::mn_centre_width(&Architecture::new(&model.config)) + 2
}

/// The probe's inputs for every patch of `batch`, [`probe_width`] per patch.
fn probe_rows(model: &Model, batch: &patch::PatchBatch) -> Vec<f64> {
    let d = probe_width(model);
    let w = d - 2;
    let f = cpu::forward::mn_centre_features(model, batch);
    let mut x = Vec::with_capacity(batch.len() * d);
    for p in 0..batch.len() {
        x.extend(f[p * w..(p + 1) * w].iter().map(|&v| v as f64));
        x.push(batch.feat[p * batch.n * FEAT + 6] as f64);
        x.push(1.0);
    }
    x
}

/// Solves `a x = b` for symmetric positive definite `a` (d × d) by Cholesky.
fn solve_spd(mut a: Vec<f64>, mut b: Vec<f64>, d: usize) -> Vec<f64> {
    for j in 0..d {
        let mut s = a[j * d + j];
        for k in 0..j {
            s -= a[j * d + k] * a[j * d + k];
        }
        let l = s.max(1e-300).sqrt();
        a[j * d + j] = l;
        for i in j + 1..d {
            let mut s = a[i * d + j];
            for k in 0..j {
                s -= a[i * d + k] * a[j * d + k];
            }
            a[i * d + j] = s / l;
        }
    }
    for i in 0..d {
        let mut s = b[i];
        for k in 0..i {
            s -= a[i * d + k] * b[k];
        }
        b[i] = s / a[i * d + i];
    }
    for i in (0..d).rev() {
        let mut s = b[i];
        for k in i + 1..d {
            s -= a[k * d + i] * b[k];
        }
        b[i] = s / a[i * d + i];
    }
    b
}

/// Runs the study; `argv[0]` is its name, the rest its arguments.
pub fn run(argv: Vec<String>) -> fcl_gpu::Result<()> {
    let args: Vec<String> = argv.into_iter().skip(1).collect();
    let arg = |name: &str| validation::arg(&args, name);
    let data = std::path::PathBuf::from(arg("--data").unwrap_or_else(|| "../shared/data".into()));
    let model = match arg("--model") {
        Some(path) => Model::load(std::path::Path::new(&path))?,
        None => Model::builtin(),
    };
    let train_noise = arg("--train-noise").unwrap_or_else(|| {
        "normal:0.1,normal:0.2,normal:0.3,normal:0.5,normal:0.7,iso:0.2,iso:0.4,imp:0.2,imp:0.5,\
normal:0.2+imp:0.2,corr:0.3,corr:0.6,view:0.3,view:0.6,depth:0.2,depth:0.4"
            .into()
    });
    let noises = arg("--noise").unwrap_or_else(|| {
        "normal:0.1,normal:0.3,iso:0.3,imp:0.2,view:0.3,corr:0.3,depth:0.4".into()
    });
    let per_mesh: usize = arg("--per-mesh").map_or(1500, |s| s.parse().expect("--per-mesh N"));
    let cfg = &model.config;
    let estimator = match arg("--estimator") {
        Some(path) => Some(Model::load(std::path::Path::new(&path))?),
        None => None,
    };

    // Fit on the training meshes (never a validation mesh), noise seeds 1, 2, ...
    let held: Vec<&str> = MESHES.iter().map(|m| m.1).collect();
    let mut train: Vec<String> = std::fs::read_dir(data.join("train"))
        .map_err(|e| fcl_gpu::Error::Invalid(format!("{}: {e}", data.display())))?
        .filter_map(|e| e.ok())
        .filter_map(|e| {
            let p = e.path();
            let stem = p.file_stem()?.to_str()?.to_string();
            (p.extension()? == "obj" && !held.contains(&stem.as_str())).then_some(stem)
        })
        .collect();
    train.sort();
    let d = probe_width(&model);
    let (mut xtx, mut xty) = (vec![0.0f64; d * d], vec![0.0f64; d]);
    let mut fitted_rows = 0;
    let t0 = std::time::Instant::now();
    for name in train.iter().filter(|_| estimator.is_none()) {
        let (clean, topo, truth) = validation::load(&data, "train", name)?;
        for (ni, spec) in train_noise.split(',').enumerate() {
            let noisy = validation::noisy_seeded(&clean, spec, 1 + ni as u64)?;
            let pf = cpu::PassFeatures::new(&noisy, &topo, cfg.mean_iters);
            let src = pf.source(&noisy, &topo);
            let nf = noisy.num_faces();
            let step = nf.div_ceil(per_mesh).max(1);
            let centres: Vec<u32> = (0..nf as u32).step_by(step).collect();
            let batch = patch::build(&src, &centres, cfg.r, cfg.n);
            let x = probe_rows(&model, &batch);
            for (p, &c) in centres.iter().enumerate() {
                let row = &x[p * d..(p + 1) * d];
                let y = shift_angle(pf.normals[c as usize], truth[c as usize]) as f64;
                for i in 0..d {
                    xty[i] += row[i] * y;
                    let ri = row[i];
                    for j in 0..=i {
                        xtx[i * d + j] += ri * row[j];
                    }
                }
                fitted_rows += 1;
            }
        }
        eprintln!("fitted on {name} ({:.0} s)", t0.elapsed().as_secs_f64());
    }
    for i in 0..d {
        for j in 0..i {
            xtx[j * d + i] = xtx[i * d + j];
        }
    }
    let lambda: f64 = arg("--ridge").map_or(1e-3, |s| s.parse().expect("--ridge X"));
    for i in 0..d - 1 {
        xtx[i * d + i] *= 1.0 + lambda;
    }
    let beta = if estimator.is_none() {
        eprintln!("{fitted_rows} training rows, {d} inputs");
        solve_spd(xtx, xty, d)
    } else {
        Vec::new()
    };

    let mut cols = vec![
        "true_deg".to_string(),
        "probe_deg".into(),
        "probe_r".into(),
        "wn_r".into(),
        "plain_b".into(),
    ];
    cols.extend(KAPPAS.iter().map(|k| format!("cap_probe{k}_b")));
    let cols = cols.join(",");
    Table::header(&cols);
    let mut table = Table::default();
    validation::each_case(&data, &noises, cfg, |c| {
        let (clean, topo, truth, noisy, pf) = (c.clean, c.topo, c.truth, &c.noisy, &c.pf);
        let batch = &c.batch;
        let out = cpu::forward(&model, batch);
        let filtered = cpu::filter_normals(batch, &out.coeff, &pf.normals);
        let pred: Vec<f32> = match &estimator {
            Some(e) => {
                let wn = cpu::forward(e, batch).wn;
                (0..batch.len())
                    .map(|p| (1.0 - wn[p * batch.n]) * std::f32::consts::PI)
                    .collect()
            }
            None => {
                let x = probe_rows(&model, batch);
                (0..batch.len())
                    .map(|p| {
                        let row = &x[p * d..(p + 1) * d];
                        let y: f64 = row.iter().zip(&beta).map(|(a, b)| a * b).sum();
                        y.max(0.0) as f32
                    })
                    .collect()
            }
        };
        let truth_deg: Vec<f64> = (0..batch.len())
            .map(|f| shift_angle(pf.normals[f], truth[f]).to_degrees() as f64)
            .collect();
        let pred_deg: Vec<f64> = pred.iter().map(|p| p.to_degrees() as f64).collect();
        let wn_deg: Vec<f64> = (0..batch.len())
            .map(|p| (1.0 - out.wn[p * batch.n] as f64) * 180.0)
            .collect();
        let n = batch.len() as f64;
        let mut row = vec![
            truth_deg.iter().sum::<f64>() / n,
            pred_deg.iter().sum::<f64>() / n,
            correlation(&truth_deg, &pred_deg),
            correlation(&truth_deg, &wn_deg),
            updated_error(noisy, topo, &filtered, clean),
        ];
        for k in KAPPAS {
            let capped: Vec<Vec3> = (0..batch.len())
                .map(|f| turn_towards(pf.normals[f], filtered[f], k * pred[f]))
                .collect();
            row.push(updated_error(noisy, topo, &capped, clean));
        }
        table.row(c.name, c.kind, c.ni, c.spec, &row);
        Ok(())
    })?;
    table.means(&noises, &cols);
    Ok(())
}
