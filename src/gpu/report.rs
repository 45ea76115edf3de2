//! One table that measures any GPU (`fcl-gpu gpu-report`, `scripts/gpu-report`): the GEMM
//! in each form with its share of the device's fp32 peak, whole denoises of procedural meshes
//! (`small` and `paper`, every kernel variant the device runs; GPU time from timestamps
//! beside wall time), GPU = CPU checks with the built-in model (f32 storage per variant, and
//! f16 where the device has it), and training samples/s. `quick` shrinks every size so the table
//! comes out in well under a minute on lavapipe (what CI runs); the full sizes (100k and 1M
//! faces) are for a real GPU (on lavapipe they would take hours).

use super::kernels::{Kernels, Program, Variant};
use super::ops::{gemm, gemm_flops, Gemm};
use super::{read_back, scratch, storage, GpuContext, GpuDenoiser};
use crate::net::{Act, Config, DenoiseOptions, Model, Precision, Stage};
use crate::train::adam::{AdamConfig, AdamState};
use crate::{cpu, metrics, noise, procedural, Error, Mesh, Result, Topology};
use std::sync::Arc;
use std::time::Instant;

/// The table's columns, in order.
pub const COLUMNS: [&str; 7] = [
    "what",
    "kernels",
    "size",
    "GPU time",
    "wall time",
    "rate",
    "share of fp32 peak",
];

/// What to measure.
#[derive(Clone, Debug, Default)]
pub struct ReportOptions {
    /// Small sizes (CI on lavapipe).
    pub quick: bool,
    /// The device's fp32 peak in GFLOP/s, when the built-in list does not know it.
    pub peak_gflops: Option<f64>,
}

/// One measured row.
#[derive(Clone, Debug)]
pub struct Row {
    /// What was measured.
    pub what: String,
    /// Kernel variant.
    pub kernels: String,
    /// Problem size.
    pub size: String,
    /// GPU seconds from timestamps, where the device has them.
    pub gpu_s: Option<f64>,
    /// Wall seconds.
    pub wall_s: f64,
    /// The rate (GFLOP/s, faces/s, samples/s) or the check's result.
    pub rate: String,
    /// Achieved / peak fp32 FLOP rate, where both are known.
    pub peak_share: Option<f64>,
}

/// The whole report.
#[derive(Clone, Debug)]
pub struct Report {
    /// The adapter, as `GpuContext::describe` gives it.
    pub adapter: String,
    /// fp32 peak used for the shares, GFLOP/s.
    pub peak_gflops: Option<f64>,
    /// The rows.
    pub rows: Vec<Row>,
}

impl Report {
    /// The report as a Markdown table headed by the adapter.
    pub fn table(&self) -> String {
        let mut s = header(&self.adapter, self.peak_gflops);
        for r in &self.rows {
            s += &r.line();
        }
        s
    }
}

/// The adapter, the peak and the table's head: what [`run`] emits before its first row.
fn header(adapter: &str, peak_gflops: Option<f64>) -> String {
    let peak = peak_gflops.map_or("unknown (pass --peak-gflops)".into(), |p| {
        format!("{p:.0} GFLOP/s")
    });
    let mut s = format!("adapter: {adapter}\nfp32 peak: {peak}\n\n");
    s += &format!("| {} |\n", COLUMNS.join(" | "));
    s += &format!("|{}\n", "---|".repeat(COLUMNS.len()));
    s
}

impl Row {
    /// The row as one Markdown table line.
    pub fn line(&self) -> String {
        let secs = |t: f64| {
            if t < 1.0 {
                format!("{:.1} ms", t * 1e3)
            } else {
                format!("{t:.2} s")
            }
        };
        let cells = [
            self.what.clone(),
            self.kernels.clone(),
            self.size.clone(),
            self.gpu_s.map_or("—".into(), secs),
            secs(self.wall_s),
            self.rate.clone(),
            self.peak_share
                .map_or("—".into(), |p| format!("{:.1}%", 100.0 * p)),
        ];
        format!("| {} |\n", cells.join(" | "))
    }
}

