//! `--backend auto|cpu|gpu`: which simulation runs a model.

use anyhow::Result;
use clap::ValueEnum;

use phyxel::{Backend, Coefficients, CpuSimulation};
use phyxel_gpu::{AdapterChoice, Gpu, GpuSimulation};

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum, Default)]
pub enum Choice {
    /// A hardware GPU if there is one, else the CPU (the software Vulkan is
    /// slower than the CPU kernel, so it is never picked on its own).
    #[default]
    Auto,
    Cpu,
    /// The GPU, a software one included.
    Gpu,
}

/// The GPU to simulate on, if `choice` wants one and one is there (auto: a
/// hardware one only); `None`: the CPU.
pub fn gpu_for(choice: Choice) -> Result<Option<std::sync::Arc<Gpu>>> {
    Ok(match choice {
        Choice::Cpu => None,
        Choice::Gpu => Some(Gpu::new(AdapterChoice::Any)?),
        Choice::Auto => Gpu::new(AdapterChoice::Hardware).ok(),
    })
}

/// The backend for `coef`, saying which one it took and why.
pub fn make(choice: Choice, coef: Coefficients, threads: Option<usize>) -> Result<Box<dyn Backend>> {
    match choice {
        Choice::Cpu => Ok(Box::new(CpuSimulation::with_threads(coef, threads))),
        Choice::Gpu => {
            let gpu = Gpu::new(AdapterChoice::Any)?;
            Ok(Box::new(GpuSimulation::new(gpu, coef)?))
        }
        Choice::Auto => match Gpu::new(AdapterChoice::Hardware) {
            Ok(gpu) => match GpuSimulation::new(gpu, coef.clone()) {
                Ok(g) => Ok(Box::new(g)),
                Err(e) => {
                    eprintln!("note: {e}; running on the CPU");
                    Ok(Box::new(CpuSimulation::with_threads(coef, threads)))
                }
            },
            Err(_) => Ok(Box::new(CpuSimulation::with_threads(coef, threads))),
        },
    }
}
