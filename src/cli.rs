//! The `fcl-gpu` command line: denoise, noise, eval, info.

use crate::cpu;
use crate::net::{DenoiseOptions, PassCount};
use crate::eval::{self, EvalMethod};
use crate::filter::{self, BnfParams, TaubinParams};
use crate::gpu::GpuDenoiser;
use crate::io::{self, LoadedMesh};
use crate::metrics;
use crate::net::{Config, Model, Precision};
use crate::noise::{self, NoiseSpec};
use crate::{gpu, Error, Result};
use clap::{Parser, Subcommand, ValueEnum};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// Mesh denoising with FCL filtering coefficients on the GPU.
#[derive(Parser, Debug)]
#[command(name = "fcl-gpu", version, about)]
pub struct Cli {
    /// Print nothing but errors.
    #[arg(long, short, global = true)]
    pub quiet: bool,
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// Denoising method.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Method {
    /// Bilateral normal filtering (Zheng et al. 2011), the classic baseline.
    Bnf,
    /// Taubin λ|μ smoothing (uniform weights), what MeshLab users reach for.
    Taubin,
    /// FCL filtering coefficients (needs a model; arrives with the FCL pipeline).
    Fcl,
}

/// Where the FCL network runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Backend {
    /// The GPU when one is usable, else the CPU with a one-line warning.
    Auto,
    /// The GPU (WGSL kernels through wgpu); an error when none is usable.
    Gpu,
    /// The CPU reference (rayon + gemm).
    Cpu,
}

/// `fcl-gpu model ...`
#[derive(Subcommand, Debug)]
pub enum ModelCommand {
    /// Write a randomly initialised model (He-scaled truncated normal).
    Init {
        /// Preset (paper, small, tiny) or a JSON config file.
        #[arg(long, default_value = "small")]
        config: String,
        /// Output model file (.safetensors).
        #[arg(short, long)]
        output: PathBuf,
        /// Random seed.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Store the weights as f16.
        #[arg(long)]
        f16: bool,
        /// Overwrite an existing file.
        #[arg(long)]
        force: bool,
    },
    /// Rewrite a model (or the model inside a training checkpoint) as f32 or f16.
    Convert {
        /// Model or checkpoint file.
        input: PathBuf,
        /// Output model file.
        #[arg(short, long)]
        output: PathBuf,
        /// Store the weights as f16.
        #[arg(long)]
        f16: bool,
        /// Overwrite an existing file.
        #[arg(long)]
        force: bool,
    },
    /// Print a model's config, parameter count and FLOPs per patch.
    Info {
        /// Model file.
        file: PathBuf,
    },
}

/// `fcl-gpu train` options.
#[derive(clap::Args, Debug)]
pub struct TrainArgs {
    /// Folder of clean meshes.
    #[arg(long, default_value = "../shared/data/train")]
    pub data: PathBuf,
    /// Preset (paper, small, tiny) or a JSON config file.
    #[arg(long, default_value = "small")]
    pub config: String,
    /// Where the trained model goes; the checkpoint and CSV go beside it.
    #[arg(long, default_value = "model.safetensors")]
    pub out: PathBuf,
    /// Epochs of the three stages (M_n, classifier, joint).
    #[arg(long, value_delimiter = ',', default_values_t = [4usize, 4, 8])]
    pub epochs: Vec<usize>,
    /// Patches per batch.
    #[arg(long, default_value_t = 64)]
    pub batch: usize,
    /// Base learning rate (warmed up over --warmup steps, halved at --halve-at epochs of each stage).
    #[arg(long, default_value_t = 0.001)]
    pub lr: f32,
    /// Steps of linear learning-rate warm-up at the start of each stage.
    #[arg(long, default_value_t = crate::train::trainer::DEFAULT_WARMUP)]
    pub warmup: usize,
    /// Epochs within a stage at which the learning rate halves.
    #[arg(long, value_delimiter = ',', default_values_t = [3usize, 6])]
    pub halve_at: Vec<usize>,
    /// Centre faces sampled per noisy mesh per epoch (category-balanced).
    #[arg(long, default_value_t = 256)]
    pub samples: usize,
    /// Noise kinds, one noisy copy of each mesh per entry: spec strings (normal:0.2, iso:0.3,
    /// imp:0.5, normal:0.2+imp:0.2, ...; a bare number is normal:σ).
    #[arg(long, value_delimiter = ',', default_values = ["0.1", "0.2", "0.3"])]
    pub levels: Vec<NoiseSpec>,
    /// Impulsive noise fractions, one more noisy copy per value.
    #[arg(long, value_delimiter = ',')]
    pub impulsive: Vec<f32>,
    /// Meshes held out for validation (never trained on).
    #[arg(long, value_delimiter = ',', default_values_t = ["cow".to_string(), "joint".to_string(), "star".to_string(), "lucy".to_string()])]
    pub holdout: Vec<String>,
    /// Train only on these meshes (stems).
    #[arg(long, value_delimiter = ',')]
    pub only: Vec<String>,
    /// Validate on held-out meshes up to this many faces (larger ones are skipped, loudly).
    #[arg(long, default_value_t = 50_000)]
    pub val_max_faces: usize,
    /// Skip validation.
    #[arg(long)]
    pub no_val: bool,
    /// Where training runs: the CPU reference or the GPU's backward kernels.
    #[arg(long, value_enum, default_value_t = TrainBackend::Cpu)]
    pub backend: TrainBackend,
    /// Continue from a checkpoint (its settings win over the flags above).
    #[arg(long)]
    pub resume: Option<PathBuf>,
    /// Seed of noise, sampling and initialisation.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Overwrite existing outputs.
    #[arg(long)]
    pub force: bool,
}

