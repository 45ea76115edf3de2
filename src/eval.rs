//! Accuracy evaluation on synthetic noise: every method on every (mesh, noise) pair, and the
//! tables `fcl-gpu eval` prints — per mesh, and a summary per noise kind and mesh group with
//! the methods side by side and the best of each row in bold.

use crate::cpu;
use crate::filter::{self, BnfParams, TaubinParams};
use crate::metrics::{self, Scores};
use crate::net::DenoiseOptions;
use crate::net::Model;
use crate::noise::{self, NoiseSpec};
use crate::{Mesh, Result, Topology};
use std::collections::HashMap;
use std::fmt::Write;
use std::path::Path;

/// A column of the evaluation.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
pub enum EvalMethod {
    /// The noisy input itself.
    Noisy,
    /// Bilateral normal filtering, default parameters.
    Bnf,
    /// Taubin λ|μ smoothing, MeshLab's defaults.
    Taubin,
    /// FCL with the given model and options.
    Fcl,
}

impl EvalMethod {
    /// Every method, in column order.
    pub const ALL: [EvalMethod; 4] = [Self::Noisy, Self::Bnf, Self::Taubin, Self::Fcl];

    /// Its column name.
    pub fn label(self) -> &'static str {
        match self {
            Self::Noisy => "noisy",
            Self::Bnf => "BNF",
            Self::Taubin => "Taubin",
            Self::Fcl => "FCL",
        }
    }
}

/// One scored result.
#[derive(Clone, Debug)]
pub struct EvalRow {
    /// Mesh name.
    pub mesh: String,
    /// The noise, as its spec string.
    pub noise: String,
    /// The method.
    pub method: EvalMethod,
    /// Its scores against the clean mesh.
    pub scores: Scores,
    /// FCL passes run (it varies with `--passes auto`); `None` for the other methods.
    pub passes: Option<usize>,
}

/// What the FCL column runs.
#[derive(Clone, Copy, Debug)]
pub struct FclRun<'a> {
    /// The model.
    pub model: &'a Model,
    /// With the built-in default model, the built-in model for long thin triangles: a noisy
    /// mesh that [`wants_slivers_model`](crate::net::wants_slivers_model) runs on it instead,
    /// as `fcl-gpu denoise` does.
    pub slivers: Option<&'a Model>,
    /// The options.
    pub opts: &'a DenoiseOptions,
}

impl<'a> FclRun<'a> {
    /// The model `noisy` runs on.
    pub fn model_for(&self, noisy: &Mesh) -> &'a Model {
        match self.slivers {
            Some(m) if crate::net::wants_slivers_model(noisy) => m,
            _ => self.model,
        }
    }
}

/// Noises each clean mesh with each spec (the spec's seed is used as given) and scores each
/// method; `progress` is told (mesh, noise) before each pair.
pub fn synthetic(
    meshes: &[(String, Mesh)],
    specs: &[NoiseSpec],
    methods: &[EvalMethod],
    fcl: Option<FclRun>,
    progress: &dyn Fn(&str, &str),
) -> Result<Vec<EvalRow>> {
    synthetic_with(meshes, specs, methods, fcl, progress, &mut |_| {}, None)
}

/// What [`synthetic_with`] hands over per (mesh, noise): mesh name, noise spec string, the
/// clean mesh and every method's result.
pub type PairResults<'a> = (&'a str, &'a str, &'a Mesh, &'a [(EvalMethod, Mesh)]);

/// A receiver of [`PairResults`].
pub type PairSink<'a> = &'a mut dyn FnMut(PairResults) -> Result<()>;

/// [`synthetic`], also handing every (mesh, noise) pair's rows to `on_rows` as soon as they
/// are scored (a long run's table can be printed as it grows), and its output meshes to
/// `on_pair` (for pictures).
pub fn synthetic_with(
    meshes: &[(String, Mesh)],
    specs: &[NoiseSpec],
    methods: &[EvalMethod],
    fcl: Option<FclRun>,
    progress: &dyn Fn(&str, &str),
    on_rows: &mut dyn FnMut(&[EvalRow]),
    mut on_pair: Option<PairSink>,
) -> Result<Vec<EvalRow>> {
    let mut rows: Vec<EvalRow> = Vec::new();
    for (name, clean) in meshes {
        let topo = Topology::new(clean);
        for spec in specs {
            let label = spec.to_string();
            progress(name, &label);
            let noisy = noise::add_noise(clean, spec);
            let mut kept = Vec::new();
            let first = rows.len();
            for &m in methods {
                let mut passes = None;
                let out = match m {
                    EvalMethod::Noisy => noisy.clone(),
                    EvalMethod::Bnf => filter::bnf_with(&noisy, &topo, &BnfParams::default()),
                    EvalMethod::Taubin => filter::taubin(&noisy, &TaubinParams::default()),
                    EvalMethod::Fcl => match fcl {
                        Some(run) => {
                            let model = run.model_for(&noisy);
                            let (out, stats) =
                                cpu::denoise(&noisy, &topo, model, run.opts, &|_, _| {});
                            passes = Some(stats.pass_signals.len());
                            out
                        }
                        None => continue,
                    },
                };
                rows.push(EvalRow {
                    mesh: name.clone(),
                    noise: label.clone(),
                    method: m,
                    scores: metrics::evaluate(&out, clean)?,
                    passes,
                });
                if on_pair.is_some() {
                    kept.push((m, out));
                }
            }
            on_rows(&rows[first..]);
            if let Some(f) = on_pair.as_mut() {
                f((name, &label, clean, &kept))?;
            }
        }
    }
    Ok(rows)
}

