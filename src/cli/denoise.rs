//! `fcl-gpu denoise`: BNF, Taubin or FCL on one mesh file, FCL on the GPU or the CPU.

use super::common::*;
use super::{Backend, DenoiseArgs, Method};
use crate::cpu;
use crate::filter::{self, BnfParams, TaubinParams};
use crate::gpu::GpuDenoiser;
use crate::net::{DenoiseOptions, Model, PassSignals};
use crate::{io, Error, Result};
use std::path::Path;
use std::time::Instant;

/// Runs `fcl-gpu denoise`.
pub fn run(a: DenoiseArgs, quiet: bool, verbose: bool) -> Result<()> {
    let DenoiseArgs {
        input,
        shard,
        output,
        method,
        backend,
        model,
        passes,
        relax,
        tangential,
        force,
        normal_iters,
        lambda,
        mu,
        steps,
        vertex_iters,
    } = a;
    let job = match method {
        Method::Bnf => Job::Bnf(BnfParams {
            normal_iters,
            vertex_iters: vertex_iters.unwrap_or(BnfParams::default().vertex_iters),
            ..Default::default()
        }),
        Method::Taubin => {
            if !(lambda > 0.0 && mu < -lambda) {
                return Err(Error::Usage(format!(
                    "Taubin needs λ > 0 and μ < −λ (got λ {lambda}, μ {mu})"
                )));
            }
            Job::Taubin(TaubinParams { lambda, mu, steps })
        }
        Method::Fcl => {
            let opts = DenoiseOptions {
                tangential,
                ..DenoiseOptions::from_counts(passes, relax, vertex_iters)
            };
            Job::Fcl {
                model: Box::new(load_model(model.as_deref())?),
                // The default model: a mesh made largely of long thin triangles gets the
                // built-in model trained on such parts instead.
                slivers: names_builtin(model.as_deref())
                    .then(|| Box::new(Model::builtin_slivers())),
                opts,
                backend,
                verbose,
            }
        }
    };
    // One file is one output even with --shard: -o names that file, and a shard that does
    // not hold it has nothing to do.
    let single = input.len() == 1 && !input[0].is_dir();
    if single {
        if let Some(s) = shard {
            if s.index != 0 {
                say(
                    quiet,
                    &format!(
                        "nothing to do: shard {}/{} holds none of the 1 mesh given",
                        s.index, s.count
                    ),
                );
                return Ok(());
            }
        }
        // An input that cannot be looked at is the error, not the output it would have had.
        Error::check_input(&input[0])?;
        let out = output.unwrap_or_else(|| crate::batch::default_output(&input[0], "denoised"));
        // The GPU is opened only once the input has loaded: a bad file fails first, alone.
        let mut gpu = GpuSlot::pending();
        let (_, summary) = denoise(&input[0], &out, &job, &mut gpu, force, quiet)?;
        say(quiet, &summary);
        return Ok(());
    }
    super::batch::run(&input, output.as_deref(), shard, &job, force, quiet)
}

/// What `denoise` runs.
pub(super) enum Job {
    Bnf(BnfParams),
    Taubin(TaubinParams),
    Fcl {
        model: Box<Model>,
        /// With the built-in default model, the built-in model for long thin triangles,
        /// which a mesh runs on instead when [`crate::net::wants_slivers_model`].
        slivers: Option<Box<Model>>,
        opts: DenoiseOptions,
        backend: Backend,
        /// The summary with the auto rules' numbers and each stage's time.
        verbose: bool,
    },
}

