//! The real binary: happy paths, overwrite protection, and every bad input ending in a
//! one-line error, a non-zero exit and no output file.

mod common;

use fcl_gpu::{io, noise, procedural};
use std::path::Path;

fn write_sample(dir: &Path, name: &str) -> std::path::PathBuf {
    let m = noise::add_noise(
        &procedural::cube(6),
        &noise::NoiseSpec {
            gaussian: 0.2,
            seed: 2,
            ..Default::default()
        },
    );
    let p = dir.join(name);
    io::write_mesh(&m, &p).unwrap();
    p
}

#[test]
fn denoise_writes_the_default_output_and_refuses_to_overwrite() {
    let dir = common::tempdir();
    let input = write_sample(dir.path(), "box.obj");
    let out = dir.path().join("box-denoised.obj");
    let r = common::bin()
        .args(["denoise", input.to_str().unwrap(), "--quiet"])
        .output()
        .unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    assert!(out.exists());
    let before = std::fs::read(&out).unwrap();
    let noisy = io::read(&input).unwrap().mesh;
    let den = io::read(&out).unwrap().mesh;
    assert_eq!(den.faces, noisy.faces, "face order kept");
    assert_ne!(den.positions, noisy.positions);

    // Second run: refuses, leaves the file alone.
    let r = common::bin()
        .args(["denoise", input.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(!r.status.success());
    assert!(String::from_utf8_lossy(&r.stderr).contains("--force"));
    assert_eq!(std::fs::read(&out).unwrap(), before);
    // With --force it runs.
    let r = common::bin()
        .args(["denoise", input.to_str().unwrap(), "--force", "-q"])
        .output()
        .unwrap();
    assert!(r.status.success());
}

#[test]
fn noise_then_eval_pairs() {
    let dir = common::tempdir();
    let clean_dir = dir.path().join("clean");
    let den_dir = dir.path().join("den");
    std::fs::create_dir_all(&clean_dir).unwrap();
    std::fs::create_dir_all(&den_dir).unwrap();
    let clean = clean_dir.join("box.ply");
    io::write_mesh(&procedural::cube(6), &clean).unwrap();
    let noisy = den_dir.join("box-noisy.ply");
    let r = common::bin()
        .args([
            "noise",
            clean.to_str().unwrap(),
            "-o",
            noisy.to_str().unwrap(),
            "--gaussian",
            "0.3",
            "--seed",
            "4",
            "-q",
        ])
        .output()
        .unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let r = common::bin()
        .args([
            "eval",
            "--denoised",
            den_dir.to_str().unwrap(),
            "--clean",
            clean_dir.to_str().unwrap(),
            "-q",
        ])
        .output()
        .unwrap();
    let table = String::from_utf8_lossy(&r.stdout);
    assert!(r.status.success());
    assert!(table.contains("| box-noisy | box |"), "{table}");
}

#[test]
fn fcl_without_a_model_uses_the_built_in_one() {
    let dir = common::tempdir();
    let input = write_sample(dir.path(), "box.off");
    let denoise = |extra: &[&str]| {
        let r = common::bin()
            .args(["denoise", input.to_str().unwrap(), "--backend", "cpu"])
            .args(extra)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&r.stderr).into_owned();
        assert!(r.status.success(), "{err}");
        err
    };
    let err = denoise(&[]);
    assert!(err.contains("FCL (CPU, 'small' model)"), "{err}");
    let default_out = std::fs::read(dir.path().join("box-denoised.off")).unwrap();

    // `--model builtin` names the same model, as `train --init` and `model graft --from` read it.
    let named = dir.path().join("named.off");
    denoise(&["--model", "builtin", "-o", named.to_str().unwrap()]);
    assert_eq!(std::fs::read(&named).unwrap(), default_out);
}

#[test]
fn a_real_scan_denoises_with_the_built_in_model() {
    let Some(shared) = common::shared_dir() else {
        return;
    };
    let dir = common::tempdir();
    let scan = shared.join("data/scans/angel.obj");
    let out = dir.path().join("angel-denoised.obj");
    let r = common::bin()
        .args([
            "denoise",
            scan.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
            "-q",
        ])
        .output()
        .unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let a = io::read(&scan).unwrap();
    let b = io::read(&out).unwrap();
    assert_eq!(
        a.file_to_mesh.len(),
        b.file_to_mesh.len(),
        "vertex count kept"
    );
    assert_eq!(a.mesh.faces, b.mesh.faces, "face order kept");
    assert_ne!(a.mesh.positions, b.mesh.positions);
}

/// `model init`, `model info`, then `denoise --method fcl --backend cpu` end to end.
fn fcl_end_to_end(input: &Path, dir: &Path, config: &str) {
    let model = dir.join(format!("{config}.safetensors"));
    let r = common::bin()
        .args([
            "model",
            "init",
            "--config",
            config,
            "-o",
            model.to_str().unwrap(),
            "--seed",
            "3",
        ])
        .output()
        .unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let r = common::bin()
        .args(["model", "info", model.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(String::from_utf8_lossy(&r.stdout).contains("parameters"));
    let out = dir.join("fcl-out.obj");
    let r = common::bin()
        .args([
            "denoise",
            input.to_str().unwrap(),
            "--method",
            "fcl",
            "--backend",
            "cpu",
            "--model",
            model.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
            "-v",
        ])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(r.status.success(), "{err}");
    // -v: the auto rules' numbers and each stage's time.
    for word in [
        "faces",
        "patches",
        " s ",
        "GFLOP/s",
        "auto: predicted input noise",
    ] {
        assert!(err.contains(word), "summary lacks '{word}': {err}");
    }
    // Without: one short line a person reads (what, how long, where).
    let short = dir.join("fcl-short.obj");
    let r = common::bin()
        .args([
            "denoise",
            input.to_str().unwrap(),
            "--backend",
            "cpu",
            "--model",
        ])
        .arg(&model)
        .arg("-o")
        .arg(&short)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(r.status.success(), "{err}");
    let line = err.lines().last().unwrap_or_default();
    let what = line.split(" -> ").next().unwrap_or_default();
    assert!(line.contains("faces") && line.contains(" s -> "), "{err}");
    assert!(
        what.len() < 100 && !what.contains("GFLOP"),
        "a short line: {line}"
    );
    let a = io::read(input).unwrap();
    let b = io::read(&out).unwrap();
    assert_eq!(a.mesh.faces, b.mesh.faces, "face order kept");
    assert_eq!(
        a.mesh.num_vertices(),
        b.mesh.num_vertices(),
        "vertex count kept"
    );
    assert_ne!(a.mesh.positions, b.mesh.positions);
    assert!(b.mesh.positions.iter().all(|p| p.is_finite()));
}

#[test]
fn fcl_cpu_end_to_end_on_a_procedural_mesh() {
    let dir = common::tempdir();
    let input = write_sample(dir.path(), "box.obj");
    fcl_end_to_end(&input, dir.path(), "tiny");
}

#[test]
fn fcl_cpu_end_to_end_on_a_training_mesh() {
    let Some(shared) = common::shared_dir() else {
        return;
    };
    let dir = common::tempdir();
    let clean = shared.join("data/train/cow.obj");
    let noisy = dir.path().join("cow-noisy.obj");
    let r = common::bin()
        .args([
            "noise",
            clean.to_str().unwrap(),
            "-o",
            noisy.to_str().unwrap(),
            "--gaussian",
            "0.2",
            "-q",
        ])
        .output()
        .unwrap();
    assert!(r.status.success());
    fcl_end_to_end(&noisy, dir.path(), "small");
}

/// Environment under which the Vulkan loader finds no driver at all.
fn no_gpu(cmd: &mut std::process::Command) -> &mut std::process::Command {
    cmd.env("VK_ICD_FILENAMES", "/nonexistent/icd.json")
        .env("VK_DRIVER_FILES", "/nonexistent/icd.json")
        .env("WGPU_BACKEND", "vulkan")
}

#[test]
fn backends_without_an_adapter() {
    let dir = common::tempdir();
    let input = write_sample(dir.path(), "box.obj");
    let model = dir.path().join("tiny.safetensors");
    fcl_gpu::net::Model::init(fcl_gpu::net::Config::tiny(), 1)
        .unwrap()
        .save(&model, fcl_gpu::net::Precision::F32)
        .unwrap();
    let run = |backend: &str, out: &str| {
        no_gpu(&mut common::bin())
            .args([
                "denoise",
                input.to_str().unwrap(),
                "--method",
                "fcl",
                "--model",
                model.to_str().unwrap(),
                "--backend",
                backend,
                "-o",
                dir.path().join(out).to_str().unwrap(),
            ])
            .output()
            .unwrap()
    };
    // gpu: a clear one-line error, no output.
    let r = run("gpu", "g.obj");
    let err = String::from_utf8_lossy(&r.stderr);
    assert_eq!(r.status.code(), Some(1), "{err}");
    assert!(err.contains("no GPU adapter"), "{err}");
    assert!(!dir.path().join("g.obj").exists());
    // auto: falls back to the CPU with a one-line warning and gives the CPU's result.
    let r = run("auto", "a.obj");
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(r.status.success(), "{err}");
    assert!(err.contains("falling back to the CPU"), "{err}");
    let r = run("cpu", "c.obj");
    assert!(r.status.success());
    assert_eq!(
        io::read(&dir.path().join("a.obj")).unwrap().mesh,
        io::read(&dir.path().join("c.obj")).unwrap().mesh
    );
}

#[test]
fn info_runs() {
    let r = common::bin().arg("info").output().unwrap();
    assert!(r.status.success());
    let out = String::from_utf8_lossy(&r.stdout);
    if out.contains("no GPU adapter") {
        assert!(
            std::env::var("FCL_REQUIRE_GPU").as_deref() != Ok("1"),
            "FCL_REQUIRE_GPU=1 but wgpu finds no adapter: {out}"
        );
        eprintln!("\n*** no GPU adapter: `info` reported none (install mesa-vulkan-drivers) ***\n");
    } else {
        assert!(out.contains("backend"), "{out}");
    }
}

/// Each bad input: (file name, contents).
fn bad_inputs() -> Vec<(&'static str, Vec<u8>)> {
    let mut huge_stl = vec![0u8; 84];
    huge_stl[80..84].copy_from_slice(&u32::MAX.to_le_bytes());
    let mut truncated_stl = io::write_plain(&procedural::cube(2), io::Format::Stl).unwrap();
    truncated_stl.truncate(truncated_stl.len() - 30);
    vec![
        ("empty.obj", vec![]),
        ("unknown.xyz", b"v 0 0 0\n".to_vec()),
        ("nan.obj", b"v 0 0 0\nv 1 0 0\nv nan 1 0\nf 1 2 3\n".to_vec()),
        ("inf.off", b"OFF\n3 1 0\n0 0 0\n1 0 inf\n0 1 0\n3 0 1 2\n".to_vec()),
        ("range.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n".to_vec()),
        ("range.ply", b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n".to_vec()),
        ("notris.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\n".to_vec()),
        ("truncated.ply", b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n".to_vec()),
        ("truncated.stl", truncated_stl),
        ("truncated.glb", b"glTF\x02\x00\x00\x00\x40\x00\x00\x00".to_vec()),
        ("garbage.ply", b"\x00\x01\x02 not a mesh".to_vec()),
        ("toolarge.off", b"OFF\n99999999999 1 0\n0 0 0\n".to_vec()),
        ("toolarge.stl", huge_stl),
    ]
}

#[test]
fn every_bad_input_exits_non_zero_with_one_line_and_no_output() {
    let dir = common::tempdir();
    let mut cases: Vec<(String, std::path::PathBuf)> = bad_inputs()
        .into_iter()
        .map(|(name, bytes)| {
            let p = dir.path().join(name);
            std::fs::write(&p, bytes).unwrap();
            (name.to_string(), p)
        })
        .collect();
    cases.push(("missing.obj".into(), dir.path().join("missing.obj")));
    for (name, p) in &cases {
        for cmd in ["denoise", "noise"] {
            let out = dir.path().join(format!("out-{cmd}-{name}.obj"));
            let r = common::bin()
                .args([cmd, p.to_str().unwrap(), "-o", out.to_str().unwrap()])
                .output()
                .unwrap();
            let err = String::from_utf8_lossy(&r.stderr);
            assert_eq!(r.status.code(), Some(1), "{cmd} {name}: {err}");
            let lines: Vec<&str> = err.lines().collect();
            assert_eq!(lines.len(), 1, "{cmd} {name}: one line, got {err}");
            assert!(lines[0].starts_with("error: "), "{cmd} {name}: {err}");
            assert!(!err.contains("panicked"), "{cmd} {name}");
            assert!(!out.exists(), "{cmd} {name}: output left behind");
        }
    }
    // The NaN message names the bad vertex.
    let r = common::bin()
        .args(["denoise", dir.path().join("nan.obj").to_str().unwrap()])
        .output()
        .unwrap();
    assert!(String::from_utf8_lossy(&r.stderr).contains("vertex 2"));
    // No stray temporary files either.
    let leftovers: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().ends_with(".tmp"))
        .collect();
    assert!(leftovers.is_empty());
}

/// `train` of `tiny` on `data` into `out`, 16 samples per mesh in batches of 8.
fn tiny_train_args(data: &std::path::Path, out: &std::path::Path, epochs: &str) -> Vec<String> {
    let (d, o) = (data.to_str().unwrap(), out.to_str().unwrap());
    let a = ["train", "--data", d, "--config", "tiny", "--epochs", epochs];
    let b = ["--samples", "16", "--batch", "8", "--out", o];
    a.iter().chain(&b).map(|s| s.to_string()).collect()
}

/// A folder `data` in `dir` with two small training meshes (a box and a ball).
fn train_data(dir: &std::path::Path) -> std::path::PathBuf {
    let data = dir.join("data");
    std::fs::create_dir_all(&data).unwrap();
    io::write_mesh(&procedural::cube(4), &data.join("box.obj")).unwrap();
    io::write_mesh(&procedural::sphere(2), &data.join("ball.obj")).unwrap();
    data
}

#[test]
fn train_writes_model_checkpoint_and_csv_and_resumes() {
    let dir = common::tempdir();
    let data = train_data(dir.path());
    io::write_mesh(&procedural::octahedron(2, true), &data.join("held.obj")).unwrap();
    let out = dir.path().join("m.safetensors");
    let args = |extra: &[&str]| {
        let mut v = tiny_train_args(&data, &out, "1,1,1");
        v.extend(
            ["--holdout", "held"]
                .iter()
                .chain(extra)
                .map(|s| s.to_string()),
        );
        v
    };
    let r = common::bin().args(args(&[])).output().unwrap();
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(r.status.success(), "{err}");
    assert!(err.contains("validating on 1 meshes"), "{err}");
    let csv = std::fs::read_to_string(dir.path().join("m.csv")).unwrap();
    assert_eq!(csv.lines().count(), 4, "header + one row per epoch: {csv}");
    assert!(fcl_gpu::net::Model::load(&out).is_ok());
    let ckpt = dir.path().join("m.ckpt.safetensors");
    assert!(ckpt.exists());
    // The checkpoint records the noise it trained on, so a resume keeps it whatever the flags.
    let state = fcl_gpu::train::checkpoint::load_checkpoint(&ckpt).unwrap();
    assert_eq!(
        state.train.levels,
        ["normal:0.1", "normal:0.2", "normal:0.3"]
    );
    // Refuses to overwrite; resuming a finished run has nothing left to do.
    let r = common::bin().args(args(&[])).output().unwrap();
    assert_eq!(r.status.code(), Some(1));
    let r = common::bin()
        .args(args(&["--resume", ckpt.to_str().unwrap()]))
        .output()
        .unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    assert!(String::from_utf8_lossy(&r.stderr).contains("nothing left to train"));
    // The same run on the GPU: its own outputs, the same shape of log, close weights.
    let cpu_model = fcl_gpu::net::Model::load(&out).unwrap();
    let r = common::bin()
        .args(args(&["--backend", "gpu", "--force"]))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&r.stderr);
    if fcl_gpu::gpu::GpuContext::new().is_err() {
        assert!(std::env::var("FCL_REQUIRE_GPU").as_deref() != Ok("1"));
        common::skip("train --backend gpu (no GPU adapter)");
        assert_eq!(r.status.code(), Some(1), "{err}");
        return;
    }
    assert!(r.status.success(), "{err}");
    assert!(err.contains("training on"), "{err}");
    let csv = std::fs::read_to_string(dir.path().join("m.csv")).unwrap();
    assert_eq!(csv.lines().count(), 4, "{csv}");
    let gpu_model = fcl_gpu::net::Model::load(&out).unwrap();
    let diff = common::max_weight_diff(&cpu_model, &gpu_model);
    // Adam normalises each gradient, so a weight whose gradient is rounding noise on both
    // backends can step ±lr either way: 12 steps of lr ≤ 0.001 bound the drift (measured on
    // lavapipe: 4.1e-4). The gradient checks themselves are in tests/gpu_training.rs.
    eprintln!("largest GPU/CPU weight difference after training: {diff:e}");
    assert!(diff < 5e-3, "GPU and CPU runs differ by {diff}");
}

#[test]
fn train_time_limit_stops_between_epochs_and_the_checkpoint_finishes_the_run() {
    let dir = common::tempdir();
    let data = train_data(dir.path());
    let out = dir.path().join("m.safetensors");
    let ckpt = dir.path().join("m.ckpt.safetensors");
    let o = out.to_str().unwrap();
    let mut base = tiny_train_args(&data, &out, "1,1,2");
    base.push("--no-val".into());
    // A limit of under a millisecond: at most the first epoch runs (the next would end later).
    let r = common::bin()
        .args(base)
        .args(["--time-limit", "0.00001"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(r.status.success(), "{err}");
    assert!(err.contains("stopped at the time limit"), "{err}");
    // The line to continue names what the checkpoint does not hold.
    let again = format!("--data {} --no-val", data.display());
    assert!(err.contains("--resume") && err.contains(&again), "{err}");
    let rows = |p: &std::path::Path| std::fs::read_to_string(p).unwrap().lines().count() - 1;
    let csv = dir.path().join("m.csv");
    assert!(
        rows(&csv) <= 1,
        "{}",
        std::fs::read_to_string(&csv).unwrap()
    );
    let state = fcl_gpu::train::checkpoint::load_checkpoint(&ckpt).unwrap();
    assert!(!state.finished());
    // The resume runs the rest, no more and no less.
    let r = common::bin()
        .args(["train", "--resume", ckpt.to_str().unwrap(), "--data"])
        .args([data.to_str().unwrap(), "--no-val", "--out", o, "--force"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(r.status.success(), "{err}");
    assert!(err.contains("done in"), "{err}");
    assert_eq!(rows(&csv), 4, "{}", std::fs::read_to_string(&csv).unwrap());
    assert!(fcl_gpu::train::checkpoint::load_checkpoint(&ckpt)
        .unwrap()
        .finished());
}

#[test]
fn train_init_fine_tunes_a_given_model() {
    use fcl_gpu::net::Model;
    let dir = common::tempdir();
    let data = train_data(dir.path());
    let init = dir.path().join("init.safetensors");
    let r = common::bin()
        .args(["model", "init", "--config", "tiny", "--seed", "9", "-o"])
        .arg(&init)
        .output()
        .unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let out = dir.path().join("m.safetensors");
    let train = |epochs: &str, init_arg: &str| {
        let mut a = tiny_train_args(&data, &out, epochs);
        // --config paper is ignored: the size is the given model's.
        a.retain(|s| s != "--config" && s != "tiny");
        a.extend(
            [
                "--init", init_arg, "--config", "paper", "--no-val", "--seed", "1", "--force",
            ]
            .map(String::from),
        );
        common::bin().args(a).output().unwrap()
    };
    // No epochs: the output is the given model itself, not seed 1's random start.
    let i = init.to_str().unwrap();
    let r = train("0,0,0", i);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let given = Model::load(&init).unwrap();
    assert_eq!(Model::load(&out).unwrap(), given);
    // One joint epoch moves it, and the checkpoint resumes as any other.
    let r = train("0,0,1", i);
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(r.status.success() && err.contains("starting from"), "{err}");
    let tuned = Model::load(&out).unwrap();
    assert_eq!(tuned.config.name, "tiny");
    assert_ne!(tuned, given);
    assert!(
        fcl_gpu::train::checkpoint::load_checkpoint(&dir.path().join("m.ckpt.safetensors"))
            .unwrap()
            .finished()
    );
    // --freeze keeps the noise estimator and the classifier as given; M_g alone learns.
    let mut a = tiny_train_args(&data, &out, "0,0,1");
    a.extend(
        [
            "--init",
            i,
            "--freeze",
            "noise,classifier",
            "--no-val",
            "--force",
        ]
        .map(String::from),
    );
    let r = common::bin().args(a).output().unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    common::assert_only_mg_moved(&given, &Model::load(&out).unwrap());
    // A stage left with nothing to train is refused before any work.
    let mut a = tiny_train_args(&data, &out, "1,0,1");
    a.extend(["--init", i, "--freeze", "noise", "--no-val", "--force"].map(String::from));
    let r = common::bin().args(a).output().unwrap();
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(
        !r.status.success() && err.contains("--epochs 0,0,1"),
        "{err}"
    );
    // The model to start from is an input: it may not be the output.
    let mut a = tiny_train_args(&data, &init, "0,0,1");
    a.extend(["--init", i, "--no-val", "--force"].map(String::from));
    let r = common::bin().args(a).output().unwrap();
    assert!(!r.status.success());
    // --init and --resume exclude each other.
    let r = common::bin()
        .args(["train", "--init", i, "--resume", i])
        .output()
        .unwrap();
    assert!(!r.status.success());
    assert!(String::from_utf8_lossy(&r.stderr).contains("cannot be used with"));
}

#[test]
fn taubin_denoise_and_eval_with_noise_kinds() {
    let dir = common::tempdir();
    let clean = dir.path().join("ball.obj");
    io::write_mesh(&procedural::sphere(4), &clean).unwrap();
    let noisy = dir.path().join("ball-noisy.obj");
    let r = common::bin()
        .args(["noise", "--noise", "iso:0.3", "--seed", "2", "-q"])
        .arg(&clean)
        .arg("-o")
        .arg(&noisy)
        .output()
        .unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let out = dir.path().join("ball-taubin.obj");
    let r = common::bin()
        .args(["denoise", "--method", "taubin", "--mu", "-0.53"])
        .arg(&noisy)
        .arg("-o")
        .arg(&out)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(r.status.success(), "{err}");
    assert!(err.contains("Taubin"), "{err}");
    let score = |p: &std::path::Path| {
        fcl_gpu::metrics::evaluate(&io::read(p).unwrap().mesh, &io::read(&clean).unwrap().mesh)
            .unwrap()
            .e_a
    };
    assert!(
        score(&out) < 0.7 * score(&noisy),
        "{} vs {}",
        score(&out),
        score(&noisy)
    );
    // A μ that does not undo the shrinking is refused with the command line (exit 2).
    let r = common::bin()
        .args(["denoise", "--method", "taubin", "--mu", "-0.2", "--force"])
        .arg(&noisy)
        .output()
        .unwrap();
    assert_eq!(r.status.code(), Some(2));
    // eval: two noise kinds, three methods side by side.
    let data = dir.path().join("data");
    std::fs::create_dir_all(&data).unwrap();
    io::write_mesh(&procedural::sphere(3), &data.join("ball.obj")).unwrap();
    io::write_mesh(&procedural::cube(5), &data.join("box.obj")).unwrap();
    let r = common::bin()
        .args([
            "eval",
            "--noise",
            "normal:0.2,iso:0.2+imp:0.1",
            "--methods",
            "noisy,bnf,taubin",
            "-q",
            "--clean",
        ])
        .arg(&data)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&r.stdout);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    assert!(
        text.contains("| noise | group | noisy E_a | BNF E_a | Taubin E_a | noisy E_v |"),
        "{text}"
    );
    assert!(text.contains("| iso:0.2+imp:0.1 | all 2 |"), "{text}");
    assert!(!text.contains("FCL"), "{text}");
    // Two folders make one table; a name in both is refused (rows are keyed by name).
    let more = dir.path().join("more");
    std::fs::create_dir_all(&more).unwrap();
    io::write_mesh(&procedural::octahedron(2, true), &more.join("gem.obj")).unwrap();
    let two = |second: &std::path::Path| {
        common::bin()
            .args([
                "eval",
                "--noise",
                "normal:0.2",
                "--methods",
                "noisy,taubin",
                "-q",
            ])
            .arg("--clean")
            .arg(&data)
            .arg("--clean")
            .arg(second)
            .output()
            .unwrap()
    };
    let r = two(&more);
    let text = String::from_utf8_lossy(&r.stdout);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    assert!(text.contains("| normal:0.2 | all 3 |"), "{text}");
    for name in ["ball", "box", "gem"] {
        assert!(text.contains(&format!("| {name} |")), "{name}: {text}");
    }
    io::write_mesh(&procedural::cube(3), &more.join("box.obj")).unwrap();
    let r = two(&more);
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(
        !r.status.success() && err.contains("two clean meshes are named 'box'"),
        "{err}"
    );
}

/// Folder mode: three meshes, one broken — two outputs, one error line, a non-zero exit; a
/// second run skips the two; `--shard` parts partition the list.
#[test]
fn denoise_a_folder_goes_on_past_a_broken_mesh_and_skips_existing_outputs() {
    let dir = common::tempdir();
    let scans = dir.path().join("scans");
    std::fs::create_dir_all(scans.join("sub")).unwrap();
    write_sample(&scans, "a.obj");
    write_sample(&scans.join("sub"), "b.ply");
    std::fs::write(scans.join("broken.off"), "OFF\n3 1 0\n0 0 0\n").unwrap();
    let out = dir.path().join("out");
    let run = |extra: &[&str]| {
        let mut args = vec![
            "denoise",
            scans.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
            "--method",
            "taubin",
        ];
        args.extend_from_slice(extra);
        common::bin().args(&args).output().unwrap()
    };
    let r = run(&[]);
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(!r.status.success(), "a failed mesh fails the run");
    assert!(
        out.join("a.obj").exists() && out.join("sub/b.ply").exists(),
        "{err}"
    );
    assert!(!out.join("broken.off").exists());
    let errors: Vec<&str> = err.lines().filter(|l| l.starts_with("error:")).collect();
    assert_eq!(
        errors.len(),
        2,
        "one line for the mesh, one for the run: {err}"
    );
    assert!(errors[0].contains("broken.off"), "{err}");
    assert!(err.contains("2 denoised, 0 skipped, 1 failed"), "{err}");

    let before = std::fs::read(out.join("a.obj")).unwrap();
    let r = run(&[]);
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(err.contains("0 denoised, 2 skipped, 1 failed"), "{err}");
    assert_eq!(std::fs::read(out.join("a.obj")).unwrap(), before);

    // Shards: each mesh in exactly one part.
    let mut seen = Vec::new();
    for i in 0..2 {
        let shard = format!("{i}/2");
        let r = run(&["--shard", &shard, "--force"]);
        let err = String::from_utf8_lossy(&r.stderr).into_owned();
        for name in ["a.obj", "sub/b.ply", "broken.off"] {
            if err.lines().any(|l| l.starts_with(&format!("| {name} |"))) {
                seen.push(name.to_string());
            }
        }
    }
    seen.sort();
    assert_eq!(seen, ["a.obj", "broken.off", "sub/b.ply"]);
}

/// Without an output folder results sit beside their inputs, and a second pass over the folder
/// does not take them for inputs.
#[test]
fn denoise_a_folder_in_place_ignores_its_own_outputs() {
    let dir = common::tempdir();
    write_sample(dir.path(), "a.obj");
    write_sample(dir.path(), "b.obj");
    let run = || {
        common::bin()
            .args(["denoise", dir.path().to_str().unwrap(), "--method", "bnf"])
            .output()
            .unwrap()
    };
    let r = run();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    assert!(dir.path().join("a-denoised.obj").exists());
    let r = run();
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(r.status.success(), "{err}");
    assert!(err.contains("0 denoised, 2 skipped, 0 failed"), "{err}");
    assert!(!dir.path().join("a-denoised-denoised.obj").exists());
}

/// `fcl-gpu gpu-report --quick` (what scripts/gpu-report runs): one table with the report's
/// columns, a GEMM row per kernel variant, `small` and `paper` denoises, a passing GPU = CPU
/// check and a training row.
#[test]
fn gpu_report_quick_prints_its_table() {
    let Some(ctx) = common::gpu_ctx() else {
        return;
    };
    // The variants this adapter runs (lavapipe all three; GL llvmpipe has no subgroups).
    let variants = common::variants(&ctx.device);
    let r = common::bin()
        .args(["gpu-report", "--quick", "-q"])
        .output()
        .unwrap();
    let out = String::from_utf8_lossy(&r.stdout);
    assert!(
        r.status.success(),
        "{out}{}",
        String::from_utf8_lossy(&r.stderr)
    );
    let header = format!("| {} |", fcl_gpu::gpu::report::COLUMNS.join(" | "));
    assert!(out.lines().any(|l| l == header), "{out}");
    let rows: Vec<Vec<&str>> = out
        .lines()
        .filter(|l| l.starts_with("| ") && *l != header)
        .map(|l| l.trim_matches('|').split(" | ").map(str::trim).collect())
        .collect();
    assert!(
        rows.iter()
            .all(|r| r.len() == fcl_gpu::gpu::report::COLUMNS.len()),
        "{out}"
    );
    // One GEMM row per GEMM form; a GPU = CPU check per variant the adapter runs.
    for v in &variants {
        assert_eq!(
            rows.iter()
                .any(|r| r[0] == "GEMM" && r[1] == v.name() && r[5].ends_with("GFLOP/s")),
            *v != fcl_gpu::gpu::kernels::Variant::Subgroup,
            "{out}"
        );
        assert!(
            rows.iter().any(|r| r[0].starts_with("GPU f32 = CPU")
                && r[1] == v.name()
                && r[5].starts_with("ok")),
            "{out}"
        );
    }
    for cfg in ["`small`", "`paper`"] {
        assert!(
            rows.iter()
                .any(|r| r[0].starts_with("denoise") && r[0].contains(cfg)),
            "{out}"
        );
    }
    // The f16 check where the adapter has f16 shaders (lavapipe: CI sees both checks).
    let checks: &[&str] = if ctx.device.features().contains(wgpu::Features::SHADER_F16) {
        &["GPU f32 = CPU", "GPU f16 = CPU"]
    } else {
        common::skip("the GPU f16 = CPU row: the adapter has no f16 shaders");
        &["GPU f32 = CPU"]
    };
    for check in checks {
        assert!(
            rows.iter()
                .any(|r| r[0].starts_with(check) && r[5].starts_with("ok")),
            "{out}"
        );
    }
    assert!(
        rows.iter()
            .any(|r| r[0].starts_with("training") && r[5].ends_with("samples/s")),
        "{out}"
    );
    assert!(out.starts_with("adapter: "), "{out}");
}

/// `model graft`: the noise estimator from one model, the rest from another; a model of
/// another size is refused with a message, and nothing is written.
#[test]
fn model_graft_takes_the_noise_estimator_from_the_other_model() {
    use fcl_gpu::net::{Model, Module};
    let d = common::tempdir();
    let p = |n: &str| d.path().join(n);
    for (name, seed) in [("a.safetensors", "1"), ("b.safetensors", "2")] {
        let r = common::bin()
            .args([
                "model", "init", "--config", "tiny", "--seed", seed, "-q", "-o",
            ])
            .arg(p(name))
            .output()
            .unwrap();
        assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    }
    let r = common::bin()
        .args(["model", "graft"])
        .arg(p("a.safetensors"))
        .arg("--from")
        .arg(p("b.safetensors"))
        .args(["--module", "noise", "-q", "-o"])
        .arg(p("g.safetensors"))
        .output()
        .unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let (a, b) = (
        Model::load(&p("a.safetensors")).unwrap(),
        Model::load(&p("b.safetensors")).unwrap(),
    );
    let g = Model::load(&p("g.safetensors")).unwrap();
    for (name, data) in g.tensors() {
        let from = if Module::of_name(name) == Some(Module::Mn) {
            &b
        } else {
            &a
        };
        assert_eq!(data, from.get(name), "{name}");
    }
    assert_ne!(g, a);
    // The built-in model is `small`: a tiny model cannot take its noise estimator.
    let r = common::bin()
        .args(["model", "graft"])
        .arg(p("a.safetensors"))
        .args(["--from", "builtin", "--module", "noise", "-o"])
        .arg(p("h.safetensors"))
        .output()
        .unwrap();
    assert!(!r.status.success());
    assert!(
        String::from_utf8_lossy(&r.stderr).contains("same size"),
        "{}",
        String::from_utf8_lossy(&r.stderr)
    );
    assert!(!p("h.safetensors").exists());
}

/// The statistics row of `eval --noise-stats`: (RMS, normal, tangential, axis share,
/// correlations) from its markdown line.
fn stats_row(stdout: &str, name: &str) -> (Vec<f64>, Vec<f64>) {
    let line = stdout
        .lines()
        .find(|l| l.starts_with(&format!("| {name}")))
        .unwrap_or_else(|| panic!("no row for {name} in\n{stdout}"));
    let cells: Vec<&str> = line.trim_matches('|').split('|').map(str::trim).collect();
    let nums = cells[1..5].iter().map(|c| c.parse().unwrap()).collect();
    let corr = cells[5]
        .split('/')
        .map(|c| c.trim().parse().unwrap())
        .collect();
    (nums, corr)
}

#[test]
fn noise_stats_tell_per_vertex_noise_from_a_wide_field_along_the_view() {
    let dir = common::tempdir();
    let clean = dir.path().join("ball.obj");
    io::write_mesh(&procedural::sphere(5), &clean).unwrap();
    // Pairs mode: a noisy file written by `noise`, measured against its clean mesh.
    let noisy = dir.path().join("ball-noisy.obj");
    let r = common::bin()
        .args([
            "noise",
            clean.to_str().unwrap(),
            "-o",
            noisy.to_str().unwrap(),
        ])
        .args(["--noise", "normal:0.3", "-q"])
        .output()
        .unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let r = common::bin()
        .args([
            "eval",
            "--noise-stats",
            "--denoised",
            noisy.to_str().unwrap(),
        ])
        .args(["--clean", clean.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let out = String::from_utf8_lossy(&r.stdout).to_string();
    let (n, c) = stats_row(&out, "ball-noisy vs ball");
    assert!((n[0] - 0.3).abs() < 0.04 && n[2] < 0.01, "{out}");
    assert!(c.iter().all(|x| x.abs() < 0.1), "{out}");
    // Synthesis mode: the scan-like mix lies along one axis and stays correlated further.
    let r = common::bin()
        .args([
            "eval",
            "--noise-stats",
            "--clean",
            dir.path().to_str().unwrap(),
        ])
        .args(["--only", "ball", "--noise", "view:0.5@10+axis:0.4,view:0.6"])
        .output()
        .unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let out = String::from_utf8_lossy(&r.stdout).to_string();
    let (mix, mix_c) = stats_row(&out, "ball view:0.5@10+axis:0.4");
    let (_, near_c) = stats_row(&out, "ball view:0.6 ");
    assert!(mix[3] > 0.99, "{out}");
    assert!(mix_c[0] < near_c[0] && mix_c[3] > near_c[3], "{out}");
    // A pair that does not share its vertices is refused in one line.
    let r = common::bin()
        .args([
            "eval",
            "--noise-stats",
            "--denoised",
            noisy.to_str().unwrap(),
        ])
        .args([
            "--clean",
            write_sample(dir.path(), "box.obj").to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert_eq!(r.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&r.stderr).contains("must share its vertices"));
}

#[test]
fn a_mesh_of_long_thin_triangles_gets_a_warning_before_fcl_only() {
    let dir = common::tempdir();
    // A box stretched 60 times along x: its four long sides are slivers (aspect ~60).
    let mut m = procedural::cube(6);
    for p in &mut m.positions {
        p.x *= 60.0;
    }
    let input = dir.path().join("bar.obj");
    io::write_mesh(&m, &input).unwrap();
    let plain = write_sample(dir.path(), "box.obj");
    let run = |input: &Path, out: &str, method: &str| {
        let r = common::bin()
            .args([
                "denoise",
                input.to_str().unwrap(),
                "--method",
                method,
                "--backend",
                "cpu",
                "-o",
            ])
            .arg(dir.path().join(out))
            .output()
            .unwrap();
        assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
        String::from_utf8_lossy(&r.stderr).into_owned()
    };
    let err = run(&input, "bar-fcl.obj", "fcl");
    assert!(
        err.contains("% of the faces are long thin triangles"),
        "{err}"
    );
    assert!(err.contains("BNF method (--method bnf)"), "{err}");
    // The default model hands such a mesh to the built-in model trained on them.
    assert!(
        err.contains("'small' model for long thin triangles"),
        "{err}"
    );
    assert!(!run(&input, "bar-bnf.obj", "bnf").contains("long thin"));
    assert!(!run(&plain, "box-fcl.obj", "fcl").contains("long thin"));
    // A model named as a file is what runs, whatever the mesh.
    let mpath = dir.path().join("tiny.safetensors");
    fcl_gpu::net::Model::init(fcl_gpu::net::Config::tiny(), 1)
        .unwrap()
        .save(&mpath, fcl_gpu::net::Precision::F32)
        .unwrap();
    let r = common::bin()
        .args(["denoise", input.to_str().unwrap(), "--backend", "cpu"])
        .args(["--model", mpath.to_str().unwrap(), "-o"])
        .arg(dir.path().join("bar-tiny.obj"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(r.status.success(), "{err}");
    assert!(err.contains("'tiny' model)"), "{err}");
    // Nearly clean as it is, the auto rules give way to one plain pass, and -v says why.
    let r = common::bin()
        .args([
            "-v",
            "denoise",
            input.to_str().unwrap(),
            "--backend",
            "cpu",
            "-o",
        ])
        .arg(dir.path().join("bar-v.obj"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(r.status.success(), "{err}");
    assert!(err.contains("1 pass(es) (auto: "), "{err}");
    assert!(
        err.contains("already flat: nearly clean, one plain pass"),
        "{err}"
    );
}
