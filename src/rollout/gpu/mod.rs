//! The GPU backend: `shaders/rollout.wgsl` through wgpu.
//!
//! [`GpuContext::acquire`] finds an adapter (or says there is none) and builds the pipeline
//! once; [`GpuContext::run`] uploads a batch and runs every rollout for all its steps on the
//! device, in chunks of [`STEPS_PER_CHUNK`] steps. After each chunk the rollouts still running
//! are compacted on the device into a list (the shader's `Live`, ping-ponged between two) and
//! the next chunk is an indirect dispatch over that list alone, so finished rollouts give their
//! lanes back without a host round trip. A batch whose longest rollout fits in
//! [`CHUNKS_PER_SYNC`] chunks (hfta-512's, and every yard plan's) is one submission with its
//! read-back: one host sync. Only the finished rollouts' [`Totals`] come back (each invocation
//! writes its rollout's when it ends), not their whole states: 36 bytes a rollout instead of
//! 208. Longer batches look at the count of rollouts still running after every
//! [`CHUNKS_PER_SYNC`] chunks, to stop early and report progress. Terrain buffers are kept and
//! reused while the same terrain is planned on, and the per-batch buffers grow but are not
//! reallocated when a batch fits.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use wgpu::util::DeviceExt;

use super::Batch;
use super::kernel::types::{Job, State, Totals};

mod cache;
use cache::KeptCache;
pub mod device_nodes;
pub use cache::{CACHE_DIR_ENV, default_cache_dir};
mod pipeline;
use pipeline::{Kernel, Pipelines};
pub mod shader;
pub use shader::WORKGROUP;
mod error;
mod readback;
pub use error::GpuError;
use shader::Contraction;
/// The wgpu this backend is built on (for [`GpuContext::api`]).
pub use wgpu;

/// Steps one dispatch advances every rollout still running (5 s of simulated time at the
/// default 0.05 s step). Between two dispatches the device compacts the rollouts still running
/// into a list and sizes the next dispatch to them (indirect), so short chunks cost no host
/// round trip and the lanes of finished rollouts are given back after at most this many steps.
pub const STEPS_PER_CHUNK: u32 = 100;
/// Dispatches submitted between two looks at the count of rollouts still running (8,000 steps:
/// 400 s of simulated time at the default 0.05 s step); a dispatch after every rollout ended
/// has no workgroups.
pub const CHUNKS_PER_SYNC: u32 = 80;

/// `HFTA_GPU_KERNEL=wgsl` hands the WGSL module to the driver even where hfta's SPIR-V, with
/// contraction forbidden, would be taken ([`shader`]): for comparing the two.
pub const KERNEL_ENV: &str = "HFTA_GPU_KERNEL";

/// Environment variable that makes "no adapter" an error in tests (set by `.ci/run`).
pub const REQUIRE_ENV: &str = "HFTA_REQUIRE_GPU";

#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct Chunk {
    n_jobs: u32,
    steps: u32,
    _pad: [u32; 2],
}

struct TerrainBuffers {
    key: u64,
    heights: wgpu::Buffer,
    cells: wgpu::Buffer,
}

struct BatchBuffers {
    params: wgpu::Buffer,
    soils: wgpu::Buffer,
    points: wgpu::Buffer,
    jobs: wgpu::Buffer,
    states: wgpu::Buffer,
    totals: wgpu::Buffer,
    readback: wgpu::Buffer,
    chunk: wgpu::Buffer,
    /// The two lists of rollouts still running and their counts (the shader's `Live`).
    live: wgpu::Buffer,
    /// The indirect dispatch's workgroup counts, written by `next`.
    args: wgpu::Buffer,
    running_read: wgpu::Buffer,
    cap: [u64; 6],
}

