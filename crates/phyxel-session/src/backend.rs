//! Which simulation runs a model: the one choice every front end offers
//! (`--backend`, the app's backend menu, Python's `backend=`).

use std::sync::Arc;

use phyxel::volume::{VolumeBackend, VolumeCoefficients, VolumeCpu};
use phyxel::{Backend, Coefficients, CpuSimulation, GridMismatch, Marker, SimulationError};
use phyxel_gpu::{AdapterChoice, Gpu, GpuError, GpuSimulation, GpuVolume};
use serde::{Deserialize, Serialize};

/// The backend a user asks for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "lowercase")]
pub enum BackendChoice {
    /// A hardware GPU if there is one, else the CPU (the software Vulkan is
    /// slower than the CPU kernel, so it is never picked on its own).
    #[default]
    Auto,
    /// The CPU kernel, on all cores unless told otherwise.
    Cpu,
    /// The GPU, a software one (Mesa's llvmpipe) included.
    Gpu,
}

impl BackendChoice {
    pub const ALL: [BackendChoice; 3] = [BackendChoice::Auto, BackendChoice::Cpu, BackendChoice::Gpu];

    pub fn name(self) -> &'static str {
        match self {
            BackendChoice::Auto => "auto",
            BackendChoice::Cpu => "cpu",
            BackendChoice::Gpu => "gpu",
        }
    }

    /// The GPU this choice simulates on, if it wants one and one is there
    /// (auto: a hardware one only); `None`: the CPU. `Gpu` without an adapter is an error.
    pub fn gpu(self) -> Result<Option<Arc<Gpu>>, GpuError> {
        Ok(match self {
            BackendChoice::Cpu => None,
            BackendChoice::Gpu => Some(Gpu::new(AdapterChoice::Any)?),
            BackendChoice::Auto => Gpu::new(AdapterChoice::Hardware).ok(),
        })
    }
}

impl std::fmt::Display for BackendChoice {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for BackendChoice {
    type Err = String;
    fn from_str(s: &str) -> Result<BackendChoice, String> {
        BackendChoice::ALL
            .into_iter()
            .find(|b| b.name() == s)
            .ok_or_else(|| format!("`{s}` is not a backend: one of auto, cpu, gpu"))
    }
}

/// The most CPU worker threads per core a run may ask for.
pub const THREADS_PER_CORE: usize = 4;

/// Where a choice lands: on a device already open (the app's own, so its
/// view reads the heights in place), or on a fresh one.
#[derive(Clone)]
pub struct Placement {
    pub choice: BackendChoice,
    /// CPU worker threads (`None`: all cores).
    pub threads: Option<usize>,
    /// The device a GPU choice runs on; `None`: open one as the choice says.
    pub gpu: Option<Arc<Gpu>>,
}

impl Placement {
    pub fn new(choice: BackendChoice) -> Placement {
        Placement { choice, threads: None, gpu: None }
    }

    /// A choice on a device already open (the app's window device, so that
    /// its view reads the heights in place). Auto treats it as it treats
    /// any device: it simulates there only if it is a hardware GPU.
    pub fn on_device(choice: BackendChoice, gpu: Arc<Gpu>) -> Placement {
        Placement { choice, threads: None, gpu: (choice != BackendChoice::Cpu).then_some(gpu) }
    }

    /// Where the simulation of a model runs here, in words: "cpu" or "gpu"
    /// (what [`Placement::start`] will pick, the fallback for a model too
    /// large for the device aside).
    pub fn lands_on(&self) -> BackendChoice {
        match (&self.gpu, self.choice) {
            (_, BackendChoice::Cpu) | (None, BackendChoice::Auto) => BackendChoice::Cpu,
            (Some(g), BackendChoice::Auto) if g.is_software() => BackendChoice::Cpu,
            _ => BackendChoice::Gpu,
        }
    }

    /// Where a model that is listened to runs: `auto` becomes the CPU, whose
    /// heights a sample a step reads in place (a GPU would read its whole
    /// field back every step). An explicit choice stays.
    pub fn for_listening(mut self) -> Placement {
        if self.choice == BackendChoice::Auto {
            self.choice = BackendChoice::Cpu;
            self.gpu = None;
        }
        self
    }

    pub fn with_threads(mut self, threads: Option<usize>) -> Placement {
        self.threads = threads;
        self
    }

    /// A CPU thread count a user may ask for: at least 1, at most
    /// [`threads_per_core`] per core of this machine (more only makes the
    /// threads take turns, and 1,000 is a typo).
    pub fn check_threads(threads: Option<usize>) -> Result<(), String> {
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        match threads {
            Some(0) => Err("threads must be at least 1".into()),
            Some(t) if t > THREADS_PER_CORE * cores => Err(format!(
                "threads = {t}: at most {} on this machine ({THREADS_PER_CORE} per core, {cores} cores); leave it out for one per core",
                THREADS_PER_CORE * cores
            )),
            _ => Ok(()),
        }
    }

