//! The GPU side: adapter discovery and device setup, WGSL kernels and the stages that bind
//! them, [`GpuDenoiser`], the FCL pipeline a host renderer embeds, and
//! [`trainer::GpuTrainer`], training on the GPU.

mod adapters;
pub mod backend;
mod denoise_run;
pub mod denoiser;
pub mod geometry;
pub mod grad_ops;
pub mod kernels;
pub mod layout;
pub mod network;
pub mod ops;
mod prepare;
mod probes;
mod program;
mod relax_probe;
pub mod report;
mod sources;
pub mod trainer;
mod variant;
pub mod vertex_layout;
pub mod weights;

pub use adapters::{instance, list_adapters, AdapterReport};
pub use denoiser::{GpuDenoiser, Prepared, VertexLayout};

use crate::{Error, Result};
use std::sync::{Arc, Mutex};
use wgpu::util::DeviceExt;

/// A device of our own (for the CLI and the convenience constructor), with error capture;
/// clones share the device and the error log.
#[derive(Clone)]
pub struct GpuContext {
    /// The device.
    pub device: wgpu::Device,
    /// Its queue.
    pub queue: wgpu::Queue,
    /// What adapter it runs on.
    pub info: wgpu::AdapterInfo,
    errors: Arc<Mutex<Vec<String>>>,
}

impl GpuContext {
    /// Picks an adapter (the one `WGPU_ADAPTER_NAME` names, else a discrete GPU, else an
    /// integrated one, else anything) and opens a device with the adapter's real limits.
    pub fn new() -> Result<Self> {
        let inst = instance();
        let adapters =
            pollster::block_on(inst.enumerate_adapters(wgpu::Backends::all().with_env()));
        if adapters.is_empty() {
            return Err(Error::NoAdapter(
                "no GPU adapter found (on Linux without a GPU: apt-get install mesa-vulkan-drivers, then set WGPU_BACKEND=vulkan)".into(),
            ));
        }
        let adapter = choose(adapters)?;
        let info = adapter.get_info();
        // Timestamps, where offered, let benchmarks time the GPU work itself; f16 lets the
        // denoiser store activations and weights in half precision; subgroups give the
        // reductions their fast form (Variant::Subgroup).
        let features = adapter.features()
            & (wgpu::Features::TIMESTAMP_QUERY
                | wgpu::Features::SHADER_F16
                | wgpu::Features::SUBGROUP);
        let desc = wgpu::DeviceDescriptor {
            label: Some("fcl-gpu"),
            required_features: features,
            required_limits: adapter.limits(),
            ..Default::default()
        };
        let (device, queue) = pollster::block_on(adapter.request_device(&desc)).map_err(|e| {
            Error::NoAdapter(format!("{}: could not open a device: {e}", info.name))
        })?;
        let errors = Arc::new(Mutex::new(Vec::new()));
        let sink = errors.clone();
        device.on_uncaptured_error(Arc::new(move |e: wgpu::Error| {
            sink.lock().unwrap().push(e.to_string());
        }));
        let sink = errors.clone();
        device.set_device_lost_callback(move |reason, msg| {
            sink.lock()
                .unwrap()
                .push(format!("device lost ({reason:?}): {msg}"));
        });
        Ok(Self {
            device,
            queue,
            info,
            errors,
        })
    }

    /// The first error the device reported since the last call, if any.
    pub fn take_error(&self) -> Option<String> {
        let mut e = self.errors.lock().unwrap();
        let first = e.first().cloned();
        e.clear();
        first
    }

    /// One line naming the adapter.
    pub fn describe(&self) -> String {
        format!(
            "{} ({:?}, {:?}, {})",
            self.info.name, self.info.backend, self.info.device_type, self.info.driver
        )
    }
}

