//! What the studies over the validation meshes share: the nine meshes (never trained on: the
//! validation split of ../shared/data/train and the meshes of ../shared/data/validation-extra)
//! and their `--name value` arguments.

/// (folder under ../shared/data, name, kind).
pub const MESHES: [(&str, &str, &str); 9] = [
    ("train", "cow", "organic"),
    ("train", "joint", "CAD"),
    ("train", "star", "CAD"),
    ("train", "lucy", "organic"),
    ("validation-extra", "girl", "organic"),
    ("validation-extra", "snoopy", "organic"),
    ("validation-extra", "armor-cat", "organic"),
    ("validation-extra", "building", "CAD"),
    ("validation-extra", "buildings-merged", "CAD"),
];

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

/// `clean` with the noise of `spec` (seed 0).
pub fn noisy(clean: &fcl_gpu::Mesh, spec: &str) -> fcl_gpu::Result<fcl_gpu::Mesh> {
    let parsed: fcl_gpu::noise::NoiseSpec = spec.parse().map_err(fcl_gpu::Error::Invalid)?;
    Ok(fcl_gpu::noise::add_noise(clean, &parsed.with_seed(0)))
}
