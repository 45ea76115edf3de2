//! What a denoise run is asked to do and what it reports, the same for both backends: pass
//! count (fixed or noise-adaptive), vertex iterations, chunking, and the statistics.

/// Options of the FCL denoise pipeline.
#[derive(Clone, Debug, PartialEq)]
pub struct DenoiseOptions {
    /// FCL passes P (each: features, network, filtering, vertex update); with
    /// [`Self::auto_passes`], the most passes.
    pub passes: usize,
    /// Noise-adaptive passes: after each pass, [`auto_continue`](super::auto_continue)
    /// decides from that pass's [`PassSignals`](super::PassSignals) whether another runs,
    /// up to [`Self::passes`].
    pub auto_passes: bool,
    /// Vertex update iterations K after each pass (default 10: chosen on the validation
    /// split, see docs/training.md; the spec's default is 20).
    pub vertex_iters: usize,
    /// The share of the way each vertex iteration also moves a vertex towards its ring mean
    /// along the surface (within its tangent plane, or along a crease;
    /// [`update_vertices`](crate::filter::update_vertices)); 0: vertex iterations move
    /// vertices along face normals only, as the spec's, and the default
    /// ([`DEFAULT_TANGENTIAL`]); [`HEAVY_NOISE_TANGENTIAL`] is the share measured for heavy
    /// noise.
    pub tangential: f32,
    /// Patches per network chunk on the CPU backend (bounds memory on any mesh size). The GPU
    /// sizes its chunks from the device's binding limits when it prepares a mesh instead
    /// (`GpuDenoiser::set_max_chunk_patches` caps them), so it does not read this field.
    pub chunk: usize,
    /// Tangential relaxation rounds after each pass's vertex update: each moves vertices
    /// half-way to their ring's mean within the tangent plane
    /// ([`relax_tangential`](crate::filter::relax_tangential)), then re-runs the vertex
    /// update onto the filtered normals' planes (0: off). With [`Self::auto_relax`], the
    /// rounds when the rule relaxes.
    pub relax: usize,
    /// Taubin steps (λ 0.5, μ −0.53, uniform weights) on the input before the first pass
    /// (0: off). Host-side: [`GpuDenoiser::encode`](crate::gpu::GpuDenoiser::encode)
    /// refuses it, `denoise` applies it on both backends.
    pub presmooth: usize,
    /// Decide relaxation and pre-smoothing by [`relax_fires`](super::relax_fires): the first
    /// pass runs without either; when the rule fires after it, the run starts again with
    /// `presmooth` steps and `relax` rounds per pass.
    pub auto_relax: bool,
}

impl DenoiseOptions {
    /// Passes a run with these options made, given how many passes it measured
    /// ([`DenoiseStats::pass_signals`],
    /// [`GpuDenoiser::last_pass_signals`](crate::gpu::GpuDenoiser::last_pass_signals)): an
    /// auto run makes as many as it measured, at least one (the GPU measures none where the
    /// sliver guard made the run one plain pass); a fixed count runs that count (the GPU
    /// measures none).
    pub fn passes_ran(&self, measured: usize) -> usize {
        if self.auto_passes {
            measured.max(1)
        } else {
            self.passes
        }
    }

    /// An error naming the first field outside its range ([`crate::limits`]): the same
    /// ranges the command line parses with.
    pub fn validate(&self) -> crate::Result<()> {
        use crate::limits::{CHUNK, PASSES, PRESMOOTH, RELAX, TANGENTIAL, VERTEX_ITERS};
        TANGENTIAL
            .check(self.tangential as f64)
            .map(|_| 0)
            .and(PASSES.check(self.passes))
            .and(VERTEX_ITERS.check(self.vertex_iters))
            .and(RELAX.check(self.relax))
            .and(PRESMOOTH.check(self.presmooth))
            .and(CHUNK.check(self.chunk))
            .map(|_| ())
            .map_err(crate::Error::Usage)
    }
}

/// Default K: chosen on the validation split (docs/training.md); the spec's default is 20.
pub const DEFAULT_VERTEX_ITERS: usize = 10;

/// Default tangential share of the vertex update: 0, the spec's update (the command line's,
/// [`DenoiseOptions::default`]'s and [`DenoiseOptions::plain`]'s). A share lowers E_a under
/// heavy noise but moves vertices along the surface, away from where the clean mesh has
/// them (E_v up 22–82% on the validation meshes; docs/method.md, "The vertex update").
pub const DEFAULT_TANGENTIAL: f32 = 0.0;

/// The tangential share measured on the validation meshes for heavy noise
/// (`--tangential 0.1`: E_a −6% at σ 0.5, −13% at σ 0.7; docs/method.md);
/// [`GpuDenoiser::prepare`](crate::gpu::GpuDenoiser::prepare) records its steps beside the
/// spec's, so [`GpuDenoiser::encode`](crate::gpu::GpuDenoiser::encode) takes either.
pub const HEAVY_NOISE_TANGENTIAL: f32 = 0.1;

/// How many FCL passes to run: a fixed count, or noise-adaptive (`auto`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PassCount {
    /// Exactly this many (at least 1).
    Fixed(usize),
    /// 1 to [`AUTO_MAX_PASSES`](super::AUTO_MAX_PASSES), by [`auto_continue`](super::auto_continue).
    Auto,
}

impl std::str::FromStr for PassCount {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "auto" => Ok(Self::Auto),
            _ => crate::limits::PASSES
                .parse(s)
                .map(Self::Fixed)
                .map_err(|w| format!("{w}, or 'auto'")),
        }
    }
}