fn choose(adapters: Vec<wgpu::Adapter>) -> Result<wgpu::Adapter> {
    if let Ok(want) = std::env::var("WGPU_ADAPTER_NAME") {
        let want = want.to_lowercase();
        let names: Vec<String> = adapters.iter().map(|a| a.get_info().name).collect();
        return adapters
            .into_iter()
            .find(|a| a.get_info().name.to_lowercase().contains(&want))
            .ok_or_else(|| {
                Error::Gpu(format!(
                    "WGPU_ADAPTER_NAME={want} matches none of {names:?}"
                ))
            });
    }
    let rank = |a: &wgpu::Adapter| match a.get_info().device_type {
        wgpu::DeviceType::DiscreteGpu => 0,
        wgpu::DeviceType::IntegratedGpu => 1,
        wgpu::DeviceType::VirtualGpu => 2,
        wgpu::DeviceType::Other => 3,
        wgpu::DeviceType::Cpu => 4,
    };
    Ok(adapters.into_iter().min_by_key(rank).expect("non-empty"))
}

/// A storage buffer holding `data` (at least 16 bytes, so empty inputs still bind).
pub(crate) fn storage<T: bytemuck::Pod>(
    device: &wgpu::Device,
    label: &str,
    data: &[T],
) -> wgpu::Buffer {
    let bytes: &[u8] = bytemuck::cast_slice(data);
    let mut padded;
    let contents = if bytes.len() < 16 {
        padded = bytes.to_vec();
        padded.resize(16, 0);
        &padded[..]
    } else {
        bytes
    };
    device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: Some(label),
        contents,
        usage: wgpu::BufferUsages::STORAGE
            | wgpu::BufferUsages::COPY_SRC
            | wgpu::BufferUsages::COPY_DST,
    })
}

/// An uninitialised storage buffer of `floats` 4-byte words (at least 4).
pub(crate) fn scratch(device: &wgpu::Device, label: &str, words: usize) -> wgpu::Buffer {
    device.create_buffer(&wgpu::BufferDescriptor {
        label: Some(label),
        size: (words.max(4) * 4) as u64,
        usage: wgpu::BufferUsages::STORAGE
            | wgpu::BufferUsages::COPY_SRC
            | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    })
}

/// Reads `words` 4-byte values back from `buffer` (blocking).
pub fn read_back<T: bytemuck::Pod>(
    device: &wgpu::Device,
    queue: &wgpu::Queue,
    buffer: &wgpu::Buffer,
    words: usize,
) -> Result<Vec<T>> {
    Ok(read_back_many(device, queue, &[(buffer, words)])?
        .pop()
        .expect("one buffer read"))
}

/// Reads several buffers back (`words` 4-byte values from each) through one staging buffer,
/// one submit and one wait.
pub fn read_back_many<T: bytemuck::Pod>(
    device: &wgpu::Device,
    queue: &wgpu::Queue,
    buffers: &[(&wgpu::Buffer, usize)],
) -> Result<Vec<Vec<T>>> {
    let total: u64 = buffers.iter().map(|&(_, w)| (w * 4) as u64).sum();
    if total == 0 {
        return Ok(vec![Vec::new(); buffers.len()]);
    }
    let staging = device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("readback"),
        size: total,
        usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    });
    let mut enc = device.create_command_encoder(&Default::default());
    let mut at = 0u64;
    for &(b, w) in buffers {
        let size = (w * 4) as u64;
        if size > 0 {
            enc.copy_buffer_to_buffer(b, 0, &staging, at, size);
        }
        at += size;
    }
    queue.submit([enc.finish()]);
    let (tx, rx) = std::sync::mpsc::channel();
    staging.slice(..).map_async(wgpu::MapMode::Read, move |r| {
        let _ = tx.send(r);
    });
    device
        .poll(wgpu::PollType::wait_indefinitely())
        .map_err(|e| Error::Gpu(format!("waiting for the GPU: {e}")))?;
    rx.recv()
        .map_err(|_| Error::Gpu("readback never completed".into()))?
        .map_err(|e| Error::Gpu(format!("readback failed: {e}")))?;
    let data = staging
        .slice(..)
        .get_mapped_range()
        .map_err(|e| Error::Gpu(format!("readback mapping failed: {e}")))?;
    let mut out = Vec::with_capacity(buffers.len());
    let mut at = 0usize;
    for &(_, w) in buffers {
        out.push(bytemuck::cast_slice(&data[at..at + w * 4]).to_vec());
        at += w * 4;
    }
    drop(data);
    staging.unmap();
    Ok(out)
}
