//! Fits a model's noise calibration: the linear map of its predicted noise angle onto the
//! built-in model's, the scale `--passes auto` and `--relax auto` were fitted on. For every
//! training mesh (the validation meshes left out) and noise kind, both models read the
//! noisy mesh through `--relax auto`'s probe (the network on a fixed sample of 2048 faces and
//! a neighbour of each); a least-squares line through the pairs is the calibration. Prints
//! one CSV row per mesh and kind, then the fit, and writes the model with it (f32) to `--out`.
//!
//! ```sh
//! cargo run --release -p fcl-studies -- noise_calibration --model training/gen3/fcl-small-gen3.safetensors \
//!     --out fcl-small-gen3-calibrated.safetensors [--data ../shared/data/train] [--noise normal:0.1,...]
//! ```

use fcl_gpu::net::{DenoiseStats, Model, NoiseCalibration, Precision};
use fcl_gpu::{cpu, io, Topology};

// Only the mesh list, the argument reader and the noise are used here.
#[allow(dead_code)]
use crate::validation;

/// Both models' probe reading of `noisy` (raw for the candidate: its calibration removed).
fn readings(
    noisy: &fcl_gpu::Mesh,
    topo: &Topology,
    reference: &Model,
    candidate: &Model,
) -> (f64, f64) {
    let read = |m: &Model| cpu::probe(noisy, topo, m, 2048, &mut DenoiseStats::default()).noise_deg;
    (read(reference), read(candidate))
}

/// Runs the study; `argv[0]` is its name, the rest its arguments.
pub fn run(argv: Vec<String>) -> fcl_gpu::Result<()> {
    let args: Vec<String> = argv.into_iter().skip(1).collect();
    let arg = |name: &str| validation::arg(&args, name);
    let path = arg("--model").expect("--model FILE");
    let out = arg("--out").expect("--out FILE");
    let data =
        std::path::PathBuf::from(arg("--data").unwrap_or_else(|| "../shared/data/train".into()));
    let noises = arg("--noise").unwrap_or_else(|| {
        "normal:0.1,normal:0.3,normal:0.5,normal:0.7,iso:0.2,iso:0.4,imp:0.5,view:0.3,depth:0.3"
            .into()
    });
    let reference = Model::builtin();
    let mut candidate = Model::load(std::path::Path::new(&path))?;
    candidate.config.noise_calibration = None;
    let validation: Vec<&str> = validation::MESHES.iter().map(|(_, n)| *n).collect();
    let mut files = fcl_gpu::batch::list_meshes(&data)?;
    files.retain(|p| {
        let stem = p.file_stem().and_then(|s| s.to_str()).unwrap_or("");
        !validation.contains(&stem)
    });
    println!("mesh,noise,reference_deg,raw_deg");
    let mut pairs = Vec::new();
    for f in &files {
        let clean = io::read(f)?.mesh;
        let topo = Topology::new(&clean);
        let name = f.file_stem().and_then(|s| s.to_str()).unwrap_or("?");
        for spec in noises.split(',') {
            let noisy = validation::noisy(&clean, spec)?;
            let (r, c) = readings(&noisy, &topo, &reference, &candidate);
            println!("{name},{spec},{r:.2},{c:.2}");
            pairs.push((c, r));
        }
    }
    // Least squares reference ≈ scale × raw + offset.
    let n = pairs.len() as f64;
    let (mx, my) = pairs
        .iter()
        .fold((0.0, 0.0), |(a, b), &(x, y)| (a + x / n, b + y / n));
    let (sxy, sxx) = pairs.iter().fold((0.0, 0.0), |(a, b), &(x, y)| {
        (a + (x - mx) * (y - my), b + (x - mx) * (x - mx))
    });
    let scale = sxy / sxx;
    let offset = my - scale * mx;
    let rms = (pairs
        .iter()
        .map(|&(x, y)| (scale * x + offset - y).powi(2))
        .sum::<f64>()
        / n)
        .sqrt();
    eprintln!(
        "{} rows from {} training meshes: reference = {scale:.4} × raw + {offset:.2}° (rms residual {rms:.2}°)",
        pairs.len(),
        files.len()
    );
    candidate.config.noise_calibration = Some(NoiseCalibration { scale, offset });
    candidate.config.validate()?;
    candidate.save(std::path::Path::new(&out), Precision::F32)?;
    eprintln!("wrote {out}");
    Ok(())
}
