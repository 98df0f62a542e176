//! # phyxel-gpu — the DPCM on the graphics card
//!
//! The paper's point (§4, Fig. 4): the simulation in compute shaders, its
//! state kept on the GPU, the renderer reading the same buffers. This crate
//! follows the data like the CPU one:
//!
//! * [`device`] — an adapter, its device and queue, and what it is;
//! * [`simulation`] — [`GpuSimulation`], a [`phyxel::Backend`] running
//!   `simulation/step.wgsl` from the same [`phyxel::Coefficients`] as the CPU
//!   kernel;
//! * [`volume`] — [`GpuVolume`], a [`phyxel::volume::VolumeBackend`]
//!   running `volume/step.wgsl` from the same
//!   [`phyxel::volume::VolumeCoefficients`] as the CPU volume kernels;
//! * [`render`] — [`render::Renderer`], the heights buffer to pixels
//!   (colour map, bump), offscreen;
//! * [`selftest`] — the agreement checks, for the tests and `phyxel selftest --gpu`.

pub mod device;
pub mod golden;
#[cfg(test)]
mod layout;
pub mod render;
pub mod selftest;
pub mod simulation;
pub mod volume;

pub use device::{AdapterChoice, Gpu, GpuError};
pub use simulation::GpuSimulation;
pub use volume::GpuVolume;
// the buffers a front end draws in place are wgpu's
pub use wgpu;
