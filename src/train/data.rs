//! Training data (spec §6): clean meshes, noisy versions synthesised from recorded seeds,
//! category labels, coefficient targets, and category-balanced sampling into patch batches.
//! Everything is a pure function of the seed, the stage and the epoch, so runs (and resumed
//! runs) are reproducible.

use crate::cpu::PassFeatures;
use crate::features::{category_labels, coefficient_targets};
use crate::net::Targets;
use crate::net::{Config, DenoiseOptions, Model, CATEGORIES};
use crate::noise::{add_noise, NoiseSpec};
use crate::patch::{self, PatchBatch};
use crate::rng::Rng;
use crate::{Mesh, Topology};
use glam::Vec3;
use rayon::prelude::*;

/// One noisy training instance of a clean mesh.
pub struct Instance {
    /// Mesh name and noise, for logs.
    pub name: String,
    /// The noise it was made with (seed included).
    pub spec: NoiseSpec,
    noisy: Mesh,
    topo: Topology,
    pf: PassFeatures,
    layout_centroids: Vec<Vec3>,
    targets: Vec<f32>,
    labels: Vec<u8>,
    clean_normals: Vec<Vec3>,
    /// Faces of each category.
    by_category: [Vec<u32>; CATEGORIES],
}

impl Instance {
    /// Synthesises `spec` noise on `clean` and precomputes everything a batch needs; with
    /// `first`, the noisy copy is first denoised by one plain pass of that model (a
    /// cascade's second model learns from what the first leaves).
    pub fn new(
        name: &str,
        clean: &Mesh,
        clean_topo: &Topology,
        labels: &[u8],
        spec: NoiseSpec,
        cfg: &Config,
        first: Option<&Model>,
    ) -> Self {
        let mut noisy = add_noise(clean, &spec);
        if let Some(m) = first {
            noisy = first_pass(&noisy, clean_topo, m);
        }
        let topo = clean_topo.clone();
        let pf = PassFeatures::new(&noisy, &topo, cfg.mean_iters);
        let clean_normals = clean.face_normals();
        let targets = coefficient_targets(&pf.normals, &clean_normals);
        let mut by_category: [Vec<u32>; CATEGORIES] = Default::default();
        for (f, &l) in labels.iter().enumerate() {
            by_category[l as usize].push(f as u32);
        }
        Self {
            name: format!("{name} ({spec}, seed {})", spec.seed),
            spec,
            layout_centroids: noisy.face_centroids(),
            noisy,
            topo,
            pf,
            targets,
            labels: labels.to_vec(),
            clean_normals,
            by_category,
        }
    }

    /// `count` centre faces balanced over the categories present (sampling with replacement
    /// where a category has too few).
    pub fn sample(&self, count: usize, rng: &mut Rng) -> Vec<u32> {
        let present: Vec<&Vec<u32>> = self.by_category.iter().filter(|c| !c.is_empty()).collect();
        let mut out = Vec::with_capacity(count);
        for i in 0..count {
            let cat = present[i % present.len()];
            out.push(cat[rng.below(cat.len())]);
        }
        out
    }

    /// Patches and targets centred at `centers`.
    pub fn batch(&self, centers: &[u32], cfg: &Config) -> (PatchBatch, Targets) {
        let src = self.pf.source(&self.noisy, &self.topo);
        let mut b = patch::layout(&self.topo, &self.layout_centroids, centers, cfg.r, cfg.n);
        patch::fill_features(&mut b, &src);
        let n = cfg.n;
        let mut t = Targets {
            wn: vec![0.0; b.len() * n],
            labels: Vec::with_capacity(b.len()),
            clean: Vec::with_capacity(b.len()),
            normals: vec![Vec3::ZERO; b.len() * n],
        };
        for p in 0..b.len() {
            for j in 0..b.valid[p] as usize {
                let f = b.faces[p * n + j] as usize;
                t.wn[p * n + j] = self.targets[f];
                t.normals[p * n + j] = self.pf.normals[f];
            }
            let c = b.centers[p] as usize;
            t.labels.push(self.labels[c]);
            t.clean.push(self.clean_normals[c]);
        }
        (b, t)
    }

    /// The noisy mesh.
    pub fn noisy(&self) -> &Mesh {
        &self.noisy
    }
}

/// One plain pass of `first` over `noisy` (same faces as the clean mesh, so its topology).
fn first_pass(noisy: &Mesh, topo: &Topology, first: &Model) -> Mesh {
    crate::cpu::denoise(noisy, topo, first, &DenoiseOptions::plain(), &|_, _| {}).0
}

/// Builds the noisy instances of one clean mesh: one per noise level, seeds derived from
/// `seed`, the mesh's index and the level's index.
pub fn instances(
    name: &str,
    index: usize,
    clean: &Mesh,
    levels: &[NoiseSpec],
    seed: u64,
    cfg: &Config,
) -> Vec<Instance> {
    instances_after(name, index, clean, levels, seed, cfg, None)
}

