//! Mutation fuzzing of every reader (OBJ, PLY ASCII and binary, OFF, STL, glTF/GLB, the
//! safetensors model), run inside `cargo test`.
//!
//! Each target starts from valid files built in code and applies random byte-level and
//! token-level mutations (bit flips, "interesting" integers over header words, huge counts
//! in text, truncation, spliced and duplicated ranges). Every input must come back as `Ok`
//! or `Err` — no panic — within [`TIME_LIMIT`] (the best of three tries, so a busy machine
//! does not fail it), and the reader's peak heap use (counted per
//! thread by the allocator below) must stay within [`budget`] of the input size.
//!
//! `cargo test --test fuzz_readers` runs [`DEFAULT_ITERS`] inputs per target (seeded, so CI
//! sees the same inputs each time). For a long run:
//!
//! ```sh
//! FCL_FUZZ_SECS=600 FCL_FUZZ_SEED=$RANDOM cargo test --release --test fuzz_readers -- --nocapture
//! ```
//!
//! A failing input is saved under `target/fuzz-failures/` to reproduce it.

mod common;

use common::gltf_doc::{octa_doc, Doc, FLOAT, U32};
use fcl_gpu::{io, io::Format, procedural, rng::Rng};
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::time::{Duration, Instant};

/// Inputs per target in a plain `cargo test`.
const DEFAULT_ITERS: usize = 400;
/// Longest any one input may take.
const TIME_LIMIT: Duration = Duration::from_secs(1);

/// Peak heap a read may use for an input of `len` bytes: the file's bytes are kept for the
/// rewrite, and each vertex or triangle costs some tens of bytes (positions, spans, weld map,
/// faces) while needing at least 6 bytes of file, so O(file size) with a constant of 64, plus
/// a fixed 8 MiB for the readers' own tables (the glTF document model, safetensors header).
fn budget(len: usize) -> usize {
    64 * len + (8 << 20)
}

thread_local! {
    static CUR: Cell<isize> = const { Cell::new(0) };
    static PEAK: Cell<isize> = const { Cell::new(0) };
}

/// The system allocator, counting live and peak bytes per thread.
struct Counting;

fn add(n: isize) {
    let _ = CUR.try_with(|c| {
        let v = c.get() + n;
        c.set(v);
        let _ = PEAK.try_with(|p| p.set(p.get().max(v)));
    });
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        add(l.size() as isize);
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        add(-(l.size() as isize));
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, new: usize) -> *mut u8 {
        add(new as isize - l.size() as isize);
        unsafe { System.realloc(p, l, new) }
    }
}

#[global_allocator]
static ALLOC: Counting = Counting;

/// Peak heap above the level at entry while running `f`.
fn peak_of<T>(f: impl FnOnce() -> T) -> (T, usize) {
    let base = CUR.with(Cell::get);
    PEAK.with(|p| p.set(base));
    let r = f();
    (r, (PEAK.with(Cell::get) - base).max(0) as usize)
}

/// How a target reads its input.
#[derive(Clone, Copy)]
enum Reader {
    Mesh(Format),
    Model,
}

impl Reader {
    /// Reads; `Ok(true)` for a file accepted, `Ok(false)` for a clean error.
    fn run(self, bytes: &[u8], base: &std::path::Path) -> bool {
        self.result(bytes, base).is_ok()
    }

    fn result(self, bytes: &[u8], base: &std::path::Path) -> fcl_gpu::Result<()> {
        match self {
            Reader::Mesh(f) => io::read_bytes(bytes, f, Some(base)).map(|_| ()),
            Reader::Model => fcl_gpu::net::Model::from_safetensors(bytes).map(|_| ()),
        }
    }
}

const INTERESTING: [u32; 10] = [
    0,
    1,
    3,
    0x7f,
    0xff,
    0xffff,
    0x7fff_ffff,
    0x8000_0000,
    0xffff_fffe,
    0xffff_ffff,
];
const TEXT_NUMBERS: [&str; 11] = [
    "0",
    "-1",
    "3",
    "4294967296",
    "18446744073709551615",
    "99999999999999999999999",
    "1e308",
    "-1e-45",
    "nan",
    "inf",
    "0x10",
];

