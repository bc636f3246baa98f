//! Whether this machine can have a hardware GPU at all, asked of its device nodes before
//! `--backend auto` probes wgpu.
//!
//! On Linux a process reaches a GPU only through a device node: a DRM render node
//! (`/dev/dri/renderD*`, which Mesa's and AMD's Vulkan and GL drivers open), NVIDIA's
//! proprietary nodes (`/dev/nvidia0`, ...) or WSL2's `/dev/dxg`. A display-only device
//! (`/dev/dri/card*` alone: simpledrm, a virtual console) computes nothing. Without one,
//! the only adapters wgpu can offer are software ones (lavapipe, llvmpipe), which `auto`
//! refuses anyway; finding that out loads the Vulkan and GL drivers, 30-90 ms of CPU on the
//! development box's two cores, taken from the plan running beside it (an anytime plan of
//! 15 ms screened a third of the candidates it screens on `--backend cpu` and overran its
//! budget by half).

use std::path::Path;

/// Where Linux keeps its device nodes.
pub const DEV: &str = "/dev";

/// The GPU device nodes under `dev` (a Linux `/dev`), by path, sorted; empty when there are
/// none or `dev` cannot be read.
pub fn gpu_nodes_in(dev: &Path) -> Vec<String> {
    let names = |dir: &Path| -> Vec<String> {
        std::fs::read_dir(dir)
            .map(|rd| {
                rd.filter_map(|e| e.ok())
                    .filter_map(|e| e.file_name().into_string().ok())
                    .collect()
            })
            .unwrap_or_default()
    };
    let digits = |s: &str| !s.is_empty() && s.bytes().all(|b| b.is_ascii_digit());
    let mut nodes: Vec<String> = names(&dev.join("dri"))
        .into_iter()
        .filter(|n| n.strip_prefix("renderD").is_some_and(digits))
        .map(|n| format!("{}/dri/{n}", dev.display()))
        .collect();
    nodes.extend(
        names(dev)
            .into_iter()
            .filter(|n| n == "dxg" || n.strip_prefix("nvidia").is_some_and(digits))
            .map(|n| format!("{}/{n}", dev.display())),
    );
    nodes.sort();
    nodes
}

/// Whether a hardware GPU may be reachable: on Linux, some GPU device node exists
/// ([`gpu_nodes_in`] of [`DEV`]); elsewhere always (the probe decides).
pub fn hardware_gpu_possible() -> bool {
    if cfg!(target_os = "linux") {
        !gpu_nodes_in(Path::new(DEV)).is_empty()
    } else {
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dev_with(files: &[&str]) -> tempfile::TempDir {
        let d = tempfile::tempdir().unwrap();
        for f in files {
            let p = d.path().join(f);
            std::fs::create_dir_all(p.parent().unwrap()).unwrap();
            std::fs::write(p, "").unwrap();
        }
        d
    }

    #[test]
    fn render_nodes_nvidia_and_wsl_count_display_only_and_control_nodes_do_not() {
        let none = dev_with(&[
            "null",
            "dri/card0",
            "nvidiactl",
            "nvidia-uvm",
            "tty0",
            "kvm",
        ]);
        assert!(gpu_nodes_in(none.path()).is_empty());
        let d = dev_with(&["dri/card1", "dri/renderD128", "nvidia0", "nvidiactl", "dxg"]);
        let at = |n: &str| format!("{}/{n}", d.path().display());
        assert_eq!(
            gpu_nodes_in(d.path()),
            vec![at("dri/renderD128"), at("dxg"), at("nvidia0")]
        );
        assert!(gpu_nodes_in(&d.path().join("absent")).is_empty());
    }
}
