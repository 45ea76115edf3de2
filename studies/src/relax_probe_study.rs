//! How well `--relax auto`'s probe (the network on a sample of the input's patches, before
//! any pass) stands in for the plain first pass the rule used to read: for each mesh and
//! noise whose tangential ratio reaches the rule's bound, the probe's predicted noise and
//! flat share beside the whole first pass's, what the rule decides from each, and what each
//! cost. One CSV row per mesh and noise on stdout; seed 0, like `fcl-gpu eval`.
//!
//! ```sh
//! cargo run --release -p fcl-studies -- relax_probe_study ../shared/data/train,../shared/data/validation-extra \
//!     cow,star,girl normal:0.1,iso:0.2,iso:0.4 [MODEL|builtin] [probe-only]
//! ```
//!
//! `probe-only` leaves the whole pass out (its columns empty): the whole pass's signals do
//! not depend on the probe, so a changed probe can be compared against an earlier run's.

use fcl_gpu::cpu;
use fcl_gpu::net::{
    relax_fires, tangential_ratio, DenoiseOptions, DenoiseStats, PassSignals, AUTO_RELAX_RATIO,
};
use fcl_gpu::{io, net::Model, noise::NoiseSpec, Topology};
use std::time::Instant;

/// Runs the study; `args[0]` is its name, the rest its arguments.
pub fn run(args: Vec<String>) -> fcl_gpu::Result<()> {
    let arg = |i: usize, default: &str| args.get(i).map_or(default.to_string(), |s| s.clone());
    let dirs: Vec<std::path::PathBuf> = arg(1, "../shared/data/train")
        .split(',')
        .map(Into::into)
        .collect();
    let model = match args.get(4).map(String::as_str) {
        Some(path) if path != "builtin" => Model::load(std::path::Path::new(path))?,
        _ => Model::builtin(),
    };
    let probe_only = args.get(5).is_some_and(|a| a == "probe-only");
    println!(
        "mesh,noise,faces,ratio,probe_noise_deg,probe_flat,pass_noise_deg,pass_flat,probe_relaxes,pass_relaxes,probe_patches,probe_s,pass_s"
    );
    for name in arg(2, "cow,star").split(',') {
        let file = format!("{name}.obj");
        let Some(path) = dirs.iter().map(|d| d.join(&file)).find(|p| p.exists()) else {
            eprintln!("{name}: not found in {dirs:?}");
            continue;
        };
        let clean = io::read(&path)?.mesh;
        let topo = Topology::new(&clean);
        for spec in arg(3, "normal:0.1,iso:0.2,iso:0.4").split(',') {
            let spec: NoiseSpec = spec.parse().map_err(fcl_gpu::Error::Invalid)?;
            let noisy = fcl_gpu::noise::add_noise(&clean, &spec.clone().with_seed(0));
            let ratio = tangential_ratio(&noisy, &topo);
            if ratio < AUTO_RELAX_RATIO {
                // The rule never probes here: nothing to compare.
                continue;
            }
            let t = Instant::now();
            let mut work = DenoiseStats::default();
            let probe = cpu::probe(&noisy, &topo, &model, 2048, &mut work);
            let probe_s = t.elapsed().as_secs_f64();
            let whole = (!probe_only).then(|| {
                let t = Instant::now();
                let plain = DenoiseOptions::plain();
                let (_, st) = cpu::denoise(&noisy, &topo, &model, &plain, &|_, _| {});
                (st.pass_signals[0], t.elapsed().as_secs_f64())
            });
            // The whole pass's columns, empty with `probe-only`.
            let col = |f: &dyn Fn(PassSignals, f64) -> String| {
                whole.map_or(String::new(), |(w, t)| f(w, t))
            };
            println!(
                "{name},{spec},{},{ratio:.3},{:.2},{:.4},{},{},{},{},{},{probe_s:.2},{}",
                noisy.num_faces(),
                probe.noise_deg,
                probe.flat_share,
                col(&|w, _| format!("{:.2}", w.noise_deg)),
                col(&|w, _| format!("{:.4}", w.flat_share)),
                relax_fires(ratio, probe),
                col(&|w, _| relax_fires(ratio, w).to_string()),
                work.patches,
                col(&|_, t| format!("{t:.2}")),
            );
        }
    }
    Ok(())
}
