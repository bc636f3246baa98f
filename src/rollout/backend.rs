//! Choosing where rollouts run: `Backend::{Cpu, Gpu}` behind `--backend cpu|gpu|auto`.
//!
//! `auto` takes a hardware GPU adapter when there is one and says which; a software adapter
//! (lavapipe) is only used when asked for with `gpu`, because on a CPU-only machine the native
//! CPU backend is the faster way to use those cores. A device lost mid-batch falls back to the
//! CPU and the whole batch is rerun there, so no result is lost.
//!
//! The library prints nothing: what `auto` picked comes back from [`Backend::select`] as a note,
//! and a fallback is told by the description [`Backend::run`] returns (it starts
//! `cpu fallback after GPU failure` and names the failure); the caller says them.

use super::gpu::{GpuContext, GpuError};
use super::{Batch, RolloutError, RolloutResult};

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

    /// What runs the rollouts, for reports.
    pub fn describe(&self) -> String {
        match self {
            Self::Cpu => format!(
                "cpu ({} threads, {})",
                rayon::current_num_threads(),
                super::cpu::lanes::simd_name()
            ),
            Self::Gpu(g) => g.describe(),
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
        match self {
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
