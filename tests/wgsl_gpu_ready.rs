//! The rollout kernel as a GPU driver receives it: `shaders/rollout.wgsl` specialised by naga
//! the way wgpu specialises it for a pipeline (the `N_WHEELS` override set, then SPIR-V out).
//! The per-wheel loops are bounded by the pipeline's constant, not by the runtime uniform, so
//! a driver sees fixed trip counts over the per-wheel arrays.

use hfta::rollout::gpu::shader;
use naga::{Expression, Module, Statement};

/// The kernel as naga parsed and validated it, the one hfta's pipelines are built from.
fn parsed() -> &'static (Module, naga::valid::ModuleInfo) {
    shader::parsed().unwrap()
}

/// The module specialised for `n_wheels` wheels (entry `main`), as wgpu does before handing
/// it to a backend and as hfta's own SPIR-V is written from.
fn specialised(n_wheels: u32) -> (Module, naga::valid::ModuleInfo) {
    shader::specialised(shader::ENTRY, n_wheels).unwrap()
}

/// Every function of `m`, the entry points' included.
fn functions(m: &Module) -> impl Iterator<Item = &naga::Function> {
    m.functions
        .iter()
        .map(|(_, f)| f)
        .chain(m.entry_points.iter().map(|e| &e.function))
}

/// Every function's expressions that read member `member` of global `global` (a struct).
fn reads_of(m: &Module, global: &str, member: &str) -> Vec<String> {
    let (gh, gv) = m
        .global_variables
        .iter()
        .find(|(_, g)| g.name.as_deref() == Some(global))
        .unwrap_or_else(|| panic!("no global `{global}`"));
    let naga::TypeInner::Struct { members, .. } = &m.types[gv.ty].inner else {
        panic!("`{global}` is not a struct");
    };
    let idx = members
        .iter()
        .position(|x| x.name.as_deref() == Some(member))
        .unwrap_or_else(|| panic!("no member `{member}`")) as u32;
    let mut found = Vec::new();
    for f in functions(m) {
        for (_, e) in f.expressions.iter() {
            if let Expression::AccessIndex { base, index } = *e {
                if index == idx
                    && matches!(f.expressions[base], Expression::GlobalVariable(h) if h == gh)
                {
                    found.push(f.name.clone().unwrap_or_default());
                }
            }
        }
    }
    found
}

#[test]
fn the_wheel_count_is_an_override_the_runtime_count_is_never_read() {
    let (m, _) = parsed();
    let o = m
        .overrides
        .iter()
        .find(|(_, o)| o.name.as_deref() == Some("N_WHEELS"))
        .expect("an `override N_WHEELS`");
    assert!(o.1.init.is_some(), "N_WHEELS has a default");
    // `p.n_wheels` stays in the uniform (the layout is shared with the CPU) but no code reads
    // it: every per-wheel loop is bounded by the pipeline's constant.
    assert_eq!(reads_of(&m, "p", "n_wheels"), Vec::<String>::new());
    // The check can fail: the uniform's other members are read.
    assert!(!reads_of(&m, "p", "dt").is_empty());
}

/// After specialisation no function reads an override (the wheel count is a constant in the
/// code the driver compiles), and the module writes out as SPIR-V for each wheel count hfta's
/// rovers use.
#[test]
fn the_specialised_kernel_validates_and_writes_spirv_for_each_wheel_count() {
    for n in [4u32, 6, 8] {
        let (m, info) = specialised(n);
        for f in functions(&m) {
            assert!(
                !f.expressions
                    .iter()
                    .any(|(_, e)| matches!(e, Expression::Override(_))),
                "{:?} still reads an override after specialisation",
                f.name
            );
        }
        let words = naga::back::spv::write_vec(
            &m,
            &info,
            &naga::back::spv::Options::default(),
            Some(&naga::back::spv::PipelineOptions {
                shader_stage: naga::ShaderStage::Compute,
                entry_point: "main".into(),
            }),
        )
        .unwrap();
        assert_eq!(words[0], 0x0723_0203, "SPIR-V magic");
        assert!(words.len() > 1000);
    }
}

/// The kernel's per-wheel arrays are private or function arrays of fixed length; with the
/// override their loops have a constant trip count. Count the loops of the specialised module
/// whose exit compares against a literal: more than the unspecialised module's, by the per-wheel
/// loops the override turned constant.
#[test]
fn specialising_turns_the_wheel_loops_constant() {
    fn const_bounded_loops(m: &Module) -> usize {
        fn walk(block: &naga::Block, f: &naga::Function, m: &Module, n: &mut usize) {
            for st in block.iter() {
                match st {
                    Statement::Loop {
                        body, continuing, ..
                    } => {
                        // naga lowers `for (..; i < B; ..)` to a loop whose body starts with
                        // `if (i < B) {} else { break; }`.
                        if let Some(Statement::If { condition, .. }) =
                            body.iter().find(|s| matches!(s, Statement::If { .. }))
                        {
                            if let Expression::Binary { right, .. } = f.expressions[*condition] {
                                if is_constant(&f.expressions[right], m) {
                                    *n += 1;
                                }
                            }
                        }
                        walk(body, f, m, n);
                        walk(continuing, f, m, n);
                    }
                    Statement::Block(b) => walk(b, f, m, n),
                    Statement::If { accept, reject, .. } => {
                        walk(accept, f, m, n);
                        walk(reject, f, m, n);
                    }
                    _ => {}
                }
            }
        }
        fn is_constant(e: &Expression, _m: &Module) -> bool {
            matches!(e, Expression::Literal(_) | Expression::Constant(_))
        }
        let mut n = 0;
        for (_, f) in m.functions.iter() {
            walk(&f.body, f, m, &mut n);
        }
        for ep in &m.entry_points {
            walk(&ep.function.body, &ep.function, m, &mut n);
        }
        n
    }
    let (generic, _) = parsed();
    let (four, _) = specialised(4);
    let (a, b) = (const_bounded_loops(&generic), const_bounded_loops(&four));
    println!("{a} constant-bounded loops before specialisation, {b} after");
    assert!(
        b >= a + 3,
        "{a} constant-bounded loops before specialisation, {b} after"
    );
}