/// Nominal fp32 (non-tensor) peaks of some GPUs from their data sheets, GFLOP/s, matched on
/// the adapter name.
fn known_peak(name: &str) -> Option<f64> {
    let n = name.to_ascii_uppercase();
    let table = [
        ("H200", 66_900.0),
        ("H100 PCIE", 51_200.0),
        ("H100", 66_900.0),
        ("A100", 19_500.0),
        ("L40S", 91_600.0),
        ("L4", 30_300.0),
        ("RTX 4090", 82_600.0),
    ];
    table.iter().find(|(k, _)| n.contains(k)).map(|&(_, p)| p)
}

/// Runs every measurement on the adapter `GpuContext::new` picks; `progress` hears what runs
/// and `emit` gets the table as it grows (the head, then each row when measured), so a run
/// stopped part-way still leaves the rows it finished.
pub fn run(opts: &ReportOptions, progress: &dyn Fn(&str), emit: &dyn Fn(&str)) -> Result<Report> {
    let ctx = GpuContext::new()?;
    let peak = opts.peak_gflops.or_else(|| known_peak(&ctx.info.name));
    let share = |flops: f64, s: f64| peak.map(|p| flops / s / 1e9 / p);
    emit(&header(&ctx.describe(), peak));
    let mut rows = Rows {
        rows: Vec::new(),
        emit,
    };
    let features = ctx.device.features();
    let auto = Variant::for_adapter(&ctx.info, features);
    // Each variant the device runs, compiled once for every row that uses it.
    let sets: Vec<Arc<Kernels>> = Variant::ALL
        .iter()
        .filter(|v| v.available(features))
        .map(|&v| Arc::new(Kernels::with_variant(&ctx.device, v)))
        .collect();
    let gemms: &[(usize, usize, usize)] = if opts.quick {
        &[(2048, 64, 64)]
    } else {
        &[(65536, 128, 128), (16384, 512, 1024)]
    };
    // One GEMM row per GEMM form (the subgroup variant shares the tiled GEMM).
    for kernels in sets.iter().filter(|k| k.variant != Variant::Subgroup) {
        let v = kernels.variant;
        for &(m, k, n) in gemms {
            progress(&format!("GEMM {m}×{k}×{n}, {} kernels", v.name()));
            let s = gemm_seconds(&ctx, kernels, m, k, n)?;
            let f = gemm_flops(m, k, n);
            rows.push(Row {
                what: "GEMM".into(),
                kernels: v.name().into(),
                size: format!("{m}×{k}×{n}"),
                gpu_s: None,
                wall_s: s,
                rate: format!("{:.1} GFLOP/s", f / s / 1e9),
                peak_share: share(f, s),
            });
        }
    }
    // Cubes of 12 n² faces: 108 (quick; `paper` runs ~10 faces/s on lavapipe), ~100k, ~1M,
    // made once. The full run times every variant (what the per-patch and subgroup forms buy
    // on this device); the quick one the adapter's own.
    let sizes: &[usize] = if opts.quick { &[3] } else { &[91, 289] };
    let meshes: Vec<Mesh> = sizes.iter().map(|&n| noisy(&procedural::cube(n))).collect();
    for k in sets.iter().filter(|k| !opts.quick || k.variant == auto) {
        for cfg in [Config::small(), Config::paper()] {
            for mesh in &meshes {
                progress(&format!(
                    "denoise {} faces, {}, {} kernels",
                    mesh.num_faces(),
                    cfg.name,
                    k.variant.name()
                ));
                rows.push(denoise_row(&ctx, k, &cfg, mesh, &share)?);
            }
        }
    }
    // Every variant the device runs against the CPU: on a real GPU this is the check that the
    // forms lavapipe only proves correct are correct there too.
    for k in &sets {
        progress(&format!("GPU = CPU check, {} kernels", k.variant.name()));
        rows.push(check_row(&ctx, k, opts.quick, 0.01)?);
    }
    if ctx.device.features().contains(wgpu::Features::SHADER_F16) {
        progress("GPU f16 = CPU check");
        let f16 = Kernels::with_options(&ctx.device, auto, Precision::F16);
        rows.push(check_row(&ctx, &Arc::new(f16), opts.quick, 0.05)?);
    }
    progress("training");
    rows.push(train_row(&ctx, opts.quick)?);
    Ok(Report {
        adapter: ctx.describe(),
        peak_gflops: peak,
        rows: rows.rows,
    })
}

