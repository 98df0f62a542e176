//! Frame files: colour-mapped PNG previews, and the raw deformation as
//! 16-bit PNG, OpenEXR (32-bit float) or NumPy `.npy` (`<f4`, shape (H, W)).
//!
//! Images are written north-up: the top row of the file is the grid's last
//! row (j = H − 1). NPY arrays keep the grid's own order (row 0 = j = 0).
//! Every output folder gets an `index.json` listing the frames with their
//! step, time and value range (and, for png16, the mapping back to metres).

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use serde::Serialize;

use super::colormap::{robust_amplitude, ColorMap};

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum FrameFormat {
    /// Colour-mapped 8-bit RGB preview.
    Png,
    /// Raw deformation, 16-bit grey over a fixed range (see index.json).
    Png16,
    /// Raw deformation, 32-bit float, channel "Y".
    Exr,
    /// Raw deformation, little-endian float32.
    Npy,
}

impl FrameFormat {
    pub fn extension(self) -> &'static str {
        match self {
            FrameFormat::Png | FrameFormat::Png16 => "png",
            FrameFormat::Exr => "exr",
            FrameFormat::Npy => "npy",
        }
    }
    pub fn from_name(s: &str) -> Option<FrameFormat> {
        match s {
            "png" => Some(FrameFormat::Png),
            "png16" => Some(FrameFormat::Png16),
            "exr" => Some(FrameFormat::Exr),
            "npy" => Some(FrameFormat::Npy),
            _ => None,
        }
    }
}

#[derive(Debug, Serialize)]
struct FrameEntry {
    file: String,
    step: u64,
    time: f64,
    min: f32,
    max: f32,
}

#[derive(Debug, Serialize)]
struct Index<'a> {
    preset: &'a str,
    grid: [usize; 2],
    format: &'a str,
    quantity: &'a str,
    /// png16: deformation = low + (value / 65535)·(high − low)
    #[serde(skip_serializing_if = "Option::is_none")]
    png16_range: Option<[f32; 2]>,
    /// A volume's npy frames: their shape (D, H, W, 3).
    #[serde(skip_serializing_if = "Option::is_none")]
    shape: Option<[usize; 4]>,
    frames: &'a [FrameEntry],
}

/// Writes numbered frames into a folder and keeps its index.
pub struct FrameWriter {
    dir: PathBuf,
    format: FrameFormat,
    colormap: ColorMap,
    /// Fixed symmetric range ±a for previews and png16; `None`: automatic.
    range: Option<f32>,
    width: usize,
    height: usize,
    preset: String,
    frames: Vec<FrameEntry>,
    /// The previews kept for the animation (RGB, north-up).
    previews: Vec<image::RgbImage>,
    keep_previews: bool,
    /// Set once a volume's frame is written: its npy files are (D, H, W, 3).
    volume_depth: Option<usize>,
}

impl FrameWriter {
    pub fn new(dir: &Path, format: FrameFormat, width: usize, height: usize, preset: &str) -> Result<FrameWriter> {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create the output folder {}", dir.display()))?;
        // what an earlier run wrote here would mix with this run's frames:
        // the files its index lists, its animation, and stray numbered frames
        let listed = earlier_index_files(dir);
        super::frames::remove_own_frames(dir, |name| {
            listed.iter().any(|f| f == name)
                || name == "index.json"
                || name == "animation.gif"
                || super::frames::is_frame_name(name, 6, &["png", "exr", "npy"])
        })?;
        // fail now, not after the first frame, if the folder cannot be written
        let probe = dir.join("index.json");
        std::fs::write(&probe, b"{\"frames\": []}\n").with_context(|| format!("cannot write {}", probe.display()))?;
        Ok(FrameWriter {
            dir: dir.to_path_buf(),
            format,
            colormap: ColorMap::default(),
            range: None,
            width,
            height,
            preset: preset.to_string(),
            frames: Vec::new(),
            previews: Vec::new(),
            keep_previews: false,
            volume_depth: None,
        })
    }

    pub fn with_colormap(mut self, c: ColorMap) -> Self {
        self.colormap = c;
        self
    }
    pub fn with_range(mut self, r: Option<f32>) -> Self {
        self.range = r.filter(|a| *a > 0.0);
        self
    }
    /// Keep every preview so that [`FrameWriter::write_animation`] can make a GIF.
    pub fn keep_previews(mut self, keep: bool) -> Self {
        self.keep_previews = keep;
        self
    }

