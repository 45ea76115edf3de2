//! `fcl-gpu noise`: synthetic noise on a mesh file.

use super::common::*;
use super::NoiseArgs;
use crate::noise::{self, NoiseSpec};
use crate::{io, Error, Result};
use std::path::Path;

/// Runs `fcl-gpu noise`.
pub fn run(a: NoiseArgs, quiet: bool) -> Result<()> {
    let NoiseArgs {
        input,
        output,
        noise,
        gaussian,
        impulsive,
        isotropic,
        seed,
        force,
    } = a;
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

fn add_noise(input: &Path, out: &Path, spec: &NoiseSpec, force: bool, quiet: bool) -> Result<()> {
    if !(spec.gaussian >= 0.0 && (0.0..=1.0).contains(&spec.impulsive)) {
        return Err(Error::Usage(
            "--gaussian must be ≥ 0 and --impulsive within 0..1".into(),
        ));
    }
    io::Format::from_path(out)?;
    check_output(out, &[input], force)?;
    let loaded = load(input, quiet)?;
    check_outputs(&loaded, out, force)?;
    let noisy = noise::add_noise(&loaded.mesh, spec);
    loaded.write(&noisy.positions, out)?;
    say(quiet, &format!("wrote {} ({:?})", out.display(), spec));
    Ok(())
}