/// An adapter, its device and the rollout pipeline, reusable across batches.
pub struct GpuContext {
    device: wgpu::Device,
    queue: wgpu::Queue,
    info: wgpu::AdapterInfo,
    /// The kernel's layout and its pipeline per wheel count.
    kernel: Kernel,
    terrain: Option<TerrainBuffers>,
    buffers: Option<BatchBuffers>,
    lost: Arc<AtomicBool>,
    /// The pipeline cache, where the adapter has them and a folder is given.
    kept: Option<KeptCache>,
    /// Host waits on the device so far ([`Self::host_syncs`]).
    syncs: u64,
    /// Bytes of results the last batch read back ([`Self::last_readback_bytes`]).
    read_bytes: u64,
    /// Where asked ([`Self::trace_dispatches`]): the first submission's indirect arguments.
    trace: Option<wgpu::Buffer>,
    /// The workgroups of each dispatch of the last batch's first submission.
    traced: Vec<u32>,
}

/// Whether tests must treat "no adapter" as a failure.
pub fn adapter_required() -> bool {
    std::env::var(REQUIRE_ENV).is_ok_and(|v| !v.is_empty() && v != "0")
}

impl GpuContext {
    /// The first adapter wgpu offers (high-performance preference), or `Ok(None)` when
    /// there is none. `allow_cpu`: accept a CPU (software) adapter such as lavapipe.
    pub fn acquire(allow_cpu: bool) -> Result<Option<Self>, GpuError> {
        Self::acquire_caching(allow_cpu, default_cache_dir().as_deref())
    }

