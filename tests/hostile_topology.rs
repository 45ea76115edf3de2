//! Hostile topology (issue 44): meshes whose cost the file's length does not show — one
//! triangle repeated, a fan of many faces around one vertex, faces that all name one
//! vertex. Each runs `fcl-gpu denoise` in a child process under a memory cap and a CPU-time
//! cap (`ulimit -v`, `ulimit -t`: `setrlimit` in the child), both many times what an
//! ordinary mesh of the same face count needs, so the test shows the bound without timing
//! anything. Before the bound the first two aborted allocating gigabytes and the third ran
//! for minutes.

mod common;

use std::path::Path;
use std::process::Output;

/// Address space the child may map (KiB): an ordinary 20k-face denoise on the CPU fits in
/// 400 MiB here; the unbounded adjacency of a 20k-face fan needed 1.6 GB for one array.
const MEMORY_CAP_KB: u64 = 1_000_000;
/// CPU seconds the child may use (an ordinary 20k-face pass takes about 5 here).
const CPU_CAP_S: u64 = 120;

/// A binary little-endian PLY of `v` and `f`.
fn write_ply(path: &Path, v: &[[f32; 3]], f: &[[u32; 3]]) {
    let mut b = format!(
        "ply\nformat binary_little_endian 1.0\nelement vertex {}\nproperty float x\nproperty float y\nproperty float z\nelement face {}\nproperty list uchar int vertex_indices\nend_header\n",
        v.len(),
        f.len()
    )
    .into_bytes();
    for p in v {
        for x in p {
            b.extend_from_slice(&x.to_le_bytes());
        }
    }
    for t in f {
        b.push(3);
        for i in t {
            b.extend_from_slice(&i.to_le_bytes());
        }
    }
    std::fs::write(path, b).unwrap();
}

/// `fcl-gpu denoise --backend cpu --passes 1 IN -o OUT` under the caps.
fn denoise_capped(input: &Path, out: &Path) -> Output {
    let bin = env!("CARGO_BIN_EXE_fcl-gpu");
    std::process::Command::new("sh")
        .arg("-c")
        .arg(format!(
            "ulimit -v {MEMORY_CAP_KB} && ulimit -t {CPU_CAP_S} && exec \"$0\" \"$@\""
        ))
        .arg(bin)
        .args(["denoise", "--backend", "cpu", "--passes", "1", "--force"])
        .arg(input)
        .arg("-o")
        .arg(out)
        .output()
        .unwrap()
}

fn check_ok(name: &str, r: &Output, out: &Path) -> String {
    let err = String::from_utf8_lossy(&r.stderr).to_string();
    assert!(
        r.status.success(),
        "{name}: {:?} (a signal means a cap was hit): {err}",
        r.status
    );
    assert!(out.exists(), "{name}: no output");
    err
}

#[test]
fn one_triangle_repeated_is_denoised_as_one_within_the_caps() {
    let d = common::tempdir();
    let (input, out) = (d.path().join("rep.ply"), d.path().join("rep-out.ply"));
    write_ply(
        &input,
        &[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
        &[[0, 1, 2]; 20_000],
    );
    let err = check_ok("repeated triangle", &denoise_capped(&input, &out), &out);
    assert!(err.contains("19999 duplicate faces"), "{err}");
}

#[test]
fn a_wide_fan_is_denoised_within_the_caps() {
    let d = common::tempdir();
    let (input, out) = (d.path().join("fan.ply"), d.path().join("fan-out.ply"));
    let n = 20_000u32;
    let mut v = vec![[0.0f32; 3]];
    v.extend((0..n).map(|k| {
        let a = std::f32::consts::TAU * k as f32 / n as f32;
        [a.cos(), a.sin(), 0.01 * (7.0 * k as f32).sin()]
    }));
    let f: Vec<[u32; 3]> = (0..n).map(|k| [0, 1 + k, 1 + (k + 1) % n]).collect();
    write_ply(&input, &v, &f);
    check_ok("fan", &denoise_capped(&input, &out), &out);
    let m = fcl_gpu::io::read(&out).unwrap().mesh;
    assert!(m.positions.iter().all(|p| p.is_finite()));
}

#[test]
fn faces_that_all_name_one_vertex_are_bounded_or_refused() {
    let d = common::tempdir();
    let v = [[0.0f32, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]];
    // 200 000 faces on vertex 0 (one real triangle among them): duplicates, denoised as one.
    let (input, out) = (d.path().join("one.ply"), d.path().join("one-out.ply"));
    let mut f = vec![[0, 0, 0]; 200_000];
    f.push([0, 1, 2]);
    write_ply(&input, &v, &f);
    check_ok("one vertex", &denoise_capped(&input, &out), &out);
    // Only degenerate faces: the error an empty mesh gets, exit 1, no output.
    let (input, out) = (d.path().join("degen.ply"), d.path().join("degen-out.ply"));
    write_ply(&input, &v, &[[0, 0, 0], [1, 1, 2], [0, 1, 1]]);
    let r = denoise_capped(&input, &out);
    let err = String::from_utf8_lossy(&r.stderr);
    assert_eq!(r.status.code(), Some(1), "{err}");
    assert!(
        err.contains("no triangles") && err.contains("degenerate"),
        "{err}"
    );
    assert!(!out.exists());
    // Faces with distinct vertices but no area are degenerate too.
    let line = [[0.0f32, 0.0, 0.0], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0]];
    write_ply(&input, &line, &[[0, 1, 2]]);
    let r = denoise_capped(&input, &out);
    assert_eq!(r.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&r.stderr).contains("no triangles"));
}

