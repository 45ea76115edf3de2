//! The `fcl-gpu` command line, a thin layer over the library: the argument types here, one
//! file per command, shared helpers (progress, messages, output checks) in `common`.

mod batch;
mod common;
mod denoise;
mod eval;
mod model;
mod noise;
mod render;
mod train;

pub use crate::batch::default_output;

/// `s` on one line: newlines, tabs and other control characters written as escapes (`\n`),
/// so that a file name holding one cannot split an error line or a table row.
pub fn one_line(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '\n' => out.push_str("\\n"),
            '\r' => out.push_str("\\r"),
            '\t' => out.push_str("\\t"),
            c if c.is_control() => out.push_str(&format!("\\u{{{:x}}}", c as u32)),
            c => out.push(c),
        }
    }
    out
}

/// clap value parsers over the ranges in [`crate::limits`].
mod parse {
    use crate::limits::*;
    macro_rules! count {
        ($($f:ident: $c:ident),* $(,)?) => {$(
            pub fn $f(s: &str) -> Result<usize, String> {
                $c.parse(s)
            }
        )*};
    }
    macro_rules! real {
        ($($f:ident: $c:ident -> $t:ty),* $(,)?) => {$(
            pub fn $f(s: &str) -> Result<$t, String> {
                $c.parse(s).map(|v| v as $t)
            }
        )*};
    }
    count!(vertex_iters: VERTEX_ITERS, normal_iters: NORMAL_ITERS, steps: STEPS,
        epochs: EPOCHS, batch: BATCH, samples: SAMPLES, warmup: WARMUP, halve_at: HALVE_AT,
        val_max_faces: VAL_MAX_FACES);

    /// A picture's side in pixels (`render --size` is a `u32`).
    pub fn size(s: &str) -> Result<u32, String> {
        PICTURE_SIZE.parse(s).map(|v| v as u32)
    }
    real!(lambda: LAMBDA -> f32, mu: MU -> f32, lr: LR -> f32, impulsive: IMPULSIVE -> f32,
        gaussian: GAUSSIAN -> f32, noise_impulsive: NOISE_IMPULSIVE -> f32,
        max_deg: MAX_DEG -> f32, peak_gflops: PEAK_GFLOPS -> f64, tangential: TANGENTIAL -> f32,
        time_limit: TIME_LIMIT -> f64);
}

use crate::eval::EvalMethod;
use crate::filter::{BnfParams, TaubinParams};
use crate::net::{PassCount, RelaxCount};
use crate::noise::NoiseSpec;
use crate::Result;
use clap::{Parser, Subcommand, ValueEnum};
use std::path::PathBuf;

/// Mesh denoising with FCL filtering coefficients on the GPU.
#[derive(Parser, Debug)]
#[command(name = "fcl-gpu", version, about)]
pub struct Cli {
    /// Print nothing but errors.
    #[arg(long, short, global = true)]
    pub quiet: bool,
    /// Say more: the numbers the auto rules decided by, each stage's time.
    #[arg(long, short, global = true)]
    pub verbose: bool,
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
    /// FCL filtering coefficients: the built-in model, or --model FILE.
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

/// Where `fcl-gpu model init|convert|graft` writes its model, and how.
#[derive(clap::Args, Debug)]
pub struct ModelOutput {
    /// Output model file (.safetensors).
    #[arg(short, long)]
    pub output: PathBuf,
    /// Store the weights as f16.
    #[arg(long)]
    pub f16: bool,
    /// Overwrite an existing file.
    #[arg(long)]
    pub force: bool,
}

impl ModelOutput {
    /// The precision `--f16` asks for.
    pub fn precision(&self) -> crate::net::Precision {
        if self.f16 {
            crate::net::Precision::F16
        } else {
            crate::net::Precision::F32
        }
    }
}

/// `fcl-gpu model ...`
#[derive(Subcommand, Debug)]
pub enum ModelCommand {
    /// Write a randomly initialised model (He-scaled truncated normal).
    Init {
        /// Preset (paper, medium, small, tiny) or a JSON config file.
        #[arg(long, default_value = "small")]
        config: String,
        /// Random seed.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Where the model goes.
        #[command(flatten)]
        out: ModelOutput,
    },
    /// Rewrite a model (or the model inside a training checkpoint) as f32 or f16.
    Convert {
        /// Model or checkpoint file.
        input: PathBuf,
        /// Where the model goes.
        #[command(flatten)]
        out: ModelOutput,
    },
    /// Write a model with one sub-network's weights taken from another model of the same
    /// size, e.g. a fine-tuned model with the built-in noise estimator (`--module noise
    /// --from builtin`), so that `--passes auto` and `--relax auto` read noise as they were
    /// tuned to.
    Graft {
        /// Model or checkpoint file whose other sub-networks are kept.
        input: PathBuf,
        /// The model the sub-network comes from: a file, or `builtin`.
        #[arg(long)]
        from: String,
        /// Which sub-network to take.
        #[arg(long, value_enum)]
        module: SubNetwork,
        /// Where the model goes.
        #[command(flatten)]
        out: ModelOutput,
    },
    /// Print a model's config, parameter count and FLOPs per patch.
    Info {
        /// Model file.
        file: PathBuf,
    },
}

/// One of the network's three sub-networks, in users' words.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum SubNetwork {
    /// The noise estimator (M_n): how noisy each face looks.
    Noise,
    /// The classifier: what kind of surface a patch is.
    Classifier,
    /// The geometry weights (M_g): which neighbours' normals to trust.
    Geometry,
}

