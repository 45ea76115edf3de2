//! Kernel variants per adapter class ([`Variant`]), chosen from the adapter or by
//! `FCL_KERNELS`.

/// Which form of the kernels that have several a device runs: chosen from the adapter
/// ([`Variant::for_adapter`]) and overridable with the environment variable `FCL_KERNELS`
/// (`auto`, or a [`Variant::name`]) for testing and measuring.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Variant {
    /// For CPU drivers such as lavapipe, whose barriers are slow: the register-blocked GEMM
    /// without workgroup memory, one thread per patch or per output everywhere else.
    Cpu,
    /// For GPUs: the GEMM tiled in workgroup memory, and one workgroup per patch for the
    /// per-patch kernels (frame, filter) with their sums in workgroup memory.
    Tiled,
    /// [`Variant::Tiled`] plus subgroup reductions (pooling max/mean, per-patch and column
    /// sums, the per-patch kernels' sums), for devices with `wgpu::Features::SUBGROUP`.
    Subgroup,
}

impl Variant {
    /// Every variant.
    pub const ALL: &'static [Variant] = &[Variant::Cpu, Variant::Tiled, Variant::Subgroup];

    /// The name `FCL_KERNELS` takes.
    pub fn name(self) -> &'static str {
        match self {
            Variant::Cpu => "cpu",
            Variant::Tiled => "tiled",
            Variant::Subgroup => "subgroup",
        }
    }

    /// Whether a device with `features` can run this variant.
    pub fn available(self, features: wgpu::Features) -> bool {
        self != Variant::Subgroup || features.contains(wgpu::Features::SUBGROUP)
    }

    /// Whether the GEMMs are the workgroup-memory tiled ones (which also split K for the
    /// weight gradients).
    pub fn tiled_gemm(self) -> bool {
        self != Variant::Cpu
    }

    /// Whether the per-patch kernels (frame, filter) run one workgroup per patch.
    pub fn workgroup_per_patch(self) -> bool {
        self != Variant::Cpu
    }

    /// Whether reductions use subgroup operations.
    pub fn subgroups(self) -> bool {
        self == Variant::Subgroup
    }

    /// The variant for an adapter whose device has `features`: software rasterisers get
    /// [`Variant::Cpu`], other devices [`Variant::Subgroup`] where they have subgroups and
    /// [`Variant::Tiled`] where not.
    pub fn for_adapter(info: &wgpu::AdapterInfo, features: wgpu::Features) -> Self {
        if info.device_type == wgpu::DeviceType::Cpu {
            Variant::Cpu
        } else if Variant::Subgroup.available(features) {
            Variant::Subgroup
        } else {
            Variant::Tiled
        }
    }

    /// `FCL_KERNELS`'s choice: `value` unset, empty or `auto` gives `auto` (the adapter's
    /// [`Self::for_adapter`]), a [`Self::name`] its variant when the device's `features`
    /// allow it, anything else an error.
    pub fn choose(
        value: Option<&str>,
        auto: Variant,
        features: wgpu::Features,
    ) -> crate::Result<Self> {
        let v = match value.map(str::trim) {
            None | Some("") | Some("auto") => return Ok(auto),
            Some(v) => v,
        };
        let names: Vec<_> = Self::ALL.iter().map(|k| k.name()).collect();
        let k = Self::ALL
            .iter()
            .copied()
            .find(|k| k.name() == v)
            .ok_or_else(|| {
                crate::Error::Invalid(format!(
                    "FCL_KERNELS={v}: auto or one of {}",
                    names.join(", ")
                ))
            })?;
        if !k.available(features) {
            return Err(crate::Error::Invalid(format!(
                "FCL_KERNELS={v}: the device has no subgroup operations (wgpu::Features::SUBGROUP)"
            )));
        }
        Ok(k)
    }
}