/// Where training runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum TrainBackend {
    /// The CPU reference.
    Cpu,
    /// The GPU (any adapter wgpu finds; see `fcl-gpu adapters`).
    Gpu,
}

/// The subcommands.
#[derive(Subcommand, Debug)]
pub enum Command {
    /// Remove noise from a mesh file.
    Denoise {
        /// Input mesh (.glb, .gltf, .obj, .ply, .off, .stl).
        input: PathBuf,
        /// Output path (default: `<stem>-denoised.<ext>` beside the input).
        #[arg(short, long)]
        output: Option<PathBuf>,
        /// Denoising method.
        #[arg(long, value_enum, default_value_t = Method::Fcl)]
        method: Method,
        /// Where FCL runs.
        #[arg(long, value_enum, default_value_t = Backend::Auto)]
        backend: Backend,
        /// FCL model file (.safetensors) [default: the built-in model].
        #[arg(long)]
        model: Option<PathBuf>,
        /// FCL passes P: a count, or `auto` (more passes on heavier noise, by the network's own
        /// noise estimate; at most 3).
        #[arg(long, default_value = "1")]
        passes: PassCount,
        /// Overwrite an existing output file.
        #[arg(long)]
        force: bool,
        /// BNF: normal filtering iterations.
        #[arg(long, default_value_t = BnfParams::default().normal_iters)]
        normal_iters: usize,
        /// Taubin: shrinking factor λ.
        #[arg(long, default_value_t = TaubinParams::default().lambda)]
        lambda: f32,
        /// Taubin: inflating factor μ (below −λ).
        #[arg(long, default_value_t = TaubinParams::default().mu, allow_negative_numbers = true)]
        mu: f32,
        /// Taubin: steps (one λ and one μ pass each).
        #[arg(long, default_value_t = TaubinParams::default().steps)]
        steps: usize,
        /// Vertex update iterations [default: 10 for BNF, 10 per FCL pass].
        #[arg(long)]
        vertex_iters: Option<usize>,
    },
    /// Add synthetic noise to a mesh (spec §6).
    Noise {
        /// Input mesh.
        input: PathBuf,
        /// Output path.
        #[arg(short, long)]
        output: PathBuf,
        /// The noise as a spec string (normal:0.3, iso:0.3, imp:0.5@0.5, normal:0.2+imp:0.2);
        /// replaces --gaussian, --impulsive and --isotropic.
        #[arg(long)]
        noise: Option<NoiseSpec>,
        /// Gaussian σ in units of the mean edge length.
        #[arg(long, default_value_t = 0.2)]
        gaussian: f32,
        /// Fraction of vertices hit by impulsive noise (σ = 0.5 ē).
        #[arg(long, default_value_t = 0.0)]
        impulsive: f32,
        /// Displace along random directions instead of the vertex normals.
        #[arg(long)]
        isotropic: bool,
        /// Random seed.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Overwrite an existing output file.
        #[arg(long)]
        force: bool,
    },
    /// Score denoised meshes against clean ones (E_a, E_v, E_s).
    ///
    /// Pairs: `--denoised A --clean B` (files, or folders matched by name: X.ext in the clean
    /// folder pairs with X.* and X-*.* in the denoised one). Synthesis: `--clean DIR --noise
    /// 0.1,0.2` noises every clean mesh, denoises it with each method and prints a table.
    Eval {
        /// Denoised mesh or folder (pairs mode).
        #[arg(long)]
        denoised: Option<PathBuf>,
        /// Clean mesh or folder.
        #[arg(long)]
        clean: PathBuf,
        /// Noise to synthesise (synthesis mode): spec strings, comma separated (normal:0.3,
        /// iso:0.2, imp:0.5, normal:0.2+imp:0.2; a bare number is normal:σ).
        #[arg(long, value_delimiter = ',')]
        noise: Vec<NoiseSpec>,
        /// Methods to compare (synthesis mode).
        #[arg(long, value_enum, value_delimiter = ',', default_values = ["noisy", "bnf", "taubin", "fcl"])]
        methods: Vec<EvalMethod>,
        /// Also an impulsive-noise level with this fraction of vertices (synthesis mode).
        #[arg(long)]
        impulsive: Option<f32>,
        /// Only these meshes (file stems), comma separated.
        #[arg(long, value_delimiter = ',')]
        only: Vec<String>,
        /// Seed of the synthetic noise.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// FCL model for the FCL rows (synthesis mode; CPU reference) [default: the built-in model].
        #[arg(long)]
        model: Option<PathBuf>,
        /// Leave out the FCL column (the same as leaving fcl out of --methods).
        #[arg(long)]
        no_fcl: bool,
        /// FCL passes: a count or `auto`.
        #[arg(long, default_value = "1")]
        passes: PassCount,
        /// FCL vertex iterations per pass (with --model).
        #[arg(long, default_value_t = crate::net::DEFAULT_VERTEX_ITERS)]
        vertex_iters: usize,
    },
    /// Train an FCL model on clean meshes (spec §6's three stages).
    Train(TrainArgs),
    /// Draw the loss curves of a training CSV as a PNG.
    Plot {
        /// CSV written by `fcl-gpu train`.
        csv: PathBuf,
        /// Output PNG.
        #[arg(short, long)]
        output: PathBuf,
    },
    /// Create or inspect FCL model files.
    #[command(subcommand)]
    Model(ModelCommand),
    /// List the GPU adapters wgpu can reach, with the limits that matter here.
    Info,
}

