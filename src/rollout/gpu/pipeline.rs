//! The rollout kernel's bindings and its compiled pipeline per wheel count: from hfta's SPIR-V
//! with contraction forbidden where the adapter takes it as it is, else from the WGSL module
//! with the `N_WHEELS` override ([`super::shader`]).

use std::collections::HashMap;

use super::cache::KeptCache;
use super::error::GpuError;
use super::shader::{self, Contraction, WORKGROUP};

/// The kernel's layout and its pipelines, built on a device.
pub(super) struct Kernel {
    /// The WGSL module, where the adapter does not take hfta's SPIR-V.
    wgsl: Option<wgpu::ShaderModule>,
    pipeline_layout: wgpu::PipelineLayout,
    pub(super) layout: wgpu::BindGroupLayout,
    /// The compiled kernel per wheel count, built on first use.
    pipelines: HashMap<u32, wgpu::ComputePipeline>,
}

impl Kernel {
    /// The bindings of `shaders/rollout.wgsl`; with `passthrough` the pipelines are built from
    /// hfta's SPIR-V (the device must have [`wgpu::Features::PASSTHROUGH_SHADERS`]).
    pub(super) fn new(device: &wgpu::Device, passthrough: bool) -> Self {
        let wgsl = (!passthrough).then(|| {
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
        });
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
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("rollout"),
            entries: &[
                entry(0, uniform),
                entry(1, storage(true)),
                entry(2, storage(true)),
                entry(3, storage(true)),
                entry(4, storage(true)),
                entry(5, storage(true)),
                entry(6, storage(false)),
                entry(7, uniform),
                entry(8, storage(false)),
                entry(9, storage(false)),
            ],
        });
        let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("rollout"),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        Self {
            wgsl,
            pipeline_layout,
            layout,
            pipelines: HashMap::new(),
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

    /// The kernel for rovers of `n_wheels` wheels, compiled at the first batch of that wheel
    /// count and kept (in `kept` too, where there is a pipeline cache).
    pub(super) fn pipeline_for(
        &mut self,
        device: &wgpu::Device,
        n_wheels: u32,
        kept: Option<&KeptCache>,
    ) -> Result<&wgpu::ComputePipeline, GpuError> {
        use std::collections::hash_map::Entry;
        let vacant = match self.pipelines.entry(n_wheels) {
            Entry::Occupied(o) => return Ok(o.into_mut()),
            Entry::Vacant(v) => v,
        };
        let constants = [("N_WHEELS", n_wheels as f64)];
        let (module, constants): (wgpu::ShaderModule, &[(&str, f64)]) = match &self.wgsl {
            Some(m) => (m.clone(), &constants),
            None => {
                let (words, _) = shader::spirv_for(n_wheels)?;
                let entry = wgpu::PassthroughShaderEntryPoint {
                    name: shader::ENTRY.into(),
                    workgroup_size: (WORKGROUP, 1, 1),
                };
                // SAFETY: the words are naga's validated output for this very WGSL module,
                // written with indices and buffer accesses clamped, plus decorations only.
                let m = unsafe {
                    device.create_shader_module_passthrough(
                        wgpu::ShaderModuleDescriptorPassthrough {
                            label: Some("rollout.spv"),
                            entry_points: std::slice::from_ref(&entry).into(),
                            spirv: Some(words.into()),
                            ..Default::default()
                        },
                    )
                };
                (m, &[])
            }
        };
        let p = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some("rollout"),
            layout: Some(&self.pipeline_layout),
            module: &module,
            entry_point: Some(shader::ENTRY),
            compilation_options: wgpu::PipelineCompilationOptions {
                constants,
                ..Default::default()
            },
            cache: kept.map(KeptCache::cache),
        });
        if let Some(k) = kept {
            k.save();
        }
        Ok(vacant.insert(p))
    }
}