impl SubNetwork {
    /// Its name on the command line (clap's, from the variant).
    pub fn label(self) -> String {
        clap::ValueEnum::to_possible_value(&self)
            .expect("no variant is skipped")
            .get_name()
            .to_string()
    }

    /// The library's name for it.
    pub fn module(self) -> crate::net::Module {
        match self {
            SubNetwork::Noise => crate::net::Module::Mn,
            SubNetwork::Classifier => crate::net::Module::Cls,
            SubNetwork::Geometry => crate::net::Module::Mg,
        }
    }
}

/// `fcl-gpu train` options.
#[derive(clap::Args, Debug)]
pub struct TrainArgs {
    /// Folders of clean meshes, comma separated or repeated (e.g.
    /// `../shared/data/train,../shared/data/train-extra`); a mesh name found in two is an error.
    #[arg(long, default_value = "../shared/data/train", value_delimiter = ',')]
    pub data: Vec<PathBuf>,
    /// Preset (paper, medium, small, tiny) or a JSON config file.
    #[arg(long, default_value = "small")]
    pub config: String,
    /// Where the trained model goes; the checkpoint and CSV go beside it.
    #[arg(long, default_value = "model.safetensors")]
    pub out: PathBuf,
    /// Epochs of the three stages (M_n, classifier, joint).
    #[arg(long, value_delimiter = ',', default_values_t = [4usize, 4, 8], value_parser = parse::epochs)]
    pub epochs: Vec<usize>,
    /// Patches per batch.
    #[arg(long, default_value_t = 64, value_parser = parse::batch)]
    pub batch: usize,
    /// Base learning rate (warmed up over --warmup steps, halved at --halve-at epochs of each stage).
    #[arg(long, default_value_t = 0.001, value_parser = parse::lr)]
    pub lr: f32,
    /// Steps of linear learning-rate warm-up at the start of each stage.
    #[arg(long, default_value_t = crate::train::trainer::DEFAULT_WARMUP, value_parser = parse::warmup)]
    pub warmup: usize,
    /// Epochs within a stage at which the learning rate halves.
    #[arg(long, value_delimiter = ',', default_values_t = [3usize, 6], value_parser = parse::halve_at)]
    pub halve_at: Vec<usize>,
    /// Centre faces sampled per noisy mesh per epoch (category-balanced).
    #[arg(long, default_value_t = 256, value_parser = parse::samples)]
    pub samples: usize,
    /// Noisy copies built per epoch, drawn anew each epoch from every (mesh, noise kind)
    /// pair, instead of keeping one copy of each pair for the whole run: for data whose
    /// copies do not fit in memory (169 meshes × 23 kinds). Each epoch then costs building
    /// its copies too. Default: every pair, kept.
    #[arg(long)]
    pub per_epoch: Option<usize>,
    /// Noise kinds, one noisy copy of each mesh per entry: spec strings (normal:0.2, iso:0.3,
    /// imp:0.5, normal:0.2+imp:0.2, ...; a bare number is normal:σ).
    #[arg(long, value_delimiter = ',', default_values = ["0.1", "0.2", "0.3"])]
    pub levels: Vec<NoiseSpec>,
    /// Impulsive noise fractions (above 0, up to 1), one more noisy copy per value.
    #[arg(long, value_delimiter = ',', value_parser = parse::impulsive)]
    pub impulsive: Vec<f32>,
    /// Meshes held out for validation (never trained on).
    #[arg(long, value_delimiter = ',', default_values_t = ["cow".to_string(), "joint".to_string(), "star".to_string(), "lucy".to_string()])]
    pub holdout: Vec<String>,
    /// Train only on these meshes (stems).
    #[arg(long, value_delimiter = ',')]
    pub only: Vec<String>,
    /// Validate on held-out meshes up to this many faces (larger ones are skipped, loudly).
    #[arg(long, default_value_t = 50_000, value_parser = parse::val_max_faces)]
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
    /// Start from a trained model's weights instead of random ones (fine-tuning): a model
    /// file, or `builtin` for the built-in model. Its size wins over --config; usually with
    /// --epochs 0,0,N and a lower --lr.
    #[arg(long, value_name = "MODEL", conflicts_with = "resume")]
    pub init: Option<String>,
    /// Train the second model of a cascade: every training and validation copy is first
    /// denoised by one pass of this model (a file, or `builtin`), so the new model learns what
    /// the later passes see. Kept in the checkpoint: a resume uses it again.
    #[arg(long, value_name = "MODEL", conflicts_with = "resume")]
    pub cascade: Option<String>,
    /// Sub-networks to keep as they are, e.g. `--freeze noise,classifier` with --init
    /// builtin: only the part that filters the normals learns, beside the noise estimator
    /// that `--passes auto` and `--relax auto` were tuned on (its noise calibration kept).
    #[arg(long, value_enum, value_delimiter = ',', value_name = "SUB-NETWORK")]
    pub freeze: Vec<SubNetwork>,
    /// Stop after about this many minutes: no epoch starts that would end later, judged by
    /// the last one's time (and the next stage's work per sample). The checkpoint beside
    /// --out then continues the run (--resume).
    #[arg(long, value_name = "MINUTES", value_parser = parse::time_limit)]
    pub time_limit: Option<f64>,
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
    /// Remove noise from mesh files (one file, several, or folders).
    Denoise(DenoiseArgs),
    /// Add synthetic noise to a mesh (Gaussian, impulsive, mixed or sensor-like).
    Noise(NoiseArgs),
    /// Score denoised meshes against clean ones (E_a, E_v, E_s).
    ///
    /// Pairs: `--denoised A --clean B` (files, or folders matched by name: X.ext in the clean
    /// folder pairs with X.* and X-*.* in the denoised one, the longest such X when several
    /// fit; a mesh without a partner is named in a warning). Synthesis: `--clean DIR --noise
    /// 0.1,0.2` noises every clean mesh, denoises it with each method and prints a table.
    Eval(EvalArgs),
    /// Draw a mesh as a PNG (headless GPU; lavapipe is fine), optionally coloured by its
    /// per-face normal error against a clean mesh.
    Render(RenderArgs),
    /// Train an FCL model on clean meshes (M_n, then the classifier, then everything jointly).
    Train(TrainArgs),
    /// Draw the loss curves of a training CSV as a PNG.
    Plot(PlotArgs),
    /// Create or inspect FCL model files.
    #[command(subcommand)]
    Model(ModelCommand),
    /// List the GPU adapters wgpu can reach, with the limits that matter here.
    Info,
    /// Measure the GPU: GEMM per form, denoises, a GPU = CPU check per kernel variant,
    /// training; one table (what `scripts/gpu-report` runs).
    GpuReport(GpuReportArgs),
}

