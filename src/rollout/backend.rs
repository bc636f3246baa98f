//! Choosing where rollouts run: `Backend::{Cpu, Gpu}` behind `--backend cpu|gpu|auto`.
//!
//! `auto` takes a hardware GPU adapter when there is one and says which; a software adapter
//! (lavapipe) is only used when asked for with `gpu`, because on a CPU-only machine the native
//! CPU backend is the faster way to use those cores. On a Linux machine with no GPU device node
//! (`super::gpu::device_nodes`) `auto` is the CPU at once: probing loads the drivers only to
//! find software adapters, and takes that CPU from the plan beside it. A device lost
//! mid-batch falls back to the CPU and the whole batch is rerun there, so no result is lost.
//!
//! The library prints nothing: what `auto` picked comes back from [`Backend::select`] as a note,
//! and a fallback is told by the description [`Backend::run`] returns (it starts
//! `cpu fallback after GPU failure` and names the failure); the caller says them.
//!
//! [`Backend::spawn`] acquires the backend on a thread of its own (the GPU's instance, device
//! and the kernel for the rover's wheel count, 0.1-0.5 s on a card by the estimate, more
//! on lavapipe), so that a plan's terrain, maps and D* search run meanwhile; the first
//! [`Backend::run`] waits for it, and `auto`'s note lands in the [`Note`] `spawn` returned.

use super::gpu::device_nodes::hardware_gpu_possible;
use super::gpu::{GpuContext, GpuError};
use super::{Batch, RolloutError, RolloutResult};

/// `auto`'s note where the machine has no GPU device node ([`hardware_gpu_possible`]).
const NO_GPU_NODE: &str = "--backend auto: no GPU device on this machine (no /dev/dri render node, \
                           /dev/nvidia* or /dev/dxg), using the CPU; --backend gpu probes anyway";

/// The user's choice.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
pub enum BackendChoice {
    /// A hardware GPU if there is one, else the CPU.
    Auto,
    /// The CPU (rayon).
    Cpu,
    /// A GPU adapter, software ones included; an error if there is none.
    Gpu,
}

/// An acquired backend.
pub enum Backend {
    /// The CPU twin on rayon.
    Cpu,
    /// A wgpu device with the rollout pipeline.
    Gpu(Box<GpuContext>),
    /// Being acquired on a thread of its own ([`Backend::spawn`]).
    Pending(Pending),
}

/// A backend being acquired: the thread doing it, and where its note goes. Dropped unresolved
/// (a plan refused before its first batch), it still waits for the thread: a process must not
/// exit while a driver is half way through making a device.
pub struct Pending {
    handle: Option<std::thread::JoinHandle<Result<(Backend, Option<String>), RolloutError>>>,
    note: Note,
    choice: BackendChoice,
}

impl Drop for Pending {
    fn drop(&mut self) {
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}

/// Where a spawned backend leaves its note for the user (what `auto` picked) once acquired.
pub type Note = std::sync::Arc<std::sync::OnceLock<String>>;

/// A selection, with the kernel for `n_wheels`-wheel rovers compiled when it is a GPU.
fn select_prepared(
    choice: BackendChoice,
    n_wheels: Option<u32>,
) -> Result<(Backend, Option<String>), RolloutError> {
    let (mut b, note) = Backend::select(choice)?;
    if let (Backend::Gpu(g), Some(n)) = (&mut b, n_wheels) {
        g.prepare(n).map_err(|e| RolloutError::Gpu(e.to_string()))?;
    }
    Ok((b, note))
}

impl Backend {
    /// Acquire the backend the user chose, with a note for the user when the choice was
    /// `auto` (which adapter it picked, or why the CPU): `cpu` and `gpu` give no note, and
    /// `gpu` without a usable adapter is an error.
    pub fn select(choice: BackendChoice) -> Result<(Self, Option<String>), RolloutError> {
        match choice {
            BackendChoice::Cpu => Ok((Self::Cpu, None)),
            BackendChoice::Gpu => match GpuContext::acquire(true) {
                Ok(Some(g)) => Ok((Self::Gpu(Box::new(g)), None)),
                Ok(None) => Err(RolloutError::Gpu(GpuError::NoAdapter.to_string())),
                Err(e) => Err(RolloutError::Gpu(e.to_string())),
            },
            BackendChoice::Auto if !hardware_gpu_possible() => {
                Ok((Self::Cpu, Some(NO_GPU_NODE.into())))
            }
            BackendChoice::Auto => Ok(match GpuContext::acquire(false) {
                Ok(Some(g)) => {
                    let note = format!("--backend auto picked {}", g.describe());
                    (Self::Gpu(Box::new(g)), Some(note))
                }
                Ok(None) => (
                    Self::Cpu,
                    Some("--backend auto: no hardware GPU adapter, using the CPU".into()),
                ),
                Err(e) => (
                    Self::Cpu,
                    Some(format!("--backend auto: GPU unusable ({e}), using the CPU")),
                ),
            }),
        }
    }