    /// [`Self::acquire`] with the pipeline cache kept in `cache_dir` (`None`: none kept).
    pub fn acquire_caching(
        allow_cpu: bool,
        cache_dir: Option<&std::path::Path>,
    ) -> Result<Option<Self>, GpuError> {
        let mut desc = wgpu::InstanceDescriptor::new_without_display_handle_from_env();
        // wgpu checks every indirect dispatch's arguments with a dispatch of its own. The
        // kernel's come from `next`, at most the batch's own workgroup count (checked against
        // the device's limit before the batch), so that check is turned off: it doubled the
        // dispatches of a chunk.
        desc.flags
            .remove(wgpu::InstanceFlags::VALIDATION_INDIRECT_CALL);
        let instance = wgpu::Instance::new(desc);
        let adapter = pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions {
            power_preference: wgpu::PowerPreference::HighPerformance,
            force_fallback_adapter: false,
            compatible_surface: None,
            ..Default::default()
        }));
        let adapter = match adapter {
            Ok(a) => a,
            Err(_) => return Ok(None),
        };
        let info = adapter.get_info();
        if info.device_type == wgpu::DeviceType::Cpu && !allow_cpu {
            return Ok(None);
        }
        Self::from_adapter_caching(adapter, cache_dir).map(Some)
    }

    /// Build the device and pipeline on a given adapter, the pipeline cache kept in
    /// [`default_cache_dir`].
    pub fn from_adapter(adapter: wgpu::Adapter) -> Result<Self, GpuError> {
        Self::from_adapter_caching(adapter, default_cache_dir().as_deref())
    }

    /// [`Self::from_adapter`] with the pipeline cache kept in `cache_dir` (`None`: none kept).
    pub fn from_adapter_caching(
        adapter: wgpu::Adapter,
        cache_dir: Option<&std::path::Path>,
    ) -> Result<Self, GpuError> {
        let info = adapter.get_info();
        let limits = adapter.limits();
        let cache_file = cache_dir
            .filter(|_| adapter.features().contains(wgpu::Features::PIPELINE_CACHE))
            .and_then(|d| Some(d.join(wgpu::util::pipeline_cache_key(&info)?)));
        let mut features = wgpu::Features::empty();
        if cache_file.is_some() {
            features |= wgpu::Features::PIPELINE_CACHE;
        }
        // hfta's SPIR-V, contraction forbidden, goes to Vulkan drivers as it is.
        let passthrough = info.backend == wgpu::Backend::Vulkan
            && adapter
                .features()
                .contains(wgpu::Features::PASSTHROUGH_SHADERS)
            && std::env::var(KERNEL_ENV).map_or(true, |v| v != "wgsl");
        if passthrough {
            features |= wgpu::Features::PASSTHROUGH_SHADERS;
        }
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("hfta"),
            required_features: features,
            required_limits: wgpu::Limits {
                max_storage_buffer_binding_size: limits.max_storage_buffer_binding_size,
                max_buffer_size: limits.max_buffer_size,
                max_storage_buffers_per_shader_stage:
                    limits.max_storage_buffers_per_shader_stage.max(8),
                ..wgpu::Limits::downlevel_defaults()
            },
            ..Default::default()
        }))
        .map_err(|e| GpuError::Device(e.to_string()))?;
        let lost = Arc::new(AtomicBool::new(false));
        let flag = lost.clone();
        device.set_device_lost_callback(move |_reason, _msg| flag.store(true, Ordering::SeqCst));
        let kernel = Kernel::new(&device, passthrough);
        let kept = cache_file.map(|path| KeptCache::open(&device, path));
        Ok(Self {
            device,
            queue,
            info,
            kernel,
            terrain: None,
            buffers: None,
            lost,
            kept,
            syncs: 0,
            read_bytes: 0,
            trace: None,
            traced: Vec::new(),
        })
    }

    /// The kernel for rovers of `n_wheels` wheels, compiled at its first batch and kept.
    fn pipelines_for(&mut self, n_wheels: u32) -> Result<&Pipelines, GpuError> {
        self.kernel
            .pipelines_for(&self.device, n_wheels, self.kept.as_ref())
    }

    /// The graphics API the adapter is driven through.
    pub fn api(&self) -> wgpu::Backend {
        self.info.backend
    }

    /// Whether the driver may fuse the kernel's multiply-adds ([`shader`]).
    pub fn contraction(&self) -> Contraction {
        self.kernel.contraction()
    }

    /// Compile the kernel for rovers of `n_wheels` wheels now rather than at the first batch
    /// (what [`crate::rollout::backend::Backend::spawn`] does while a plan's maps run).
    pub fn prepare(&mut self, n_wheels: u32) -> Result<(), GpuError> {
        self.pipelines_for(n_wheels).map(|_| ())
    }

    /// The file the pipeline cache is kept in, where the adapter has pipeline caches and a
    /// folder was given.
    pub fn pipeline_cache_file(&self) -> Option<&std::path::Path> {
        self.kept.as_ref().map(KeptCache::path)
    }

    /// The adapter's name, backend and kind; software adapters are labelled as CPU emulation.
    pub fn describe(&self) -> String {
        let kind = match self.info.device_type {
            wgpu::DeviceType::Cpu => "CPU emulation",
            wgpu::DeviceType::DiscreteGpu => "discrete GPU",
            wgpu::DeviceType::IntegratedGpu => "integrated GPU",
            wgpu::DeviceType::VirtualGpu => "virtual GPU",
            wgpu::DeviceType::Other => "other",
        };
        let fused = match (self.contraction(), self.kernel.refused()) {
            (Contraction::Forbidden, _) => "no FMA contraction".to_string(),
            (Contraction::DriverChoice, None) => "driver may fuse".to_string(),
            (Contraction::DriverChoice, Some(why)) => {
                format!("driver may fuse: it refused hfta's SPIR-V ({why})")
            }
        };
        format!(
            "gpu: {} ({:?}, {kind}, {fused})",
            self.info.name, self.info.backend
        )
    }

    /// Mark the device lost, as the device-lost callback would (for testing the fallback).
    #[doc(hidden)]
    pub fn simulate_device_loss(&self) {
        self.lost.store(true, Ordering::SeqCst);
    }

    /// Whether the adapter is a software (CPU) one such as lavapipe.
    pub fn is_cpu_emulation(&self) -> bool {
        self.info.device_type == wgpu::DeviceType::Cpu
    }

    fn storage(&self, label: &str, size: u64, extra: wgpu::BufferUsages) -> wgpu::Buffer {
        self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some(label),
            size: size.max(16),
            usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST | extra,
            mapped_at_creation: false,
        })
    }

    fn ensure_buffers(&mut self, b: &Batch) {
        let need = [
            (b.plant.soils.len() * size_of::<super::kernel::wheel::SoilGpu>()) as u64,
            (b.points.len() * 8) as u64,
            (b.jobs.len() * size_of::<Job>()) as u64,
            (b.jobs.len() * size_of::<State>()) as u64,
            (b.jobs.len() * size_of::<Totals>()) as u64,
            16 + 8 * b.jobs.len() as u64,
        ];
        let fits = self
            .buffers
            .as_ref()
            .is_some_and(|bb| need.iter().zip(&bb.cap).all(|(n, c)| n <= c));
        if fits {
            return;
        }
        let cap = need.map(|n| n.next_power_of_two().max(256));
        let d = &self.device;
        let states = self.storage("states", cap[3], wgpu::BufferUsages::empty());
        let totals = self.storage("totals", cap[4], wgpu::BufferUsages::COPY_SRC);
        let readback = d.create_buffer(&wgpu::BufferDescriptor {
            label: Some("readback"),
            size: cap[4],
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let uniform = |label, size| {
            d.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size,
                usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            })
        };
        self.buffers = Some(BatchBuffers {
            params: uniform(
                "params",
                size_of::<super::kernel::types::SimParams>() as u64,
            ),
            soils: self.storage("soils", cap[0], wgpu::BufferUsages::empty()),
            points: self.storage("points", cap[1], wgpu::BufferUsages::empty()),
            jobs: self.storage("jobs", cap[2], wgpu::BufferUsages::empty()),
            states,
            totals,
            readback,
            chunk: uniform("chunk", size_of::<Chunk>() as u64),
            live: self.storage("live", cap[5], wgpu::BufferUsages::COPY_SRC),
            args: self.storage(
                "args",
                16,
                wgpu::BufferUsages::INDIRECT | wgpu::BufferUsages::COPY_SRC,
            ),
            running_read: d.create_buffer(&wgpu::BufferDescriptor {
                label: Some("running_read"),
                size: 16,
                usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            }),
            cap,
        });
    }

    fn ensure_terrain(&mut self, b: &Batch) -> Result<(), GpuError> {
        if self
            .terrain
            .as_ref()
            .is_some_and(|t| t.key == b.plant.terrain_key)
        {
            return Ok(());
        }
        let max = self.device.limits().max_storage_buffer_binding_size;
        let bytes = (b.plant.heights.len() * 4) as u64;
        if bytes > max {
            return Err(GpuError::TooLarge(format!(
                "terrain of {bytes} bytes, binding limit {max}"
            )));
        }
        let d = &self.device;
        let usage = wgpu::BufferUsages::STORAGE;
        self.terrain = Some(TerrainBuffers {
            key: b.plant.terrain_key,
            heights: d.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some("heights"),
                contents: bytemuck::cast_slice(&b.plant.heights),
                usage,
            }),
            cells: d.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some("cells"),
                contents: bytemuck::cast_slice(&b.plant.cells),
                usage,
            }),
        });
        Ok(())
    }

    fn check_lost(&self) -> Result<(), GpuError> {
        if self.lost.load(Ordering::SeqCst) {
            return Err(GpuError::Lost("the device was lost".into()));
        }
        Ok(())
    }

    /// Times the host has waited on the device since the context was made (each read-back is
    /// one): a batch of hfta-512's size costs one.
    pub fn host_syncs(&self) -> u64 {
        self.syncs
    }

    /// Bytes of results the last batch read back from the device: its rollouts' [`Totals`].
    pub fn last_readback_bytes(&self) -> u64 {
        self.read_bytes
    }

    /// `len` values of `T` from the start of a mappable buffer, once the device is idle.
    fn read<T: bytemuck::Pod>(&self, buf: &wgpu::Buffer, len: usize) -> Result<Vec<T>, GpuError> {
        readback::read(&self.device, buf, len, || self.check_lost())
    }

    /// The kernel's bindings, in the order of `shaders/rollout.wgsl`'s `@binding`s, and those
    /// of the compaction step between chunks.
    fn bind_groups(&self) -> (wgpu::BindGroup, wgpu::BindGroup) {
        let bb = self
            .buffers
            .as_ref()
            .expect("buffers are made before binding");
        let tb = self
            .terrain
            .as_ref()
            .expect("terrain is uploaded before binding");
        // The buffer behind each `@binding` of shaders/rollout.wgsl.
        let buffer = |binding: u32| match binding {
            0 => &bb.params,
            1 => &tb.heights,
            2 => &tb.cells,
            3 => &bb.soils,
            4 => &bb.points,
            5 => &bb.jobs,
            6 => &bb.states,
            7 => &bb.chunk,
            8 => &bb.live,
            9 => &bb.totals,
            10 => &bb.args,
            _ => unreachable!("shaders/rollout.wgsl has no binding {binding}"),
        };
        let group = |entry: &str, layout: &wgpu::BindGroupLayout| {
            let entries: Vec<wgpu::BindGroupEntry> = shader::bindings(entry)
                .iter()
                .map(|&binding| wgpu::BindGroupEntry {
                    binding,
                    resource: buffer(binding).as_entire_binding(),
                })
                .collect();
            self.device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some(entry),
                layout,
                entries: &entries,
            })
        };
        (
            group(shader::ENTRY, &self.kernel.layout),
            group(shader::NEXT, &self.kernel.next_layout),
        )
    }

    /// Run every rollout of `b` to its end on the device and read back how each ended and its
    /// totals; `progress(done, total)` hears how many have finished after each sync.
    pub fn run(
        &mut self,
        b: &Batch,
        progress: &mut dyn FnMut(usize, usize),
    ) -> Result<Vec<Totals>, GpuError> {
        let out = self.run_chunks(b, progress)?;
        if let Some(t) = &self.trace {
            let args: Vec<u32> = self.read(t, 4 * CHUNKS_PER_SYNC as usize)?;
            self.traced = args.chunks(4).map(|a| a[0]).collect();
        }
        Ok(out)
    }

    /// Record, from the next batch on, how many workgroups each dispatch of a batch's first
    /// submission covered (at the cost of one more host sync a batch): what the device-side
    /// compaction is checked by.
    pub fn trace_dispatches(&mut self) {
        self.trace = Some(self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("trace"),
            size: 16 * CHUNKS_PER_SYNC as u64,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        }));
    }

    /// The workgroups of each dispatch of the last batch's first submission, where
    /// [`Self::trace_dispatches`] asked for them.
    pub fn traced_workgroups(&self) -> &[u32] {
        &self.traced
    }

    fn run_chunks(
        &mut self,
        b: &Batch,
        progress: &mut dyn FnMut(usize, usize),
    ) -> Result<Vec<Totals>, GpuError> {
        self.check_lost()?;
        let n = b.jobs.len();
        if n == 0 {
            return Ok(Vec::new());
        }
        let groups = (n as u32).div_ceil(WORKGROUP);
        if groups > self.device.limits().max_compute_workgroups_per_dimension {
            return Err(GpuError::TooLarge(format!("{n} rollouts")));
        }
        self.ensure_terrain(b)?;
        self.ensure_buffers(b);
        let pipes = self.pipelines_for(b.plant.params.n_wheels)?;
        let (main, next) = (pipes.main.clone(), pipes.next.clone());
        let bb = self.buffers.as_ref().expect("buffers were just made");
        let q = &self.queue;
        q.write_buffer(&bb.params, 0, bytemuck::bytes_of(&b.plant.params));
        q.write_buffer(&bb.soils, 0, bytemuck::cast_slice(&b.plant.soils));
        q.write_buffer(&bb.points, 0, bytemuck::cast_slice(&b.points));
        q.write_buffer(&bb.jobs, 0, bytemuck::cast_slice(&b.jobs));
        let inputs = b.inputs();
        let init: Vec<State> = b
            .jobs
            .iter()
            .map(|j| super::cpu::reference::initial_state(&inputs, j))
            .collect();
        q.write_buffer(&bb.states, 0, bytemuck::cast_slice(&init));
        q.write_buffer(
            &bb.chunk,
            0,
            bytemuck::bytes_of(&Chunk {
                n_jobs: n as u32,
                steps: STEPS_PER_CHUNK,
                _pad: [0; 2],
            }),
        );
        // Every rollout in list 0, and a dispatch that covers them.
        let mut live = vec![n as u32, 0, 0, 0];
        live.extend(0..n as u32);
        q.write_buffer(&bb.live, 0, bytemuck::cast_slice(&live));
        q.write_buffer(&bb.args, 0, bytemuck::cast_slice(&[groups, 1, 1, 0]));
        let (bind, next_bind) = self.bind_groups();
        let max_steps = b.jobs.iter().map(|j| j.max_steps).max().unwrap_or(0);
        // The longest budget and a chunk more; a dispatch after every rollout ended is empty.
        let chunks = max_steps / STEPS_PER_CHUNK + 2;
        let totals_bytes = (n * size_of::<Totals>()) as u64;
        self.read_bytes = totals_bytes;
        let mut done_chunks = 0u32;
        loop {
            let this = (chunks - done_chunks).min(CHUNKS_PER_SYNC);
            let mut enc = self
                .device
                .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                    label: Some("chunks"),
                });
            if done_chunks == 0 {
                // No rollout of an earlier batch leaves its totals where this one reads.
                enc.clear_buffer(&bb.totals, 0, Some(totals_bytes));
            }
            for k in 0..this {
                if let (Some(t), 0) = (&self.trace, done_chunks) {
                    enc.copy_buffer_to_buffer(&bb.args, 0, t, 16 * k as u64, 16);
                }
                let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                    label: Some("rollout"),
                    timestamp_writes: None,
                });
                pass.set_pipeline(&main);
                pass.set_bind_group(0, &bind, &[]);
                pass.dispatch_workgroups_indirect(&bb.args, 0);
                drop(pass);
                let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                    label: Some("next"),
                    timestamp_writes: None,
                });
                pass.set_pipeline(&next);
                pass.set_bind_group(0, &next_bind, &[]);
                pass.dispatch_workgroups(1, 1, 1);
            }
            done_chunks += this;
            let last = done_chunks >= chunks;
            if last {
                enc.copy_buffer_to_buffer(&bb.totals, 0, &bb.readback, 0, totals_bytes);
            } else {
                enc.copy_buffer_to_buffer(&bb.live, 0, &bb.running_read, 0, 16);
            }
            q.submit([enc.finish()]);
            self.syncs += 1;
            if last {
                let out = self.read(&bb.readback, n)?;
                progress(n, n);
                return Ok(out);
            }
            // [count 0, count 1, parity]: the list `next` just made current.
            let head: Vec<u32> = self.read(&bb.running_read, 4)?;
            let running = head[head[2] as usize & 1] as usize;
            progress(n - running, n);
            if running == 0 {
                break;
            }
        }
        let mut enc = self
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("readback"),
            });
        enc.copy_buffer_to_buffer(&bb.totals, 0, &bb.readback, 0, totals_bytes);
        q.submit([enc.finish()]);
        self.syncs += 1;
        self.read(&bb.readback, n)
    }
}