/// One row per (mesh, noise, method), as markdown: [`PER_MESH_HEADER`], then a
/// [`per_mesh_row`] per row.
pub fn per_mesh_table(rows: &[EvalRow]) -> String {
    let mut s = String::from(PER_MESH_HEADER);
    for r in rows {
        let _ = writeln!(s, "{}", per_mesh_row(r));
    }
    s
}

/// The header lines of [`per_mesh_table`] (newline-terminated).
pub const PER_MESH_HEADER: &str =
    "| mesh | noise | method | E_a (°) | E_v (×1e-3) | E_s (×1e-3) |\n|---|---|---|---|---|---|\n";

/// One line of [`per_mesh_table`] (no newline).
pub fn per_mesh_row(r: &EvalRow) -> String {
    format!(
        "| {} | {} | {} | {:.2} | {:.4} | {:.4} |",
        r.mesh,
        r.noise,
        r.method.label(),
        r.scores.e_a,
        r.scores.e_v * 1e3,
        r.scores.e_s * 1e3
    )
}

/// A summary metric: its accessor, display scale and decimals.
type Column = (fn(&Scores) -> f64, f64, usize);

/// Means per (noise, group) with the methods side by side (E_a, then E_v), the smallest of
/// each metric in bold, and FCL's mean pass count when it varied (`--passes auto`). Groups:
/// all meshes, then each kind in `kinds` (mesh → kind).
pub fn summary_table(rows: &[EvalRow], kinds: &HashMap<String, String>) -> String {
    let mut methods: Vec<EvalMethod> = rows.iter().map(|r| r.method).collect();
    methods.sort();
    methods.dedup();
    let mut noises: Vec<&str> = Vec::new();
    let mut meshes: Vec<&str> = Vec::new();
    for r in rows {
        if !noises.contains(&r.noise.as_str()) {
            noises.push(&r.noise);
        }
        if !meshes.contains(&r.mesh.as_str()) {
            meshes.push(&r.mesh);
        }
    }
    let mut groups: Vec<(String, Vec<&str>)> =
        vec![(format!("all {}", meshes.len()), meshes.clone())];
    let mut kind_names: Vec<&String> = meshes.iter().filter_map(|m| kinds.get(*m)).collect();
    kind_names.sort();
    kind_names.dedup();
    for k in kind_names {
        let sel: Vec<&str> = meshes
            .iter()
            .copied()
            .filter(|m| kinds.get(*m) == Some(k))
            .collect();
        groups.push((format!("{k} ({})", sel.join(", ")), sel));
    }
    let mut s = String::from("| noise | group |");
    for metric in ["E_a", "E_v"] {
        for m in &methods {
            let _ = write!(s, " {} {metric} |", m.label());
        }
    }
    let passes: Vec<usize> = rows.iter().filter_map(|r| r.passes).collect();
    let show_passes = passes.iter().any(|&p| Some(&p) != passes.first());
    if show_passes {
        s.push_str(" FCL mean P |");
    }
    s.push_str("\n|---|---|");
    s.push_str(&"---|".repeat(2 * methods.len() + show_passes as usize));
    s.push('\n');
    for noise in &noises {
        for (gname, sel) in &groups {
            let mean = |m: EvalMethod, f: fn(&Scores) -> f64| {
                let v: Vec<f64> = rows
                    .iter()
                    .filter(|r| {
                        r.method == m && r.noise == *noise && sel.contains(&r.mesh.as_str())
                    })
                    .map(|r| f(&r.scores))
                    .collect();
                (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
            };
            let _ = write!(s, "| {noise} | {gname} |");
            let metrics: [Column; 2] = [(|x| x.e_a, 1.0, 2), (|x| x.e_v, 1e3, 4)];
            for (f, scale, digits) in metrics {
                let vals: Vec<Option<f64>> = methods.iter().map(|&m| mean(m, f)).collect();
                let best = vals.iter().flatten().copied().fold(f64::INFINITY, f64::min);
                for v in vals {
                    match v {
                        Some(x) if x == best => {
                            let _ = write!(s, " **{:.*}** |", digits, x * scale);
                        }
                        Some(x) => {
                            let _ = write!(s, " {:.*} |", digits, x * scale);
                        }
                        None => s.push_str(" – |"),
                    }
                }
            }
            if show_passes {
                let p: Vec<f64> = rows
                    .iter()
                    .filter(|r| r.noise == *noise && sel.contains(&r.mesh.as_str()))
                    .filter_map(|r| r.passes.map(|p| p as f64))
                    .collect();
                let _ = write!(s, " {:.2} |", p.iter().sum::<f64>() / p.len().max(1) as f64);
            }
            s.push('\n');
        }
    }
    s
}

/// Mesh kinds ("CAD", "organic", ...) from a markdown table with `file` and `kind` columns in
/// `<dir>/README.md`, or its parent's (the layout of ../shared/data/README.md); empty when
/// there is none. `eval` groups its summary by these, and the studies label their rows.
pub fn mesh_kinds(dir: &Path) -> HashMap<String, String> {
    let mut out = HashMap::new();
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::procedural;

    #[test]
    fn mesh_kinds_come_from_the_readme_table_of_the_folder_or_its_parent() {
        let root = std::env::temp_dir().join(format!("fcl-kinds-{}", std::process::id()));
        let sub = root.join("train");
        std::fs::create_dir_all(&sub).unwrap();
        std::fs::write(
            root.join("README.md"),
            "Meshes.\n\n| file | faces | kind |\n|---|---|---|\n| cow.obj | 5804 | organic |\n| joint.obj | 41808 | CAD |\n\nNot a table row: | x.obj | 1 | odd |\n",
        )
        .unwrap();
        let kinds = mesh_kinds(&sub);
        assert_eq!(kinds.get("cow").map(String::as_str), Some("organic"));
        assert_eq!(kinds.get("joint").map(String::as_str), Some("CAD"));
        assert_eq!(kinds.len(), 2, "{kinds:?}");
        assert!(mesh_kinds(&root.join("missing/deeper")).is_empty());
        std::fs::remove_dir_all(&root).unwrap();
    }

    #[test]
    fn summary_bolds_the_best_and_groups_by_kind() {
        let meshes = vec![
            ("box".to_string(), procedural::cube(6)),
            ("ball".to_string(), procedural::sphere(3)),
        ];
        let specs = ["normal:0.3".parse().unwrap(), "iso:0.3".parse().unwrap()];
        let methods = [EvalMethod::Noisy, EvalMethod::Bnf, EvalMethod::Taubin];
        let rows = synthetic(&meshes, &specs, &methods, None, &|_, _| {}).unwrap();
        assert_eq!(rows.len(), 2 * 2 * 3);
        let kinds: HashMap<String, String> = [("box", "CAD"), ("ball", "organic")]
            .iter()
            .map(|(a, b)| (a.to_string(), b.to_string()))
            .collect();
        let t = summary_table(&rows, &kinds);
        let lines: Vec<&str> = t.lines().collect();
        assert_eq!(lines.len(), 2 + 2 * 3, "{t}");
        assert!(lines[0].contains("Taubin E_a") && lines[0].contains("noisy E_v"));
        assert!(lines[2].starts_with("| normal:0.3 | all 2 |"), "{t}");
        assert!(t.contains("CAD (box)") && t.contains("organic (ball)"));
        // Two bold cells per row (one per metric), and never the noisy E_a on a cube.
        for l in &lines[2..] {
            assert_eq!(l.matches("**").count(), 4, "{l}");
        }
        let cad = lines
            .iter()
            .find(|l| l.contains("normal:0.3 | CAD"))
            .unwrap();
        let cells: Vec<&str> = cad.split('|').map(str::trim).collect();
        assert!(
            !cells[3].starts_with("**"),
            "noisy is not the best on a noisy cube: {cad}"
        );
    }

    #[test]
    fn summary_shows_the_mean_pass_count_when_it_varies() {
        let row = |mesh: &str, passes| EvalRow {
            mesh: mesh.into(),
            noise: "normal:0.7".into(),
            method: EvalMethod::Fcl,
            scores: Scores {
                e_a: 1.0,
                e_v: 0.0,
                e_s: 0.0,
                skipped_faces: 0,
            },
            passes: Some(passes),
        };
        let t = summary_table(&[row("a", 1), row("b", 2)], &HashMap::new());
        assert!(t.lines().next().unwrap().ends_with(" FCL mean P |"), "{t}");
        assert!(
            t.contains("| normal:0.7 | all 2 | **1.00** | **0.0000** | 1.50 |"),
            "{t}"
        );
        let t = summary_table(&[row("a", 1), row("b", 1)], &HashMap::new());
        assert!(!t.contains("mean P"), "{t}");
    }
}
