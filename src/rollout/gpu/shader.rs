//! The rollout kernel as the driver receives it, with floating-point contraction forbidden.
//!
//! wgpu hands a WGSL module to a Vulkan driver as SPIR-V written by naga, and naga decorates no
//! arithmetic `NoContraction`: a vendor compiler may then fuse `a * b + c` into one
//! multiply-add, rounded once instead of twice. The CPU twins never fuse (Rust does not contract
//! without `mul_add`), so the GPU would drift from them by a rounding per fused pair, and the
//! chaotic parts of a rollout (skid steer's yaw, the Newton solves' exits) turn such drifts
//! into visible differences. Lavapipe happens not to fuse, which is why the agreement seen there
//! would not carry over.
//!
//! Where the adapter takes SPIR-V as it is (Vulkan with [`wgpu::Features::PASSTHROUGH_SHADERS`])
//! hfta writes the SPIR-V itself: `shaders/rollout.wgsl` parsed and validated by naga, the
//! `N_WHEELS` override specialised per wheel count (so every per-wheel loop has a constant trip
//! count), written with wgpu's own checks (indices and buffer accesses clamped, loops not
//! force-bounded, as [`super::GpuContext`] asks of the WGSL path) and then every floating-point
//! arithmetic result decorated `NoContraction` (SPIR-V specification, "Decoration", NoContraction:
//! "Apply to an arithmetic instruction to indicate the operation cannot be combined with another
//! instruction to form a single operation"). Other adapters get the WGSL module and the
//! driver's own choice ([`Contraction::DriverChoice`]).
//!
//! What is left to the driver either way: the precision of division and `sqrt`, which Vulkan
//! bounds at 2.5 ULP and "inherited from 1/inversesqrt" rather than correctly rounded. The
//! agreement tests' bounds are tolerances, not bit equality, for that reason.

use naga::back::spv;
use naga::proc::{BoundsCheckPolicies, BoundsCheckPolicy};
use std::sync::OnceLock;

use spirv::{Decoration, Op};

/// The kernel's source, as compiled into the binary.
pub const SOURCE: &str = include_str!("../../../shaders/rollout.wgsl");
/// The kernel's entry point: a chunk of steps of every rollout still running.
pub const ENTRY: &str = "main";
/// The entry point run between chunks: the next dispatch's size from the rollouts left.
pub const NEXT: &str = "next";
/// Invocations per workgroup of `main`: the shader's `WORKGROUP`, which sizes its
/// `@workgroup_size` and `next`'s dispatch (held equal by the mirrored-constant test).
pub const WORKGROUP: u32 = 64;

/// Whether the driver may fuse the kernel's multiply-adds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Contraction {
    /// Every floating-point arithmetic result is decorated `NoContraction`.
    Forbidden,
    /// The WGSL module went to the backend as it is: the driver decides.
    DriverChoice,
}

/// The kernel could not be written as SPIR-V (a defect of the shader, not of the input).
#[derive(Debug, Clone, thiserror::Error)]
#[error("the rollout kernel could not be written as SPIR-V: {0}")]
pub struct ShaderError(pub String);

/// The `@binding`s of each entry point's bind group (group 0), in its layout's order. wgpu's
/// Vulkan backend numbers a layout's entries 0, 1, 2... in this order and rewrites the bindings
/// of the SPIR-V it writes to match; SPIR-V handed over as it is must carry those numbers
/// itself, so [`plain_spirv_for`] writes them the same way.
pub fn bindings(entry: &str) -> &'static [u32] {
    if entry == NEXT {
        &[8, 10]
    } else {
        &[0, 1, 2, 3, 4, 5, 6, 7, 8, 9]
    }
}

/// Entry point `entry` ([`ENTRY`] or [`NEXT`]) for rovers of `n_wheels` wheels as SPIR-V
/// words, contraction forbidden; also the number of arithmetic results decorated.
pub fn spirv_for(entry: &str, n_wheels: u32) -> Result<(Vec<u32>, usize), ShaderError> {
    let words = plain_spirv_for(entry, n_wheels)?;
    forbid_contraction(&words)
}