/// Parses the arguments and runs the command.
pub fn run(cli: Cli) -> Result<()> {
    let quiet = cli.quiet;
    match cli.command {
        Command::Denoise {
            input,
            output,
            method,
            backend,
            model,
            passes,
            force,
            normal_iters,
            lambda,
            mu,
            steps,
            vertex_iters,
        } => {
            let out = output.unwrap_or_else(|| default_output(&input, "denoised"));
            let job = match method {
                Method::Bnf => Job::Bnf(BnfParams {
                    normal_iters,
                    vertex_iters: vertex_iters.unwrap_or(BnfParams::default().vertex_iters),
                    ..Default::default()
                }),
                Method::Taubin => {
                    if !(lambda > 0.0 && mu < -lambda) {
                        return Err(Error::Invalid(format!(
                            "Taubin needs λ > 0 and μ < −λ (got λ {lambda}, μ {mu})"
                        )));
                    }
                    Job::Taubin(TaubinParams { lambda, mu, steps })
                }
                Method::Fcl => {
                    let opts = passes.apply(DenoiseOptions {
                        vertex_iters: vertex_iters.unwrap_or(crate::net::DEFAULT_VERTEX_ITERS),
                        ..Default::default()
                    });
                    Job::Fcl {
                        model: Box::new(match &model {
                            Some(p) => Model::load(p)?,
                            None => Model::builtin(),
                        }),
                        opts,
                        backend,
                    }
                }
            };
            denoise(&input, &out, job, force, quiet)
        }
        Command::Noise {
            input,
            output,
            noise,
            gaussian,
            impulsive,
            isotropic,
            seed,
            force,
        } => {
            let spec = match noise {
                Some(n) => n.with_seed(seed),
                None => NoiseSpec {
                    gaussian,
                    impulsive,
                    isotropic,
                    seed,
                    ..Default::default()
                },
            };
            add_noise(&input, &output, &spec, force, quiet)
        }
        Command::Eval {
            denoised: Some(d),
            clean,
            ..
        } => eval_pairs(&d, &clean, quiet),
        Command::Eval {
            denoised: None,
            clean,
            noise,
            methods,
            impulsive,
            only,
            seed,
            model,
            no_fcl,
            passes,
            vertex_iters,
        } => {
            let no_fcl = no_fcl || !methods.contains(&EvalMethod::Fcl);
            let fcl = if no_fcl {
                None
            } else {
                let model = match model {
                    Some(p) => Model::load(&p)?,
                    None => Model::builtin(),
                };
                let opts = passes.apply(DenoiseOptions {
                    vertex_iters,
                    ..Default::default()
                });
                Some((model, opts))
            };
            let mut specs: Vec<NoiseSpec> = noise.into_iter().map(|n| n.with_seed(seed)).collect();
            if let Some(p) = impulsive {
                specs.push(NoiseSpec {
                    gaussian: 0.0,
                    impulsive: p,
                    seed,
                    ..Default::default()
                });
            }
            eval_synth(&clean, &specs, &methods, &only, fcl.as_ref(), quiet)
        }
        Command::Train(args) => train(args, quiet),
        Command::Plot { csv, output } => {
            let text = std::fs::read_to_string(&csv).map_err(|e| Error::io(&csv, e))?;
            io::write_atomic(&output, &crate::train::plot::loss_png(&text)?)?;
            say(quiet, &format!("wrote {}", output.display()));
            Ok(())
        }
        Command::Model(ModelCommand::Init {
            config,
            output,
            seed,
            f16,
            force,
        }) => {
            if output.exists() && !force {
                return Err(Error::Invalid(format!(
                    "{} already exists (use --force to overwrite)",
                    output.display()
                )));
            }
            let m = Model::init(Config::from_name_or_file(&config)?, seed)?;
            m.save(&output, if f16 { Precision::F16 } else { Precision::F32 })?;
            say(
                quiet,
                &format!(
                    "wrote {} ({} config, {} parameters, seed {seed})",
                    output.display(),
                    m.config.name,
                    m.config.parameter_count()
                ),
            );
            Ok(())
        }
        Command::Model(ModelCommand::Convert {
            input,
            output,
            f16,
            force,
        }) => {
            if output.exists() && !force {
                return Err(Error::Invalid(format!(
                    "{} already exists (use --force to overwrite)",
                    output.display()
                )));
            }
            let m = Model::load(&input)?;
            m.save(&output, if f16 { Precision::F16 } else { Precision::F32 })?;
            say(
                quiet,
                &format!(
                    "wrote {} ({})",
                    output.display(),
                    if f16 { "f16" } else { "f32" }
                ),
            );
            Ok(())
        }
        Command::Model(ModelCommand::Info { file }) => {
            let m = Model::load(&file)?;
            let c = &m.config;
            println!(
                "{}: config '{}' (format version {})",
                file.display(),
                c.name,
                c.version
            );
            println!(
                "  N = {}, r = {}, I = {}, slope = {}",
                c.n, c.r, c.mean_iters, c.slope
            );
            println!("  M_n: GraphConv {:?}, MLP {:?} → 1", c.mn_gc, c.mn_mlp);
            println!(
                "  classifier: GraphConv {:?}, FC {:?} → 4",
                c.cls_gc, c.cls_fc
            );
            println!(
                "  M_g: GraphConv {:?}, MLP {:?}, similarity FC {:?} → N",
                c.mg_gc, c.mg_mlp, c.sim_fc
            );
            println!("  parameters: {}", c.parameter_count());
            println!("  FLOPs per patch (spec §8, nominal): {:.1} M at 70 valid faces, {:.1} M at N = {}", c.flops_per_patch(70) / 1e6, c.flops_per_patch(c.n) / 1e6, c.n);
            Ok(())
        }
        Command::Info => {
            info();
            Ok(())
        }
    }
}