impl Job {
    /// Everything that decides the result, in one line: a batch records it beside each
    /// output and skips an output only when it matches.
    pub(super) fn settings(&self) -> String {
        match self {
            Job::Bnf(p) => format!("bnf {p:?}"),
            Job::Taubin(p) => format!("taubin {p:?}"),
            Job::Fcl {
                model,
                slivers,
                opts,
                ..
            } => {
                // The weights themselves: two model files of one name differ.
                let hash = |m: &Model| {
                    crate::batch::fnv1a(m.tensors().iter().flat_map(|(name, t)| {
                        name.bytes().chain(t.iter().flat_map(|v| v.to_le_bytes()))
                    }))
                };
                let routed = slivers
                    .as_deref()
                    .map_or(String::new(), |m| format!(" slivers {:016x}", hash(m)));
                format!(
                    "fcl model '{}' {:016x}{routed} {opts:?}",
                    model.config.name,
                    hash(model)
                )
            }
        }
    }

    /// The GPU denoiser this job runs on, if any (made once, shared by every mesh of a batch).
    pub(super) fn gpu(&self, quiet: bool) -> Result<Option<GpuDenoiser>> {
        match self {
            Job::Fcl { model, backend, .. } => pick_gpu(model, *backend, quiet),
            _ => Ok(None),
        }
    }
}

/// The GPU a job runs on: opened on first use, or given; and beside it, made when a mesh
/// first needs it, a denoiser for the built-in model for long thin triangles on the same
/// device, sharing its kernels.
pub(super) struct GpuSlot {
    main: Option<Option<GpuDenoiser>>,
    slivers: Option<Option<GpuDenoiser>>,
}

impl GpuSlot {
    /// Opened (or found absent) when a mesh first needs it.
    pub(super) fn pending() -> Self {
        Self {
            main: None,
            slivers: None,
        }
    }

    /// Already decided.
    pub(super) fn ready(gpu: Option<GpuDenoiser>) -> Self {
        Self {
            main: Some(gpu),
            slivers: None,
        }
    }

    /// The denoiser for the job's model, or with `slivers` for that model (`None` on the CPU).
    fn get(
        &mut self,
        job: &Job,
        slivers: Option<&Model>,
        quiet: bool,
    ) -> Result<Option<&mut GpuDenoiser>> {
        if self.main.is_none() {
            self.main = Some(job.gpu(quiet)?);
        }
        let main = self.main.as_mut().and_then(|g| g.as_mut());
        let Some(m) = slivers else { return Ok(main) };
        if self.slivers.is_none() {
            self.slivers = Some(match main {
                Some(g) => Some(g.sibling(m)?),
                None => None,
            });
        }
        Ok(self.slivers.as_mut().and_then(|g| g.as_mut()))
    }
}

/// Denoises one file into `out`: (faces, the one-line summary naming what was written).
pub(super) fn denoise(
    input: &Path,
    out: &Path,
    job: &Job,
    gpu: &mut GpuSlot,
    force: bool,
    quiet: bool,
) -> Result<(usize, String)> {
    // Cheap checks first, so a bad output path fails before any work.
    io::Format::from_path(out)?;
    refuse_existing(out, force)?;
    let made = make(input, out, job, gpu, quiet, &|l| {
        check_outputs(l, out, force)
    })?;
    io::write_all_atomic(&made.files)?;
    let names: Vec<String> = made
        .files
        .iter()
        .map(|(p, _)| p.display().to_string())
        .collect();
    Ok((
        made.faces,
        format!("{} -> {}", made.summary, names.join(", ")),
    ))
}

/// A denoised mesh, encoded and not yet written.
pub(super) struct Made {
    /// Every file of the output (the main one first) and its bytes.
    pub files: Vec<(std::path::PathBuf, Vec<u8>)>,
    /// Faces of the mesh.
    pub faces: usize,
    /// What was done, in one line.
    pub summary: String,
}