/// Whether this process runs as root (who enters any folder).
fn is_root() -> bool {
    std::process::Command::new("id")
        .arg("-u")
        .output()
        .is_ok_and(|o| String::from_utf8_lossy(&o.stdout).trim() == "0")
}

#[test]
#[cfg(unix)]
fn an_input_behind_a_closed_folder_is_named_as_the_input() {
    use std::os::unix::fs::PermissionsExt;
    let mode =
        |p: &Path, m: u32| std::fs::set_permissions(p, std::fs::Permissions::from_mode(m)).unwrap();
    let d = common::tempdir();
    let cube = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/cube-noisy.obj");
    let private = d.path().join("private");
    std::fs::create_dir(&private).unwrap();
    std::fs::copy(&cube, private.join("in")).unwrap();
    let other = d.path().join("ok.obj");
    std::fs::copy(&cube, &other).unwrap();
    let outdir = d.path().join("out");
    std::fs::create_dir(&outdir).unwrap();
    // Root enters any folder: the command then runs as `nobody` (setpriv), for whom the
    // test folder is open, the output folder writable and `private` closed.
    let root = is_root();
    if root {
        mode(d.path(), 0o755);
        mode(&outdir, 0o777);
        mode(&other, 0o644);
    }
    mode(&private, 0o000);
    let run = |args: &[&std::ffi::OsStr]| {
        let mut c = if root {
            let mut c = std::process::Command::new("setpriv");
            c.args(["--reuid=65534", "--regid=65534", "--clear-groups"])
                .arg(env!("CARGO_BIN_EXE_fcl-gpu"));
            c
        } else {
            common::bin()
        };
        c.args(args).env("HOME", d.path()).output().unwrap()
    };
    let input = private.join("in");
    let out_arg = format!("{}/", outdir.display());
    let r = run(&[
        "denoise".as_ref(),
        input.as_os_str(),
        "-o".as_ref(),
        out_arg.as_ref(),
    ]);
    let err = String::from_utf8_lossy(&r.stderr).to_string();
    // A batch row says the same, and the batch goes on.
    let rb = run(&[
        "denoise".as_ref(),
        "--method".as_ref(),
        "taubin".as_ref(),
        input.as_os_str(),
        other.as_os_str(),
        "-o".as_ref(),
        outdir.as_os_str(),
    ]);
    let errb = String::from_utf8_lossy(&rb.stderr).to_string();
    mode(&private, 0o755);
    if root && err.contains("setpriv") {
        common::skip(&format!("cannot drop to nobody: {err}"));
        return;
    }
    assert_eq!(r.status.code(), Some(1), "{err}");
    let want = format!("cannot read {}: permission denied", input.display());
    assert!(err.contains(&want), "{err}");
    assert!(errb.contains(&want), "{errb}");
    assert!(outdir.join("ok.obj").exists(), "the batch went on: {errb}");
}