/// `<stem>-<tag>.<ext>` beside `input`.
pub fn default_output(input: &Path, tag: &str) -> PathBuf {
    let stem = input.file_stem().and_then(|s| s.to_str()).unwrap_or("mesh");
    let ext = input.extension().and_then(|s| s.to_str()).unwrap_or("obj");
    input.with_file_name(format!("{stem}-{tag}.{ext}"))
}

fn spinner(quiet: bool, msg: impl Into<String>) -> ProgressBar {
    if quiet {
        return ProgressBar::hidden();
    }
    let pb = ProgressBar::new_spinner();
    pb.set_style(ProgressStyle::with_template("{spinner} {msg} [{elapsed}]").unwrap());
    pb.set_message(msg.into());
    pb.enable_steady_tick(Duration::from_millis(120));
    pb
}

fn say(quiet: bool, msg: &str) {
    if !quiet {
        eprintln!("{msg}");
    }
}

fn load(path: &Path, quiet: bool) -> Result<LoadedMesh> {
    let pb = spinner(quiet, format!("reading {}", path.display()));
    let loaded = io::read(path);
    pb.finish_and_clear();
    let loaded = loaded?;
    for w in &loaded.warnings {
        say(quiet, &format!("warning: {w}"));
    }
    Ok(loaded)
}

fn check_outputs(loaded: &LoadedMesh, out: &Path, force: bool) -> Result<()> {
    io::Format::from_path(out)?;
    for p in loaded.outputs_for(out) {
        // Covers the input file itself and every file it references.
        loaded.check_not_input(&p)?;
        if p.exists() && !force {
            return Err(Error::Invalid(format!(
                "{} already exists (use --force to overwrite)",
                p.display()
            )));
        }
    }
    Ok(())
}