    /// [`Self::select`] on a thread of its own, the GPU kernel for rovers of `n_wheels` wheels
    /// compiled there too; the first [`Self::run`] (or [`Self::resolve`]) waits for it and
    /// leaves `auto`'s note in the [`Note`] returned beside it.
    pub fn spawn(choice: BackendChoice, n_wheels: Option<u32>) -> (Self, Note) {
        let note = Note::default();
        if choice == BackendChoice::Cpu {
            return (Self::Cpu, note);
        }
        // Nothing to probe for: no thread, and no driver loaded beside the plan.
        if choice == BackendChoice::Auto && !hardware_gpu_possible() {
            let _ = note.set(NO_GPU_NODE.into());
            return (Self::Cpu, note);
        }
        let handle = std::thread::spawn(move || select_prepared(choice, n_wheels));
        (
            Self::Pending(Pending {
                handle: Some(handle),
                note: note.clone(),
                choice,
            }),
            note,
        )
    }

    /// Wait for a backend being acquired ([`Self::spawn`]), its note left in its [`Note`]; an
    /// acquired backend returns at once.
    pub fn resolve(&mut self) -> Result<(), RolloutError> {
        if !matches!(self, Self::Pending(_)) {
            return Ok(());
        }
        let Self::Pending(mut p) = std::mem::replace(self, Self::Cpu) else {
            unreachable!("matched above")
        };
        let Some(handle) = p.handle.take() else {
            return Ok(());
        };
        let (b, note) = handle
            .join()
            .map_err(|_| RolloutError::Gpu("the thread acquiring the GPU panicked".into()))??;
        if let Some(n) = note {
            let _ = p.note.set(n);
        }
        *self = b;
        Ok(())
    }

    /// For a plan on a clock: wait for a backend being acquired until `deadline`. An `auto`
    /// backend that is not ready by then is left to finish on its thread, and its note says
    /// that this plan ran on the CPU; `false` tells the caller to run on [`Backend::Cpu`]. A
    /// GPU asked for by name (`gpu`) is always waited for.
    pub fn resolve_by(&mut self, deadline: std::time::Instant) -> Result<bool, RolloutError> {
        if let Self::Pending(p) = self
            && p.choice == BackendChoice::Auto
        {
            let finished = |p: &Pending| p.handle.as_ref().is_none_or(|h| h.is_finished());
            while !finished(p) && std::time::Instant::now() < deadline {
                std::thread::sleep(std::time::Duration::from_millis(1));
            }
            if !finished(p) {
                let _ = p.note.set(
                    "--backend auto: the GPU was still being acquired when the time budget \
                     could wait no longer; this plan ran on the CPU"
                        .into(),
                );
                return Ok(false);
            }
        }
        self.resolve().map(|()| true)
    }

