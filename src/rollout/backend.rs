//! Choosing where rollouts run: `Backend::{Cpu, Gpu}` behind `--backend cpu|gpu|auto`.
//!
//! `auto` takes a hardware GPU adapter when there is one and says which; a software adapter
//! (lavapipe) is only used when asked for with `gpu`, because on a CPU-only machine the native
//! CPU backend is the faster way to use those cores. A device lost mid-batch falls back to the
//! CPU with a warning, and the whole batch is rerun there, so no result is lost.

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
    /// Acquire the backend the user chose. `auto` prints which adapter it picked.
    pub fn select(choice: BackendChoice) -> Result<Self, RolloutError> {
        match choice {
            BackendChoice::Cpu => Ok(Self::Cpu),
            BackendChoice::Gpu => match GpuContext::acquire(true) {
                Ok(Some(g)) => Ok(Self::Gpu(Box::new(g))),
                Ok(None) => Err(RolloutError::Gpu(GpuError::NoAdapter.to_string())),
                Err(e) => Err(RolloutError::Gpu(e.to_string())),
            },
            BackendChoice::Auto => match GpuContext::acquire(false) {
                Ok(Some(g)) => {
                    eprintln!("hfta: --backend auto picked {}", g.describe());
                    Ok(Self::Gpu(Box::new(g)))
                }
                Ok(None) => {
                    eprintln!("hfta: --backend auto: no hardware GPU adapter, using the CPU");
                    Ok(Self::Cpu)
                }
                Err(e) => {
                    eprintln!("hfta: --backend auto: GPU unusable ({e}), using the CPU");
                    Ok(Self::Cpu)
                }
            },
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

    /// Run a batch; a GPU failure mid-batch falls back to the CPU with a warning.
    pub fn run(
        &mut self,
        b: &Batch,
        progress: &mut dyn FnMut(usize, usize),
    ) -> Result<(Vec<RolloutResult>, String), RolloutError> {
        match self {
            Self::Cpu => Ok((b.run_cpu_with_progress(progress), self.describe())),
            Self::Gpu(g) => match g.run(b, progress) {
                Ok(states) => Ok((
                    states.iter().map(RolloutResult::from).collect(),
                    g.describe(),
                )),
                Err(e @ (GpuError::Lost(_) | GpuError::TooLarge(_))) => {
                    eprintln!("hfta: warning: {e}; rerunning the batch on the CPU");
                    let desc = format!("cpu fallback after GPU failure ({})", g.describe());
                    *self = Self::Cpu;
                    Ok((b.run_cpu_with_progress(progress), desc))
                }
                Err(e) => Err(RolloutError::Gpu(e.to_string())),
            },
        }
    }
}