/// What `denoise` runs.
enum Job {
    Bnf(BnfParams),
    Taubin(TaubinParams),
    Fcl {
        model: Box<Model>,
        opts: DenoiseOptions,
        backend: Backend,
    },
}

fn denoise(input: &Path, out: &Path, job: Job, force: bool, quiet: bool) -> Result<()> {
    // Cheap checks first, so a bad output path fails before any work.
    io::Format::from_path(out)?;
    if out.exists() && !force {
        return Err(Error::Invalid(format!(
            "{} already exists (use --force to overwrite)",
            out.display()
        )));
    }
    let loaded = load(input, quiet)?;
    check_outputs(&loaded, out, force)?;
    let topo = crate::Topology::new(&loaded.mesh);
    if let Some(w) = topo.warning() {
        say(quiet, &format!("warning: {w}"));
    }
    let t = Instant::now();
    let nf = loaded.mesh.num_faces();
    let (result, summary) = match &job {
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
            opts,
            backend,
        } => {
            let gpu = match backend {
                Backend::Cpu => None,
                Backend::Gpu => Some(GpuDenoiser::with_own_device(model)?),
                Backend::Auto => match GpuDenoiser::with_own_device(model) {
                    // A software rasteriser (lavapipe, llvmpipe, WARP) is several times slower
                    // than the CPU reference: auto only takes real GPUs.
                    Ok(g) if g.is_software() => {
                        say(quiet, &format!("note: only a software GPU ({}) is available; the CPU reference is faster (force it with --backend gpu)", g.adapter().unwrap_or_default()));
                        None
                    }
                    Ok(g) => Some(g),
                    Err(e) => {
                        say(
                            quiet,
                            &format!("warning: {e}; falling back to the CPU reference"),
                        );
                        None
                    }
                },
            };
            match gpu {
                Some(mut g) => {
                    say(quiet, &format!("GPU: {}", g.adapter().unwrap_or_default()));
                    let pb = spinner(quiet, format!("FCL on the GPU, {nf} faces"));
                    let prepared = g.prepare_owned(&loaded.mesh)?;
                    let t1 = Instant::now();
                    let r = g.denoise_prepared(&loaded.mesh, &prepared, opts);
                    pb.finish_and_clear();
                    let r = r?;
                    let gpu_s = t1.elapsed().as_secs_f64();
                    let ran = if opts.auto_passes {
                        g.last_pass_noise_deg().len()
                    } else {
                        opts.passes
                    };
                    let flops = prepared.flops_per_pass * ran as f64;
                    let s = format!(
                        "FCL (GPU, '{}' model): {nf} faces, {} patches, {} pass(es){}, {} chunk(s), {:.2} s ({:.2} s on the GPU, {:.1} GFLOP/s nominal)",
                        model.config.name,
                        prepared.patches * ran,
                        ran,
                        auto_note(opts, g.last_pass_noise_deg()),
                        prepared.chunks(),
                        t.elapsed().as_secs_f64(),
                        gpu_s,
                        flops / gpu_s / 1e9
                    );
                    (r, s)
                }
                None => {
                    let pb = bar(quiet, nf * opts.passes);
                    pb.set_message("FCL on the CPU");
                    let (r, st) = cpu::denoise(&loaded.mesh, &topo, model, opts, &|done, _| {
                        pb.set_position(done as u64)
                    });
                    pb.finish_and_clear();
                    let s = format!(
                        "FCL (CPU, '{}' model): {} faces, {} patches, {} pass(es){}, {:.2} s ({:.2} s in the network at {:.1} GFLOP/s nominal)",
                        model.config.name,
                        st.faces,
                        st.patches,
                        st.pass_noise_deg.len(),
                        auto_note(opts, &st.pass_noise_deg),
                        st.seconds,
                        st.network_seconds,
                        st.gflops()
                    );
                    (r, s)
                }
            }
        }
    };
    let written = loaded.write(&result.positions, out)?;
    let names: Vec<String> = written.iter().map(|p| p.display().to_string()).collect();
    say(quiet, &format!("{summary} -> {}", names.join(", ")));
    Ok(())
}

/// With `--passes auto`, the noise estimates that decided the pass count.
fn auto_note(opts: &DenoiseOptions, noise_deg: &[f64]) -> String {
    if !opts.auto_passes {
        return String::new();
    }
    let est: Vec<String> = noise_deg.iter().map(|d| format!("{d:.1}°")).collect();
    format!(" (auto: predicted noise {})", est.join(" → "))
}