impl std::fmt::Display for PassCount {
    fn fmt(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        match self {
            Self::Fixed(n) => write!(f, "{n}"),
            Self::Auto => write!(f, "auto"),
        }
    }
}

impl PassCount {
    /// `opts` with this pass count.
    pub fn apply(self, opts: DenoiseOptions) -> DenoiseOptions {
        match self {
            Self::Fixed(passes) => DenoiseOptions {
                passes,
                auto_passes: false,
                ..opts
            },
            Self::Auto => DenoiseOptions {
                passes: super::AUTO_MAX_PASSES,
                auto_passes: true,
                ..opts
            },
        }
    }
}

/// Tangential relaxation: a fixed number of rounds per pass, or decided from the input
/// (`auto`: [`AUTO_PRESMOOTH_STEPS`] Taubin steps on the input and [`AUTO_RELAX_ROUNDS`]
/// rounds per pass when [`relax_fires`](super::relax_fires)).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RelaxCount {
    /// Exactly this many rounds per pass (0: off).
    Fixed(usize),
    /// [`AUTO_PRESMOOTH_STEPS`] and [`AUTO_RELAX_ROUNDS`], or none, by the input's
    /// tangential ratio.
    Auto,
}

/// The rounds per pass `--relax auto` makes when it relaxes.
pub const AUTO_RELAX_ROUNDS: usize = 1;

/// The Taubin steps on the input `--relax auto` makes when it relaxes.
pub const AUTO_PRESMOOTH_STEPS: usize = 1;

impl std::str::FromStr for RelaxCount {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "auto" => Ok(Self::Auto),
            _ => crate::limits::RELAX
                .parse(s)
                .map(Self::Fixed)
                .map_err(|w| format!("{w} (0: off), or 'auto'")),
        }
    }
}

impl std::fmt::Display for RelaxCount {
    fn fmt(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        match self {
            Self::Fixed(n) => write!(f, "{n}"),
            Self::Auto => write!(f, "auto"),
        }
    }
}

impl RelaxCount {
    /// `opts` with this relaxation.
    pub fn apply(self, opts: DenoiseOptions) -> DenoiseOptions {
        match self {
            Self::Fixed(relax) => DenoiseOptions {
                relax,
                auto_relax: false,
                ..opts
            },
            Self::Auto => DenoiseOptions {
                relax: AUTO_RELAX_ROUNDS,
                presmooth: AUTO_PRESMOOTH_STEPS,
                auto_relax: true,
                ..opts
            },
        }
    }
}

impl Default for DenoiseOptions {
    /// What `fcl-gpu denoise` does with no flags: `--passes auto`, `--relax auto`, 10 vertex
    /// iterations per pass (tested equal to the command line's parse of no flags).
    fn default() -> Self {
        Self::from_counts(PassCount::Auto, RelaxCount::Auto, None)
    }
}

impl DenoiseOptions {
    /// The options the command line (and the Python package) build from their pass count,
    /// relaxation and vertex iterations (`None`: the default K).
    pub fn from_counts(passes: PassCount, relax: RelaxCount, vertex_iters: Option<usize>) -> Self {
        relax.apply(passes.apply(Self {
            vertex_iters: vertex_iters.unwrap_or(DEFAULT_VERTEX_ITERS),
            tangential: DEFAULT_TANGENTIAL,
            ..Self::plain()
        }))
    }

    /// The spec's pipeline as it stands: one pass, no relaxation, no pre-smoothing (what
    /// [`GpuDenoiser::encode`](crate::gpu::GpuDenoiser::encode) records, and what the
    /// backend-agreement tests compare).
    pub fn plain() -> Self {
        Self {
            passes: 1,
            vertex_iters: DEFAULT_VERTEX_ITERS,
            tangential: 0.0,
            chunk: 2048,
            relax: 0,
            presmooth: 0,
            auto_relax: false,
            auto_passes: false,
        }
    }
}

/// What a denoise run did.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct DenoiseStats {
    /// Faces of the mesh.
    pub faces: usize,
    /// Patches run through the network (faces × passes, plus `--relax auto`'s probe).
    pub patches: usize,
    /// Nominal network FLOPs (spec §8 count).
    pub flops: f64,
    /// Seconds in the network forward.
    pub network_seconds: f64,
    /// CPU backend: seconds in each pass's features (face normals, the 20-round mean filter,
    /// a^M).
    pub features_seconds: f64,
    /// CPU backend: seconds cutting patches and filling their features.
    pub patch_seconds: f64,
    /// CPU backend: seconds filtering the centre normals with the coefficients.
    pub filter_seconds: f64,
    /// CPU backend: seconds in the vertex update (and relaxation).
    pub vertex_seconds: f64,
    /// Seconds overall.
    pub seconds: f64,
    /// With either auto rule, what the sliver guard measured and whether it made the run
    /// one plain pass ([`guard_slivers`](super::guard_slivers)).
    pub slivers: Option<super::SliverGuard>,
    /// With [`DenoiseOptions::auto_relax`], what the rule measured and decided.
    pub tangential: Option<super::TangentialDecision>,
    /// What each pass run measured (the signals `--passes auto` decides by), one per pass.
    pub pass_signals: Vec<super::PassSignals>,
}

impl DenoiseStats {
    /// Nominal GFLOP/s of the network part.
    pub fn gflops(&self) -> f64 {
        if self.network_seconds > 0.0 {
            self.flops / self.network_seconds / 1e9
        } else {
            0.0
        }
    }
}