/// `shaders/rollout.wgsl` parsed and validated by naga, once a process.
pub fn parsed() -> Result<&'static (naga::Module, naga::valid::ModuleInfo), ShaderError> {
    static PARSED: OnceLock<Result<(naga::Module, naga::valid::ModuleInfo), ShaderError>> =
        OnceLock::new();
    let err = |what: &str, e: &dyn std::fmt::Display| ShaderError(format!("{what}: {e}"));
    PARSED
        .get_or_init(|| {
            let module = naga::front::wgsl::parse_str(SOURCE).map_err(|e| err("parse", &e))?;
            let info = naga::valid::Validator::new(
                naga::valid::ValidationFlags::all(),
                naga::valid::Capabilities::default(),
            )
            .validate(&module)
            .map_err(|e| err("validate", &e))?;
            Ok((module, info))
        })
        .as_ref()
        .map_err(Clone::clone)
}

/// The module specialised for entry point `entry` and `n_wheels` wheels (the `N_WHEELS`
/// override set), as wgpu specialises it before handing it to a backend.
pub fn specialised(
    entry: &str,
    n_wheels: u32,
) -> Result<(naga::Module, naga::valid::ModuleInfo), ShaderError> {
    let (module, info) = parsed()?;
    let mut constants = naga::back::PipelineConstants::default();
    constants.insert("N_WHEELS".into(), n_wheels as f64);
    let (module, info) = naga::back::pipeline_constants::process_overrides(
        module,
        info,
        Some((naga::ShaderStage::Compute, entry)),
        &constants,
    )
    .map_err(|e| ShaderError(format!("N_WHEELS: {e}")))?;
    Ok((module.into_owned(), info.into_owned()))
}

/// Entry point `entry` for `n_wheels` wheels as SPIR-V, as naga writes it (no
/// `NoContraction`).
pub fn plain_spirv_for(entry: &str, n_wheels: u32) -> Result<Vec<u32>, ShaderError> {
    let (module, info) = specialised(entry, n_wheels)?;
    let options = spv::Options {
        lang_version: (1, 0),
        flags: spv::WriterFlags::empty(),
        bounds_check_policies: BoundsCheckPolicies {
            index: BoundsCheckPolicy::Restrict,
            buffer: BoundsCheckPolicy::Restrict,
            image_load: BoundsCheckPolicy::Restrict,
            binding_array: BoundsCheckPolicy::Unchecked,
        },
        zero_initialize_workgroup_memory: spv::ZeroInitializeWorkgroupMemoryMode::None,
        force_loop_bounding: false,
        binding_map: bindings(entry)
            .iter()
            .enumerate()
            .map(|(k, &binding)| {
                let at = spv::BindingInfo {
                    descriptor_set: 0,
                    binding: k as u32,
                    binding_array_size: None,
                };
                (naga::ResourceBinding { group: 0, binding }, at)
            })
            .collect(),
        ..Default::default()
    };
    let pipeline = spv::PipelineOptions {
        shader_stage: naga::ShaderStage::Compute,
        entry_point: entry.into(),
    };
    spv::write_vec(&module, &info, &options, Some(&pipeline))
        .map_err(|e| ShaderError(format!("write: {e}")))
}

/// The floating-point arithmetic instructions (each `[op, result type, result id, ...]`).
fn is_float_arithmetic(op: Op) -> bool {
    matches!(
        op,
        Op::FNegate
            | Op::FAdd
            | Op::FSub
            | Op::FMul
            | Op::FDiv
            | Op::FRem
            | Op::FMod
            | Op::VectorTimesScalar
            | Op::MatrixTimesScalar
            | Op::VectorTimesMatrix
            | Op::MatrixTimesVector
            | Op::MatrixTimesMatrix
            | Op::OuterProduct
            | Op::Dot
    )
}

