//! What limits the filtered normals of one pass (built-in model or `--model`, CPU, seed 0, the nine
//! validation meshes), three questions at once:
//!
//! - **Turns.** The spec's patch frame turns the mean normal onto +z by the minimal rotation,
//!   so the turn about z follows the mesh's orientation. E_a of the filtered normals with the
//!   patch features turned by 0°, 90°, 180°, 270° about z, and with the coefficients averaged
//!   over the four (a test-time ensemble at 4× the network's cost).
//! - **W^n as a noise estimate.** W^n's training target is 1 − angle/π between a face's noisy
//!   and clean normal: the mean true angle, the mean predicted one, their correlation over the
//!   centre faces, and the mean turn the filter gives each normal.
//! - **A cap on the turn.** Each filtered normal reached from the noisy one by turning at most
//!   κ × a noise angle: the network's own per-face estimate (κ 2), the true per-face angle
//!   (an oracle, κ 1), the true mean angle of the mesh (an oracle, κ 1.5), and the median
//!   angle between edge-adjacent input faces (measurable, κ 2). E_a of the normals (a) and of
//!   the mesh after the K = 10 vertex update (b).
//!
//! One CSV row per mesh and noise on stdout, then the group means (all nine, CAD, organic).
//!
//! ```sh
//! cargo run --release -p fcl-studies -- filter_study [--noise normal:0.1,...] [--data ../shared/data] [--model M]
//! ```

use fcl_gpu::net::{normal_shift_deg, normal_shift_sum, shift_angle, Model};
use fcl_gpu::patch::FEAT;
use fcl_gpu::{cpu, metrics, Mesh, Topology};
use glam::Vec3;

use crate::validation;
use crate::validation::{correlation, turn_towards, updated_error, Table};

/// Turns of the patch frame about z.
const TURNS: usize = 4;

const COLUMNS: &str = "turn0,turn90,turn180,turn270,turns_mean,\
true_deg,wn_deg,wn_r,filter_turn_deg,\
plain_a,plain_b,cap_wn2_a,cap_wn2_b,cap_oracle_face1_a,cap_oracle_face1_b,\
cap_oracle_level1.5_a,cap_oracle_level1.5_b,cap_dihedral2_a,cap_dihedral2_b";

/// `feat` with every slot's normal and centroid turned by `a` radians about z.
fn turned(feat: &[f32], a: f32) -> Vec<f32> {
    let (s, c) = a.sin_cos();
    let mut out = feat.to_vec();
    for slot in out.chunks_exact_mut(FEAT) {
        for o in [0, 3] {
            let (x, y) = (slot[o], slot[o + 1]);
            slot[o] = c * x - s * y;
            slot[o + 1] = s * x + c * y;
        }
    }
    out
}

/// The median angle between the normals of edge-adjacent faces (each pair once).
fn median_dihedral(normals: &[Vec3], topo: &Topology) -> f32 {
    let mut d: Vec<f32> = Vec::new();
    for (f, n) in normals.iter().enumerate() {
        for &g in topo.face_edge_neighbors.row(f) {
            if g as usize > f {
                d.push(shift_angle(*n, normals[g as usize]));
            }
        }
    }
    if d.is_empty() {
        return std::f32::consts::PI;
    }
    let k = d.len() / 2;
    *d.select_nth_unstable_by(k, |a, b| a.total_cmp(b)).1
}

/// E_a of `normals` and of `noisy` moved onto them by the shipped K vertex iterations.
fn both_errors(
    noisy: &Mesh,
    topo: &Topology,
    normals: &[Vec3],
    clean: &Mesh,
    truth: &[Vec3],
) -> [f64; 2] {
    [
        metrics::angle_error_normals(normals, truth).0,
        updated_error(noisy, topo, normals, clean),
    ]
}

/// Runs the study; `argv[0]` is its name, the rest its arguments.
pub fn run(argv: Vec<String>) -> fcl_gpu::Result<()> {
    let args: Vec<String> = argv.into_iter().skip(1).collect();
    let arg = |name: &str| validation::arg(&args, name);
    let noises = arg("--noise").unwrap_or_else(|| "normal:0.1,normal:0.3,iso:0.3,view:0.3".into());
    let data = std::path::PathBuf::from(arg("--data").unwrap_or_else(|| "../shared/data".into()));
    let model = match arg("--model") {
        Some(path) => Model::load(std::path::Path::new(&path))?,
        None => Model::builtin(),
    };
    let cfg = &model.config;
    Table::header(COLUMNS);
    let mut table = Table::default();
    validation::each_case(&data, &noises, cfg, |c| {
        let (clean, topo, truth, noisy, pf) = (c.clean, c.topo, c.truth, &c.noisy, &c.pf);
        let base = &c.batch;
        let mut row = Vec::new();

        // Turns, and the ensemble over them.
        let mut mean = vec![0.0f32; base.len() * base.n];
        let mut plain = None;
        for t in 0..TURNS {
            let mut b = base.clone();
            b.feat = turned(&base.feat, t as f32 * std::f32::consts::TAU / TURNS as f32);
            let out = cpu::forward(&model, &b);
            let filtered = cpu::filter_normals(&b, &out.coeff, &pf.normals);
            row.push(metrics::angle_error_normals(&filtered, truth).0);
            for (m, c) in mean.iter_mut().zip(&out.coeff) {
                *m += c / TURNS as f32;
            }
            if t == 0 {
                plain = Some((out, filtered));
            }
        }
        let ensemble = cpu::filter_normals(base, &mean, &pf.normals);
        row.push(metrics::angle_error_normals(&ensemble, truth).0);

        // W^n of the centre slots as a per-face noise angle.
        let (out, filtered) = plain.expect("at least one turn");
        let true_angle: Vec<f32> = (0..base.len())
            .map(|f| shift_angle(pf.normals[f], truth[f]))
            .collect();
        let wn_angle: Vec<f32> = (0..base.len())
            .map(|p| (1.0 - out.wn[p * base.n]) * std::f32::consts::PI)
            .collect();
        let deg = |v: &[f32]| {
            v.iter()
                .map(|x| x.to_degrees() as f64)
                .collect::<Vec<f64>>()
        };
        let mean_deg = |v: &[f32]| deg(v).iter().sum::<f64>() / v.len() as f64;
        row.push(mean_deg(&true_angle));
        row.push(mean_deg(&wn_angle));
        row.push(correlation(&deg(&true_angle), &deg(&wn_angle)));
        row.push(normal_shift_deg(
            normal_shift_sum(&filtered, &pf.normals),
            base.len(),
        ));

        // Caps on the turn.
        let level = true_angle.iter().sum::<f32>() / true_angle.len() as f32;
        let dihedral = median_dihedral(&pf.normals, topo);
        let caps: [&dyn Fn(usize) -> f32; 5] = [
            &|_| f32::INFINITY,
            &|f| 2.0 * wn_angle[f],
            &|f| true_angle[f],
            &|_| 1.5 * level,
            &|_| 2.0 * dihedral,
        ];
        for cap in caps {
            let capped: Vec<Vec3> = (0..base.len())
                .map(|f| turn_towards(pf.normals[f], filtered[f], cap(f)))
                .collect();
            row.extend(both_errors(noisy, topo, &capped, clean, truth));
        }

        table.row(c.name, c.kind, c.ni, c.spec, &row);
        Ok(())
    })?;
    table.means(&noises, COLUMNS);
    Ok(())
}
