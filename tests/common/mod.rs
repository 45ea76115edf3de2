//! Helpers shared by the integration tests.
#![allow(dead_code)]

pub mod gltf_doc;

use std::path::PathBuf;

/// Reports a skipped test loudly and records it in `<target>/tmp/test-skips.txt`, which
/// `.ci/run` prints after the tests (a skip never passes silently).
pub fn skip(reason: &str) {
    eprintln!("\n*** SKIPPED: {reason} ***\n");
    let exe = std::env::current_exe().ok();
    let bin = exe
        .as_ref()
        .and_then(|p| p.file_stem())
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    // Test binaries are named `<test>-<hash>`.
    let bin = bin
        .rsplit_once('-')
        .map_or(bin.as_str(), |(b, _)| b)
        .to_string();
    let test = std::thread::current().name().unwrap_or("?").to_string();
    let path = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("test-skips.txt");
    if let Ok(mut f) = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(path)
    {
        use std::io::Write;
        let _ = writeln!(f, "{bin} {test}: {reason}");
    }
}

/// `../shared` beside the repository, or `None` with a loud message (a user's fresh clone has none).
pub fn shared_dir() -> Option<PathBuf> {
    let dir = std::env::var_os("FCL_SHARED")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared"));
    if dir.join("data/train").is_dir() {
        Some(dir)
    } else {
        skip(&format!(
            "{} not found: this test needs the shared training meshes (set FCL_SHARED)",
            dir.display()
        ));
        None
    }
}

/// Whether the heavy cases run too (`FCL_FULL_TESTS=1`, which `.ci/run` sets): the default
/// run keeps every assertion on fewer kernel variants and smaller meshes, so that a first
/// `cargo test` on lavapipe stays short.
pub fn full_tests() -> bool {
    std::env::var("FCL_FULL_TESTS").as_deref() == Ok("1")
}

/// A fresh temporary folder for one test.
pub fn tempdir() -> tempfile::TempDir {
    tempfile::tempdir().expect("temp dir")
}

/// The built `fcl-gpu` binary.
pub fn bin() -> std::process::Command {
    std::process::Command::new(env!("CARGO_BIN_EXE_fcl-gpu"))
}

/// A batch of tiny-config patches with real targets from a noisy cube.
pub fn tiny_train_batch(
    cfg: &fcl_gpu::net::Config,
) -> (fcl_gpu::patch::PatchBatch, fcl_gpu::net::Targets) {
    use fcl_gpu::net::Targets;
    use fcl_gpu::{features, noise, procedural, Topology};
    use glam::Vec3;
    let clean = procedural::cube(3);
    let noisy = noise::add_noise(
        &clean,
        &noise::NoiseSpec {
            gaussian: 0.3,
            seed: 2,
            ..Default::default()
        },
    );
    let (batch, pf) = cpu_batch(&noisy, cfg, &[0, 5, 17, 30, 41]);
    let cn = clean.face_normals();
    let target = features::coefficient_targets(&pf.normals, &cn);
    let labels = features::category_labels(&clean, &Topology::new(&clean));
    let mut t = Targets {
        wn: vec![0.0; batch.len() * cfg.n],
        labels: vec![],
        clean: vec![],
        normals: vec![Vec3::ZERO; batch.len() * cfg.n],
    };
    for p in 0..batch.len() {
        for j in 0..batch.valid[p] as usize {
            let f = batch.faces[p * cfg.n + j] as usize;
            t.wn[p * cfg.n + j] = target[f];
            t.normals[p * cfg.n + j] = pf.normals[f];
        }
        t.labels.push(labels[batch.centers[p] as usize]);
        t.clean.push(cn[batch.centers[p] as usize]);
    }
    (batch, t)
}

/// CPU-made patches centred at `centers` (features from `mesh` itself) and the pass features.
pub fn cpu_batch(
    mesh: &fcl_gpu::Mesh,
    cfg: &fcl_gpu::net::Config,
    centers: &[u32],
) -> (fcl_gpu::patch::PatchBatch, fcl_gpu::cpu::PassFeatures) {
    let topo = fcl_gpu::Topology::new(mesh);
    let pf = fcl_gpu::cpu::PassFeatures::new(mesh, &topo, cfg.mean_iters);
    let batch = fcl_gpu::patch::build(&pf.source(mesh, &topo), centers, cfg.r, cfg.n);
    (batch, pf)
}

/// A GPU device of our own, or a loud skip (a failure under FCL_REQUIRE_GPU=1, as in CI).
pub fn gpu_ctx() -> Option<fcl_gpu::gpu::GpuContext> {
    gpu_or_skip(fcl_gpu::gpu::GpuContext::new())
}

/// The kernel variants `device` can run; each one it cannot is skipped loudly.
pub fn variants(device: &wgpu::Device) -> Vec<fcl_gpu::gpu::kernels::Variant> {
    use fcl_gpu::gpu::kernels::Variant;
    let features = device.features();
    let (ok, not): (Vec<Variant>, Vec<Variant>) =
        Variant::ALL.iter().partition(|v| v.available(features));
    for v in not {
        skip(&format!(
            "{} kernels: the adapter has no subgroups",
            v.name()
        ));
    }
    ok
}

/// `Some` of a GPU object, or a loud skip when no adapter could be opened (a failure under
/// FCL_REQUIRE_GPU=1, as in CI).
pub fn gpu_or_skip<T>(r: fcl_gpu::Result<T>) -> Option<T> {
    match r {
        Ok(t) => Some(t),
        Err(e) => {
            if std::env::var("FCL_REQUIRE_GPU").as_deref() == Ok("1") {
                panic!("FCL_REQUIRE_GPU=1 but no GPU: {e}");
            }
            skip(&format!("no GPU adapter ({e})"));
            None
        }
    }
}

/// Largest |a_i − b_i|.
pub fn max_abs(a: &[f32], b: &[f32]) -> f32 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f32::max)
}

/// Largest difference between any weight of two models of one config.
pub fn max_weight_diff(a: &fcl_gpu::net::Model, b: &fcl_gpu::net::Model) -> f32 {
    a.tensors()
        .iter()
        .map(|(k, v)| max_abs(v, b.get(k)))
        .fold(0.0, f32::max)
}

/// Asserts that every tensor outside M_g is bit-identical in `before` and `after` (M_n and
/// the classifier frozen) and that some of M_g's moved.
pub fn assert_only_mg_moved(before: &fcl_gpu::net::Model, after: &fcl_gpu::net::Model) {
    use fcl_gpu::net::Module;
    let (mut kept, mut moved) = (0, 0);
    for (name, b) in before.tensors() {
        let a = &after.tensors()[name];
        match Module::of_name(name) {
            Some(Module::Mg) => moved += usize::from(a != b),
            _ => {
                assert_eq!(a, b, "{name} is frozen but changed");
                kept += 1;
            }
        }
    }
    assert!(
        kept > 0 && moved > 0,
        "{kept} frozen tensors kept, {moved} of M_g's moved"
    );
}

/// Largest distance between corresponding points (positions, normals).
pub fn max_distance(a: &[glam::Vec3], b: &[glam::Vec3]) -> f32 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| x.distance(*y))
        .fold(0.0, f32::max)
}
