//! The batch contract (docs/batch.md) and the output rule every command shares, through the
//! real binary: one output per input decided before any work, names byte-exact, concurrent
//! workers, skips that are re-checked, no command replacing a file it reads, every numeric
//! option checked when the command line is parsed, and one exit-code rule.

mod common;

use fcl_gpu::{io, noise, procedural};
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

/// A small noisy cube, different per `seed`.
fn write_sample(path: &Path, seed: u64) {
    let m = noise::add_noise(
        &procedural::cube(3),
        &noise::NoiseSpec {
            gaussian: 0.2,
            seed,
            ..Default::default()
        },
    );
    if let Some(d) = path.parent() {
        std::fs::create_dir_all(d).unwrap();
    }
    io::write_mesh(&m, path).unwrap();
}

/// Runs `cmd`, killing it after `secs` (a check that used to run for days must not hang
/// the suite): its output, or a panic saying it was still running.
fn run_within(mut cmd: Command, secs: u64) -> Output {
    let what = format!("{cmd:?}");
    let mut child = cmd
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let t = Instant::now();
    while child.try_wait().unwrap().is_none() {
        if t.elapsed() > Duration::from_secs(secs) {
            let _ = child.kill();
            let _ = child.wait();
            panic!("{what} still running after {secs} s");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    child.wait_with_output().unwrap()
}

fn fcl(args: &[&str]) -> Output {
    let mut c = common::bin();
    c.args(args);
    run_within(c, 120)
}

fn fcl_in(dir: &Path, args: &[&str]) -> Output {
    let mut c = common::bin();
    c.current_dir(dir).args(args);
    run_within(c, 120)
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// The `error:` lines of a run.
fn error_lines(o: &Output) -> Vec<String> {
    stderr(o)
        .lines()
        .filter(|l| l.starts_with("error:"))
        .map(str::to_owned)
        .collect()
}

/// Exit status 2 with exactly one line, `error: ...` (the command line was refused).
fn assert_refused(o: &Output, what: &str) {
    let err = stderr(o);
    assert_eq!(
        o.status.code(),
        Some(2),
        "{what}: want exit 2, got {:?}: {err}",
        o.status.code()
    );
    let lines: Vec<&str> = err.lines().filter(|l| !l.trim().is_empty()).collect();
    assert_eq!(lines.len(), 1, "{what}: want one line, got: {err}");
    assert!(lines[0].starts_with("error: "), "{what}: {err}");
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// The bytes a single-file Taubin denoise of `input` writes (the reference for batch rows).
fn reference(input: &Path, dir: &Path, name: &str) -> Vec<u8> {
    let ext = input.extension().unwrap().to_str().unwrap();
    let out = dir.join(format!("{name}.{ext}"));
    let mut c = common::bin();
    c.arg("denoise")
        .arg(input)
        .arg("-o")
        .arg(&out)
        .args(["--method", "taubin", "-q"]);
    let r = run_within(c, 120);
    assert!(r.status.success(), "{}", stderr(&r));
    std::fs::read(&out).unwrap()
}

// 1. Two inputs that map to one output name are refused before any work, naming both.
#[test]
fn colliding_outputs_are_refused_up_front_naming_both_inputs() {
    let d = common::tempdir();
    let (mon, tue, out) = (
        d.path().join("mon"),
        d.path().join("tue"),
        d.path().join("out"),
    );
    write_sample(&mon.join("a.obj"), 1);
    write_sample(&tue.join("a.obj"), 2);
    for force in [false, true] {
        let mut args = vec![
            "denoise",
            s(&mon),
            s(&tue),
            "-o",
            s(&out),
            "--method",
            "taubin",
        ];
        if force {
            args.push("--force");
        }
        let r = fcl(&args);
        assert_refused(&r, "collision");
        let e = &error_lines(&r)[0];
        assert!(
            e.contains(s(&mon.join("a.obj"))) && e.contains(s(&tue.join("a.obj"))),
            "names both inputs: {e}"
        );
        assert!(!out.join("a.obj").exists(), "nothing written");
    }
    // Two shards of a job array, each holding one of the two: refused too.
    for i in 0..2 {
        let shard = format!("{i}/2");
        let r = fcl(&[
            "denoise",
            s(&mon),
            s(&tue),
            "-o",
            s(&out),
            "--shard",
            &shard,
            "--method",
            "taubin",
        ]);
        assert_refused(&r, &format!("collision across shards, part {shard}"));
    }
    assert!(!out.join("a.obj").exists(), "nothing written");
}

// 1. The same folder named twice is one batch: each mesh once.
#[test]
fn the_same_folder_named_twice_denoises_each_mesh_once() {
    let d = common::tempdir();
    let (input, out) = (d.path().join("in"), d.path().join("out"));
    write_sample(&input.join("a.obj"), 1);
    write_sample(&input.join("b.obj"), 2);
    let again = input.join("..").join("in");
    let r = fcl(&[
        "denoise",
        s(&input),
        s(&again),
        "-o",
        s(&out),
        "--method",
        "taubin",
    ]);
    assert!(r.status.success(), "{}", stderr(&r));
    assert!(
        stderr(&r).contains("2 denoised, 0 skipped, 0 failed"),
        "{}",
        stderr(&r)
    );
    for m in ["a.obj", "b.obj"] {
        assert_eq!(
            std::fs::read(out.join(m)).unwrap(),
            reference(&input.join(m), d.path(), &format!("ref-{m}"))
        );
    }
    // a.obj beside a.ply: two outputs, each its own.
    write_sample(&input.join("a.ply"), 3);
    let r = fcl(&["denoise", s(&input), "--method", "taubin", "--force"]);
    assert!(r.status.success(), "{}", stderr(&r));
    assert_eq!(
        std::fs::read(input.join("a-denoised.ply")).unwrap(),
        reference(&input.join("a.ply"), d.path(), "ref-a-ply")
    );
    assert_eq!(
        std::fs::read(input.join("a-denoised.obj")).unwrap(),
        reference(&input.join("a.obj"), d.path(), "ref-a-obj")
    );
}

// 2. Names that are not UTF-8 keep their bytes, in outputs and temporary files alike.
#[cfg(unix)]
#[test]
fn names_that_are_not_utf8_get_outputs_of_their_own() {
    use std::ffi::OsStr;
    use std::os::unix::ffi::OsStrExt;
    let d = common::tempdir();
    let input = d.path().join("in");
    let names: Vec<&[u8]> = vec![b"\xff1.obj", b"\xfe2.obj", b"\xff\xfe3.obj", b"\xfd4.obj"];
    let mut refs = Vec::new();
    for (k, n) in names.iter().enumerate() {
        let p = input.join(OsStr::from_bytes(n));
        write_sample(&p, k as u64 + 1);
        refs.push(reference(&p, d.path(), &format!("ref{k}")));
    }
    // Beside the inputs: `<stem>-denoised.obj`, byte for byte.
    let r = fcl(&["denoise", s(&input), "--method", "taubin"]);
    assert!(r.status.success(), "{}", stderr(&r));
    for (n, want) in names.iter().zip(&refs) {
        let stem = &n[..n.len() - 4];
        let out = input.join(OsStr::from_bytes(&[stem, b"-denoised.obj"].concat()));
        assert_eq!(&std::fs::read(&out).unwrap(), want, "{out:?}");
    }
    // Into a folder, in parallel: each output holds its own input's result.
    let out = d.path().join("out");
    let r = fcl(&["denoise", s(&input), "-o", s(&out), "--method", "taubin"]);
    assert!(r.status.success(), "{}", stderr(&r));
    for (n, want) in names.iter().zip(&refs) {
        assert_eq!(
            &std::fs::read(out.join(OsStr::from_bytes(n))).unwrap(),
            want
        );
    }
}

// 2. A newline in a name does not split the error line or the summary table.
#[test]
fn a_newline_in_a_name_stays_on_one_line() {
    let d = common::tempdir();
    let input = d.path().join("in");
    write_sample(&input.join("good.obj"), 1);
    std::fs::write(input.join("bad\nname.obj"), b"v 1 2\nf 1 2 3\n").unwrap();
    let r = fcl(&[
        "denoise",
        s(&input),
        "-o",
        s(&d.path().join("out")),
        "--method",
        "taubin",
    ]);
    assert_eq!(r.status.code(), Some(1), "{}", stderr(&r));
    let err = stderr(&r);
    let errors = error_lines(&r);
    assert_eq!(errors.len(), 2, "one per failed mesh plus the count: {err}");
    assert!(errors[0].contains("bad\\nname.obj"), "{err}");
    for line in err.lines() {
        assert!(
            !line.starts_with("name.obj"),
            "a name split the output: {err}"
        );
        if line.starts_with('|') {
            assert!(line.ends_with('|'), "a table row split: {line:?}");
        }
    }
}

// 3. An unreadable folder fails alone; the rest of the batch is denoised.
#[cfg(unix)]
#[test]
fn an_unreadable_folder_fails_alone() {
    let d = common::tempdir();
    let input = d.path().join("in");
    write_sample(&input.join("a.obj"), 1);
    // A folder whose path is longer than the system allows (this fails even for root,
    // which a folder of mode 000 does not): two chains of 12 folders, each path short enough
    // to make, one moved into the other.
    let chain = |root: &Path| -> PathBuf {
        (0..12).fold(root.to_path_buf(), |p, _| p.join("d".repeat(200)))
    };
    let a = chain(&input.join("deep"));
    std::fs::create_dir_all(&a).unwrap();
    let b_root = d.path().join("b");
    std::fs::create_dir_all(chain(&b_root)).unwrap();
    std::fs::rename(&b_root, a.join("b")).unwrap();
    let out = d.path().join("out");
    let r = fcl(&["denoise", s(&input), "-o", s(&out), "--method", "taubin"]);
    let err = stderr(&r);
    assert_eq!(r.status.code(), Some(1), "{err}");
    assert!(
        out.join("a.obj").exists(),
        "the readable mesh is denoised: {err}"
    );
    assert!(err.contains("1 denoised, 0 skipped, 1 failed"), "{err}");
}

// 4. Two workers sharing an output folder: both succeed, every output is right.
#[test]
fn concurrent_workers_sharing_an_output_folder_both_succeed() {
    let d = common::tempdir();
    let input = d.path().join("in");
    let mut refs = Vec::new();
    for k in 0..12 {
        let p = input.join(format!("m{k}.obj"));
        write_sample(&p, k + 1);
        refs.push(reference(&p, d.path(), &format!("ref{k}")));
    }
    let out = d.path().join("out");
    for round in 0..6 {
        let _ = std::fs::remove_dir_all(&out);
        let workers: Vec<_> = (0..2)
            .map(|_| {
                common::bin()
                    .args([
                        "denoise",
                        s(&input),
                        "-o",
                        s(&out),
                        "--method",
                        "taubin",
                        "-q",
                    ])
                    .stderr(Stdio::piped())
                    .spawn()
                    .unwrap()
            })
            .collect();
        for w in workers {
            let o = w.wait_with_output().unwrap();
            assert!(o.status.success(), "round {round}: {}", stderr(&o));
        }
        for (k, want) in refs.iter().enumerate() {
            assert_eq!(&std::fs::read(out.join(format!("m{k}.obj"))).unwrap(), want);
        }
    }
}

// The skip re-check: an output this tool did not finish for this input is not trusted.
#[test]
fn a_skipped_output_is_rechecked() {
    let d = common::tempdir();
    let input = d.path().join("in");
    write_sample(&input.join("a.obj"), 1);
    write_sample(&input.join("b.obj"), 2);
    let out = d.path().join("out");
    let run = || fcl(&["denoise", s(&input), "-o", s(&out), "--method", "taubin"]);
    assert!(run().status.success());
    let good = std::fs::read(out.join("a.obj")).unwrap();
    let r = run();
    assert!(
        stderr(&r).contains("0 denoised, 2 skipped, 0 failed"),
        "{}",
        stderr(&r)
    );
    // A truncated output (a clash, a disk that filled up) is redone, not trusted.
    std::fs::write(out.join("a.obj"), &good[..good.len() / 2]).unwrap();
    let r = run();
    assert!(r.status.success(), "{}", stderr(&r));
    assert!(
        stderr(&r).contains("1 denoised, 1 skipped, 0 failed"),
        "{}",
        stderr(&r)
    );
    assert_eq!(std::fs::read(out.join("a.obj")).unwrap(), good);
    // An input changed since: its output is redone.
    std::thread::sleep(Duration::from_millis(20));
    write_sample(&input.join("b.obj"), 7);
    let r = run();
    assert!(
        stderr(&r).contains("1 denoised, 1 skipped, 0 failed"),
        "{}",
        stderr(&r)
    );
    assert_eq!(
        std::fs::read(out.join("b.obj")).unwrap(),
        reference(&input.join("b.obj"), d.path(), "ref-b")
    );
    // A file this tool did not write is neither trusted nor replaced without --force.
    let foreign = out.join("c.obj");
    write_sample(&input.join("c.obj"), 3);
    std::fs::write(&foreign, b"# mine\n").unwrap();
    let r = run();
    assert_eq!(r.status.code(), Some(1), "{}", stderr(&r));
    assert!(stderr(&r).contains("--force"), "{}", stderr(&r));
    assert_eq!(std::fs::read(&foreign).unwrap(), b"# mine\n");
    // Other settings than the ones that made an output: not a silent skip.
    let r = fcl(&[
        "denoise",
        s(&input),
        "-o",
        s(&out),
        "--method",
        "taubin",
        "--steps",
        "3",
    ]);
    assert_eq!(r.status.code(), Some(1), "{}", stderr(&r));
    assert!(stderr(&r).contains("other settings"), "{}", stderr(&r));
}

// 5. No command replaces a file it reads, even with --force.
#[test]
fn no_command_replaces_a_file_it_reads() {
    let d = common::tempdir();
    let dir = d.path();
    let mesh = dir.join("in.obj");
    write_sample(&mesh, 1);
    let clean = dir.join("clean.obj");
    io::write_mesh(&procedural::cube(3), &clean).unwrap();
    let data = dir.join("data");
    write_sample(&data.join("a.obj"), 2);
    let csv = dir.join("run.csv");
    std::fs::write(
        &csv,
        format!(
            "{}\n1,1,0.001,0.1,0,0,0.1,5.0,100.0\n",
            fcl_gpu::train::checkpoint::CSV_HEADER
        ),
    )
    .unwrap();
    let model = dir.join("m.safetensors");
    let r = fcl(&["model", "init", "--config", "tiny", "-o", s(&model), "-q"]);
    assert!(r.status.success(), "{}", stderr(&r));
    let keep = |p: &Path| std::fs::read(p).unwrap();
    let before: Vec<(PathBuf, Vec<u8>)> = [&mesh, &clean, &data.join("a.obj"), &csv, &model]
        .iter()
        .map(|p| (p.to_path_buf(), keep(p)))
        .collect();
    let data_mesh = data.join("a.obj");
    let cases: Vec<Vec<&str>> = vec![
        vec!["render", s(&mesh), "-o", s(&mesh), "--force"],
        vec![
            "render",
            s(&mesh),
            "--clean",
            s(&clean),
            "-o",
            s(&clean),
            "--force",
        ],
        vec![
            "train",
            "--data",
            s(&data),
            "--config",
            "tiny",
            "--epochs",
            "0,0,1",
            "--samples",
            "4",
            "--no-val",
            "--out",
            s(&data_mesh),
            "--force",
        ],
        vec!["plot", s(&csv), "-o", s(&csv), "--force"],
        vec!["noise", s(&mesh), "-o", s(&mesh), "--force"],
        vec!["model", "convert", s(&model), "-o", s(&model), "--force"],
        vec![
            "model",
            "graft",
            s(&mesh),
            "--from",
            s(&model),
            "--module",
            "noise",
            "-o",
            s(&model),
            "--force",
        ],
        vec![
            "model",
            "init",
            "--config",
            s(&csv),
            "-o",
            s(&csv),
            "--force",
        ],
    ];
    for c in &cases {
        let r = fcl(c);
        assert!(!r.status.success(), "{c:?} succeeded");
        for (p, b) in &before {
            assert_eq!(&keep(p), b, "{c:?} changed {}", p.display());
        }
    }
    // plot has --force, and without it refuses to replace a file.
    let png = dir.join("keep.png");
    std::fs::write(&png, b"mine").unwrap();
    let r = fcl(&["plot", s(&csv), "-o", s(&png)]);
    assert!(
        !r.status.success() && stderr(&r).contains("--force"),
        "{}",
        stderr(&r)
    );
    assert_eq!(keep(&png), b"mine");
    let r = fcl(&["plot", s(&csv), "-o", s(&png), "--force", "-q"]);
    assert!(r.status.success(), "{}", stderr(&r));
}

// 5b. An output path through a folder that does not exist yet cannot name the input.
#[test]
fn an_output_through_a_missing_folder_cannot_replace_the_input() {
    let d = common::tempdir();
    let mesh = d.path().join("in.obj");
    write_sample(&mesh, 1);
    let before = std::fs::read(&mesh).unwrap();
    let r = fcl_in(
        d.path(),
        &[
            "denoise",
            "in.obj",
            "-o",
            "./sub/../in.obj",
            "--force",
            "--method",
            "taubin",
        ],
    );
    assert!(!r.status.success(), "{}", stderr(&r));
    assert!(stderr(&r).contains("input"), "{}", stderr(&r));
    assert_eq!(std::fs::read(&mesh).unwrap(), before);
}

// 6, 7, 9. Every numeric option is checked when the command line is parsed.
#[test]
fn bad_numbers_are_refused_before_any_work() {
    let d = common::tempdir();
    let dir = d.path();
    let mesh = dir.join("in.obj");
    write_sample(&mesh, 1);
    let data = dir.join("data");
    write_sample(&data.join("a.obj"), 2);
    let out = dir.join("out.obj");
    let png = dir.join("out.png");
    let model = dir.join("m.safetensors");
    let m = s(&mesh);
    let train = |extra: &[&'static str]| -> Vec<String> {
        let mut v: Vec<String> = ["train", "--data", s(&data), "--config", "tiny", "--no-val"]
            .iter()
            .map(|x| x.to_string())
            .collect();
        v.extend(["--out".to_string(), s(&model).to_string()]);
        v.extend(extra.iter().map(|x| x.to_string()));
        v
    };
    let den = |extra: &[&str]| -> Vec<String> {
        let mut v: Vec<String> = vec!["denoise".into(), m.into(), "-o".into(), s(&out).into()];
        v.extend(extra.iter().map(|x| x.to_string()));
        v
    };
    let eval = |extra: &[&str]| -> Vec<String> {
        let mut v: Vec<String> = vec!["eval".into(), "--clean".into(), s(&data).into()];
        v.extend(extra.iter().map(|x| x.to_string()));
        v
    };
    let render = |extra: &[&str]| -> Vec<String> {
        let mut v: Vec<String> = vec!["render".into(), m.into(), "-o".into(), s(&png).into()];
        v.extend(extra.iter().map(|x| x.to_string()));
        v
    };
    let mut cases: Vec<Vec<String>> = Vec::new();
    for lr in ["NaN", "inf", "1e30", "0", "-1"] {
        cases.push(train(&["--lr", lr]));
    }
    for p in ["2", "NaN", "-1", "inf"] {
        cases.push(train(&["--impulsive", p]));
        cases.push(eval(&["--noise", "0.2", "--impulsive", p]));
    }
    cases.push(train(&["--epochs", "18446744073709551615,0,0"]));
    cases.push(train(&["--epochs", "1,1"]));
    cases.push(train(&["--batch", "0"]));
    for v in ["NaN,NaN", "1e309,0", "inf,0", "0,NaN"] {
        cases.push(render(&["--view", v]));
    }
    for v in ["NaN", "0", "-1", "inf"] {
        cases.push(render(&["--max-deg", v]));
    }
    cases.push(render(&["--size", "0"]));
    cases.push(den(&["--passes", "1000000"]));
    cases.push(den(&["--vertex-iters", "1000000000000"]));
    cases.push(den(&["--relax", "1000000000000"]));
    for t in ["NaN", "-0.1", "0.6", "inf"] {
        cases.push(den(&["--tangential", t]));
        cases.push(eval(&[
            "--noise",
            "0.2",
            "--methods",
            "fcl",
            "--tangential",
            t,
        ]));
    }
    cases.push(den(&["--method", "bnf", "--normal-iters", "1000000000000"]));
    cases.push(den(&["--method", "taubin", "--steps", "1000000000000"]));
    cases.push(den(&["--method", "taubin", "--lambda", "NaN"]));
    cases.push(den(&[
        "--method", "taubin", "--lambda", "0.5", "--mu", "-0.4",
    ]));
    cases.push(eval(&[
        "--noise",
        "0.2",
        "--passes",
        "1000000",
        "--methods",
        "fcl",
    ]));
    cases.push(vec![
        "gpu-report".into(),
        "--peak-gflops".into(),
        "-1".into(),
    ]);
    cases.push(vec![
        "noise".into(),
        m.into(),
        "-o".into(),
        s(&out).into(),
        "--gaussian".into(),
        "NaN".into(),
    ]);
    for c in &cases {
        let args: Vec<&str> = c.iter().map(String::as_str).collect();
        let r = fcl(&args);
        assert_refused(&r, &format!("{args:?}"));
        for p in [&out, &png, &model] {
            assert!(!p.exists(), "{args:?} wrote {}", p.display());
        }
    }
    // A folder with no meshes is an error, not an empty table.
    let empty = dir.join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    let r = fcl(&[
        "eval",
        "--clean",
        s(&empty),
        "--noise",
        "0.2",
        "--methods",
        "bnf",
    ]);
    assert_eq!(r.status.code(), Some(1), "{}", stderr(&r));
    assert!(stderr(&r).contains("no meshes"), "{}", stderr(&r));
}

// 8. Configs, CSVs and models are read as bounded regular files: a device is refused.
#[cfg(unix)]
#[test]
fn devices_are_refused_for_every_file_read() {
    let d = common::tempdir();
    let dir = d.path();
    let data = dir.join("data");
    write_sample(&data.join("a.obj"), 2);
    let m = dir.join("m.safetensors");
    let mesh = data.join("a.obj");
    let (png, obj) = (dir.join("p.png"), dir.join("o.obj"));
    let cases: Vec<Vec<&str>> = vec![
        vec!["plot", "/dev/zero", "-o", s(&png)],
        vec!["model", "init", "--config", "/dev/zero", "-o", s(&m)],
        vec![
            "train",
            "--data",
            s(&data),
            "--config",
            "/dev/zero",
            "--out",
            s(&m),
            "--no-val",
        ],
        vec![
            "train",
            "--data",
            s(&data),
            "--resume",
            "/dev/zero",
            "--out",
            s(&m),
        ],
        vec!["denoise", s(&mesh), "-o", s(&obj), "--model", "/dev/zero"],
        vec!["model", "info", "/dev/zero"],
    ];
    for c in &cases {
        let mut cmd = common::bin();
        cmd.args(c);
        let r = run_within(cmd, 20);
        assert_eq!(r.status.code(), Some(1), "{c:?}: {}", stderr(&r));
        assert!(
            stderr(&r).contains("not a regular file"),
            "{c:?}: {}",
            stderr(&r)
        );
    }
}

// Beyond the list: an output path that names a device or pipe is never replaced by a file.
#[cfg(unix)]
#[test]
fn an_output_never_replaces_a_pipe_or_folder() {
    use std::os::unix::fs::FileTypeExt;
    let d = common::tempdir();
    let fifo = d.path().join("p.safetensors");
    assert!(Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .unwrap()
        .success());
    let folder = d.path().join("f.safetensors");
    std::fs::create_dir(&folder).unwrap();
    for out in [&fifo, &folder] {
        let r = fcl(&["model", "init", "--config", "tiny", "-o", s(out), "--force"]);
        assert_eq!(r.status.code(), Some(1), "{}", stderr(&r));
        assert!(stderr(&r).contains("not a regular file"), "{}", stderr(&r));
    }
    assert!(std::fs::symlink_metadata(&fifo)
        .unwrap()
        .file_type()
        .is_fifo());
    assert!(folder.is_dir());
}

// 10. An empty shard is a success with nothing to do.
#[test]
fn an_empty_shard_is_a_success() {
    let d = common::tempdir();
    let input = d.path().join("in");
    for k in 0..3 {
        write_sample(&input.join(format!("m{k}.obj")), k + 1);
    }
    let out = d.path().join("out");
    for i in 0..16 {
        let shard = format!("{i}/16");
        let r = fcl(&[
            "denoise",
            s(&input),
            "-o",
            s(&out),
            "--shard",
            &shard,
            "--method",
            "taubin",
        ]);
        assert!(r.status.success(), "shard {shard}: {}", stderr(&r));
        if i >= 3 {
            assert!(stderr(&r).contains("nothing to do"), "{}", stderr(&r));
        }
    }
    for k in 0..3 {
        assert!(out.join(format!("m{k}.obj")).is_file());
    }
}

// 11. A shard of one file with `-o FILE` writes that file.
#[test]
fn a_shard_of_one_file_writes_the_file_named() {
    let d = common::tempdir();
    let mesh = d.path().join("a.obj");
    write_sample(&mesh, 1);
    let out = d.path().join("x.obj");
    let r = fcl(&[
        "denoise",
        s(&mesh),
        "--shard",
        "0/1",
        "-o",
        s(&out),
        "--method",
        "taubin",
    ]);
    assert!(r.status.success(), "{}", stderr(&r));
    assert!(out.is_file(), "-o names a file");
    assert_eq!(
        std::fs::read(&out).unwrap(),
        reference(&mesh, d.path(), "ref")
    );
    let other = d.path().join("y.obj");
    let r = fcl(&[
        "denoise",
        s(&mesh),
        "--shard",
        "1/2",
        "-o",
        s(&other),
        "--method",
        "taubin",
    ]);
    assert!(r.status.success(), "{}", stderr(&r));
    assert!(!other.exists(), "the other shard has nothing to do");
}

// 12. eval pairs a result with the clean mesh whose whole name it carries.
#[test]
fn eval_pairs_by_the_longest_matching_name() {
    let d = common::tempdir();
    let (clean, den) = (d.path().join("clean"), d.path().join("den"));
    io::write_mesh(&procedural::cube(3), &clean.join("part.obj")).unwrap();
    io::write_mesh(&procedural::cube(4), &clean.join("part-lp.obj")).unwrap();
    io::write_mesh(&procedural::cube(2), &clean.join("lonely.obj")).unwrap();
    std::fs::create_dir_all(&den).unwrap();
    write_sample(&den.join("part-denoised.obj"), 1);
    let lp = noise::add_noise(
        &procedural::cube(4),
        &noise::NoiseSpec::default().with_seed(3),
    );
    io::write_mesh(&lp, &den.join("part-lp-denoised.obj")).unwrap();
    let r = fcl(&["eval", "--denoised", s(&den), "--clean", s(&clean)]);
    assert!(r.status.success(), "{}", stderr(&r));
    let table = String::from_utf8_lossy(&r.stdout).into_owned();
    let rows: Vec<&str> = table.lines().filter(|l| l.starts_with("| part")).collect();
    assert_eq!(rows.len(), 2, "{table}");
    assert!(
        rows.iter()
            .any(|l| l.starts_with("| part-denoised | part |")),
        "{table}"
    );
    assert!(
        rows.iter()
            .any(|l| l.starts_with("| part-lp-denoised | part-lp |")),
        "{table}"
    );
    assert!(
        stderr(&r).contains("lonely"),
        "a clean mesh without a result is named: {}",
        stderr(&r)
    );
}

// 13. One exit-code rule: 2 and one `error:` line for a refused command line, 1 and one
// `error:` line for work that failed.
#[test]
fn every_command_follows_one_exit_code_rule() {
    let d = common::tempdir();
    let mesh = d.path().join("in.obj");
    write_sample(&mesh, 1);
    for args in [
        vec!["denoise", s(&mesh), "--method", "nope"],
        vec!["denoise", s(&mesh), "--passes", "x"],
        vec!["denoise"],
        vec!["frobnicate"],
        vec!["render", s(&mesh)],
        vec!["train", "--epochs", "a,b,c"],
        vec!["eval", "--clean", s(&mesh), "--noise", "weird:1"],
    ] {
        assert_refused(&fcl(&args), &format!("{args:?}"));
    }
    let missing = d.path().join("missing.obj");
    for args in [
        vec!["denoise", s(&missing), "--method", "taubin"],
        vec!["noise", s(&missing), "-o", s(&d.path().join("n.obj"))],
        vec!["eval", "--denoised", s(&missing), "--clean", s(&mesh)],
        vec!["model", "info", s(&missing)],
    ] {
        let r = fcl(&args);
        assert_eq!(r.status.code(), Some(1), "{args:?}: {}", stderr(&r));
        let lines: Vec<String> = stderr(&r).lines().map(str::to_owned).collect();
        assert_eq!(lines.len(), 1, "{args:?}: {lines:?}");
        assert!(lines[0].starts_with("error: "), "{args:?}: {lines:?}");
    }
    // --help and --version are not errors.
    for args in [vec!["--help"], vec!["denoise", "--help"], vec!["--version"]] {
        assert!(fcl(&args).status.success(), "{args:?}");
    }
}