/// One random mutation of `b` in place.
fn mutate(b: &mut Vec<u8>, rng: &mut Rng) {
    let len = b.len().max(1);
    match rng.below(9) {
        0 if !b.is_empty() => {
            let i = rng.below(b.len());
            b[i] ^= 1 << rng.below(8);
        }
        1 if !b.is_empty() => {
            let i = rng.below(b.len());
            b[i] = rng.next_u64() as u8;
        }
        2 if b.len() >= 4 => {
            // An interesting word over a (likely) header field.
            let i = rng.below(b.len() - 3);
            let v = INTERESTING[rng.below(INTERESTING.len())];
            b[i..i + 4].copy_from_slice(&v.to_le_bytes());
        }
        3 => {
            // A digit run in text replaced by an extreme number.
            let starts: Vec<usize> = (0..b.len())
                .filter(|&i| b[i].is_ascii_digit() && (i == 0 || !b[i - 1].is_ascii_digit()))
                .collect();
            if let Some(&s) = starts.get(rng.below(starts.len().max(1))) {
                let mut e = s;
                while e < b.len() && (b[e].is_ascii_digit() || b[e] == b'.') {
                    e += 1;
                }
                let n = TEXT_NUMBERS[rng.below(TEXT_NUMBERS.len())];
                b.splice(s..e, n.bytes());
            }
        }
        4 => b.truncate(rng.below(len)),
        5 => {
            let i = rng.below(len);
            let n = rng.below(16) + 1;
            let ins: Vec<u8> = (0..n).map(|_| rng.next_u64() as u8).collect();
            b.splice(i.min(b.len())..i.min(b.len()), ins);
        }
        6 if !b.is_empty() => {
            let i = rng.below(b.len());
            let n = rng.below((b.len() - i).min(64)) + 1;
            b.drain(i..i + n);
        }
        7 if !b.is_empty() => {
            // Duplicate a range somewhere else (repeats records, tokens, JSON members).
            let i = rng.below(b.len());
            let n = rng.below((b.len() - i).min(256)) + 1;
            let chunk = b[i..i + n].to_vec();
            let at = rng.below(b.len());
            b.splice(at..at, chunk);
        }
        _ if b.len() >= 8 => {
            let i = rng.below(b.len() - 7);
            let v = [u64::MAX, 1 << 40, 1 << 62, u32::MAX as u64 + 1][rng.below(4)];
            b[i..i + 8].copy_from_slice(&v.to_le_bytes());
        }
        _ => b.push(b'0'),
    }
}

