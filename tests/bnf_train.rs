//! BNF on a real training mesh (needs ../shared; skips loudly without it).

mod common;

use fcl_gpu::{filter, io, metrics, noise};

#[test]
fn bnf_halves_the_angle_error_on_training_meshes() {
    let Some(shared) = common::shared_dir() else {
        return;
    };
    for name in ["part-lp", "cube"] {
        let clean = io::read(&shared.join(format!("data/train/{name}.obj")))
            .unwrap()
            .mesh;
        let noisy = noise::add_noise(
            &clean,
            &noise::NoiseSpec {
                gaussian: 0.2,
                seed: 11,
                ..Default::default()
            },
        );
        let den = filter::bnf(&noisy, &filter::BnfParams::default());
        let (before, _) = metrics::angle_error(&noisy, &clean);
        let (after, _) = metrics::angle_error(&den, &clean);
        eprintln!("{name}: E_a {before:.2}° -> {after:.2}°");
        assert!(after <= 0.5 * before, "{name}: E_a {before} -> {after}");
    }
}