    /// Write one frame of deformation `u` (row-major, j = 0 first).
    pub fn write(&mut self, u: &[f32], step: u64, time: f64) -> Result<PathBuf> {
        let (w, h) = (self.width, self.height);
        anyhow::ensure!(u.len() == w * h, "frame has {} values, expected {}×{}", u.len(), w, h);
        let name = format!("frame_{:06}.{}", step, self.format.extension());
        let path = self.dir.join(&name);
        let (min, max) = u.iter().fold((f32::INFINITY, f32::NEG_INFINITY), |(a, b), &v| (a.min(v), b.max(v)));
        match self.format {
            FrameFormat::Png => {
                let img = self.preview(u);
                img.save(&path).with_context(|| format!("cannot write {}", path.display()))?;
                if self.keep_previews {
                    self.previews.push(img);
                }
            }
            FrameFormat::Png16 => {
                let a = self.png16_amplitude(u);
                let img = image::ImageBuffer::<image::Luma<u16>, Vec<u16>>::from_fn(w as u32, h as u32, |x, y| {
                    let v = u[(h - 1 - y as usize) * w + x as usize];
                    image::Luma([(((v + a) / (2.0 * a)).clamp(0.0, 1.0) * 65535.0 + 0.5) as u16])
                });
                img.save(&path).with_context(|| format!("cannot write {}", path.display()))?;
                if self.keep_previews {
                    self.previews.push(self.preview(u));
                }
            }
            FrameFormat::Exr => {
                use exr::prelude::*;
                let pixels = SpecificChannels::build()
                    .with_channel("Y")
                    .with_pixel_fn(|pos: Vec2<usize>| (u[(h - 1 - pos.1) * w + pos.0],));
                Image::from_channels((w, h), pixels)
                    .write()
                    .to_file(&path)
                    .map_err(|e| anyhow::anyhow!("cannot write {}: {e}", path.display()))?;
                if self.keep_previews {
                    self.previews.push(self.preview(u));
                }
            }
            FrameFormat::Npy => {
                write_npy(&path, u, h, w)?;
                if self.keep_previews {
                    self.previews.push(self.preview(u));
                }
            }
        }
        self.frames.push(FrameEntry { file: name, step, time, min, max });
        self.write_index()?;
        Ok(path)
    }

    /// A volume's frame (docs/model.md#volumes-the-3d-dpcm): with the npy
    /// format the whole block's displacement, `volume` as (D, H, W, 3);
    /// with the image formats the top layer's vertical displacement `top`
    /// (W × H), the carved surface seen from above.
    pub fn write_volume(&mut self, top: &[f32], volume: &[f32], depth: usize, step: u64, time: f64) -> Result<PathBuf> {
        if self.format != FrameFormat::Npy {
            return self.write(top, step, time);
        }
        let (w, h) = (self.width, self.height);
        let name = format!("frame_{:06}.npy", step);
        let path = self.dir.join(&name);
        write_npy_shaped(&path, volume, &[depth, h, w, 3])?;
        if self.keep_previews {
            self.previews.push(self.preview(top));
        }
        let (min, max) = volume.iter().fold((f32::INFINITY, f32::NEG_INFINITY), |(a, b), &v| (a.min(v), b.max(v)));
        self.frames.push(FrameEntry { file: name, step, time, min, max });
        self.volume_depth = Some(depth);
        self.write_index()?;
        Ok(path)
    }

    /// The png16 range: the fixed one, else set by the first non-flat frame
    /// and kept, so that every file of a run decodes with the same mapping.
    fn png16_amplitude(&mut self, u: &[f32]) -> f32 {
        if self.range.is_none() {
            let a = robust_amplitude(u);
            if a > 0.0 {
                // headroom: later frames may be larger
                self.range = Some(a * 2.0);
            }
        }
        self.range.unwrap_or(1.0)
    }

    /// A colour-mapped preview (north-up).
    pub fn preview(&self, u: &[f32]) -> image::RgbImage {
        let (w, h) = (self.width, self.height);
        let a = self.range.unwrap_or_else(|| robust_amplitude(u));
        let a = if a > 0.0 { a } else { 1.0 };
        image::RgbImage::from_fn(w as u32, h as u32, |x, y| {
            let v = u[(h - 1 - y as usize) * w + x as usize];
            image::Rgb(self.colormap.rgb((v + a) / (2.0 * a)))
        })
    }