fn add_noise(input: &Path, out: &Path, spec: &NoiseSpec, force: bool, quiet: bool) -> Result<()> {
    if !(spec.gaussian >= 0.0 && (0.0..=1.0).contains(&spec.impulsive)) {
        return Err(Error::Invalid(
            "--gaussian must be ≥ 0 and --impulsive within 0..1".into(),
        ));
    }
    io::Format::from_path(out)?;
    let loaded = load(input, quiet)?;
    check_outputs(&loaded, out, force)?;
    let noisy = noise::add_noise(&loaded.mesh, spec);
    loaded.write(&noisy.positions, out)?;
    say(quiet, &format!("wrote {} ({:?})", out.display(), spec));
    Ok(())
}

fn is_mesh(p: &Path) -> bool {
    p.is_file() && io::Format::from_path(p).is_ok()
}

fn list_meshes(dir: &Path) -> Result<Vec<PathBuf>> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|e| Error::io(dir, e))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| is_mesh(p))
        .collect();
    v.sort();
    Ok(v)
}

fn stem(p: &Path) -> String {
    p.file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("")
        .to_string()
}

fn eval_pairs(denoised: &Path, clean: &Path, quiet: bool) -> Result<()> {
    let pairs: Vec<(PathBuf, PathBuf)> = if denoised.is_dir() && clean.is_dir() {
        let den = list_meshes(denoised)?;
        let mut pairs = Vec::new();
        for c in list_meshes(clean)? {
            let s = stem(&c);
            for d in den.iter().filter(|d| {
                let ds = stem(d);
                ds == s || ds.starts_with(&format!("{s}-"))
            }) {
                pairs.push((d.clone(), c.clone()));
            }
        }
        if pairs.is_empty() {
            return Err(Error::Invalid(format!(
                "no denoised mesh in {} is named after a clean mesh in {}",
                denoised.display(),
                clean.display()
            )));
        }
        pairs
    } else if denoised.is_dir() || clean.is_dir() {
        return Err(Error::Invalid(
            "--denoised and --clean must both be files or both be folders".into(),
        ));
    } else {
        vec![(denoised.to_path_buf(), clean.to_path_buf())]
    };
    let pb = bar(quiet, pairs.len());
    let mut rows = Vec::new();
    for (d, c) in &pairs {
        pb.set_message(stem(d));
        let dm = io::read(d)?.mesh;
        let cm = io::read(c)?.mesh;
        let s = metrics::evaluate(&dm, &cm)
            .map_err(|e| Error::Invalid(format!("{} vs {}: {e}", d.display(), c.display())))?;
        rows.push((stem(d), stem(c), s));
        pb.inc(1);
    }
    pb.finish_and_clear();
    println!("| denoised | clean | E_a (°) | E_v (×1e-3) | E_s (×1e-3) | skipped faces |");
    println!("|---|---|---|---|---|---|");
    for (d, c, s) in rows {
        println!(
            "| {d} | {c} | {:.3} | {:.4} | {:.4} | {} |",
            s.e_a,
            s.e_v * 1e3,
            s.e_s * 1e3,
            s.skipped_faces
        );
    }
    Ok(())
}

fn bar(quiet: bool, n: usize) -> ProgressBar {
    if quiet {
        return ProgressBar::hidden();
    }
    let pb = ProgressBar::new(n as u64);
    pb.set_style(
        ProgressStyle::with_template("{bar:30} {pos}/{len} {msg} [{elapsed}, eta {eta}]").unwrap(),
    );
    pb.enable_steady_tick(Duration::from_millis(200));
    pb
}

fn eval_synth(
    clean: &Path,
    specs: &[NoiseSpec],
    methods: &[EvalMethod],
    only: &[String],
    fcl: Option<&(Model, DenoiseOptions)>,
    quiet: bool,
) -> Result<()> {
    let mut files = if clean.is_dir() {
        list_meshes(clean)?
    } else {
        vec![clean.to_path_buf()]
    };
    if !only.is_empty() {
        for o in only {
            if !files.iter().any(|m| &stem(m) == o) {
                return Err(Error::Invalid(format!(
                    "no mesh named '{o}' in {}",
                    clean.display()
                )));
            }
        }
        files.retain(|m| only.contains(&stem(m)));
    }
    if specs.is_empty() {
        return Err(Error::Invalid("synthesis mode needs --noise SPECS or --impulsive P (or give --denoised for pairs mode)".into()));
    }
    let meshes = files
        .iter()
        .map(|f| Ok((stem(f), io::read(f)?.mesh)))
        .collect::<Result<Vec<_>>>()?;
    let pb = bar(quiet, meshes.len() * specs.len());
    let rows = eval::synthetic(
        &meshes,
        specs,
        methods,
        fcl.map(|(m, o)| (m, o)),
        &|mesh, noise| {
            pb.set_message(format!("{mesh} {noise}"));
            pb.inc(1);
        },
    )?;
    pb.finish_and_clear();
    let kinds = if clean.is_dir() {
        mesh_kinds(clean)
    } else {
        Default::default()
    };
    println!("{}", eval::per_mesh_table(&rows));
    if meshes.len() > 1 || specs.len() > 1 {
        println!("{}", eval::summary_table(&rows, &kinds));
    }
    Ok(())
}

