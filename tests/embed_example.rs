//! examples/embed_headless.rs on the test adapter: the host draws its seam-split buffer, the
//! denoise is encoded between two draws in one encoder, and the after picture is measurably
//! different from the before one and closer to a picture of the clean mesh (positions and the
//! rewritten normals both feed the shading; the shading is by the buffer's normals alone, so
//! a run that leaves them stale stays visibly further from the clean picture).

mod common;

#[allow(dead_code)]
#[path = "../examples/embed_headless.rs"]
mod embed;

#[test]
fn embed_headless_draws_a_denoise_encoded_between_two_draws() {
    let dir = common::tempdir();
    let Some(r) = common::gpu_or_skip(embed::run(dir.path(), true)) else {
        return;
    };
    for name in ["before.png", "after.png", "clean.png"] {
        assert!(dir.path().join(name).exists(), "{name}");
    }
    // Grey levels 0–255: the denoise changes the picture by several levels on average and
    // brings it at least 30% closer to the clean mesh's picture.
    assert!(r.before_after > 3.0, "{r:?}");
    assert!(r.after_clean < 0.7 * r.before_clean, "{r:?}");
    // The same without letting the denoiser rewrite the normals: the moved positions alone
    // change the picture far less, so the rewritten normals are what the first run drew.
    let stale = embed::run(&dir.path().join("stale"), false).expect("second run");
    assert!(
        r.after_clean < 0.8 * stale.after_clean,
        "{r:?} vs stale {stale:?}"
    );
}