/// Fuzzes one reader from its seeds; panics with a summary on any failure.
fn fuzz(name: &str, reader: Reader, seeds: Vec<Vec<u8>>) {
    let secs: Option<u64> = std::env::var("FCL_FUZZ_SECS")
        .ok()
        .and_then(|s| s.parse().ok());
    let seed: u64 = std::env::var("FCL_FUZZ_SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(0);
    let mut rng = Rng::new(seed ^ name.bytes().fold(7u64, |h, c| h * 31 + c as u64));
    let dir = common::tempdir();
    // Every seed must be a valid file: the mutations start from something the reader takes.
    for s in &seeds {
        if let Err(e) = reader.result(s, dir.path()) {
            panic!("{name}: a seed is not accepted: {e}");
        }
    }
    // Inputs that failed before (saved below) are replayed first, when there are any.
    let saved = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("../fuzz-failures");
    let mut replayed = 0;
    for e in std::fs::read_dir(&saved).into_iter().flatten().flatten() {
        let fname = e.file_name().to_string_lossy().into_owned();
        if fname.rsplit_once('-').is_some_and(|(n, _)| n == name) {
            let input = std::fs::read(e.path()).unwrap();
            let r = std::panic::catch_unwind(|| reader.run(&input, dir.path()));
            assert!(
                r.is_ok(),
                "{name}: saved input {} still panics",
                e.path().display()
            );
            replayed += 1;
        }
    }
    if replayed > 0 {
        eprintln!("fuzz {name}: {replayed} saved inputs replayed without a panic");
    }
    let t0 = Instant::now();
    let (mut runs, mut accepted, mut worst_ratio, mut slowest) =
        (0usize, 0usize, 0f64, Duration::ZERO);
    let mut failures: Vec<String> = Vec::new();
    loop {
        let done = match secs {
            Some(s) => t0.elapsed() >= Duration::from_secs(s),
            None => runs >= DEFAULT_ITERS,
        };
        if done || failures.len() >= 5 {
            break;
        }
        let mut input = seeds[rng.below(seeds.len())].clone();
        for _ in 0..rng.below(4) + 1 {
            mutate(&mut input, &mut rng);
        }
        runs += 1;
        let t = Instant::now();
        let (r, peak) = peak_of(|| {
            std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                reader.run(&input, dir.path())
            }))
        });
        let mut took = t.elapsed();
        // A slow input is timed twice more: a real slowdown repeats, a descheduled thread
        // on a busy machine does not.
        for _ in 0..2 {
            if took <= TIME_LIMIT {
                break;
            }
            let t = Instant::now();
            let _ = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                reader.run(&input, dir.path())
            }));
            took = took.min(t.elapsed());
        }
        slowest = slowest.max(took);
        worst_ratio = worst_ratio.max(peak as f64 / input.len().max(1) as f64);
        let problem = match r {
            Err(_) => Some("panicked".to_string()),
            Ok(_) if took > TIME_LIMIT => Some(format!("took {took:?}")),
            Ok(_) if peak > budget(input.len()) => Some(format!(
                "peak heap {peak} B for {} B of input (budget {})",
                input.len(),
                budget(input.len())
            )),
            Ok(ok) => {
                accepted += ok as usize;
                None
            }
        };
        if let Some(p) = problem {
            let keep = std::path::Path::new(env!("CARGO_TARGET_TMPDIR"))
                .join("../fuzz-failures")
                .join(format!("{name}-{runs}.bin"));
            let _ = std::fs::create_dir_all(keep.parent().unwrap());
            let _ = std::fs::write(&keep, &input);
            failures.push(format!("{p} (input saved to {})", keep.display()));
        }
    }
    eprintln!(
        "fuzz {name}: {runs} inputs in {:.1} s, {accepted} accepted, slowest {slowest:?}, \
         worst peak heap {worst_ratio:.1} B per input byte, {} failures",
        t0.elapsed().as_secs_f64(),
        failures.len()
    );
    assert!(failures.is_empty(), "fuzz {name}:\n{}", failures.join("\n"));
}

fn plain(format: Format) -> Vec<u8> {
    io::write_plain(&procedural::sphere(1), format).unwrap()
}

#[test]
fn fuzz_obj() {
    let rich = b"# comment\nmtllib a.mtl\r\nv 0 0 0 1 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvn 0 0 1\ng side\nf 1/1/1 2/1/1 3/1/1 4/1/1\nf -4 -3 -2\nl 1 2\n".to_vec();
    fuzz(
        "obj",
        Reader::Mesh(Format::Obj),
        vec![plain(Format::Obj), rich],
    );
}

#[test]
fn fuzz_ply_binary() {
    fuzz(
        "ply-binary",
        Reader::Mesh(Format::Ply),
        vec![plain(Format::Ply)],
    );
}

#[test]
fn fuzz_ply_ascii() {
    let s = b"ply\nformat ascii 1.0\ncomment x\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\nproperty float nx\nproperty float ny\nproperty float nz\nproperty uchar red\nelement face 2\nproperty list uchar int vertex_indices\nelement edge 1\nproperty int a\nend_header\n0 0 0 0 0 1 9\n1 0 0 0 0 1 9\n1 1 0 0 0 1 9\n0 1 0 0 0 1 9\n3 0 1 2\n3 0 2 3\n7\n".to_vec();
    fuzz("ply-ascii", Reader::Mesh(Format::Ply), vec![s]);
}

