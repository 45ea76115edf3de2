//! Kernel variants per adapter class ([`Variant`]), chosen from the adapter or by
//! `FCL_KERNELS`.

/// Which form of the kernels that have several a device runs: chosen from the adapter
/// ([`Variant::for_adapter`]) and overridable with the environment variable `FCL_KERNELS`
/// (`auto`, or a [`Variant::name`]) for testing and measuring.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Variant {
    /// For CPU drivers such as lavapipe: the register-blocked GEMM without workgroup memory.
    Cpu,
    /// For GPUs: the GEMM tiled in workgroup memory.
    Tiled,
}

impl Variant {
    /// Every variant.
    pub const ALL: &'static [Variant] = &[Variant::Cpu, Variant::Tiled];

    /// The name `FCL_KERNELS` takes.
    pub fn name(self) -> &'static str {
        match self {
            Variant::Cpu => "cpu",
            Variant::Tiled => "tiled",
        }
    }

    /// The variant for an adapter: software rasterisers get [`Variant::Cpu`], every other
    /// device [`Variant::Tiled`].
    pub fn for_adapter(info: &wgpu::AdapterInfo) -> Self {
        if info.device_type == wgpu::DeviceType::Cpu {
            Variant::Cpu
        } else {
            Variant::Tiled
        }
    }

    /// `FCL_KERNELS`'s choice: `value` unset, empty or `auto` gives `auto` (the adapter's
    /// [`Self::for_adapter`]), a [`Self::name`] its variant, anything else an error.
    pub fn choose(value: Option<&str>, auto: Variant) -> crate::Result<Self> {
        match value.map(str::trim) {
            None | Some("") | Some("auto") => Ok(auto),
            Some(v) => Self::ALL
                .iter()
                .copied()
                .find(|k| k.name() == v)
                .ok_or_else(|| {
                    let names: Vec<_> = Self::ALL.iter().map(|k| k.name()).collect();
                    crate::Error::Invalid(format!(
                        "FCL_KERNELS={v}: auto or one of {}",
                        names.join(", ")
                    ))
                }),
        }
    }
}