/// Mesh kinds ("CAD", "organic", ...) from a markdown table with `file` and `kind` columns in
/// `<dir>/README.md` (the layout of ../shared/data/README.md); empty when there is none.
fn mesh_kinds(dir: &Path) -> std::collections::HashMap<String, String> {
    let mut out = std::collections::HashMap::new();
    let Ok(text) = std::fs::read_to_string(dir.join("README.md"))
        .or_else(|_| std::fs::read_to_string(dir.join("../README.md")))
    else {
        return out;
    };
    let mut cols: Option<(usize, usize)> = None;
    for line in text.lines() {
        let cells: Vec<&str> = line
            .trim()
            .trim_matches('|')
            .split('|')
            .map(str::trim)
            .collect();
        match cols {
            None => {
                if let (Some(f), Some(k)) = (
                    cells.iter().position(|c| *c == "file"),
                    cells.iter().position(|c| *c == "kind"),
                ) {
                    cols = Some((f, k));
                }
            }
            Some((f, k)) => {
                if !line.trim_start().starts_with('|') {
                    cols = None;
                    continue;
                }
                if let (Some(file), Some(kind)) = (cells.get(f), cells.get(k)) {
                    if !file.starts_with('-') {
                        let stem = Path::new(file)
                            .file_stem()
                            .and_then(|s| s.to_str())
                            .unwrap_or(file);
                        out.insert(stem.to_string(), kind.to_string());
                    }
                }
            }
        }
    }
    out
}

fn info() {
    let adapters = gpu::list_adapters();
    if adapters.is_empty() {
        println!(
            "no GPU adapter found (on Linux without a GPU: apt-get install mesa-vulkan-drivers, then WGPU_BACKEND=vulkan)"
        );
    }
    for a in adapters {
        println!("{}", a.describe());
    }
}