/// Arguments of `fcl-gpu gpu-report`.
#[derive(clap::Args, Debug)]
pub struct GpuReportArgs {
    /// Small sizes (well under a minute on lavapipe; what CI runs).
    #[arg(long)]
    pub quick: bool,
    /// The device's fp32 peak in GFLOP/s, for the share column (a few GPUs are known).
    #[arg(long, value_parser = parse::peak_gflops, allow_negative_numbers = true)]
    pub peak_gflops: Option<f64>,
}

/// Arguments of `fcl-gpu denoise`.
#[derive(clap::Args, Debug)]
pub struct DenoiseArgs {
    /// Input meshes (.glb, .gltf, .obj, .ply, .off, .stl) or folders (walked recursively).
    #[arg(required = true)]
    pub input: Vec<PathBuf>,
    /// Output path (one file: default `<stem>-denoised.<ext>` beside the input); with
    /// several inputs or a folder, an output folder that keeps relative paths (default: each
    /// result beside its input).
    #[arg(short, long)]
    pub output: Option<PathBuf>,
    /// Only part `i` of `n` of the sorted list of meshes (`0/4` … `3/4`): every mesh falls in
    /// exactly one part, for job arrays (see docs/batch.md).
    #[arg(long)]
    pub shard: Option<crate::batch::Shard>,
    /// Denoising method.
    #[arg(long, value_enum, default_value_t = Method::Fcl)]
    pub method: Method,
    /// Where FCL runs.
    #[arg(long, value_enum, default_value_t = Backend::Auto)]
    pub backend: Backend,
    /// FCL model: a .safetensors file, or `builtin` [default: the built-in model; a mesh
    /// made largely of long thin triangles gets the built-in one trained on such CAD parts].
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// FCL passes P: a count, or `auto` (another pass after heavy predicted noise or on a
    /// piecewise-flat surface, up to 4, the fourth only where the normals settle; docs/cli.md,
    /// "Passes").
    #[arg(long, default_value = "auto")]
    pub passes: PassCount,
    /// FCL tangential relaxation rounds per pass (0: off), or `auto` (one round when the
    /// input shows noise along the surface; docs/cli.md, "Relaxation").
    #[arg(long, default_value = "auto")]
    pub relax: RelaxCount,
    /// FCL: how far each vertex iteration also slides vertices along the surface (and along
    /// creases) towards an even spacing, as a share of the way. 0 (the default): vertices
    /// move along the surface's normals only; 0.1 gives heavy noise a cleaner surface but
    /// moves vertices away from where they were, and texture coordinates with them (docs/cli.md,
    /// "Vertex update").
    #[arg(long, default_value_t = crate::net::DEFAULT_TANGENTIAL, value_parser = parse::tangential)]
    pub tangential: f32,
    /// Overwrite an existing output file.
    #[arg(long)]
    pub force: bool,
    /// BNF: normal filtering iterations.
    #[arg(long, default_value_t = BnfParams::default().normal_iters, value_parser = parse::normal_iters)]
    pub normal_iters: usize,
    /// Taubin: shrinking factor λ.
    #[arg(long, default_value_t = TaubinParams::default().lambda, value_parser = parse::lambda)]
    pub lambda: f32,
    /// Taubin: inflating factor μ (below −λ).
    #[arg(long, default_value_t = TaubinParams::default().mu, allow_negative_numbers = true, value_parser = parse::mu)]
    pub mu: f32,
    /// Taubin: steps (one λ and one μ pass each).
    #[arg(long, default_value_t = TaubinParams::default().steps, value_parser = parse::steps)]
    pub steps: usize,
    /// Vertex update iterations [default: 10 for BNF, 10 per FCL pass].
    #[arg(long, value_parser = parse::vertex_iters)]
    pub vertex_iters: Option<usize>,
}

