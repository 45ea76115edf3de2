//! Writes a noisy procedural cube of 12 n² faces, for measuring the denoise of a mesh of any
//! size without shipping one (n = 91: 99 372 faces; n = 289: 1 002 252 faces); `none` as the
//! noise writes it clean (`assets/cube.obj` is `-- 20 assets/cube.obj none`).
//!
//! ```sh
//! cargo run --release -p fcl-studies -- procedural_mesh 289 /tmp/cube-1m.ply [normal:0.2|none]
//! ```

use fcl_gpu::{io, noise, procedural};

/// Runs the study; `args[0]` is its name, the rest its arguments.
pub fn run(args: Vec<String>) -> fcl_gpu::Result<()> {
    let (Some(n), Some(out)) = (args.get(1), args.get(2)) else {
        eprintln!(
            "usage: procedural_mesh N OUT [NOISE-SPEC|none]   (12 N² faces; spec default normal:0.2)"
        );
        std::process::exit(2);
    };
    let n: usize = n
        .parse()
        .map_err(|_| fcl_gpu::Error::Invalid(format!("N '{n}': a whole number")))?;
    let clean = procedural::cube(n);
    let mesh = match args.get(3).map_or("normal:0.2", |s| s) {
        "none" => clean,
        s => noise::add_noise(
            &clean,
            &s.parse::<noise::NoiseSpec>()
                .map_err(fcl_gpu::Error::Invalid)?,
        ),
    };
    io::write_mesh(&mesh, std::path::Path::new(out))?;
    println!(
        "{out}: {} faces, {} vertices",
        mesh.num_faces(),
        mesh.num_vertices()
    );
    Ok(())
}
