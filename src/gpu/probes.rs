//! Test probes of [`GpuDenoiser`]: single stages run on inputs the CPU made, so tests can
//! compare them number by number. Hidden from the documentation; not for hosts.

use super::geometry::{self, GeometryScratch, MeshBuffers};
use super::kernels::Program;
use super::layout::ChunkLayout;
use super::network::{self, FaceInputs, NetScratch};
use super::{read_back_many, storage, GpuDenoiser};
use crate::{patch, Mesh, Result, Topology};
use glam::Vec3;

/// The probes upload and read activations as f32.
fn f32_only(k: &super::kernels::Kernels) -> Result<()> {
    if k.precision != crate::net::Precision::F32 {
        return Err(crate::Error::Unsupported(
            "the network probes read f32 activations: use f32 kernels".into(),
        ));
    }
    Ok(())
}

impl GpuDenoiser {
    /// Test probe: runs only the network (and the filter step) on a batch whose features were made on the
    /// CPU: the same inputs `cpu::forward` gets, so the two can be compared number by number.
    /// `normals` are the world-frame face normals the filter step sums.
    #[doc(hidden)]
    pub fn forward_batch(
        &mut self,
        batch: &patch::PatchBatch,
        normals: &[Vec3],
    ) -> Result<(crate::cpu::Outputs, Vec<Vec3>)> {
        f32_only(&self.kernels)?;
        let (d, q) = (&self.device, &self.queue);
        let chunk = ChunkLayout::new(d, batch);
        let net = NetScratch::new(d, &self.config, chunk.rows.max(1), chunk.patches.max(1));
        network::upload_features(q, batch, &net);
        let normal = storage(d, "normal", normals);
        let filtered = super::scratch(d, "filtered", 3 * normals.len());
        let mut prog = Program::new();
        network::encode_network(
            &self.kernels,
            d,
            &mut prog,
            &self.arch,
            &self.weights,
            &chunk,
            &net,
            &normal,
            &filtered,
        );
        let mut enc = d.create_command_encoder(&Default::default());
        self.kernels
            .run(&mut enc.begin_compute_pass(&Default::default()), &prog);
        q.submit([enc.finish()]);
        let n = self.config.n;
        let b = batch.len();
        let wanted = [
            (&net.wn, chunk.rows),
            (&net.wg, b * n),
            (&net.coeff, b * n),
            (&net.logits, b * crate::net::CATEGORIES),
            (&filtered, 3 * normals.len()),
        ];
        let [wn_rows, wg, coeff, logits, f]: [Vec<f32>; 5] = read_back_many(d, q, &wanted)?
            .try_into()
            .expect("five buffers read");
        self.check_errors()?;
        let mut wn = vec![0.0; b * n];
        let mut r = 0;
        for p in 0..b {
            for j in 0..batch.valid[p] as usize {
                wn[p * n + j] = wn_rows[r];
                r += 1;
            }
        }
        let filtered = batch
            .centers
            .iter()
            .map(|&c| Vec3::from_slice(&f[3 * c as usize..3 * c as usize + 3]))
            .collect();
        Ok((
            crate::cpu::Outputs {
                wn,
                wg,
                coeff,
                logits,
            },
            filtered,
        ))
    }

    /// Test probe: runs the per-pass geometry stages on `mesh` and the patch features of `batch` (its
    /// layout), returning (face normals, a^M, features as `[rows, 8]`), for comparison with
    /// the CPU (`Mesh::face_normals`, `features::*`, `patch::fill_features`).
    #[doc(hidden)]
    pub fn features_probe(
        &mut self,
        mesh: &Mesh,
        batch: &patch::PatchBatch,
    ) -> Result<(Vec<f32>, Vec<f32>, Vec<f32>)> {
        f32_only(&self.kernels)?;
        let (d, q, k) = (&self.device, &self.queue, &self.kernels);
        let topo = Topology::new(mesh);
        let m = MeshBuffers::new(d, mesh, &topo);
        let g = GeometryScratch::new(d, mesh.num_vertices(), mesh.num_faces());
        let pos = storage(d, "pos", &mesh.positions);
        let chunk = ChunkLayout::new(d, batch);
        let net = NetScratch::new(d, &self.config, chunk.rows.max(1), chunk.patches.max(1));
        let mut prog = Program::new();
        {
            let pass = &mut prog;
            geometry::face_geometry(k, d, pass, &m, &pos, &g.normal, &g.centroid);
            geometry::mean_filter_angle(k, d, pass, &m, &pos, &g, self.config.mean_iters);
            let f = FaceInputs {
                pos: &pos,
                tri: &m.tri,
                normal: &g.normal,
                centroid: &g.centroid,
                angle: &g.angle,
            };
            network::encode_features(k, d, pass, &chunk, &f, &net);
        }
        let mut enc = d.create_command_encoder(&Default::default());
        k.run(&mut enc.begin_compute_pass(&Default::default()), &prog);
        q.submit([enc.finish()]);
        let wanted = [
            (&g.normal, 3 * mesh.num_faces()),
            (&g.angle, mesh.num_faces()),
            (&net.x8, 8 * chunk.rows),
        ];
        let [normals, angle, x8]: [Vec<f32>; 3] = read_back_many(d, q, &wanted)?
            .try_into()
            .expect("three buffers read");
        self.check_errors()?;
        Ok((normals, angle, x8))
    }
}
