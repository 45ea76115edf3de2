//! What the studies over the validation meshes share: the nine meshes (never trained on: the
//! validation split of ../shared/data/train and the meshes of ../shared/data/validation-extra)
//! and their `--name value` arguments.

/// (folder under ../shared/data, name); each mesh's kind (CAD, organic) comes from the data
/// folder's README, as `fcl-gpu eval` reads it ([`kind`]).
pub const MESHES: [(&str, &str); 9] = [
    ("train", "cow"),
    ("train", "joint"),
    ("train", "star"),
    ("train", "lucy"),
    ("validation-extra", "girl"),
    ("validation-extra", "snoopy"),
    ("validation-extra", "armor-cat"),
    ("validation-extra", "building"),
    ("validation-extra", "buildings-merged"),
];

/// The kind of mesh `name` in `data`/`dir` by the folder's README (`fcl_gpu::eval::mesh_kinds`).
pub fn kind(data: &std::path::Path, dir: &str, name: &str) -> fcl_gpu::Result<String> {
    fcl_gpu::eval::mesh_kinds(&data.join(dir))
        .remove(name)
        .ok_or_else(|| {
            fcl_gpu::Error::Invalid(format!(
                "{name}: no kind in the README of {}",
                data.join(dir).display()
            ))
        })
}

/// The value after `--name` in `args`, if any.
pub fn arg(args: &[String], name: &str) -> Option<String> {
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1))
        .cloned()
}

/// Mesh `name` of `data`/`dir`: the clean mesh, its topology and its face normals.
pub fn load(
    data: &std::path::Path,
    dir: &str,
    name: &str,
) -> fcl_gpu::Result<(fcl_gpu::Mesh, fcl_gpu::Topology, Vec<glam::Vec3>)> {
    let clean = fcl_gpu::io::read(&data.join(dir).join(format!("{name}.obj")))?.mesh;
    let topo = fcl_gpu::Topology::new(&clean);
    let truth = clean.face_normals();
    Ok((clean, topo, truth))
}

/// `clean` with the noise of `spec` (seed 0, what the evaluation uses).
pub fn noisy(clean: &fcl_gpu::Mesh, spec: &str) -> fcl_gpu::Result<fcl_gpu::Mesh> {
    noisy_seeded(clean, spec, 0)
}

/// `clean` with the noise of `spec` drawn from `seed`.
pub fn noisy_seeded(
    clean: &fcl_gpu::Mesh,
    spec: &str,
    seed: u64,
) -> fcl_gpu::Result<fcl_gpu::Mesh> {
    let parsed: fcl_gpu::noise::NoiseSpec = spec.parse().map_err(fcl_gpu::Error::Invalid)?;
    Ok(fcl_gpu::noise::add_noise(clean, &parsed.with_seed(seed)))
}

/// `from` turned towards `to` by at most `limit` radians (the turn cap the studies try).
#[allow(dead_code)] // not every study that includes this module caps turns
pub fn turn_towards(from: glam::Vec3, to: glam::Vec3, limit: f32) -> glam::Vec3 {
    let phi = fcl_gpu::net::shift_angle(from, to);
    let axis = from.cross(to);
    if phi <= limit || axis.length() < 1e-9 {
        return to;
    }
    glam::Quat::from_axis_angle(axis.normalize(), limit) * from
}

/// Pearson correlation of two equally long series.
#[allow(dead_code)]
pub fn correlation(x: &[f64], y: &[f64]) -> f64 {
    let n = x.len() as f64;
    let (mx, my) = (x.iter().sum::<f64>() / n, y.iter().sum::<f64>() / n);
    let (mut sxy, mut sxx, mut syy) = (0.0, 0.0, 0.0);
    for (a, b) in x.iter().zip(y) {
        sxy += (a - mx) * (b - my);
        sxx += (a - mx) * (a - mx);
        syy += (b - my) * (b - my);
    }
    sxy / (sxx * syy).sqrt().max(1e-300)
}

/// A study's CSV on stdout: one row per mesh and noise as it comes, then the means per noise
/// over all nine meshes and per kind of mesh.
#[allow(dead_code)]
#[derive(Default)]
pub struct Table {
    sums: std::collections::BTreeMap<(usize, String), (usize, Vec<f64>)>,
}

