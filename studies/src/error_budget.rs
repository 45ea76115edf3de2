//! Where the error is: for every validation mesh, noise and pass of one FCL run (built-in
//! model, fixed passes, no relaxation, CPU), E_a of
//!
//! - **(a)** the filtered normals, before the vertex update, against the clean face normals;
//! - **(b)** the mesh after the vertex update (K iterations, K = 10 as shipped), and the same
//!   normals given K = 40 and K = 200 from the same pass input (these do not feed the next pass);
//! - **(c)** the oracle: the vertex update driven by the *clean* face normals from the same pass
//!   input, at K = 10, 40 and 200 — what the update alone costs.
//!
//! (c) is what the vertex update costs with perfect normals; (a)→(b) what it costs with ours.
//! One CSV row per mesh, noise and pass (to `--csv FILE`, default docs/studies/error-budget.csv), then a
//! markdown table of group means (all nine, CAD, organic) per noise and pass on stdout.
//!
//! ```sh
//! cargo run --release -p fcl-studies -- error_budget [--passes 4] [--noise normal:0.1,...] [--csv FILE]
//! ```

use fcl_gpu::filter::update_vertices;
use fcl_gpu::net::{DenoiseOptions, PassCount};
use fcl_gpu::{cpu, metrics, net::Model, Mesh, Topology};
use std::collections::BTreeMap;
use std::fmt::Write as _;

use crate::validation;
use crate::validation::MESHES;

/// Vertex update iteration counts measured beside the shipped one (the first).
const KS: [usize; 3] = [10, 40, 200];

/// One row: (a), then (b) at each of [`KS`], then (c) at each of [`KS`].
struct Row {
    kind: String,
    noise: String,
    pass: usize,
    e: [f64; 7],
}

/// E_a of `input` moved by the vertex update onto `normals`, K iterations.
fn updated_error(
    input: &Mesh,
    topo: &Topology,
    normals: &[glam::Vec3],
    k: usize,
    clean: &Mesh,
) -> f64 {
    let mut m = input.clone();
    update_vertices(&mut m.positions, &m.faces, topo, normals, k, None, 0.0);
    metrics::angle_error(&m, clean).0
}

/// Runs the study; `argv[0]` is its name, the rest its arguments.
pub fn run(argv: Vec<String>) -> fcl_gpu::Result<()> {
    let args: Vec<String> = argv.into_iter().skip(1).collect();
    let arg = |name: &str| validation::arg(&args, name);
    let passes: usize = arg("--passes").map_or(4, |s| s.parse().expect("a pass count"));
    let noises =
        arg("--noise").unwrap_or_else(|| "normal:0.1,normal:0.3,normal:0.5,iso:0.3".into());
    let csv_path = arg("--csv").unwrap_or_else(|| "docs/studies/error-budget.csv".into());
    let data = std::path::PathBuf::from(arg("--data").unwrap_or_else(|| "../shared/data".into()));
    let model = Model::builtin();
    let mut csv = String::from(
        "mesh,kind,noise,pass,filtered,after_k10,after_k40,after_k200,oracle_k10,oracle_k40,oracle_k200\n",
    );
    let mut rows = Vec::new();
    for (dir, name) in MESHES {
        let kind = validation::kind(&data, dir, name)?;
        let (clean, topo, truth) = validation::load(&data, dir, name)?;
        for spec in noises.split(',') {
            let noisy = validation::noisy(&clean, spec)?;
            let opts = PassCount::Fixed(passes).apply(DenoiseOptions::plain());
            let mut input = noisy.clone();
            let t = std::time::Instant::now();
            cpu::denoise_observed(
                &noisy,
                &topo,
                &model,
                &opts,
                &|_, _| {},
                &mut |pass, out, filtered| {
                    let mut e = [0.0; 7];
                    e[0] = metrics::angle_error_normals(filtered, &truth).0;
                    e[1] = metrics::angle_error(out, &clean).0;
                    for (i, &k) in KS.iter().enumerate() {
                        if i > 0 {
                            e[1 + i] = updated_error(&input, &topo, filtered, k, &clean);
                        }
                        e[4 + i] = updated_error(&input, &topo, &truth, k, &clean);
                    }
                    let cells: Vec<String> = e.iter().map(|x| format!("{x:.3}")).collect();
                    let _ = writeln!(csv, "{name},{kind},{spec},{},{}", pass + 1, cells.join(","));
                    rows.push(Row {
                        kind: kind.clone(),
                        noise: spec.to_string(),
                        pass: pass + 1,
                        e,
                    });
                    input = out.clone();
                },
            );
            eprintln!("{name} {spec}: {:.1} s", t.elapsed().as_secs_f64());
        }
    }
    std::fs::write(&csv_path, csv).map_err(|source| fcl_gpu::Error::Io {
        path: csv_path.into(),
        source,
    })?;
    print!("{}", table(&rows));
    Ok(())
}

/// Group means per noise and pass, as a markdown table.
fn table(rows: &[Row]) -> String {
    const GROUPS: [&str; 3] = ["all 9", "CAD", "organic"];
    let mut groups: BTreeMap<(usize, usize, usize), (usize, [f64; 7])> = BTreeMap::new();
    // Noises in the order asked for, then the groups, then the passes.
    let order = |noise: &str| rows.iter().position(|r| r.noise == noise).unwrap_or(0);
    for r in rows {
        for g in ["all 9", r.kind.as_str()] {
            let gi = GROUPS.iter().position(|&x| x == g).unwrap_or(0);
            let slot = groups
                .entry((order(&r.noise), gi, r.pass))
                .or_insert((0, [0.0; 7]));
            slot.0 += 1;
            for (s, e) in slot.1.iter_mut().zip(r.e) {
                *s += e;
            }
        }
    }
    let mut out = String::from(
        "| noise | group | pass | (a) filtered normals | (b) after update, K 10 | K 40 | K 200 | (c) oracle, K 10 | K 40 | K 200 |\n|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for ((first, group, pass), (n, sums)) in &groups {
        let cells: Vec<String> = sums
            .iter()
            .map(|s| format!("{:.2}", s / *n as f64))
            .collect();
        let noise = &rows[*first].noise;
        let group = GROUPS[*group];
        let _ = writeln!(
            out,
            "| {noise} | {group} | {pass} | {} |",
            cells.join(" | ")
        );
    }
    out
}
