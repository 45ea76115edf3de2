//! The bundled sample is exactly what the generator makes (regenerate with FCL_REGEN_ASSETS=1).

use fcl_gpu::{io, noise, procedural, Mesh};
use std::path::PathBuf;

/// The README's quick-start input: a 4800-face cube (sharp edges and corners, flat sides)
/// with Gaussian noise of σ = 0.3 ē along the vertex normals.
fn sample() -> Mesh {
    noise::add_noise(
        &procedural::cube(20),
        &noise::NoiseSpec {
            gaussian: 0.3,
            seed: 2024,
            ..Default::default()
        },
    )
}

#[test]
fn bundled_sample_matches_its_generator() {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("assets/cube-noisy.obj");
    if std::env::var("FCL_REGEN_ASSETS").as_deref() == Ok("1") {
        io::write_mesh(&sample(), &path).unwrap();
    }
    let stored =
        io::read(&path).expect("assets/cube-noisy.obj is missing: run with FCL_REGEN_ASSETS=1");
    assert_eq!(stored.mesh, sample());
}