/// The SPIR-V the GPU pipeline is built from ([`hfta::rollout::gpu::shader::spirv_for`]) read
/// back by Khronos' own tools, not by the code that wrote it: `spirv-val` accepts it for Vulkan,
/// and in `spirv-dis`'s listing every floating-point arithmetic result is decorated
/// `NoContraction`, so no driver may fuse a multiply and an add the CPU twins round apart.
/// naga's output as wgpu would pass it on carries no such decoration (the check can fail).
#[test]
fn the_pipelines_spirv_forbids_contraction_on_every_float_operation() {
    use hfta::rollout::gpu::shader::{ENTRY, NEXT, plain_spirv_for, spirv_for};
    let tools = ["spirv-val", "spirv-dis"].map(|t| {
        std::process::Command::new(t)
            .arg("--version")
            .output()
            .is_ok()
    });
    if tools.contains(&false) {
        assert!(
            !hfta::rollout::gpu::adapter_required(),
            "spirv-val/spirv-dis not found (scripts/setup-system.sh installs spirv-tools)"
        );
        eprintln!("skipping: spirv-tools not installed (scripts/setup-system.sh)");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let listing = |words: &[u32], name: &str| -> String {
        let f = dir.path().join(name);
        std::fs::write(&f, bytemuck::cast_slice::<u32, u8>(words)).unwrap();
        let val = std::process::Command::new("spirv-val")
            .args(["--target-env", "vulkan1.0"])
            .arg(&f)
            .output()
            .unwrap();
        assert!(
            val.status.success(),
            "spirv-val refused {name}: {}",
            String::from_utf8_lossy(&val.stderr)
        );
        let dis = std::process::Command::new("spirv-dis")
            .args(["--raw-id", "--no-color"])
            .arg(&f)
            .output()
            .unwrap();
        assert!(dis.status.success());
        String::from_utf8(dis.stdout).unwrap()
    };
    // (float arithmetic results, results decorated NoContraction) in a listing.
    let count = |text: &str| -> (Vec<String>, std::collections::HashSet<String>) {
        const OPS: [&str; 8] = [
            "OpFAdd",
            "OpFSub",
            "OpFMul",
            "OpFDiv",
            "OpFNegate",
            "OpFMod",
            "OpFRem",
            "OpVectorTimesScalar",
        ];
        let mut results = Vec::new();
        let mut decorated = std::collections::HashSet::new();
        for line in text.lines() {
            let t: Vec<&str> = line.split_whitespace().collect();
            if t.len() >= 3 && t[1] == "=" && OPS.contains(&t[2]) {
                results.push(t[0].to_string());
            }
            if t.len() == 3 && t[0] == "OpDecorate" && t[2] == "NoContraction" {
                decorated.insert(t[1].to_string());
            }
        }
        (results, decorated)
    };
    for n in [4u32, 6, 8] {
        let (words, added) = spirv_for(ENTRY, n).unwrap();
        let (results, decorated) = count(&listing(&words, &format!("k{n}.spv")));
        assert!(results.len() > 500, "{} float operations", results.len());
        let bare: Vec<&String> = results.iter().filter(|r| !decorated.contains(*r)).collect();
        assert!(
            bare.is_empty(),
            "{n} wheels: undecorated {:?}",
            &bare[..bare.len().min(5)]
        );
        assert_eq!(added, results.len(), "one decoration per float operation");
        println!("{n} wheels: {added} float operations, each NoContraction");
        let (plain, none) = count(&listing(
            &plain_spirv_for(ENTRY, n).unwrap(),
            &format!("p{n}.spv"),
        ));
        assert_eq!(plain.len(), results.len(), "the same code, decorated");
        assert!(none.is_empty(), "naga alone decorates nothing");
    }
    // The compaction step between chunks is valid SPIR-V too.
    let (next, added) = spirv_for(NEXT, 6).unwrap();
    let next_text = listing(&next, "next.spv");
    assert_eq!(count(&next_text).0.len(), added);
    // SPIR-V handed to the driver as it is carries the binding numbers wgpu's Vulkan backend
    // gives a layout's entries, 0, 1, 2... in order (`next` binds the shader's 8 and 10), not
    // the shader's own: written with the shader's, `next` wrote its arguments over the list.
    let decorated = |text: &str| -> Vec<u32> {
        let mut b: Vec<u32> = text
            .lines()
            .filter_map(|l| {
                let t: Vec<&str> = l.split_whitespace().collect();
                (t.len() == 4 && t[0] == "OpDecorate" && t[2] == "Binding")
                    .then(|| t[3].parse().unwrap())
            })
            .collect();
        b.sort();
        b
    };
    assert_eq!(decorated(&next_text), vec![0, 1]);
    let main_text = listing(&spirv_for(ENTRY, 6).unwrap().0, "main.spv");
    assert_eq!(decorated(&main_text), (0..10).collect::<Vec<u32>>());
    assert_eq!(hfta::rollout::gpu::shader::bindings(NEXT), &[8, 10]);
}
