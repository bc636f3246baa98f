//! The rollout kernel's bindings and its compiled pipeline per wheel count: from hfta's SPIR-V
//! with contraction forbidden where the adapter takes it as it is, else from the WGSL module
//! with the `N_WHEELS` override ([`super::shader`]).

use std::collections::HashMap;

use super::cache::KeptCache;
use super::error::GpuError;
use super::shader::{self, Contraction, WORKGROUP};

/// The two entry points compiled for one wheel count.
pub(super) struct Pipelines {
    /// A chunk of steps of every rollout still running ([`shader::ENTRY`]).
    pub(super) main: wgpu::ComputePipeline,
    /// The next dispatch's size from the rollouts left ([`shader::NEXT`]).
    pub(super) next: wgpu::ComputePipeline,
}

/// The kernel's layout and its pipelines, built on a device.
pub(super) struct Kernel {
    /// The WGSL module, where the adapter does not take hfta's SPIR-V.
    wgsl: Option<wgpu::ShaderModule>,
    pipeline_layout: wgpu::PipelineLayout,
    pub(super) layout: wgpu::BindGroupLayout,
    next_pipeline_layout: wgpu::PipelineLayout,
    /// `next`'s bindings: the running lists (8) and the indirect arguments (10).
    pub(super) next_layout: wgpu::BindGroupLayout,
    /// The compiled kernel per wheel count, built on first use.
    pipelines: HashMap<u32, Pipelines>,
    /// Why the driver refused hfta's SPIR-V, where it did (the WGSL module is used since).
    refused: Option<String>,
}

impl Kernel {
    /// The bindings of `shaders/rollout.wgsl`; with `passthrough` the pipelines are built from
    /// hfta's SPIR-V (the device must have [`wgpu::Features::PASSTHROUGH_SHADERS`]).
    pub(super) fn new(device: &wgpu::Device, passthrough: bool) -> Self {
        let wgsl = (!passthrough).then(|| wgsl_module(device));
        let entry = |binding, ty| wgpu::BindGroupLayoutEntry {
            binding,
            visibility: wgpu::ShaderStages::COMPUTE,
            ty,
            count: None,
        };
        let storage = |read_only| wgpu::BindingType::Buffer {
            ty: wgpu::BufferBindingType::Storage { read_only },
            has_dynamic_offset: false,
            min_binding_size: None,
        };
        let uniform = wgpu::BindingType::Buffer {
            ty: wgpu::BufferBindingType::Uniform,
            has_dynamic_offset: false,
            min_binding_size: None,
        };
        // The kind of each binding of shaders/rollout.wgsl: uniforms 0 and 7, read-only storage
        // 1-5, the rest read-write storage.
        let kind = |binding| match binding {
            0 | 7 => uniform,
            1..=5 => storage(true),
            _ => storage(false),
        };
        let layout_of = |name, ep| {
            let entries: Vec<_> = shader::bindings(ep)
                .iter()
                .map(|&b| entry(b, kind(b)))
                .collect();
            device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
                label: Some(name),
                entries: &entries,
            })
        };
        let layout = layout_of("rollout", shader::ENTRY);
        let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("rollout"),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        let next_layout = layout_of("next", shader::NEXT);
        let next_pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("next"),
            bind_group_layouts: &[Some(&next_layout)],
            immediate_size: 0,
        });
        Self {
            wgsl,
            pipeline_layout,
            layout,
            next_pipeline_layout,
            next_layout,
            pipelines: HashMap::new(),
            refused: None,
        }
    }

    /// Whether the driver may fuse the kernel's multiply-adds.
    pub(super) fn contraction(&self) -> Contraction {
        if self.wgsl.is_some() {
            Contraction::DriverChoice
        } else {
            Contraction::Forbidden
        }
    }

    /// Why the driver refused hfta's SPIR-V, where it did.
    pub(super) fn refused(&self) -> Option<&str> {
        self.refused.as_deref()
    }

    /// Both entry points for `n_wheels` wheels, any error wgpu or the driver reports while they
    /// are built returned rather than left to wgpu's handler (which panics).
    fn build(
        &self,
        device: &wgpu::Device,
        n_wheels: u32,
        kept: Option<&KeptCache>,
    ) -> Result<Pipelines, GpuError> {
        let validation = device.push_error_scope(wgpu::ErrorFilter::Validation);
        let internal = device.push_error_scope(wgpu::ErrorFilter::Internal);
        let compile = |entry: &str, layout: &wgpu::PipelineLayout| {
            compile(device, self.wgsl.as_ref(), entry, layout, n_wheels, kept)
        };
        let main = compile(shader::ENTRY, &self.pipeline_layout)?;
        let next = compile(shader::NEXT, &self.next_pipeline_layout)?;
        for scope in [internal, validation] {
            if let Some(e) = pollster::block_on(scope.pop()) {
                return Err(GpuError::Device(format!("the rollout kernel: {e}")));
            }
        }
        Ok(Pipelines { main, next })
    }

    /// The kernel for rovers of `n_wheels` wheels, compiled at the first batch of that wheel
    /// count and kept (in `kept` too, where there is a pipeline cache).
    pub(super) fn pipelines_for(
        &mut self,
        device: &wgpu::Device,
        n_wheels: u32,
        kept: Option<&KeptCache>,
    ) -> Result<&Pipelines, GpuError> {
        if self.pipelines.contains_key(&n_wheels) {
            return Ok(&self.pipelines[&n_wheels]);
        }
        let p = match self.build(device, n_wheels, kept) {
            Ok(p) => p,
            // A driver that refuses hfta's SPIR-V gets the WGSL module, and says so.
            Err(e) if self.wgsl.is_none() => {
                self.refused = Some(e.to_string());
                self.wgsl = Some(wgsl_module(device));
                self.build(device, n_wheels, kept)?
            }
            Err(e) => return Err(e),
        };
        if let Some(k) = kept {
            k.save();
        }
        Ok(self.pipelines.entry(n_wheels).or_insert(p))
    }
}