/// The rows so far; each one pushed is emitted at once.
struct Rows<'a> {
    rows: Vec<Row>,
    emit: &'a dyn Fn(&str),
}

impl Rows<'_> {
    fn push(&mut self, r: Row) {
        (self.emit)(&r.line());
        self.rows.push(r);
    }
}

fn noisy(clean: &Mesh) -> Mesh {
    noise::add_noise(clean, &"normal:0.2".parse().expect("a valid spec"))
}

/// Deterministic GEMM operands: x `[rows, k]` and W `[out, k]` with entries in about ±0.5.
pub fn gemm_operands(rows: usize, k: usize, out: usize) -> (Vec<f32>, Vec<f32>) {
    let x = (0..rows * k)
        .map(|i| ((i * 7919) % 97) as f32 * 0.01 - 0.5)
        .collect();
    let w = (0..out * k)
        .map(|i| ((i * 104729) % 89) as f32 * 0.01 - 0.4)
        .collect();
    (x, w)
}

/// Seconds of one `rows × k × out` GEMM (several replays in one submit, after a warm-up),
/// checked against the CPU on a sample of outputs first.
pub fn gemm_seconds(
    ctx: &GpuContext,
    kernels: &Kernels,
    rows: usize,
    k: usize,
    out: usize,
) -> Result<f64> {
    let d = &ctx.device;
    let (x, w) = gemm_operands(rows, k, out);
    let (xb, wb) = (storage(d, "report x", &x), storage(d, "report w", &w));
    let (yb, dummy) = (scratch(d, "report y", rows * out), scratch(d, "dummy", 4));
    let reps = 5;
    let mut prog = Program::new();
    let g = Gemm {
        x: &xb,
        x_stride: k,
        x_off: 0,
        k,
        w: &wb,
        w_stride: k,
        w_off: 0,
        bias: None,
        u: None,
        y: &yb,
        y_stride: out,
        y_off: 0,
        out,
        rows,
        act: Act::Linear,
        slope: 0.2,
    };
    gemm(kernels, d, &mut prog, &g, &dummy);
    let run = |times: usize| -> Result<f64> {
        let mut enc = d.create_command_encoder(&Default::default());
        {
            let mut pass = enc.begin_compute_pass(&Default::default());
            for _ in 0..times {
                kernels.run(&mut pass, &prog);
            }
        }
        let t = Instant::now();
        ctx.queue.submit([enc.finish()]);
        d.poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| Error::Gpu(e.to_string()))?;
        Ok(t.elapsed().as_secs_f64())
    };
    run(1)?;
    let y: Vec<f32> = read_back(d, &ctx.queue, &yb, rows * out)?;
    for i in (0..rows * out).step_by((rows * out / 97).max(1)) {
        let (r, o) = (i / out, i % out);
        let want: f32 = (0..k).map(|j| x[r * k + j] * w[o * k + j]).sum();
        if (y[i] - want).abs() > 1e-3 * want.abs().max(1.0) {
            return Err(Error::Gpu(format!("GEMM y[{r},{o}] = {} ≠ {want}", y[i])));
        }
    }
    Ok(run(reps)? / reps as f64)
}