/// The instructions of a module's sections before its annotations end (capabilities through
/// decorations, SPIR-V spec section 2.4 "Logical Layout of a Module").
fn before_types(op: Op) -> bool {
    matches!(
        op,
        Op::Capability
            | Op::Extension
            | Op::ExtInstImport
            | Op::MemoryModel
            | Op::EntryPoint
            | Op::ExecutionMode
            | Op::ExecutionModeId
            | Op::String
            | Op::SourceExtension
            | Op::Source
            | Op::SourceContinued
            | Op::Name
            | Op::MemberName
            | Op::ModuleProcessed
            | Op::Decorate
            | Op::MemberDecorate
            | Op::DecorationGroup
            | Op::GroupDecorate
            | Op::GroupMemberDecorate
            | Op::DecorateId
            | Op::DecorateString
            | Op::MemberDecorateString
    )
}

/// `words` with `OpDecorate %r NoContraction` added, at the end of the annotations, for the
/// result `%r` of every floating-point arithmetic instruction; and how many were added.
pub fn forbid_contraction(words: &[u32]) -> Result<(Vec<u32>, usize), ShaderError> {
    if words.len() < 5 || words[0] != spirv::MAGIC_NUMBER {
        return Err(ShaderError("not a SPIR-V module".into()));
    }
    let mut at = 5;
    let mut types_at = None;
    let mut results = Vec::new();
    while at < words.len() {
        let (count, code) = ((words[at] >> 16) as usize, words[at] & 0xffff);
        if count == 0 || at + count > words.len() {
            return Err(ShaderError(format!(
                "instruction at word {at} runs past the end"
            )));
        }
        let op = Op::from_u32(code);
        if types_at.is_none() && !op.is_some_and(before_types) {
            types_at = Some(at);
        }
        if op.is_some_and(is_float_arithmetic) {
            if count < 3 {
                return Err(ShaderError(format!(
                    "arithmetic at word {at} has no result"
                )));
            }
            results.push(words[at + 2]);
        }
        at += count;
    }
    let types_at = types_at.ok_or_else(|| ShaderError("a module with no types".into()))?;
    let mut out = Vec::with_capacity(words.len() + 3 * results.len());
    out.extend_from_slice(&words[..types_at]);
    for &id in &results {
        out.extend_from_slice(&[
            (3 << 16) | Op::Decorate as u32,
            id,
            Decoration::NoContraction as u32,
        ]);
    }
    out.extend_from_slice(&words[types_at..]);
    Ok((out, results.len()))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A hand-assembled module: `%5 = OpFMul %f32 %c %c; %6 = OpFAdd %f32 %5 %c` inside a
    /// function, one name before the types.
    fn tiny() -> Vec<u32> {
        let ins = |op: Op, args: &[u32]| {
            let mut v = vec![((args.len() as u32 + 1) << 16) | op as u32];
            v.extend_from_slice(args);
            v
        };
        let mut w = vec![spirv::MAGIC_NUMBER, 0x0001_0000, 0, 10, 0];
        w.extend(ins(Op::Capability, &[1]));
        w.extend(ins(Op::MemoryModel, &[0, 1]));
        w.extend(ins(Op::Name, &[5, 0x0061])); // "a"
        w.extend(ins(Op::TypeFloat, &[2, 32]));
        w.extend(ins(Op::Constant, &[2, 3, 0x3f80_0000]));
        w.extend(ins(Op::FMul, &[2, 5, 3, 3]));
        w.extend(ins(Op::FAdd, &[2, 6, 5, 3]));
        w.extend(ins(Op::IAdd, &[7, 8, 9, 9]));
        w
    }

    #[test]
    fn every_float_result_is_decorated_once_among_the_annotations() {
        let (out, n) = forbid_contraction(&tiny()).unwrap();
        assert_eq!(n, 2);
        assert_eq!(out.len(), tiny().len() + 6);
        // The decorations follow OpName (words 5-6 the capability, 7-9 the memory model, 10-12
        // the name) and precede OpTypeFloat.
        let deco = (3 << 16) | Op::Decorate as u32;
        let nc = Decoration::NoContraction as u32;
        assert_eq!(&out[13..19], &[deco, 5, nc, deco, 6, nc]);
        assert_eq!(out[19] & 0xffff, Op::TypeFloat as u32);
    }

    #[test]
    fn a_cut_module_is_an_error_not_a_panic() {
        let w = tiny();
        assert!(forbid_contraction(&w[..w.len() - 1]).is_err());
        assert!(forbid_contraction(&[1, 2, 3]).is_err());
    }
}
