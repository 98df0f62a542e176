//! Deformation frames out: colour maps and file formats.

pub mod colormap;
pub mod formats;
mod frames;
pub mod look;
pub mod video;

pub use colormap::{robust_amplitude, ColorMap};
pub use formats::{FrameFormat, FrameWriter};
pub use look::{RenderMode, VolumeChannel, VolumeView};
pub use video::VideoSink;
