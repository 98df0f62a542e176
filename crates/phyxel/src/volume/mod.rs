//! The 3D DPCM (docs/model.md#volumes-the-3d-dpcm): a block of phyxels,
//! each a mass with a 3-vector displacement, tied to its rest position by
//! the ground and to its neighbours — within its layer and across layers —
//! by links, carved, pushed and shaken by markers in three dimensions.
//!
//! The data flows as in 2D, one module per stage:
//!
//! * [`coefficients`] — a volume model per step: the 2D coefficients of
//!   one layer (calibration, ground, markers, the columns' maps) and the
//!   stencil, faces and stability of the block;
//! * [`law`] — the vector laws, per phyxel, in the one order of operations
//!   every kernel uses;
//! * [`state`] — the displacements every kernel keeps, the edge rule of a
//!   face and what each marker feels;
//! * [`VolumeReference`] — the naive kernel, the source of truth;
//!   [`VolumeCpu`] — the fast one (rayon over rows of the block, loops the
//!   compiler vectorises), held to it bit for bit.

pub mod coefficients;
mod cpu;
pub mod law;
mod reference;
pub mod state;
mod step;
pub mod surface;

pub use coefficients::{Grouped3, Link3, VolumeCoefficients};
pub use cpu::VolumeCpu;
pub use reference::VolumeReference;
pub use state::{VolumeReaction, VolumeState};

use crate::markers::Marker;

/// A volume's displacement stopped being finite; the last finite state is kept.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("step {step}: phyxel ({i}, {j}, {k}) became {value} — the volume is unstable there; the last finite state (step {last}) is kept", last = .step - 1)]
pub struct VolumeError {
    pub step: u64,
    pub i: usize,
    pub j: usize,
    pub k: usize,
    pub value: f32,
}

/// What every volume kernel offers: take markers, step, read the state, reset.
pub trait VolumeBackend {
    fn coefficients(&self) -> &VolumeCoefficients;
    /// The markers of the next step (positions at n; n−1 remembered by id).
    fn set_markers(&mut self, markers: &[Marker]);
    /// Advance one step; on a non-finite displacement the state stays at the last finite step.
    fn step(&mut self) -> Result<(), VolumeError>;
    /// Advance one step per frame of markers (a GPU encodes them together).
    fn step_many(&mut self, frames: &[&[Marker]]) -> Result<(), VolumeError> {
        for f in frames {
            self.set_markers(f);
            self.step()?;
        }
        Ok(())
    }
    fn steps_done(&self) -> u64;
    /// The state (displacements at n and n−1, plastic rest).
    fn state(&self) -> &VolumeState;
    fn reset(&mut self);
    /// Place the block at `L0 + values` ((D, H, W, 3) values), at rest.
    fn set_displacement(&mut self, values: &[f32]) -> Result<(), crate::simulation::FieldMismatch>;
    /// One line: which kernel, how many threads.
    fn describe(&self) -> String;
    /// Compute what the markers feel after each step.
    fn set_reactions(&mut self, on: bool);
    fn reactions(&self) -> &[VolumeReaction];
    /// The kernel itself, for a renderer that reads a GPU kernel's buffers in place.
    fn as_any(&self) -> &dyn std::any::Any;
}
