//! Picks `--passes auto`'s rule on validation meshes: for each mesh and noise, E_a after
//! P = 1, 2, 3 fixed passes and the network's predicted noise angle of each pass's input
//! (the signal the rule reads).
//!
//! ```sh
//! cargo run --release --example passes_study -- ../shared/data/train cow,star normal:0.1,iso:0.4
//! ```

use fcl_gpu::cpu;
use fcl_gpu::net::DenoiseOptions;
use fcl_gpu::{io, metrics, net::Model, noise::NoiseSpec, Topology};

fn main() -> fcl_gpu::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let dir = std::path::PathBuf::from(args.get(1).map_or("../shared/data/train", |s| s));
    let meshes = args.get(2).map_or("cow,star", |s| s);
    let specs = args.get(3).map_or("normal:0.1,normal:0.5", |s| s);
    let model = Model::builtin();
    println!("| mesh | noise | E_a P=1 | E_a P=2 | E_a P=3 | predicted noise of pass 1, 2, 3 input (°) |");
    println!("|---|---|---|---|---|---|");
    for name in meshes.split(',') {
        let clean = io::read(&dir.join(format!("{name}.obj")))?.mesh;
        let topo = Topology::new(&clean);
        for spec in specs.split(',') {
            let spec: NoiseSpec = spec.parse().map_err(fcl_gpu::Error::Invalid)?;
            let noisy = fcl_gpu::noise::add_noise(&clean, &spec.clone().with_seed(0));
            let mut ea = Vec::new();
            let mut pred = Vec::new();
            for passes in 1..=3 {
                let opts = DenoiseOptions {
                    passes,
                    ..Default::default()
                };
                let (m, stats) = cpu::denoise(&noisy, &topo, &model, &opts, &|_, _| {});
                ea.push(metrics::evaluate(&m, &clean)?.e_a);
                pred = stats.pass_noise_deg;
            }
            println!(
                "| {name} | {spec} | {:.2} | {:.2} | {:.2} | {:.2}, {:.2}, {:.2} |",
                ea[0], ea[1], ea[2], pred[0], pred[1], pred[2]
            );
        }
    }
    Ok(())
}