/// Arguments of `fcl-gpu noise`.
#[derive(clap::Args, Debug)]
pub struct NoiseArgs {
    /// Input mesh.
    pub input: PathBuf,
    /// Output path.
    #[arg(short, long)]
    pub output: PathBuf,
    /// The noise as a spec string (normal:0.3, iso:0.3, imp:0.5@0.5, normal:0.2+imp:0.2);
    /// replaces --gaussian, --impulsive and --isotropic.
    #[arg(long)]
    pub noise: Option<NoiseSpec>,
    /// Gaussian σ in units of the mean edge length.
    #[arg(long, default_value_t = 0.2, value_parser = parse::gaussian)]
    pub gaussian: f32,
    /// Fraction of vertices hit by impulsive noise (σ = 0.5 ē).
    #[arg(long, default_value_t = 0.0, value_parser = parse::noise_impulsive)]
    pub impulsive: f32,
    /// Displace along random directions instead of the vertex normals.
    #[arg(long)]
    pub isotropic: bool,
    /// Random seed.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Overwrite an existing output file.
    #[arg(long)]
    pub force: bool,
}

/// Arguments of `fcl-gpu eval`.
#[derive(clap::Args, Debug)]
pub struct EvalArgs {
    /// Denoised mesh or folder (pairs mode).
    #[arg(long)]
    pub denoised: Option<PathBuf>,
    /// Clean mesh or folder; in synthesis mode it may be given again for more folders (the
    /// meshes of all of them form one table, e.g. a training folder's validation meshes and
    /// a second folder's).
    #[arg(long, required = true)]
    pub clean: Vec<PathBuf>,
    /// Noise to synthesise (synthesis mode): spec strings, comma separated (normal:0.3,
    /// iso:0.2, imp:0.5, normal:0.2+imp:0.2; a bare number is normal:σ).
    #[arg(long, value_delimiter = ',')]
    pub noise: Vec<NoiseSpec>,
    /// Methods to compare (synthesis mode).
    #[arg(long, value_enum, value_delimiter = ',', default_values = ["noisy", "bnf", "taubin", "fcl"])]
    pub methods: Vec<EvalMethod>,
    /// Also an impulsive-noise level with this fraction of vertices (synthesis mode).
    #[arg(long, value_parser = parse::impulsive)]
    pub impulsive: Option<f32>,
    /// Only these meshes (file stems), comma separated.
    #[arg(long, value_delimiter = ',')]
    pub only: Vec<String>,
    /// Seed of the synthetic noise.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// FCL model for the FCL rows (synthesis mode; CPU reference): a .safetensors file, or
    /// `builtin` [default: the built-in model; a noisy mesh made largely of long thin
    /// triangles gets the built-in one trained on such CAD parts, as `denoise` does].
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Leave out the FCL column (the same as leaving fcl out of --methods).
    #[arg(long)]
    pub no_fcl: bool,
    /// FCL passes: a count or `auto`.
    #[arg(long, default_value = "auto")]
    pub passes: PassCount,
    /// FCL tangential relaxation rounds per pass, or `auto`.
    #[arg(long, default_value = "auto")]
    pub relax: RelaxCount,
    /// FCL: the share of the way each vertex iteration slides vertices along the surface
    /// (0, the default: off; 0.1 for heavy noise).
    #[arg(long, default_value_t = crate::net::DEFAULT_TANGENTIAL, value_parser = parse::tangential)]
    pub tangential: f32,
    /// FCL vertex iterations per pass.
    #[arg(long, default_value_t = crate::net::DEFAULT_VERTEX_ITERS, value_parser = parse::vertex_iters)]
    pub vertex_iters: usize,
    /// Write a contact sheet per mesh and noise into this folder (synthesis mode): each
    /// method's result then the clean mesh, their error heat maps below (needs a GPU adapter;
    /// lavapipe is fine).
    #[arg(long)]
    pub pictures: Option<PathBuf>,
    /// Replace contact sheets that exist (with --pictures).
    #[arg(long)]
    pub force: bool,
    /// Print what the noise is instead of denoising: displacement RMS (× mean edge), its
    /// parts along the normals and in the tangent planes, its share along one direction,
    /// and the correlation of the normal displacement 1 / 2 / 4 / 8 rings apart. With
    /// --denoised NOISY --clean CLEAN for a scan and its ground truth (the same vertices), or
    /// with --noise for synthetic kinds on each clean mesh; to pick the noise spec that
    /// matches a scanner.
    #[arg(long)]
    pub noise_stats: bool,
}

