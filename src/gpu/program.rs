//! Recorded dispatches ([`Program`]): built once, replayed by `Kernels::run`; a spec program
//! notes dispatches without creating anything, for re-parameterising a built one.

use super::kernels::Kernel;

/// One recorded dispatch: the kernel, its bind group and parameter block (none in a spec),
/// the parameter bytes (kept by specs only), the storage buffers it binds and its workgroup
/// counts.
pub(super) struct Dispatch {
    pub(super) kernel: Kernel,
    pub(super) bound: Option<(wgpu::BindGroup, wgpu::Buffer)>,
    pub(super) params: Vec<u8>,
    pub(super) buffers: Vec<wgpu::Buffer>,
    pub(super) groups: (u32, u32, u32),
}

/// A recorded sequence of dispatches, built once and replayed any number of times. A
/// program recorded with [`Program::spec`] creates nothing: it only notes the dispatches, so
/// [`Program::update`] can carry new parameters and workgroup counts into a built program of
/// the same shape (the training step, whose batch sizes change from step to step).
#[derive(Default)]
pub struct Program {
    pub(super) dispatches: Vec<Dispatch>,
    pub(super) spec: bool,
}

impl Program {
    /// An empty program.
    pub fn new() -> Self {
        Self::default()
    }

    /// An empty spec: recording into it creates no GPU objects.
    pub fn spec() -> Self {
        Self {
            spec: true,
            ..Self::default()
        }
    }

    /// Takes `spec`'s parameter blocks (queued with `write_buffer`, so they apply to work
    /// submitted after this call) and workgroup counts, when `spec` records the same kernels on
    /// the same buffers in the same order as this built program; otherwise changes nothing and
    /// returns false (record a new program then).
    pub fn update(&mut self, queue: &wgpu::Queue, spec: &Program) -> bool {
        let same = !self.spec
            && spec.spec
            && self.dispatches.len() == spec.dispatches.len()
            && self
                .dispatches
                .iter()
                .zip(&spec.dispatches)
                .all(|(a, b)| a.kernel == b.kernel && a.buffers == b.buffers);
        if !same {
            return false;
        }
        for (a, b) in self.dispatches.iter_mut().zip(&spec.dispatches) {
            if let Some((_, ubuf)) = &a.bound {
                queue.write_buffer(ubuf, 0, &b.params);
            }
            a.groups = b.groups;
        }
        true
    }

    /// Number of dispatches.
    pub fn len(&self) -> usize {
        self.dispatches.len()
    }

    /// Whether it records nothing.
    pub fn is_empty(&self) -> bool {
        self.dispatches.is_empty()
    }
}