    fn write_index(&self) -> Result<()> {
        let format = match self.format {
            FrameFormat::Png => "png",
            FrameFormat::Png16 => "png16",
            FrameFormat::Exr => "exr",
            FrameFormat::Npy => "npy",
        };
        let idx = Index {
            preset: &self.preset,
            grid: [self.width, self.height],
            format,
            quantity: if self.volume_depth.is_some() {
                "displacement u - L0 of every phyxel, (x, y, z) (world units)"
            } else {
                "deformation u = z - L0 (world units)"
            },
            shape: self.volume_depth.map(|d| [d, self.height, self.width, 3]),
            png16_range: (self.format == FrameFormat::Png16).then(|| {
                let a = self.range.unwrap_or(1.0);
                [-a, a]
            }),
            frames: &self.frames,
        };
        let path = self.dir.join("index.json");
        std::fs::write(&path, serde_json::to_vec_pretty(&idx)?)
            .with_context(|| format!("cannot write {}", path.display()))
    }

    /// Write the kept previews as an animated GIF (scaled to at most 512 px).
    pub fn write_animation(&self, name: &str, fps: u32) -> Result<Option<PathBuf>> {
        if self.previews.is_empty() {
            return Ok(None);
        }
        let path = self.dir.join(name);
        let file = std::fs::File::create(&path).with_context(|| format!("cannot write {}", path.display()))?;
        let mut enc = image::codecs::gif::GifEncoder::new_with_speed(std::io::BufWriter::new(file), 10);
        enc.set_repeat(image::codecs::gif::Repeat::Infinite)?;
        let scale = (512.0 / self.width.max(self.height) as f32).min(1.0);
        let (gw, gh) = (((self.width as f32 * scale) as u32).max(1), ((self.height as f32 * scale) as u32).max(1));
        let delay = image::Delay::from_numer_denom_ms(1000, fps.max(1));
        for p in &self.previews {
            let small = image::imageops::resize(p, gw, gh, image::imageops::FilterType::Triangle);
            let rgba = image::DynamicImage::ImageRgb8(small).into_rgba8();
            enc.encode_frame(image::Frame::from_parts(rgba, 0, 0, delay))?;
        }
        Ok(Some(path))
    }
}

/// The files listed by an `index.json` phyxel wrote into `dir` earlier.
fn earlier_index_files(dir: &Path) -> Vec<String> {
    let Ok(text) = std::fs::read_to_string(dir.join("index.json")) else { return Vec::new() };
    let Ok(v) = serde_json::from_str::<serde_json::Value>(&text) else { return Vec::new() };
    v["frames"]
        .as_array()
        .map(|a| a.iter().filter_map(|f| f["file"].as_str().map(str::to_string)).collect())
        .unwrap_or_default()
}

/// NumPy format 1.0: magic, header dict padded to 64 bytes, raw data.
pub fn write_npy(path: &Path, data: &[f32], rows: usize, cols: usize) -> Result<()> {
    write_npy_shaped(path, data, &[rows, cols])
}

/// A float32 array of any shape (C order) in NumPy format 1.0.
pub fn write_npy_shaped(path: &Path, data: &[f32], shape: &[usize]) -> Result<()> {
    anyhow::ensure!(
        shape.iter().product::<usize>() == data.len(),
        "{} values for an array of shape {shape:?}",
        data.len()
    );
    let dims: Vec<String> = shape.iter().map(|d| d.to_string()).collect();
    let dims = if dims.len() == 1 { format!("{},", dims[0]) } else { dims.join(", ") };
    let mut header = format!("{{'descr': '<f4', 'fortran_order': False, 'shape': ({dims}), }}");
    let total = 10 + header.len() + 1;
    header.push_str(&" ".repeat((64 - total % 64) % 64));
    header.push('\n');
    let mut out = Vec::with_capacity(10 + header.len() + data.len() * 4);
    out.extend_from_slice(b"\x93NUMPY\x01\x00");
    out.extend_from_slice(&(header.len() as u16).to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    for v in data {
        out.extend_from_slice(&v.to_le_bytes());
    }
    let mut f = std::fs::File::create(path).with_context(|| format!("cannot write {}", path.display()))?;
    f.write_all(&out).with_context(|| format!("cannot write {}", path.display()))
}