/// Arguments of `fcl-gpu plot`.
#[derive(clap::Args, Debug)]
pub struct PlotArgs {
    /// CSV written by `fcl-gpu train`.
    pub csv: PathBuf,
    /// Output PNG.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Overwrite an existing output file.
    #[arg(long)]
    pub force: bool,
}

/// Parses the arguments and runs the command.
pub fn run(cli: Cli) -> Result<()> {
    let quiet = cli.quiet;
    match cli.command {
        Command::Denoise(a) => denoise::run(a, quiet, cli.verbose),
        Command::Noise(a) => noise::run(a, quiet),
        Command::Eval(a) => eval::run(a, quiet),
        Command::Train(a) => train::run(a, quiet),
        Command::Render(a) => render::run(a, quiet),
        Command::Plot(a) => model::plot(a, quiet),
        Command::Model(m) => model::run(m, quiet),
        Command::Info => {
            model::info();
            Ok(())
        }
        Command::GpuReport(a) => model::gpu_report(a, quiet),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_argument_parses_into_its_field() {
        // clap checks each value parser's type against its field only when the argument is
        // read: this walks them all.
        use clap::CommandFactory;
        Cli::command().debug_assert();
        for args in [
            vec![
                "fcl-gpu",
                "render",
                "a.obj",
                "-o",
                "a.png",
                "--size",
                "64",
                "--max-deg",
                "20",
                "--view",
                "10,20",
            ],
            vec![
                "fcl-gpu",
                "denoise",
                "a.obj",
                "--vertex-iters",
                "3",
                "--normal-iters",
                "4",
                "--steps",
                "5",
                "--lambda",
                "0.4",
                "--mu",
                "-0.6",
                "--passes",
                "2",
                "--relax",
                "1",
                "--tangential",
                "0.25",
            ],
            vec![
                "fcl-gpu",
                "train",
                "--epochs",
                "1,2,3",
                "--batch",
                "8",
                "--lr",
                "0.01",
                "--warmup",
                "5",
                "--halve-at",
                "2",
                "--samples",
                "9",
                "--impulsive",
                "0.2",
                "--val-max-faces",
                "10",
            ],
            vec![
                "fcl-gpu",
                "eval",
                "--clean",
                "d",
                "--noise",
                "0.2",
                "--impulsive",
                "0.3",
                "--vertex-iters",
                "4",
                "--passes",
                "auto",
            ],
            vec![
                "fcl-gpu",
                "noise",
                "a.obj",
                "-o",
                "b.obj",
                "--gaussian",
                "0.1",
                "--impulsive",
                "0.2",
            ],
            vec!["fcl-gpu", "gpu-report", "--peak-gflops", "100"],
        ] {
            Cli::try_parse_from(&args).unwrap_or_else(|e| panic!("{args:?}: {e}"));
        }
    }

    #[test]
    fn the_library_defaults_are_the_command_lines() {
        let cli = Cli::try_parse_from(["fcl-gpu", "denoise", "scan.glb"]).unwrap();
        let Command::Denoise(a) = cli.command else {
            panic!("a denoise command")
        };
        assert_eq!(a.method, Method::Fcl);
        assert_eq!(a.backend, Backend::Auto);
        let opts = crate::net::DenoiseOptions {
            tangential: a.tangential,
            ..crate::net::DenoiseOptions::from_counts(a.passes, a.relax, a.vertex_iters)
        };
        assert_eq!(opts, crate::net::DenoiseOptions::default());
        // And the defaults are the auto rules, not the plain pipeline.
        assert!(opts.auto_passes && opts.auto_relax);
        assert_ne!(opts, crate::net::DenoiseOptions::plain());
    }
}

/// Arguments of `fcl-gpu render`.
#[derive(clap::Args, Debug)]
pub struct RenderArgs {
    /// Mesh to draw.
    pub input: PathBuf,
    /// Output PNG.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Width and height in pixels.
    #[arg(long, default_value_t = 512, value_parser = parse::size)]
    pub size: u32,
    /// View: iso, front, back, left, right, top, bottom, or AZ,EL in degrees.
    #[arg(long, default_value = "iso", allow_hyphen_values = true)]
    pub view: crate::render::View,
    /// Smooth shading (area-weighted vertex normals) instead of flat faces.
    #[arg(long)]
    pub smooth: bool,
    /// Colour each face by its normal-angle error against this clean mesh (same faces).
    #[arg(long)]
    pub clean: Option<PathBuf>,
    /// Top of the error scale in degrees (with --clean).
    #[arg(long, default_value_t = 30.0, value_parser = parse::max_deg)]
    pub max_deg: f32,
    /// Overwrite an existing output file.
    #[arg(long)]
    pub force: bool,
}
