//! Pictures: size and foreground, the heat map's colour following a known per-face error, and
//! the `render` command writing a PNG.

mod common;

use fcl_gpu::gpu::GpuContext;
use fcl_gpu::render::{self, Shading, View, BACKGROUND};
use fcl_gpu::{procedural, Mesh};
use glam::Quat;

fn ctx() -> Option<GpuContext> {
    common::gpu_or_skip(GpuContext::new())
}

#[test]
fn a_render_has_its_size_and_a_foreground() {
    let Some(c) = ctx() else { return };
    let m = procedural::sphere(2);
    let img = render::render(
        &c.device,
        &c.queue,
        &m,
        64,
        "iso".parse().unwrap(),
        Shading::Smooth,
        None,
    )
    .unwrap();
    assert_eq!(
        (img.width, img.height, img.rgba.len()),
        (64, 64, 64 * 64 * 4)
    );
    let fg = (0..64 * 64)
        .filter(|i| img.rgba[4 * i..4 * i + 3] != BACKGROUND)
        .count();
    // A sphere framed by its bounding sphere covers π/4 · (1/√3)² ≈ 26% of the square.
    assert!(
        fg > 64 * 64 / 8 && fg < 64 * 64 / 2,
        "{fg} foreground pixels"
    );
}

/// A grid seen from the front, left half at error 0 and right half at the top of the scale:
/// blue on the left, red on the right; and a grid rotated by 30° reads 30° on every face.
#[test]
fn the_heat_map_follows_the_per_face_error() {
    let Some(c) = ctx() else { return };
    let clean = procedural::grid(8, 8);
    let rot = Quat::from_rotation_y(30f32.to_radians());
    let turned = Mesh {
        positions: clean.positions.iter().map(|&p| rot * p).collect(),
        faces: clean.faces.clone(),
    };
    let err = render::face_errors_deg(&turned, &clean).unwrap();
    assert!(err.iter().all(|e| (e - 30.0).abs() < 1e-3), "{err:?}");

    let mid = 4.0;
    let errors: Vec<f32> = clean
        .face_centroids()
        .iter()
        .map(|c| if c.x < mid { 0.0 } else { 30.0 })
        .collect();
    let colors: Vec<[f32; 3]> = errors.iter().map(|&e| render::heat(e, 30.0)).collect();
    let front = View {
        azimuth: 0.0,
        elevation: 0.0,
    };
    let img = render::render(
        &c.device,
        &c.queue,
        &clean,
        64,
        front,
        Shading::Flat,
        Some(&colors),
    )
    .unwrap();
    let (l, r) = (img.pixel(24, 32), img.pixel(40, 32));
    assert!(l[2] > 100 && l[0] < 40, "left {l:?} should be blue");
    assert!(r[0] > 100 && r[2] < 40, "right {r:?} should be red");
    assert_eq!(render::heat(0.0, 30.0), [0.0, 0.0, 1.0]);
    assert_eq!(render::heat(45.0, 30.0), [1.0, 0.0, 0.0]);
}

#[test]
fn the_render_command_writes_a_png() {
    if ctx().is_none() {
        return;
    }
    let dir = common::tempdir();
    let input = dir.path().join("s.obj");
    fcl_gpu::io::write_mesh(&procedural::sphere(2), &input).unwrap();
    let out = dir.path().join("s.png");
    let r = common::bin()
        .args([
            "render",
            input.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
            "--size",
            "48",
            "--clean",
        ])
        .arg(&input)
        .output()
        .unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let dec = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&out).unwrap()));
    let info = dec.read_info().unwrap().info().clone();
    assert_eq!((info.width, info.height), (48, 48));
    // A second run refuses to overwrite.
    let r = common::bin()
        .args([
            "render",
            input.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(!r.status.success());
}

#[test]
fn eval_pictures_writes_one_contact_sheet_per_mesh_and_noise() {
    if ctx().is_none() {
        return;
    }
    let dir = common::tempdir();
    let clean = dir.path().join("clean");
    std::fs::create_dir_all(&clean).unwrap();
    fcl_gpu::io::write_mesh(&procedural::sphere(2), &clean.join("ball.obj")).unwrap();
    let pics = dir.path().join("pics");
    let r = common::bin()
        .args([
            "eval",
            "--clean",
            clean.to_str().unwrap(),
            "--noise",
            "0.2,iso:0.2",
        ])
        .args([
            "--methods",
            "noisy,bnf",
            "--pictures",
            pics.to_str().unwrap(),
            "-q",
        ])
        .output()
        .unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    for name in ["ball-normal_0.2.png", "ball-iso_0.2.png"] {
        let f = std::fs::File::open(pics.join(name)).unwrap_or_else(|_| panic!("{name}"));
        let info = png::Decoder::new(std::io::BufReader::new(f))
            .read_info()
            .unwrap()
            .info()
            .clone();
        // Two methods and the clean mesh across, pictures over heat maps.
        assert_eq!((info.width, info.height), (3 * 320, 2 * 320), "{name}");
    }
}
