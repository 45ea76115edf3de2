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

/// `clean` with the noise of `spec` (seed 0).
pub fn noisy(clean: &fcl_gpu::Mesh, spec: &str) -> fcl_gpu::Result<fcl_gpu::Mesh> {
    let parsed: fcl_gpu::noise::NoiseSpec = spec.parse().map_err(fcl_gpu::Error::Invalid)?;
    Ok(fcl_gpu::noise::add_noise(clean, &parsed.with_seed(0)))
}
