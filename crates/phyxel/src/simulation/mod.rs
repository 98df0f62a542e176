//! The simulation pass: one model, several backends.
//!
//! [`CpuSimulation`] is the fast kernel (rayon over row bands, interior rows
//! in loops the compiler vectorises, wide SIMD chosen at run time);
//! [`ReferenceSimulation`] is the naive kernel, written for clarity, that the
//! tests check it against. Both implement [`Backend`]; the GPU backend will too.

mod cpu;
pub mod law;
pub mod reaction;
pub mod reading;
mod reference;

pub use cpu::form::{group_mask, GroupedLinks};
pub use cpu::{CpuSimulation, Isa};
pub use reaction::Reaction;
pub use reading::MarkerSet;
pub use reference::ReferenceSimulation;

use crate::coefficients::Coefficients;
use crate::markers::Marker;

/// A run stopped because a height stopped being finite. The backend keeps
/// the last finite state (step `step − 1`).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("step {step}: phyxel ({i}, {j}) became {value} — the model is unstable there; the last finite state (step {last}) is kept", last = .step - 1)]
pub struct SimulationError {
    pub step: u64,
    pub i: usize,
    pub j: usize,
    pub value: f32,
}

/// A field must have one value per phyxel.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{got} values for a grid of {expected} phyxels")]
pub struct FieldMismatch {
    pub expected: usize,
    pub got: usize,
}

/// Live coefficients must keep the grid the state was laid out for.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("the new coefficients are for a {}×{} grid but the simulation runs {}×{}: a live change cannot resize the grid", .new[0], .new[1], .old[0], .old[1])]
pub struct GridMismatch {
    pub old: [usize; 2],
    pub new: [usize; 2],
}

/// What every backend offers: take markers, step, read the state, reset.
pub trait Backend {
    fn coefficients(&self) -> &Coefficients;
    /// Replace the coefficients between two steps (a live parameter change),
    /// keeping the state. The grid must stay the same.
    fn set_coefficients(&mut self, coef: Coefficients) -> Result<(), GridMismatch>;
    /// The markers of the next step (positions at n; n−1 is remembered by id).
    fn set_markers(&mut self, markers: &[Marker]);
    /// Advance one step. On a non-finite height the state is left at the last finite step.
    fn step(&mut self) -> Result<(), SimulationError>;
    /// Advance one step per frame of markers. Backends may take several
    /// steps at once (the CPU's temporal blocking); the result is the same
    /// as `set_markers` + `step` for each frame.
    fn step_many(&mut self, frames: &[&[Marker]]) -> Result<(), SimulationError> {
        for f in frames {
            self.set_markers(f);
            self.step()?;
        }
        Ok(())
    }
    /// Wait until the steps asked for are done: a backend that queues work
    /// (the GPU) finishes it; one that steps where it is called has nothing to do.
    fn finish(&self) {}
    /// Steps taken since the rest state.
    fn steps_done(&self) -> u64;
    /// Heights `z` at step n, row-major (`j·W + i`).
    fn read_heights(&self, out: &mut Vec<f32>);
    /// Rest lengths `L` (the plastic memory).
    fn read_rest_lengths(&self, out: &mut Vec<f32>);
    /// Deformation `u = z − L0`, the rendered scalar.
    fn read_deformation(&self, out: &mut Vec<f32>) {
        self.read_heights(out);
        let l0 = self.coefficients().ground.rest_length;
        out.iter_mut().for_each(|z| *z -= l0);
    }
    /// Velocity `Δz = z[n] − z[n−1]` (per step).
    fn read_velocity(&self, out: &mut Vec<f32>);
    /// Back to the rest state (paper §4.2.4): `z = L = L0`, `Δz = 0`, no markers.
    fn reset(&mut self);
    /// Start from the heights `z` (row-major, one per phyxel) at rest:
    /// `z[n−1] = z[n]`, so no velocity. The rest lengths, the markers and the
    /// step count stay.
    fn set_heights(&mut self, z: &[f32]) -> Result<(), FieldMismatch>;
    /// A short name for reports ("cpu (avx512, 2 threads)").
    fn describe(&self) -> String;
    /// Compute what each marker feels ([`Reaction`], docs/model.md#what-a-marker-feels)
    /// after the steps that follow. Off by default: it costs a pass over
    /// every marker's footprint after each `step` or `step_many`.
    fn set_reactions(&mut self, on: bool);
    /// What the markers of the last step feel in the state the last
    /// `step`/`step_many` ended in, in id order (empty when off).
    fn reactions(&self) -> &[Reaction];
}

