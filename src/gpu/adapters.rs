//! GPU discovery through wgpu: which adapters exist, and what their limits are.

/// One adapter wgpu can reach, with the limits that matter for this crate.
#[derive(Clone, Debug)]
pub struct AdapterReport {
    /// Adapter name, backend, type, driver.
    pub info: wgpu::AdapterInfo,
    /// Its limits.
    pub limits: wgpu::Limits,
    /// Its optional features.
    pub features: wgpu::Features,
}

/// A wgpu instance configured from the environment (`WGPU_BACKEND` and friends).
pub fn instance() -> wgpu::Instance {
    wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env())
}

/// Every adapter of every backend the environment allows.
pub fn list_adapters() -> Vec<AdapterReport> {
    let inst = instance();
    let adapters = pollster::block_on(inst.enumerate_adapters(wgpu::Backends::all().with_env()));
    adapters
        .into_iter()
        .map(|a| AdapterReport {
            info: a.get_info(),
            limits: a.limits(),
            features: a.features(),
        })
        .collect()
}

impl AdapterReport {
    /// A few lines describing the adapter, for `fcl-gpu info`.
    pub fn describe(&self) -> String {
        let i = &self.info;
        let l = &self.limits;
        let mib = |b: u64| b as f64 / (1u64 << 20) as f64;
        format!(
            "{name}\n  backend {backend:?}, type {ty:?}, driver {driver} {dinfo}\n  \
             max storage binding {sb:.0} MiB, max buffer {mb:.0} MiB, workgroup storage {ws} KiB, \
             invocations/workgroup {inv}, workgroups/dim {wg}\n  f16 shaders: {f16}, subgroups: {sg}, timestamps: {ts}",
            name = i.name,
            backend = i.backend,
            ty = i.device_type,
            driver = i.driver,
            dinfo = i.driver_info,
            sb = mib(l.max_storage_buffer_binding_size),
            mb = mib(l.max_buffer_size),
            ws = l.max_compute_workgroup_storage_size / 1024,
            inv = l.max_compute_invocations_per_workgroup,
            wg = l.max_compute_workgroups_per_dimension,
            f16 = self.features.contains(wgpu::Features::SHADER_F16),
            sg = self.features.contains(wgpu::Features::SUBGROUP),
            ts = self.features.contains(wgpu::Features::TIMESTAMP_QUERY),
        )
    }
}
