//! Measures what the vertex update could add against noise that slides vertices along the
//! surface (issue: tangential noise): FCL with the built-in model as shipped, FCL followed by
//! tangential relaxation, Taubin pre-smoothing before FCL, and Taubin alone.
//!
//! ```sh
//! cargo run --release --example vertex_update_study -- ../shared/data/train cow,star iso:0.3,normal:0.3
//! ```

use fcl_gpu::cpu;
use fcl_gpu::filter::{self, TaubinParams};
use fcl_gpu::net::DenoiseOptions;
use fcl_gpu::{io, metrics, net::Model, noise::NoiseSpec, Topology};

fn main() -> fcl_gpu::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let dir = std::path::PathBuf::from(args.get(1).map_or("../shared/data/train", |s| s));
    let meshes = args.get(2).map_or("cow,star", |s| s);
    let specs = args.get(3).map_or("iso:0.3,normal:0.3", |s| s);
    let model = Model::builtin();
    let opts = DenoiseOptions::default();
    println!("| mesh | noise | variant | E_a (°) | E_v (×1e-3) |\n|---|---|---|---|---|");
    for name in meshes.split(',') {
        let clean = io::read(&dir.join(format!("{name}.obj")))?.mesh;
        let topo = Topology::new(&clean);
        for spec in specs.split(',') {
            let spec: NoiseSpec = spec.parse().map_err(fcl_gpu::Error::Invalid)?;
            let noisy = fcl_gpu::noise::add_noise(&clean, &spec.clone().with_seed(3));
            let fcl = cpu::denoise(&noisy, &topo, &model, &opts, &|_, _| {}).0;
            let mut variants = vec![("FCL".to_string(), fcl.clone())];
            for steps in [3, 10] {
                let mut m = fcl.clone();
                for _ in 0..steps {
                    filter::relax_tangential(&mut m.positions, &m.faces, &topo);
                }
                variants.push((format!("FCL + tangential {steps}×½"), m));
            }
            for relax in [1, 3] {
                let o = DenoiseOptions {
                    relax,
                    ..opts.clone()
                };
                let m = cpu::denoise(&noisy, &topo, &model, &o, &|_, _| {}).0;
                variants.push((format!("FCL, {relax} relax + update rounds"), m));
            }
            for steps in [2, 5] {
                let pre = filter::taubin(
                    &noisy,
                    &TaubinParams {
                        steps,
                        ..Default::default()
                    },
                );
                let m = cpu::denoise(&pre, &topo, &model, &opts, &|_, _| {}).0;
                variants.push((format!("Taubin {steps} steps, then FCL"), m));
            }
            variants.push((
                "Taubin".into(),
                filter::taubin(&noisy, &TaubinParams::default()),
            ));
            for (label, m) in variants {
                let s = metrics::evaluate(&m, &clean)?;
                println!(
                    "| {name} | {spec} | {label} | {:.2} | {:.4} |",
                    s.e_a,
                    s.e_v * 1e3
                );
            }
        }
    }
    Ok(())
}