    /// What runs the rollouts, for reports.
    pub fn describe(&self) -> String {
        match self {
            Self::Cpu => format!(
                "cpu ({} threads, {})",
                rayon::current_num_threads(),
                super::cpu::lanes::simd_name()
            ),
            Self::Gpu(g) => g.describe(),
            Self::Pending(_) => "a backend being acquired".into(),
        }
    }

    /// Run a batch: its results and the description of what ran them. A GPU lost mid-batch
    /// (or a batch too large for it) falls back to the CPU, reruns the whole batch there and
    /// stays on the CPU; the description then reads `cpu fallback after GPU failure (GPU:
    /// what failed); the batch was rerun on the CPU`, which is the caller's to show.
    pub fn run(
        &mut self,
        b: &Batch,
        progress: &mut dyn FnMut(usize, usize),
    ) -> Result<(Vec<RolloutResult>, String), RolloutError> {
        self.resolve()?;
        match self {
            Self::Pending(_) => unreachable!("resolved above"),
            Self::Cpu => Ok((b.run_cpu_with_progress(progress), self.describe())),
            Self::Gpu(g) => match g.run(b, progress) {
                Ok(totals) => Ok((
                    totals.iter().map(RolloutResult::from).collect(),
                    g.describe(),
                )),
                Err(e @ (GpuError::Lost(_) | GpuError::TooLarge(_))) => {
                    let desc = format!(
                        "cpu fallback after GPU failure ({}: {e}); the batch was rerun on the CPU",
                        g.describe()
                    );
                    *self = Self::Cpu;
                    Ok((b.run_cpu_with_progress(progress), desc))
                }
                Err(e) => Err(RolloutError::Gpu(e.to_string())),
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::{Duration, Instant};

    /// A backend whose acquisition takes `ms`, as `choice` would spawn it.
    fn slow(choice: BackendChoice, ms: u64) -> (Backend, Note) {
        let note = Note::default();
        let handle = std::thread::spawn(move || {
            std::thread::sleep(Duration::from_millis(ms));
            Ok((Backend::Cpu, Some("acquired".to_string())))
        });
        let p = Pending {
            handle: Some(handle),
            note: note.clone(),
            choice,
        };
        (Backend::Pending(p), note)
    }

    #[test]
    fn auto_on_a_machine_without_a_gpu_device_is_the_cpu_at_once() {
        if hardware_gpu_possible() {
            eprintln!("skipped: this machine has a GPU device node");
            return;
        }
        let (b, note) = Backend::spawn(BackendChoice::Auto, Some(4));
        assert!(
            matches!(b, Backend::Cpu),
            "no probe thread: {}",
            b.describe()
        );
        assert_eq!(note.get().map(String::as_str), Some(NO_GPU_NODE));
        let (b, note) = Backend::select(BackendChoice::Auto).unwrap();
        assert!(matches!(b, Backend::Cpu));
        assert_eq!(note.as_deref(), Some(NO_GPU_NODE));
    }

    #[test]
    fn a_plan_on_a_clock_waits_for_auto_only_until_its_deadline() {
        let (mut b, note) = slow(BackendChoice::Auto, 5000);
        let ready = b
            .resolve_by(Instant::now() + Duration::from_millis(20))
            .unwrap();
        assert!(!ready);
        assert!(matches!(b, Backend::Pending(_)), "left to finish");
        assert!(note.get().unwrap().contains("ran on the CPU"), "{note:?}");
        std::mem::forget(b); // not joined: the test need not wait out its 5 s

        let (mut b, note) = slow(BackendChoice::Auto, 10);
        let ready = b
            .resolve_by(Instant::now() + Duration::from_secs(30))
            .unwrap();
        assert!(ready && matches!(b, Backend::Cpu));
        assert_eq!(note.get().map(String::as_str), Some("acquired"));

        // A GPU asked for by name is waited for past the deadline.
        let (mut b, _) = slow(BackendChoice::Gpu, 50);
        let t0 = Instant::now();
        assert!(b.resolve_by(t0).unwrap());
        assert!(t0.elapsed() >= Duration::from_millis(50) && matches!(b, Backend::Cpu));
    }
}
