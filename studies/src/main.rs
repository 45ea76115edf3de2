//! The project's own studies: the measurements behind `--passes auto`, `--relax auto`, the
//! vertex update and the noise estimate (docs/method.md), where the error is, and the
//! procedural meshes used for timing and training. Not part of the product; their outputs
//! live under `docs/studies/`.
//!
//! ```sh
//! cargo run --release -p fcl-studies -- list          # every study, one line each
//! cargo run --release -p fcl-studies -- STUDY [ARGS]  # one of them (its file's docs say what ARGS)
//! ```

mod error_budget;
mod filter_study;
mod noise_calibration;
mod noise_probe;
mod passes_study;
mod procedural_facade;
mod procedural_mesh;
mod relax_probe_study;
mod tangential_study;
mod topology_bound;
mod validation;
mod vertex_update_study;

/// A study's entry: `argv[0]` is its name, the rest its arguments.
type Run = fn(Vec<String>) -> fcl_gpu::Result<()>;

/// Every study: name, what it answers, entry.
const STUDIES: &[(&str, &str, Run)] = &[
    (
        "passes_study",
        "which signal picks --passes auto (E_a per pass beside the candidate signals)",
        passes_study::run,
    ),
    (
        "tangential_study",
        "the study behind --relax auto (tangential ratio against relaxation rounds)",
        tangential_study::run,
    ),
    (
        "relax_probe_study",
        "how well --relax auto's probe stands in for a first pass",
        relax_probe_study::run,
    ),
    (
        "error_budget",
        "where the error is: filtered normals against the vertex update, per pass",
        error_budget::run,
    ),
    (
        "vertex_update_study",
        "vertex-update variants on one pass's filtered normals",
        vertex_update_study::run,
    ),
    (
        "filter_study",
        "what limits the filtered normals of one pass",
        filter_study::run,
    ),
    (
        "noise_probe",
        "does the network know each face's noise (a linear probe)",
        noise_probe::run,
    ),
    (
        "noise_calibration",
        "fits a new model's noise estimate onto the built-in model's scale",
        noise_calibration::run,
    ),
    (
        "topology_bound",
        "time and peak memory of a fan, a repeated triangle and an ordinary mesh",
        topology_bound::run,
    ),
    (
        "procedural_mesh",
        "writes a noisy procedural cube of any size, for timing",
        procedural_mesh::run,
    ),
    (
        "procedural_facade",
        "writes procedural buildings with shallow windows",
        procedural_facade::run,
    ),
];

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let list = || {
        eprintln!(
            "usage: fcl-studies STUDY [ARGS]  (cargo run --release -p fcl-studies -- STUDY ...)"
        );
        for (name, what, _) in STUDIES {
            eprintln!("  {name:<20} {what}");
        }
    };
    let Some(name) = args.first().cloned() else {
        list();
        std::process::exit(2);
    };
    if name == "list" || name == "--help" || name == "-h" {
        list();
        return;
    }
    let Some((_, _, run)) = STUDIES.iter().find(|(n, _, _)| *n == name) else {
        eprintln!("fcl-studies: no study '{name}'");
        list();
        std::process::exit(2);
    };
    if let Err(e) = run(args) {
        eprintln!("{name}: {e}");
        std::process::exit(1);
    }
}