#[test]
fn fuzz_off() {
    let one_line = b"OFF 4 2 0 0 0 0 1 0 0 1 1 0 0 1 0 3 0 1 2 3 0 2 3".to_vec();
    let coff = b"COFF\n# c\n3 1 0\n0 0 0 1 0 0 1\n1 0 0 1 0 0 1\n0 1 0 1 0 0 1\n3 0 1 2\n".to_vec();
    fuzz(
        "off",
        Reader::Mesh(Format::Off),
        vec![plain(Format::Off), one_line, coff],
    );
}

#[test]
fn fuzz_stl() {
    let ascii = b"solid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\nendloop\nendfacet\nendsolid t\n".to_vec();
    fuzz(
        "stl",
        Reader::Mesh(Format::Stl),
        vec![plain(Format::Stl), ascii],
    );
}

/// glTF seeds: an indexed mesh with normals (GLB and embedded .gltf) and a sparse accessor.
fn gltf_seeds() -> (Vec<Vec<u8>>, Vec<Vec<u8>>) {
    let (d, _) = octa_doc();
    let m = procedural::octahedron(0, false);
    let mut s = Doc::new();
    let view = s.view(bytemuck::cast_slice(&m.positions), None, None);
    let iv = s.view(bytemuck::cast_slice(&[1u32, 4]), None, None);
    let vv = s.view(
        bytemuck::cast_slice(&[m.positions[1], m.positions[4]]),
        None,
        None,
    );
    let a = s.accessor(
        Some(view),
        0,
        FLOAT,
        m.positions.len(),
        "VEC3",
        Some(common::gltf_doc::bounds(&m.positions)),
    );
    s.json["accessors"][a]["sparse"] = serde_json::json!({
        "count": 2, "indices": { "bufferView": iv, "componentType": U32 }, "values": { "bufferView": vv }
    });
    let flat: Vec<u32> = m.faces.iter().flatten().copied().collect();
    let idx = s.indices(&flat);
    s.mesh(vec![
        serde_json::json!({ "attributes": { "POSITION": a }, "indices": idx }),
    ]);
    (vec![d.glb(), s.glb()], vec![d.gltf_embedded()])
}

#[test]
fn fuzz_glb() {
    fuzz("glb", Reader::Mesh(Format::Glb), gltf_seeds().0);
}

#[test]
fn fuzz_gltf() {
    fuzz("gltf", Reader::Mesh(Format::Gltf), gltf_seeds().1);
}

#[test]
fn fuzz_model() {
    use fcl_gpu::net::{Config, Model, Precision};
    let m = Model::init(Config::tiny(), 0).unwrap();
    fuzz(
        "model",
        Reader::Model,
        vec![
            m.to_safetensors(Precision::F16).unwrap(),
            m.to_safetensors(Precision::F32).unwrap(),
        ],
    );
}

/// The memory bound on real-sized files (the fuzz inputs are small, where the fixed part of
/// the budget dominates): every format, a 32k-face sphere, peak heap per input byte.
#[test]
fn large_valid_files_stay_within_the_budget() {
    let mesh = procedural::sphere(6);
    let dir = common::tempdir();
    for f in [
        Format::Obj,
        Format::Ply,
        Format::Off,
        Format::Stl,
        Format::Glb,
        Format::Gltf,
    ] {
        let bytes = io::write_plain(&mesh, f).unwrap();
        let (r, peak) = peak_of(|| io::read_bytes(&bytes, f, Some(dir.path())).map(|_| ()));
        r.unwrap();
        let ratio = peak as f64 / bytes.len() as f64;
        eprintln!(
            "{f:?}: {} B read with a peak heap of {peak} B ({ratio:.1} per byte)",
            bytes.len()
        );
        assert!(
            peak <= budget(bytes.len()),
            "{f:?}: {peak} B for {} B",
            bytes.len()
        );
    }
}