/// [`instances`], each copy first denoised by one plain pass of `first` when given.
pub fn instances_after(
    name: &str,
    index: usize,
    clean: &Mesh,
    levels: &[NoiseSpec],
    seed: u64,
    cfg: &Config,
    first: Option<&Model>,
) -> Vec<Instance> {
    let topo = Topology::new(clean);
    let labels = category_labels(clean, &topo);
    levels
        .iter()
        .enumerate()
        .map(|(li, l)| {
            let spec = l.clone().with_seed(instance_seed(seed, index, li));
            Instance::new(name, clean, &topo, &labels, spec, cfg, first)
        })
        .collect()
}

/// The noise seed of mesh `index`'s copy under level `level`: the same whether the copy is
/// kept for the whole run ([`instances`]) or built when an epoch draws it ([`Streamed`]).
fn instance_seed(seed: u64, index: usize, level: usize) -> u64 {
    seed ^ ((index as u64) << 32) ^ (level as u64 * 0x9E37_79B9)
}

/// One epoch's instances: borrowed from data kept for the run, or built for this epoch.
pub enum EpochSet<'a> {
    /// Kept for the whole run.
    Kept(&'a [Instance]),
    /// Built for this epoch alone.
    Built(Vec<Instance>),
}

impl std::ops::Deref for EpochSet<'_> {
    type Target = [Instance];
    fn deref(&self) -> &[Instance] {
        match self {
            EpochSet::Kept(d) => d,
            EpochSet::Built(d) => d,
        }
    }
}

/// Where each epoch's noisy instances come from: kept for the whole run (a slice of
/// [`Instance`]s) or built per epoch ([`Streamed`]).
pub trait EpochData: Sync {
    /// The instances epoch `epoch` of stage `stage` samples from (a pure function of both).
    fn epoch(&self, stage: usize, epoch: usize) -> EpochSet<'_>;
}

impl EpochData for [Instance] {
    fn epoch(&self, _: usize, _: usize) -> EpochSet<'_> {
        EpochSet::Kept(self)
    }
}

impl EpochData for Vec<Instance> {
    fn epoch(&self, _: usize, _: usize) -> EpochSet<'_> {
        EpochSet::Kept(self)
    }
}

/// One clean training mesh with what every noisy copy of it shares.
struct CleanMesh {
    name: String,
    index: usize,
    mesh: Mesh,
    topo: Topology,
    labels: Vec<u8>,
}

/// Training data too large to keep every noisy copy: the clean meshes are kept, and each
/// epoch builds `per_epoch` noisy copies drawn without repeats from the mesh × level grid
/// (a pure function of the seed, the stage and the epoch, so a resume draws the same), then
/// drops them. A copy drawn twice is the same copy (`instance_seed`). Memory: the clean
/// meshes and one epoch's copies; time: building those copies every epoch.
pub struct Streamed {
    meshes: Vec<CleanMesh>,
    levels: Vec<NoiseSpec>,
    per_epoch: usize,
    seed: u64,
    cfg: Config,
    /// Every copy, once an epoch draws the whole grid: built once and kept (what the kept
    /// data would be, the same copies in the same order).
    all: std::sync::OnceLock<Vec<Instance>>,
    /// A cascade's first model ([`Streamed::after`], [`Instance::new`]).
    first: Option<std::sync::Arc<Model>>,
}

impl Streamed {
    /// `meshes`: (name, index in the run's mesh list, clean mesh).
    pub fn new(
        meshes: Vec<(String, usize, Mesh)>,
        levels: &[NoiseSpec],
        per_epoch: usize,
        seed: u64,
        cfg: &Config,
    ) -> Self {
        let meshes = meshes
            .into_par_iter()
            .map(|(name, index, mesh)| {
                let topo = Topology::new(&mesh);
                let labels = category_labels(&mesh, &topo);
                CleanMesh {
                    name,
                    index,
                    mesh,
                    topo,
                    labels,
                }
            })
            .collect();
        Self {
            meshes,
            levels: levels.to_vec(),
            per_epoch: per_epoch.max(1),
            seed,
            cfg: cfg.clone(),
            all: std::sync::OnceLock::new(),
            first: None,
        }
    }

    /// Every copy first denoised by one plain pass of `first` (a cascade's second model).
    pub fn after(mut self, first: Option<std::sync::Arc<Model>>) -> Self {
        self.first = first;
        self
    }

    /// Cells of the grid: (mesh, level).
    fn cells(&self) -> usize {
        self.meshes.len() * self.levels.len()
    }

