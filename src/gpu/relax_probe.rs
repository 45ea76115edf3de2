//! `--relax auto`'s probe on the GPU: the network on the [`probe_sample`]'s patches of the
//! input, recorded for one [`GpuDenoiser::denoise_prepared`] run and read back, so the
//! decision comes from the same sample and the same function as on the CPU
//! ([`probe_signals`]).

use super::denoiser::{GpuDenoiser, Prepared};
use super::read_back_many;
use crate::net::{probe_sample, probe_signals, PassSignals};
use crate::{Mesh, Result, Topology};
use glam::Vec3;

impl GpuDenoiser {
    /// Runs the probe on `mesh` (its positions, laid out as `prepared`'s faces) and returns
    /// the signals a plain first pass would show. Leaves the host vertex buffer holding
    /// `mesh`'s positions; the run that follows writes its own start positions anyway.
    pub(super) fn relax_probe(
        &self,
        mesh: &Mesh,
        topo: &Topology,
        prepared: &Prepared,
    ) -> Result<PassSignals> {
        let sample = probe_sample(topo, mesh.num_faces());
        // The probe's patches go through the prepared scratch, so its chunks fit it.
        let budget = self.row_budget().min(prepared.net.max_rows);
        let max_patches = prepared.net.max_patches;
        // The sampled faces' chunks first: their noise sums are the estimate.
        let (mut chunks, _) = self.chunks_of(mesh, topo, &sample.faces, budget, max_patches)?;
        let counted = chunks.len();
        let (partners, _) = self.chunks_of(mesh, topo, &sample.partners, budget, max_patches)?;
        chunks.extend(partners);
        let noise_sum = super::scratch(&self.device, "probe_noise_sum", chunks.len().max(1));
        let program = self.record_network(prepared, &prepared.pos, &chunks, &noise_sum);
        self.queue
            .write_buffer(&prepared.target, 0, bytemuck::cast_slice(&mesh.positions));
        let mut enc = self.device.create_command_encoder(&Default::default());
        {
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some("fcl relax probe"),
                timestamp_writes: None,
            });
            self.kernels.run(&mut pass, &prepared.programs.load);
            self.kernels.run(&mut pass, &program);
        }
        self.queue.submit([enc.finish()]);
        let nf = mesh.num_faces();
        let geo = &prepared.geo;
        let [sums, filtered, input]: [Vec<f32>; 3] = read_back_many(
            &self.device,
            &self.queue,
            &[
                (&noise_sum, chunks.len()),
                (&geo.filtered, 3 * nf),
                (&geo.normal, 3 * nf),
            ],
        )?
        .try_into()
        .expect("three buffers read");
        self.check_errors()?;
        let vecs = |v: &[f32]| -> Vec<Vec3> { v.chunks_exact(3).map(Vec3::from_slice).collect() };
        let sum: f64 = sums[..counted].iter().map(|&x| x as f64).sum();
        Ok(probe_signals(
            self.config(),
            &sample,
            sum,
            &vecs(&filtered),
            &vecs(&input),
        ))
    }
}