fn denoise_row(
    ctx: &GpuContext,
    kernels: &Arc<Kernels>,
    cfg: &Config,
    mesh: &Mesh,
    share: &dyn Fn(f64, f64) -> Option<f64>,
) -> Result<Row> {
    let model = Model::init(cfg.clone(), 1)?;
    let mut g = GpuDenoiser::with_kernels(&ctx.device, &ctx.queue, kernels.clone(), &model)?;
    let timed = g.set_profiling(true);
    let prepared = g.prepare_owned(mesh)?;
    let opts = DenoiseOptions::plain();
    let t = Instant::now();
    g.denoise_prepared(mesh, &prepared, &opts)?;
    let wall = t.elapsed().as_secs_f64();
    let gpu_s = g.last_gpu_seconds().filter(|_| timed);
    let flops = prepared.flops_per_pass * opts.passes as f64;
    Ok(Row {
        what: format!("denoise `{}`", cfg.name),
        kernels: kernels.variant.name().into(),
        size: format!("{} faces", mesh.num_faces()),
        gpu_s,
        wall_s: wall,
        rate: format!("{:.0} faces/s", mesh.num_faces() as f64 / wall),
        peak_share: share(flops, gpu_s.unwrap_or(wall)),
    })
}

/// The built-in model's denoise against the CPU's f32: mean normal difference within `tol`
/// degrees.
fn check_row(ctx: &GpuContext, kernels: &Arc<Kernels>, quick: bool, tol: f64) -> Result<Row> {
    let model = Model::builtin();
    let mesh = noisy(&procedural::cube(if quick { 4 } else { 40 }));
    let mut g = GpuDenoiser::with_kernels(&ctx.device, &ctx.queue, kernels.clone(), &model)?;
    let opts = DenoiseOptions::plain();
    let t = Instant::now();
    let got = g.denoise(&mesh, &opts)?;
    let wall = t.elapsed().as_secs_f64();
    let (want, _) = cpu::denoise(&mesh, &Topology::new(&mesh), &model, &opts, &|_, _| {});
    let deg = metrics::angle_error(&got, &want).0;
    let verdict = if deg <= tol { "ok" } else { "FAILED" };
    let storage = match kernels.precision {
        Precision::F32 => "f32",
        Precision::F16 => "f16",
    };
    Ok(Row {
        what: format!("GPU {storage} = CPU (built-in model)"),
        kernels: kernels.variant.name().into(),
        size: format!("{} faces", mesh.num_faces()),
        gpu_s: None,
        wall_s: wall,
        rate: format!("{verdict}: normals {deg:.4}° apart (tolerance {tol}°)"),
        peak_share: None,
    })
}

fn train_row(ctx: &GpuContext, quick: bool) -> Result<Row> {
    use crate::train::data::{epoch_samples, instances, make_batch};
    let cfg = Config::small();
    let model = Model::init(cfg.clone(), 1)?;
    let levels = ["normal:0.2".parse().expect("a valid spec")];
    let clean = procedural::cube(if quick { 6 } else { 32 });
    let data = instances("cube", 0, &clean, &levels, 1, &cfg);
    let batch = if quick { 32 } else { 512 };
    let steps = if quick { 2 } else { 20 };
    let samples = epoch_samples(&data, batch * (steps + 1), 1, 2, 0);
    let batches: Vec<_> = samples
        .chunks(batch)
        .map(|c| make_batch(&data, c, &cfg))
        .collect();
    let adam = AdamState::new(&model);
    let mut tr =
        super::trainer::GpuTrainer::new(ctx.clone(), &model, &adam, AdamConfig::default(), batch)?;
    let (first, rest) = batches
        .split_first()
        .ok_or(Error::Invalid("no batches".into()))?;
    tr.step(&first.0, &first.1, Stage::Joint, 1e-4)?;
    let t = Instant::now();
    let mut n = 0;
    for (b, tg) in rest {
        tr.step(b, tg, Stage::Joint, 1e-4)?;
        n += b.valid.len();
    }
    let wall = t.elapsed().as_secs_f64();
    Ok(Row {
        what: "training `small`, stage 3".into(),
        kernels: Kernels::variant_for(&ctx.device).name().into(),
        size: format!("{} steps of {batch}", rest.len()),
        gpu_s: None,
        wall_s: wall,
        rate: format!("{:.0} samples/s", n as f64 / wall),
        peak_share: None,
    })
}