/// A boxed backend is a backend (the CLI picks one at run time).
impl<B: Backend + ?Sized> Backend for Box<B> {
    fn coefficients(&self) -> &Coefficients {
        (**self).coefficients()
    }
    fn set_coefficients(&mut self, coef: Coefficients) -> Result<(), GridMismatch> {
        (**self).set_coefficients(coef)
    }
    fn set_markers(&mut self, markers: &[Marker]) {
        (**self).set_markers(markers)
    }
    fn step(&mut self) -> Result<(), SimulationError> {
        (**self).step()
    }
    fn step_many(&mut self, frames: &[&[Marker]]) -> Result<(), SimulationError> {
        (**self).step_many(frames)
    }
    fn finish(&self) {
        (**self).finish()
    }
    fn steps_done(&self) -> u64 {
        (**self).steps_done()
    }
    fn read_heights(&self, out: &mut Vec<f32>) {
        (**self).read_heights(out)
    }
    fn read_rest_lengths(&self, out: &mut Vec<f32>) {
        (**self).read_rest_lengths(out)
    }
    fn read_deformation(&self, out: &mut Vec<f32>) {
        (**self).read_deformation(out)
    }
    fn read_velocity(&self, out: &mut Vec<f32>) {
        (**self).read_velocity(out)
    }
    fn reset(&mut self) {
        (**self).reset()
    }
    fn set_heights(&mut self, z: &[f32]) -> Result<(), FieldMismatch> {
        (**self).set_heights(z)
    }
    fn describe(&self) -> String {
        (**self).describe()
    }
    fn set_reactions(&mut self, on: bool) {
        (**self).set_reactions(on)
    }
    fn reactions(&self) -> &[Reaction] {
        (**self).reactions()
    }
}

/// Make this thread's float arithmetic flush subnormal numbers to zero
/// (inputs and results), as GPUs do; returns the previous mode, for
/// [`restore_subnormals`]. Part of the model: every kernel computes so.
/// Waves decay toward the rest state through magnitudes below 1e-38,
/// where a CPU would otherwise take a microcode assist of ~100 cycles per
/// operation; and a law with a sign at 0 (the marker's `s`) must see the
/// same zero in every kernel.
pub(crate) fn flush_subnormals() -> u64 {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: reads and writes this thread's own MXCSR; FTZ (bit 15) and DAZ (bit 6) only change subnormals
    unsafe {
        let mut csr: u32 = 0;
        std::arch::asm!("stmxcsr [{}]", in(reg) &mut csr, options(nostack));
        let old = csr;
        csr |= 0x8040;
        std::arch::asm!("ldmxcsr [{}]", in(reg) &csr, options(nostack, readonly));
        old as u64
    }
    #[cfg(target_arch = "aarch64")]
    // SAFETY: sets FPCR.FZ (bit 24) of this thread only
    unsafe {
        let fpcr: u64;
        std::arch::asm!("mrs {}, fpcr", out(reg) fpcr, options(nomem, nostack));
        std::arch::asm!("msr fpcr, {}", in(reg) fpcr | (1 << 24), options(nomem, nostack));
        fpcr
    }
    #[cfg(not(any(target_arch = "x86_64", target_arch = "aarch64")))]
    0
}

/// Put back the mode [`flush_subnormals`] returned.
pub(crate) fn restore_subnormals(old: u64) {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: writes back a value read from this thread's MXCSR
    unsafe {
        let csr = old as u32;
        std::arch::asm!("ldmxcsr [{}]", in(reg) &csr, options(nostack, readonly));
    }
    #[cfg(target_arch = "aarch64")]
    // SAFETY: as above, FPCR
    unsafe {
        std::arch::asm!("msr fpcr, {}", in(reg) old, options(nomem, nostack));
    }
    let _ = old;
}

/// The state both backends keep, at rest.
#[derive(Debug, Clone)]
pub(crate) struct State {
    pub z: Vec<f32>,
    pub zp: Vec<f32>,
    pub l: Vec<f32>,
    pub markers: MarkerSet,
    pub step: u64,
    pub reactions: reaction::Reactions,
}

impl State {
    pub fn check_grid(coef: &Coefficients, new: &Coefficients) -> Result<(), GridMismatch> {
        let (old, new) = ([coef.width(), coef.height()], [new.width(), new.height()]);
        if old == new {
            Ok(())
        } else {
            Err(GridMismatch { old, new })
        }
    }

    /// The starting state: at rest, or in the model's relief.
    pub fn at_rest(coef: &Coefficients) -> State {
        let start = coef.starting_heights();
        State {
            z: start.clone(),
            zp: start,
            l: coef.starting_rest_lengths(),
            markers: MarkerSet::new(),
            step: 0,
            reactions: Default::default(),
        }
    }

    /// Start from the heights `z` at rest, in place.
    pub fn set_heights(&mut self, z: &[f32]) -> Result<(), FieldMismatch> {
        if z.len() != self.z.len() {
            return Err(FieldMismatch { expected: self.z.len(), got: z.len() });
        }
        self.z.copy_from_slice(z);
        self.zp.copy_from_slice(z);
        Ok(())
    }

    /// Back to rest in place: the buffers keep their memory (a view of them,
    /// the Python package's, stays valid).
    pub fn reset(&mut self, coef: &Coefficients) {
        let start = coef.starting_heights();
        for v in [&mut self.z, &mut self.zp] {
            v.copy_from_slice(&start);
        }
        self.l.copy_from_slice(&coef.starting_rest_lengths());
        self.markers = MarkerSet::new();
        self.step = 0;
        self.reactions.last.clear();
    }
}

/// Energy-like diagnostics used by tests and reports: `Σ Δz²` (kinetic)
/// and `Σ K0·(z − L)²` (ground potential), per step units.
pub fn kinetic_energy(z: &[f32], zp: &[f32]) -> f64 {
    z.iter().zip(zp).map(|(a, b)| ((a - b) as f64).powi(2)).sum::<f64>() * 0.5
}
