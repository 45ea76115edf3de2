//! [`GpuDenoiser::denoise_prepared`]: the submit-and-wait path, with the read-backs the
//! `auto` rules need between passes (`--passes auto`) and `--relax auto`'s probe before them.

use super::denoiser::{GpuDenoiser, Prepared, VertexLayout};
use super::{read_back, read_back_many};
use crate::net::{DenoiseOptions, PassSignals, TangentialPlan};
use crate::{Error, Mesh, Result, Topology};
use glam::Vec3;

impl GpuDenoiser {
    /// [`Self::denoise`] with a layout from [`Self::prepare_owned`] (or [`Self::prepare`] on
    /// a packed buffer with `COPY_DST` and `COPY_SRC`): `mesh`'s positions are written into
    /// the prepared vertex buffer first, so one `Prepared` serves many runs of meshes with
    /// the prepared mesh's faces (their patch layout stays the one `prepare` made).
    pub fn denoise_prepared(
        &mut self,
        mesh: &Mesh,
        prepared: &Prepared,
        opts: &DenoiseOptions,
    ) -> Result<Mesh> {
        opts.validate()?;
        let host = &prepared.target;
        let need = wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::COPY_SRC;
        if prepared.layout != VertexLayout::PACKED
            || prepared.host_vertices != prepared.vertices()
            || !host.usage().contains(need)
        {
            return Err(Error::VertexBuffer(
                "denoise_prepared needs a packed vertex buffer with COPY_DST and COPY_SRC (use prepare_owned)".into(),
            ));
        }
        if mesh.num_vertices() != prepared.vertices() {
            return Err(Error::VertexBuffer(format!(
                "the mesh has {} vertices, the prepared layout {}",
                mesh.num_vertices(),
                prepared.vertices()
            )));
        }
        // `--relax auto` (as on the CPU): the probe (the network on a sample of the input's
        // patches) decides the plan before the one run.
        // Built (once per layout) only when the rule asks for it.
        let topo = || prepared.host_topology.get_or_init(|| Topology::new(mesh));
        // A nearly clean sliver-made part: one plain pass (as on the CPU).
        let (guarded, slivers) = crate::net::guard_slivers(mesh, topo, opts);
        let opts = &guarded;
        self.last_slivers = slivers;
        let (plan, decision) = crate::net::plan_tangential(
            opts,
            || crate::net::tangential_ratio(mesh, topo()),
            || self.relax_probe(mesh, topo(), prepared),
        )?;
        let mut gpu_seconds = 0.0;
        self.run_passes(mesh, prepared, opts, plan, &mut gpu_seconds)?;
        self.last_tangential = decision;
        if self.timer.is_some() {
            self.last_gpu_seconds = Some(gpu_seconds);
        }
        let flat: Vec<f32> = read_back(&self.device, &self.queue, host, 3 * mesh.num_vertices())?;
        self.check_errors()?;
        let positions = flat
            .chunks_exact(3)
            .map(|c| Vec3::new(c[0], c[1], c[2]))
            .collect();
        Ok(Mesh {
            positions,
            faces: mesh.faces.clone(),
        })
    }

    /// [`Self::denoise_prepared`]'s passes with one tangential plan, from `mesh` (pre-smoothed
    /// as the plan says). With auto passes, one pass per submit with the signals read back
    /// between them.
    fn run_passes(
        &mut self,
        mesh: &Mesh,
        prepared: &Prepared,
        opts: &DenoiseOptions,
        plan: TangentialPlan,
        gpu_seconds: &mut f64,
    ) -> Result<()> {
        let pre = crate::net::presmoothed(mesh, plan.presmooth);
        let start = pre.as_ref().unwrap_or(mesh);
        self.queue
            .write_buffer(&prepared.target, 0, bytemuck::cast_slice(&start.positions));
        let stepwise = opts.auto_passes;
        let (rounds, per_round) = if stepwise {
            (opts.passes, 1)
        } else {
            (1, opts.passes)
        };
        let round_opts = DenoiseOptions {
            passes: per_round,
            relax: plan.relax,
            presmooth: 0,
            auto_relax: false,
            auto_passes: false,
            ..opts.clone()
        };
        // A tangential share other than the two `prepare` recorded: its steps, recorded once
        // for this run.
        let share = opts.tangential;
        let custom = prepared
            .programs
            .vertex_steps(share)
            .is_none()
            .then(|| self.record_vertex_steps(prepared, share));
        self.last_pass_signals.clear();
        for _ in 0..rounds {
            let mut enc = self.device.create_command_encoder(&Default::default());
            match &custom {
                Some(steps) => self.encode_with(&mut enc, prepared, &round_opts, steps),
                None => self.encode(&mut enc, prepared, &round_opts)?,
            }
            if stepwise {
                self.encode_signals(&mut enc, prepared);
            }
            self.queue.submit([enc.finish()]);
            if let Some(t) = &self.timer {
                let ts: Vec<u64> = read_back::<u32>(&self.device, &self.queue, &t.resolve, 4)?
                    .chunks_exact(2)
                    .map(|c| c[0] as u64 | ((c[1] as u64) << 32))
                    .collect();
                let period = self.queue.get_timestamp_period() as f64;
                *gpu_seconds += ts[1].saturating_sub(ts[0]) as f64 * period * 1e-9;
            }
            if !stepwise {
                // A fixed count costs no extra round trip.
                continue;
            }
            let signals = self.read_signals(prepared)?;
            self.last_pass_signals.push(signals);
            if opts.auto_passes && !crate::net::auto_continue(opts.passes, &self.last_pass_signals)
            {
                break;
            }
        }
        Ok(())
    }

    /// The last pass's signals: the network's noise sums (one float per chunk), the flat
    /// pair counts and the normal shift's sum.
    fn read_signals(&self, prepared: &Prepared) -> Result<PassSignals> {
        let [sums, flat, shift]: [Vec<u32>; 3] = read_back_many(
            &self.device,
            &self.queue,
            &[
                (&prepared.noise_sum, prepared.chunks.len()),
                (&prepared.flat_pairs, 2),
                (&prepared.normal_shift, 1),
            ],
        )?
        .try_into()
        .expect("three buffers read");
        self.check_errors()?;
        let sum: f64 = sums.iter().map(|&x| f32::from_bits(x) as f64).sum();
        Ok(PassSignals {
            noise_deg: self
                .config()
                .rule_noise_deg(crate::net::predicted_noise_deg(sum, prepared.patches)),
            flat_share: crate::net::flat_share(flat[0] as u64, flat[1] as u64),
            shift_deg: crate::net::normal_shift_deg(
                f32::from_bits(shift[0]) as f64,
                prepared.patches,
            ),
        })
    }
}