fn train(a: TrainArgs, quiet: bool) -> Result<()> {
    use crate::train::{data, trainer};
    let (ckpt, csv) = trainer::side_paths(&a.out);
    let mut state = match &a.resume {
        Some(p) => {
            let s = trainer::load_checkpoint(p)?;
            say(
                quiet,
                &format!(
                    "resuming {} at stage {}, epoch {} (its settings: {:?})",
                    p.display(),
                    s.stage + 1,
                    s.epoch,
                    s.train
                ),
            );
            s
        }
        None => {
            for p in [&a.out, &ckpt, &csv] {
                if p.exists() && !a.force {
                    return Err(Error::Invalid(format!(
                        "{} already exists (use --force, or --resume {})",
                        p.display(),
                        ckpt.display()
                    )));
                }
            }
            if a.epochs.len() != 3 {
                return Err(Error::Invalid(
                    "--epochs takes three numbers: stage 1, 2, 3".into(),
                ));
            }
            let tc = trainer::TrainConfig {
                epochs: [a.epochs[0], a.epochs[1], a.epochs[2]],
                batch: a.batch.max(1),
                lr: a.lr,
                halve_at: a.halve_at.clone(),
                warmup: a.warmup,
                samples_per_mesh: a.samples.max(1),
                seed: a.seed,
                levels: Vec::new(),
            };
            trainer::start(Config::from_name_or_file(&a.config)?, tc)?
        }
    };
    let mut levels: Vec<NoiseSpec> = a.levels.clone();
    levels.extend(a.impulsive.iter().map(|&p| NoiseSpec {
        gaussian: 0.0,
        impulsive: p,
        ..Default::default()
    }));
    if state.train.levels.is_empty() {
        if a.resume.is_some() {
            say(quiet, "note: this checkpoint does not record its noise levels (written before they were stored): training on --levels/--impulsive as given");
        }
        state.train.levels = levels.iter().map(|l| l.to_string()).collect();
    } else {
        // A resume trains on the noise the run started with, whatever the flags say.
        levels = state
            .train
            .levels
            .iter()
            .map(|l| l.parse::<NoiseSpec>().map_err(Error::Invalid))
            .collect::<Result<_>>()?;
    }
    let cfg = state.model.config.clone();
    let mut files = list_meshes(&a.data)?;
    if files.is_empty() {
        return Err(Error::Invalid(format!("no meshes in {}", a.data.display())));
    }
    files.retain(|f| a.only.is_empty() || a.only.contains(&stem(f)));
    if levels.is_empty() {
        return Err(Error::Invalid(
            "no noise levels (--levels / --impulsive)".into(),
        ));
    }
    let seed = state.train.seed;
    let pb = bar(quiet, files.len());
    let mut inst = Vec::new();
    let mut val = Vec::new();
    for (i, f) in files.iter().enumerate() {
        let name = stem(f);
        pb.set_message(format!("preparing {name}"));
        let clean = io::read(f)?.mesh;
        if a.holdout.contains(&name) {
            if a.no_val {
            } else if clean.num_faces() > a.val_max_faces {
                say(
                    quiet,
                    &format!(
                        "note: validation skips {name} ({} faces > --val-max-faces {})",
                        clean.num_faces(),
                        a.val_max_faces
                    ),
                );
            } else {
                let noisy = noise::add_noise(
                    &clean,
                    &NoiseSpec {
                        gaussian: 0.2,
                        seed: seed ^ 0x5EED,
                        ..Default::default()
                    },
                );
                val.push((clean, noisy));
            }
        } else {
            inst.extend(data::instances(&name, i, &clean, &levels, seed, &cfg));
        }
        pb.inc(1);
    }
    pb.finish_and_clear();
    if inst.is_empty() {
        return Err(Error::Invalid(
            "no training meshes left after --holdout/--only".into(),
        ));
    }
    let mut engine = match a.backend {
        TrainBackend::Cpu => trainer::Engine::Cpu,
        TrainBackend::Gpu => {
            let ctx = crate::gpu::GpuContext::new()?;
            if ctx.info.device_type == wgpu::DeviceType::Cpu {
                say(
                    quiet,
                    &format!(
                        "note: training on a software GPU ({}); the CPU backend is faster there",
                        ctx.info.name
                    ),
                );
            } else {
                say(quiet, &format!("training on {}", ctx.describe()));
            }
            trainer::Engine::gpu(ctx, &state)?
        }
    };
    say(quiet, &format!("training '{}' on {} noisy meshes ({} levels), validating on {} meshes; checkpoint {}, log {}", cfg.name, inst.len(), levels.len(), val.len(), ckpt.display(), csv.display()));
    if a.resume.is_none() || !csv.exists() {
        io::write_atomic(&csv, format!("{}\n", trainer::CSV_HEADER).as_bytes())?;
    }
    let t0 = Instant::now();
    let pb = std::cell::RefCell::new(ProgressBar::hidden());
    let mut rows = std::fs::read_to_string(&csv).map_err(|e| Error::io(&csv, e))?;
    let bsz = state.train.batch.max(1);
    let on_batch = |stage: usize, i: usize, n: usize, l: &crate::net::Losses| {
        let p = pb.borrow();
        if i == 1 {
            drop(p);
            let nb = bar(quiet, n);
            nb.set_prefix(format!("stage {}", stage + 1));
            *pb.borrow_mut() = nb;
            return;
        }
        p.set_position(i as u64);
        // Batches after the first, over the time since the bar started (at batch 1).
        let rate = ((i - 1) * bsz) as f64 / p.elapsed().as_secs_f64().max(1e-9);
        p.set_message(format!(
            "stage {} loss {:.5}, {rate:.0} samples/s",
            stage + 1,
            l.total
        ));
    };
    let mut last = None;
    let mut on_epoch = |l: &trainer::EpochLog| {
        pb.borrow().finish_and_clear();
        let val = if l.val_e_a.is_finite() {
            format!(", val E_a {:.3}°", l.val_e_a)
        } else {
            String::new()
        };
        say(quiet, &format!("stage {} epoch {}: loss {:.5} (mn {:.5}, cls {:.5}, normal {:.5}){val}, {:.0} samples/s", l.stage, l.epoch, l.losses.total, l.losses.mn, l.losses.cls, l.losses.normal, l.samples_per_s));
        rows.push_str(&trainer::csv_row(l));
        rows.push('\n');
        let _ = io::write_atomic(&csv, rows.as_bytes());
        last = Some(l.clone());
    };
    state = trainer::train(
        &mut engine,
        state,
        &inst,
        &val,
        Some(&ckpt),
        None,
        &on_batch,
        &mut on_epoch,
    )?;
    state.model.save(&a.out, Precision::F32)?;
    let secs = t0.elapsed().as_secs_f64();
    match last {
        Some(l) => say(
            quiet,
            &format!(
                "done in {secs:.0} s: final loss {:.5}{} -> {}",
                l.losses.total,
                if l.val_e_a.is_finite() {
                    format!(", validation E_a {:.3}°", l.val_e_a)
                } else {
                    String::new()
                },
                a.out.display()
            ),
        ),
        None => say(
            quiet,
            &format!("nothing left to train -> {}", a.out.display()),
        ),
    }
    Ok(())
}