/// Reads `input`, runs `check` on it (the output rules), denoises it and encodes the
/// result for `out` without writing anything.
pub(super) fn make(
    input: &Path,
    out: &Path,
    job: &Job,
    gpu: &mut GpuSlot,
    quiet: bool,
    check: &dyn Fn(&io::LoadedMesh) -> Result<()>,
) -> Result<Made> {
    io::Format::from_path(out)?;
    let loaded = load(input, quiet)?;
    check(&loaded)?;
    let topo = crate::Topology::new(&loaded.mesh);
    if let Some(w) = topo.warning() {
        say(quiet, &format!("warning: {w}"));
    }
    if let (Job::Fcl { .. }, Some(w)) = (job, loaded.mesh.sliver_warning()) {
        say(quiet, &format!("warning: {w} (--method bnf)"));
    }
    let t = Instant::now();
    let nf = loaded.mesh.num_faces();
    let (result, summary) = match job {
        Job::Bnf(params) => {
            let pb = spinner(quiet, format!("bilateral normal filtering, {nf} faces"));
            let r = filter::bnf_with(&loaded.mesh, &topo, params);
            pb.finish_and_clear();
            let secs = t.elapsed().as_secs_f64();
            let s = format!(
                "BNF: {nf} faces in {secs:.2} s ({:.1} M face·iterations/s)",
                (nf * params.normal_iters) as f64 / secs / 1e6
            );
            (r, s)
        }
        Job::Taubin(params) => {
            let r = filter::taubin(&loaded.mesh, params);
            let secs = t.elapsed().as_secs_f64();
            let s = format!(
                "Taubin (λ {}, μ {}, {} steps): {nf} faces in {secs:.2} s",
                params.lambda, params.mu, params.steps
            );
            (r, s)
        }
        Job::Fcl {
            model,
            slivers,
            opts,
            verbose,
            ..
        } => {
            let routed = slivers
                .as_deref()
                .filter(|_| crate::net::wants_slivers_model(&loaded.mesh));
            let g = gpu.get(job, routed, quiet)?;
            let label = match routed {
                Some(m) => format!("'{}' model for long thin triangles", m.config.name),
                None => format!("'{}' model", model.config.name),
            };
            let m = routed.unwrap_or(model);
            fcl(&loaded.mesh, &topo, m, &label, opts, g, quiet, *verbose)?
        }
    };
    Ok(Made {
        files: loaded.encode(&result.positions, out)?,
        faces: nf,
        summary,
    })
}

/// With `--passes auto` / `--relax auto`, the signals that decided the pass count and the
/// relaxation.
fn auto_note(
    opts: &DenoiseOptions,
    signals: &[PassSignals],
    tangential: Option<crate::net::TangentialDecision>,
    slivers: Option<crate::net::SliverGuard>,
) -> String {
    if let Some(g) = slivers.filter(|g| g.fired) {
        return format!(
            " (auto: {:.0}% long thin triangles, {:.0}% of face pairs already flat: nearly clean, one plain pass)",
            100.0 * g.sliver_share,
            100.0 * g.flat_share
        );
    }
    let mut note = String::new();
    if opts.auto_passes {
        let est: Vec<String> = signals
            .iter()
            .map(|s| {
                format!(
                    "{:.1}° / {:.0}% / {:.2}°",
                    s.noise_deg,
                    100.0 * s.flat_share,
                    s.shift_deg
                )
            })
            .collect();
        note += &format!(
            " (auto: predicted input noise / flat pairs / normal shift after {})",
            est.join(" → ")
        );
    }
    if let Some(t) = tangential {
        let verdict = if t.relaxed {
            "pre-smoothed and relaxed (vertices slid along the surface: texture coordinates slide with them; --relax 0 keeps them)"
        } else {
            "not relaxed"
        };
        let probe = t.probe.map_or(String::new(), |p| {
            format!(
                ", sampled first pass: predicted noise {:.1}° / flat pairs {:.0}%",
                p.noise_deg,
                100.0 * p.flat_share
            )
        });
        note += &format!(" (auto: tangential ratio {:.2}{probe}, {verdict})", t.ratio);
    }
    note
}