#[allow(dead_code)]
impl Table {
    /// Prints the header of the per-mesh rows.
    pub fn header(columns: &str) {
        println!("mesh,kind,noise,{columns}");
    }

    /// Prints one mesh's row under noise number `ni` and adds it to its groups' sums.
    pub fn row(&mut self, name: &str, kind: &str, ni: usize, spec: &str, row: &[f64]) {
        let cells: Vec<String> = row.iter().map(|e| format!("{e:.3}")).collect();
        println!("{name},{kind},{spec},{}", cells.join(","));
        for g in ["all 9", kind] {
            let e = self
                .sums
                .entry((ni, g.to_string()))
                .or_insert((0, vec![0.0; row.len()]));
            e.0 += 1;
            for (s, x) in e.1.iter_mut().zip(row) {
                *s += x;
            }
        }
    }

    /// Prints the group means, `noises` the comma-separated specs the rows were numbered by.
    pub fn means(&self, noises: &str, columns: &str) {
        println!("\nnoise,group,{columns}");
        let names: Vec<&str> = noises.split(',').collect();
        for ((ni, g), (n, s)) in &self.sums {
            let cells: Vec<String> = s.iter().map(|x| format!("{:.3}", x / *n as f64)).collect();
            println!("{},{g},{}", names[*ni], cells.join(","));
        }
    }
}

/// One mesh under one noise, ready for one pass: what every study starts from.
#[allow(dead_code)]
pub struct Case<'a> {
    /// The mesh's name.
    pub name: &'static str,
    /// Its kind (CAD, organic).
    pub kind: &'a str,
    /// The noise's number in the list.
    pub ni: usize,
    /// The noise spec.
    pub spec: &'a str,
    /// The clean mesh.
    pub clean: &'a fcl_gpu::Mesh,
    /// The topology (shared by clean and noisy).
    pub topo: &'a fcl_gpu::Topology,
    /// The clean face normals.
    pub truth: &'a [glam::Vec3],
    /// The noisy mesh (seed 0).
    pub noisy: fcl_gpu::Mesh,
    /// The pass's features of the noisy mesh.
    pub pf: fcl_gpu::cpu::PassFeatures,
    /// A patch around every face of it.
    pub batch: fcl_gpu::patch::PatchBatch,
}

/// Calls `f` on each of the nine meshes under each of `noises` (comma-separated), patches cut
/// for `cfg`.
#[allow(dead_code)]
pub fn each_case(
    data: &std::path::Path,
    noises: &str,
    cfg: &fcl_gpu::net::Config,
    mut f: impl FnMut(&Case) -> fcl_gpu::Result<()>,
) -> fcl_gpu::Result<()> {
    for (dir, name) in MESHES {
        let kind = kind(data, dir, name)?;
        let (clean, topo, truth) = load(data, dir, name)?;
        for (ni, spec) in noises.split(',').enumerate() {
            let noisy = noisy(&clean, spec)?;
            let pf = fcl_gpu::cpu::PassFeatures::new(&noisy, &topo, cfg.mean_iters);
            let centres: Vec<u32> = (0..noisy.num_faces() as u32).collect();
            let batch = fcl_gpu::patch::build(&pf.source(&noisy, &topo), &centres, cfg.r, cfg.n);
            f(&Case {
                name,
                kind: &kind,
                ni,
                spec,
                clean: &clean,
                topo: &topo,
                truth: &truth,
                noisy,
                pf,
                batch,
            })?;
        }
    }
    Ok(())
}

/// E_a of `noisy` moved onto `normals` by the shipped K vertex iterations, against `clean`.
#[allow(dead_code)]
pub fn updated_error(
    noisy: &fcl_gpu::Mesh,
    topo: &fcl_gpu::Topology,
    normals: &[glam::Vec3],
    clean: &fcl_gpu::Mesh,
) -> f64 {
    let mut m = noisy.clone();
    fcl_gpu::filter::update_vertices(
        &mut m.positions,
        &m.faces,
        topo,
        normals,
        fcl_gpu::net::DEFAULT_VERTEX_ITERS,
        None,
        0.0,
    );
    fcl_gpu::metrics::angle_error(&m, clean).0
}