    /// Open the device now, once (a session keeps it across new models and resets).
    pub fn resolve(mut self) -> Result<Placement, GpuError> {
        if self.gpu.is_none() && self.choice != BackendChoice::Cpu {
            self.gpu = self.choice.gpu()?;
        }
        if self.choice == BackendChoice::Cpu {
            self.gpu = None;
        }
        Ok(self)
    }

    /// A simulation of `coef` here. Auto never simulates on a software GPU
    /// (slower than the CPU kernel) and falls back to the CPU when the GPU
    /// cannot hold the model (with a warning).
    pub fn start(&self, coef: Coefficients) -> Result<Simulation, GpuError> {
        self.place(
            coef,
            |coef| Simulation::Cpu(CpuSimulation::with_threads(coef, self.threads)),
            |g, coef| Ok(Simulation::Gpu(GpuSimulation::new(g, coef)?)),
        )
    }

    /// A volume's kernel here, by the same rule as [`Placement::start`].
    pub fn start_volume(&self, coef: VolumeCoefficients) -> Result<Box<dyn VolumeBackend + Send>, GpuError> {
        self.place(
            coef,
            |coef| Box::new(VolumeCpu::with_threads(coef, self.threads)) as Box<dyn VolumeBackend + Send>,
            |g, coef| Ok(Box::new(GpuVolume::new(g, coef)?) as Box<dyn VolumeBackend + Send>),
        )
    }

    /// The one rule of where a model runs, for coats and volumes alike.
    fn place<C: Clone, T>(
        &self,
        coef: C,
        cpu: impl FnOnce(C) -> T,
        gpu: impl FnOnce(Arc<Gpu>, C) -> Result<T, GpuError>,
    ) -> Result<T, GpuError> {
        if self.lands_on() == BackendChoice::Cpu {
            return Ok(cpu(coef));
        }
        match (&self.gpu, self.choice) {
            (_, BackendChoice::Cpu) | (None, BackendChoice::Auto) => Ok(cpu(coef)),
            (Some(g), BackendChoice::Gpu) => gpu(g.clone(), coef),
            (None, BackendChoice::Gpu) => gpu(Gpu::new(AdapterChoice::Any)?, coef),
            (Some(g), BackendChoice::Auto) => match gpu(g.clone(), coef.clone()) {
                Ok(s) => Ok(s),
                Err(e) => {
                    tracing::warn!("{e}; running on the CPU");
                    Ok(cpu(coef))
                }
            },
        }
    }
}

/// The simulation itself, on one backend or the other.
pub enum Simulation {
    Cpu(CpuSimulation),
    Gpu(GpuSimulation),
}

impl Simulation {
    pub fn backend(&self) -> &dyn Backend {
        match self {
            Simulation::Cpu(c) => c,
            Simulation::Gpu(g) => g,
        }
    }

    pub fn backend_mut(&mut self) -> &mut dyn Backend {
        match self {
            Simulation::Cpu(c) => c,
            Simulation::Gpu(g) => g,
        }
    }

    /// The GPU's heights buffer and this step's offset in it (GPU only): a
    /// renderer on the same device draws it in place.
    pub fn heights_buffer(&self) -> Option<(&phyxel_gpu::wgpu::Buffer, u32)> {
        match self {
            Simulation::Gpu(g) => Some(g.heights_buffer()),
            Simulation::Cpu(_) => None,
        }
    }

    pub fn is_gpu(&self) -> bool {
        matches!(self, Simulation::Gpu(_))
    }
}

impl Backend for Simulation {
    fn coefficients(&self) -> &Coefficients {
        self.backend().coefficients()
    }
    fn set_coefficients(&mut self, coef: Coefficients) -> Result<(), GridMismatch> {
        self.backend_mut().set_coefficients(coef)
    }
    fn set_markers(&mut self, markers: &[Marker]) {
        self.backend_mut().set_markers(markers)
    }
    fn step(&mut self) -> Result<(), SimulationError> {
        self.backend_mut().step()
    }
    fn step_many(&mut self, frames: &[&[Marker]]) -> Result<(), SimulationError> {
        self.backend_mut().step_many(frames)
    }
    fn finish(&self) {
        self.backend().finish()
    }
    fn steps_done(&self) -> u64 {
        self.backend().steps_done()
    }
    fn read_heights(&self, out: &mut Vec<f32>) {
        self.backend().read_heights(out)
    }
    fn read_rest_lengths(&self, out: &mut Vec<f32>) {
        self.backend().read_rest_lengths(out)
    }
    fn read_deformation(&self, out: &mut Vec<f32>) {
        self.backend().read_deformation(out)
    }
    fn read_velocity(&self, out: &mut Vec<f32>) {
        self.backend().read_velocity(out)
    }
    fn reset(&mut self) {
        self.backend_mut().reset()
    }
    fn set_heights(&mut self, z: &[f32]) -> Result<(), phyxel::simulation::FieldMismatch> {
        self.backend_mut().set_heights(z)
    }
    fn describe(&self) -> String {
        self.backend().describe()
    }
    fn set_reactions(&mut self, on: bool) {
        self.backend_mut().set_reactions(on)
    }
    fn reactions(&self) -> &[phyxel::simulation::Reaction] {
        self.backend().reactions()
    }
}
