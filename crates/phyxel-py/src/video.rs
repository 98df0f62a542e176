//! `phyxel.Video`: pictures into an mp4 (through ffmpeg), a GIF, a folder
//! of PNG frames or one PNG — the writer `phyxel render` uses.

use std::path::PathBuf;

use numpy::{PyReadonlyArray3, PyUntypedArrayMethods};
use phyxel::output::VideoSink;
use pyo3::prelude::*;

use crate::{anyhow_error, value_error};

/// Pictures into a video file, as `phyxel render` writes them:
/// `Video(path, size=(width, height), fps=30)` for `.mp4` (through ffmpeg),
/// `.gif`, `.png` (the last picture) or a folder `DIR/` of PNG frames.
/// `push(picture)` adds an RGBA uint8 `(height, width, 4)` array (what
/// `Simulation.render` returns); `finish()`, or leaving a `with` block,
/// completes the file.
#[pyclass(module = "phyxel")]
pub struct Video {
    sink: Option<VideoSink>,
    size: (u32, u32),
    fps: f64,
    frames: u64,
    path: PathBuf,
}

#[pymethods]
impl Video {
    /// A video of `size` = (width, height) pixels at `fps` into `path`
    /// (`.mp4`, `.gif`, `.png` for one picture, or a folder `DIR/` of PNGs).
    #[new]
    #[pyo3(signature = (path, size, fps = 30.0))]
    fn new(path: PathBuf, size: (u32, u32), fps: f64) -> PyResult<Self> {
        if !(fps > 0.0 && fps.is_finite()) {
            return Err(value_error(format!("fps must be positive, got {fps}")));
        }
        let sink = VideoSink::open(&path, [size.0, size.1], fps).map_err(anyhow_error)?;
        Ok(Video { sink: Some(sink), size, fps, frames: 0, path })
    }

    /// Add a picture: RGBA uint8 (height, width, 4), the video's size.
    fn push(&mut self, py: Python<'_>, picture: PyReadonlyArray3<'_, u8>) -> PyResult<()> {
        let shape = picture.shape().to_vec();
        if shape != [self.size.1 as usize, self.size.0 as usize, 4] {
            return Err(value_error(format!(
                "the picture is {shape:?}; this video takes ({}, {}, 4) RGBA pictures",
                self.size.1, self.size.0
            )));
        }
        let data =
            picture.as_slice().map(<[u8]>::to_vec).unwrap_or_else(|_| picture.as_array().iter().copied().collect());
        let img = image::RgbaImage::from_raw(self.size.0, self.size.1, data).expect("the shape was checked");
        let sink = self.sink.as_mut().ok_or_else(|| value_error("the video is finished"))?;
        let (k, fps) = (self.frames, self.fps);
        py.detach(|| sink.push(k, img, fps)).map_err(anyhow_error)?;
        self.frames += 1;
        Ok(())
    }

    /// Complete the file (ffmpeg finishes, the last PNG is written).
    fn finish(&mut self, py: Python<'_>) -> PyResult<()> {
        if let Some(s) = self.sink.take() {
            py.detach(|| s.finish()).map_err(anyhow_error)?;
        }
        Ok(())
    }

    #[getter]
    fn frames(&self) -> u64 {
        self.frames
    }

    /// Where the video goes.
    #[getter]
    fn path(&self) -> PathBuf {
        self.path.clone()
    }

    /// The pictures' `(width, height)`.
    #[getter]
    fn size(&self) -> (u32, u32) {
        self.size
    }

    #[getter]
    fn fps(&self) -> f64 {
        self.fps
    }

    fn __repr__(&self) -> String {
        let state = if self.sink.is_some() { "open" } else { "finished" };
        format!(
            "Video({:?}, {}×{} at {} fps, {} frame{}, {state})",
            self.path.display().to_string(),
            self.size.0,
            self.size.1,
            self.fps,
            self.frames,
            if self.frames == 1 { "" } else { "s" }
        )
    }

    fn __enter__(slf: Py<Self>) -> Py<Self> {
        slf
    }

    fn __exit__(
        &mut self,
        py: Python<'_>,
        _t: Option<Bound<'_, PyAny>>,
        _v: Option<Bound<'_, PyAny>>,
        _tb: Option<Bound<'_, PyAny>>,
    ) -> PyResult<bool> {
        self.finish(py)?;
        Ok(false)
    }
}