/// Entry point `entry` for `n_wheels` wheels: from the WGSL module with the `N_WHEELS`
/// override where there is one, else from hfta's SPIR-V.
fn compile(
    device: &wgpu::Device,
    wgsl: Option<&wgpu::ShaderModule>,
    entry: &str,
    layout: &wgpu::PipelineLayout,
    n_wheels: u32,
    kept: Option<&KeptCache>,
) -> Result<wgpu::ComputePipeline, GpuError> {
    let constants = [("N_WHEELS", n_wheels as f64)];
    let (module, constants): (wgpu::ShaderModule, &[(&str, f64)]) = match wgsl {
        Some(m) => (m.clone(), &constants),
        None => {
            let (words, _) = shader::spirv_for(entry, n_wheels)?;
            let size = if entry == shader::ENTRY { WORKGROUP } else { 1 };
            let point = wgpu::PassthroughShaderEntryPoint {
                name: entry.into(),
                workgroup_size: (size, 1, 1),
            };
            // SAFETY: the words are naga's validated output for this very WGSL module, written
            // with indices and buffer accesses clamped, plus decorations only.
            let m = unsafe {
                device.create_shader_module_passthrough(wgpu::ShaderModuleDescriptorPassthrough {
                    label: Some(entry),
                    entry_points: std::slice::from_ref(&point).into(),
                    spirv: Some(words.into()),
                    ..Default::default()
                })
            };
            (m, &[])
        }
    };
    Ok(
        device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some(entry),
            layout: Some(layout),
            module: &module,
            entry_point: Some(entry),
            compilation_options: wgpu::PipelineCompilationOptions {
                constants,
                ..Default::default()
            },
            cache: kept.map(KeptCache::cache),
        }),
    )
}

/// The WGSL module, for adapters that do not take hfta's SPIR-V as it is.
fn wgsl_module(device: &wgpu::Device) -> wgpu::ShaderModule {
    let desc = wgpu::ShaderModuleDescriptor {
        label: Some("rollout.wgsl"),
        source: wgpu::ShaderSource::Wgsl(shader::SOURCE.into()),
    };
    // Bounds checks stay on; naga's forced loop bounding is turned off. Every loop in
    // the kernel is bounded by construction (wheel count <= 8, fixed Newton counts,
    // search windows, chunk.steps), and with the bounding counters lavapipe (Mesa
    // 22/LLVM 15) cut inner loops short after ~900 steps in one dispatch, which tipped
    // every rover over. hfta's own SPIR-V ([`shader`]) is written the same way.
    // SAFETY: the shader's loops all terminate (see above); memory accesses stay
    // checked.
    unsafe {
        device.create_shader_module_trusted(
            desc,
            wgpu::ShaderRuntimeChecks {
                force_loop_bounding: false,
                ..wgpu::ShaderRuntimeChecks::checked()
            },
        )
    }
}