    /// The (mesh, level) cells epoch `epoch` of stage `stage` draws, ascending.
    pub fn draw(&self, stage: usize, epoch: usize) -> Vec<(usize, usize)> {
        let n = self.cells();
        let k = self.per_epoch.min(n);
        let mut rng =
            Rng::new(self.seed ^ 0x57EA_0000_0000 ^ ((stage as u64) << 40) ^ (epoch as u64));
        // Partial Fisher–Yates over the cell indices.
        let mut idx: Vec<u32> = (0..n as u32).collect();
        for i in 0..k {
            let j = i + rng.below(n - i);
            idx.swap(i, j);
        }
        let mut cells: Vec<u32> = idx[..k].to_vec();
        cells.sort_unstable();
        let l = self.levels.len();
        cells
            .into_iter()
            .map(|c| (c as usize / l, c as usize % l))
            .collect()
    }

    /// Number of clean meshes.
    pub fn meshes(&self) -> usize {
        self.meshes.len()
    }
}

impl Streamed {
    /// The copies of `cells`, built in parallel.
    fn build(&self, cells: Vec<(usize, usize)>) -> Vec<Instance> {
        cells
            .into_par_iter()
            .map(|(m, l)| {
                let c = &self.meshes[m];
                let spec = self.levels[l]
                    .clone()
                    .with_seed(instance_seed(self.seed, c.index, l));
                Instance::new(
                    &c.name,
                    &c.mesh,
                    &c.topo,
                    &c.labels,
                    spec,
                    &self.cfg,
                    self.first.as_deref(),
                )
            })
            .collect()
    }
}

impl EpochData for Streamed {
    fn epoch(&self, stage: usize, epoch: usize) -> EpochSet<'_> {
        if self.per_epoch >= self.cells() {
            // Every epoch draws every cell: build them once.
            return EpochSet::Kept(self.all.get_or_init(|| self.build(self.draw(0, 0))));
        }
        EpochSet::Built(self.build(self.draw(stage, epoch)))
    }
}

/// The epoch's samples: (instance, centre face), `per_mesh` from each instance, shuffled.
pub fn epoch_samples(
    data: &[Instance],
    per_mesh: usize,
    seed: u64,
    stage: usize,
    epoch: usize,
) -> Vec<(u32, u32)> {
    let mut rng = Rng::new(seed ^ 0xA5A5_0000_0000 ^ ((stage as u64) << 40) ^ (epoch as u64));
    let mut all: Vec<(u32, u32)> = Vec::new();
    for (i, inst) in data.iter().enumerate() {
        all.extend(
            inst.sample(per_mesh, &mut rng)
                .into_iter()
                .map(|f| (i as u32, f)),
        );
    }
    for i in (1..all.len()).rev() {
        let j = rng.below(i + 1);
        all.swap(i, j);
    }
    all
}

/// One batch from `samples` (any mix of instances), in sample order.
pub fn make_batch(
    data: &[Instance],
    samples: &[(u32, u32)],
    cfg: &Config,
) -> (PatchBatch, Targets) {
    let mut out: Option<(PatchBatch, Targets)> = None;
    // Consecutive runs of one instance become one patch build; order is kept.
    let mut i = 0;
    while i < samples.len() {
        let inst = samples[i].0;
        let mut j = i;
        while j < samples.len() && samples[j].0 == inst {
            j += 1;
        }
        let centers: Vec<u32> = samples[i..j].iter().map(|s| s.1).collect();
        let (b, t) = data[inst as usize].batch(&centers, cfg);
        out = Some(match out {
            None => (b, t),
            Some((mut ob, mut ot)) => {
                ob.centers.extend(b.centers);
                ob.valid.extend(b.valid);
                ob.faces.extend(b.faces);
                ob.adj.extend(b.adj);
                ob.feat.extend(b.feat);
                ot.wn.extend(t.wn);
                ot.labels.extend(t.labels);
                ot.clean.extend(t.clean);
                ot.normals.extend(t.normals);
                (ob, ot)
            }
        });
        i = j;
    }
    out.unwrap_or_default()
}

/// Noise of the validation meshes a training run scores after each epoch: Gaussian along
/// the normals, σ in units of the mean edge length.
pub const VALIDATION_SIGMA: f32 = 0.2;

/// A validation mesh and its noisy copy (σ [`VALIDATION_SIGMA`], seeded from the run's seed
/// so every epoch and every resume scores the same input).
pub fn validation_pair(clean: crate::Mesh, seed: u64) -> (crate::Mesh, crate::Mesh) {
    validation_pair_after(clean, seed, None)
}

/// [`validation_pair`], the noisy copy first denoised by one plain pass of `first` when given.
pub fn validation_pair_after(
    clean: crate::Mesh,
    seed: u64,
    first: Option<&Model>,
) -> (crate::Mesh, crate::Mesh) {
    let spec = crate::noise::NoiseSpec {
        gaussian: VALIDATION_SIGMA,
        seed: seed ^ 0x5EED,
        ..Default::default()
    };
    let mut noisy = crate::noise::add_noise(&clean, &spec);
    if let Some(m) = first {
        noisy = first_pass(&noisy, &Topology::new(&clean), m);
    }
    (clean, noisy)
}
