//! The study behind `--relax auto` (docs/method.md, "Tangential noise"): for every mesh and
//! noise, the input's tangential ratio (the rule's signal) and E_a / E_v / E_s of FCL
//! (`--passes auto`) without relaxation, with 1 and 2 relaxation rounds per pass, after a
//! light Taubin pre-smoothing (the other lead measured), and Taubin alone. One CSV row per
//! mesh, noise and variant; seed 0, like `fcl-gpu eval`.
//!
//! ```sh
//! cargo run --release -p fcl-studies -- tangential_study ../shared/data/train cow,star normal:0.3,iso:0.3
//! ```

use fcl_gpu::cpu;
use fcl_gpu::filter::{self, TaubinParams};
use fcl_gpu::net::{tangential_ratio, DenoiseOptions, PassCount, RelaxCount};
use fcl_gpu::{io, metrics, net::Model, noise::NoiseSpec, Mesh, Topology};

/// The variants, by name: `fcl` (no relaxation), `auto` (`--relax auto`), `relaxM` (M rounds
/// per pass), `preN` (N Taubin steps, then
/// FCL), `preNrM` (the same with M rounds), `taubin` (MeshLab's 10 steps).
fn run_variant(variant: &str, noisy: &Mesh, topo: &Topology, model: &Model) -> (Mesh, usize) {
    let auto = PassCount::Auto.apply(DenoiseOptions::plain());
    let fcl = |m: &Mesh, relax: RelaxCount| {
        let opts = relax.apply(auto.clone());
        let (out, stats) = cpu::denoise(m, topo, model, &opts, &|_, _| {});
        (out, stats.pass_signals.len())
    };
    let taubin = |steps| {
        filter::taubin(
            noisy,
            &TaubinParams {
                steps,
                ..Default::default()
            },
        )
    };
    match variant {
        "taubin" => (taubin(TaubinParams::default().steps), 0),
        "auto" => fcl(noisy, RelaxCount::Auto),
        v if v.starts_with("relax") => {
            fcl(noisy, RelaxCount::Fixed(v[5..].parse().expect("relaxN")))
        }
        v if v.starts_with("pre") => {
            // `preN` or `preNrM`: N Taubin steps, then FCL with M relaxation rounds.
            let (n, m) = v[3..].split_once('r').unwrap_or((&v[3..], "0"));
            let m = RelaxCount::Fixed(m.parse().expect("preNrM"));
            fcl(&taubin(n.parse().expect("preN")), m)
        }
        _ => fcl(noisy, RelaxCount::Fixed(0)),
    }
}

/// Runs the study; `args[0]` is its name, the rest its arguments.
pub fn run(args: Vec<String>) -> fcl_gpu::Result<()> {
    let arg = |i: usize, default: &str| args.get(i).map_or(default.to_string(), |s| s.clone());
    let dir = std::path::PathBuf::from(arg(1, "../shared/data/train"));
    let variants = arg(4, "fcl,auto,relax1,relax2,pre1r1,pre2,taubin");
    let model = Model::builtin();
    println!("mesh,noise,clean_ratio,input_ratio,variant,passes,e_a,e_v,e_s");
    for name in arg(2, "cow,star").split(',') {
        let clean = io::read(&dir.join(format!("{name}.obj")))?.mesh;
        let topo = Topology::new(&clean);
        let clean_ratio = tangential_ratio(&clean, &topo);
        for spec in arg(3, "normal:0.3,iso:0.3").split(',') {
            let spec: NoiseSpec = spec.parse().map_err(fcl_gpu::Error::Invalid)?;
            let noisy = fcl_gpu::noise::add_noise(&clean, &spec.clone().with_seed(0));
            let ratio = tangential_ratio(&noisy, &topo);
            for v in variants.split(',') {
                let (m, passes) = run_variant(v, &noisy, &topo, &model);
                let s = metrics::evaluate(&m, &clean)?;
                println!(
                    "{name},{spec},{clean_ratio:.3},{ratio:.3},{v},{passes},{:.3},{:.4},{:.4}",
                    s.e_a,
                    s.e_v * 1e3,
                    s.e_s * 1e3
                );
            }
        }
    }
    Ok(())
}