/// The GPU `backend` asks for: `auto` takes a hardware GPU and otherwise none (the CPU).
fn pick_gpu(model: &Model, backend: Backend, quiet: bool) -> Result<Option<GpuDenoiser>> {
    use crate::gpu::backend;
    let choice = match backend {
        Backend::Auto => backend::Backend::Auto,
        Backend::Gpu => backend::Backend::Gpu,
        Backend::Cpu => backend::Backend::Cpu,
    };
    let (gpu, note) = backend::open(model, choice)?;
    if let Some(n) = note {
        say(quiet, &n);
    }
    if let Some(g) = &gpu {
        say(quiet, &format!("GPU: {}", g.adapter().unwrap_or_default()));
    }
    Ok(gpu)
}

/// What a person reads after a denoise: what ran, on what, how long (`-v` adds the numbers
/// the auto rules decided by and the time of each stage).
fn short_summary(
    on: &str,
    label: &str,
    faces: usize,
    passes: usize,
    relaxed: bool,
    t: Instant,
) -> String {
    format!(
        "FCL ({on}, {label}): {faces} faces, {passes} pass{}{}, {:.2} s",
        if passes == 1 { "" } else { "es" },
        if relaxed {
            ", relaxed along the surface"
        } else {
            ""
        },
        t.elapsed().as_secs_f64()
    )
}

/// FCL on `gpu`, or on the CPU without one: the result and its one-line summary, which
/// names the model as `label` says.
#[allow(clippy::too_many_arguments)]
fn fcl(
    mesh: &crate::Mesh,
    topo: &crate::Topology,
    model: &Model,
    label: &str,
    opts: &DenoiseOptions,
    gpu: Option<&mut GpuDenoiser>,
    quiet: bool,
    verbose: bool,
) -> Result<(crate::Mesh, String)> {
    let t = Instant::now();
    let nf = mesh.num_faces();
    match gpu {
        Some(g) => {
            let pb = spinner(quiet, format!("FCL on the GPU, {nf} faces"));
            let prepared = g.prepare_owned(mesh)?;
            let t1 = Instant::now();
            let r = g.denoise_prepared(mesh, &prepared, opts);
            pb.finish_and_clear();
            let r = r?;
            let gpu_s = t1.elapsed().as_secs_f64();
            let ran = opts.passes_ran(g.last_pass_signals().len());
            let flops = prepared.flops_per_pass * ran as f64;
            let relaxed = g.last_tangential().is_some_and(|d| d.relaxed);
            if !verbose {
                return Ok((r, short_summary("GPU", label, nf, ran, relaxed, t)));
            }
            let s = format!(
                "FCL (GPU, {label}): {nf} faces, {} patches, {} pass(es){}, {} chunk(s), {:.2} s ({:.2} s on the GPU, {:.1} GFLOP/s nominal)",
                prepared.patches * ran,
                ran,
                auto_note(
                    opts,
                    g.last_pass_signals(),
                    g.last_tangential(),
                    g.last_slivers()
                ),
                prepared.chunks(),
                t.elapsed().as_secs_f64(),
                gpu_s,
                flops / gpu_s / 1e9
            );
            Ok((r, s))
        }
        None => {
            let pb = bar(quiet, nf * opts.passes);
            pb.set_message("FCL on the CPU");
            let (r, st) = cpu::denoise(mesh, topo, model, opts, &|done, _| {
                pb.set_position(done as u64)
            });
            pb.finish_and_clear();
            let relaxed = st.tangential.is_some_and(|d| d.relaxed);
            if !verbose {
                let ran = st.pass_signals.len();
                return Ok((r, short_summary("CPU", label, nf, ran, relaxed, t)));
            }
            let s = format!(
                "FCL (CPU, {label}): {} faces, {} patches, {} pass(es){}, {:.2} s ({:.2} s in the network at {:.1} GFLOP/s nominal; features {:.2} s, patches {:.2} s, filtering {:.2} s, vertex update {:.2} s)",
                st.faces,
                st.patches,
                st.pass_signals.len(),
                auto_note(opts, &st.pass_signals, st.tangential, st.slivers),
                st.seconds,
                st.network_seconds,
                st.gflops(),
                st.features_seconds,
                st.patch_seconds,
                st.filter_seconds,
                st.vertex_seconds,
            );
            Ok((r, s))
        }
    }
}
