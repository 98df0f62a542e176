//! Pictures into a video: an mp4 (through ffmpeg), a GIF, a folder of PNG
//! frames, or one still (the last frame). `phyxel render` and the app's
//! recorder share it.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use anyhow::{bail, Context, Result};

/// Where rendered pictures go, every one of the size it was opened with.
pub struct VideoSink {
    kind: Sink,
    size: [u32; 2],
}

enum Sink {
    /// One picture, the last frame (`--out FILE.png`).
    Still(PathBuf, Option<image::RgbaImage>),
    Frames(PathBuf),
    Gif(image::codecs::gif::GifEncoder<std::io::BufWriter<std::fs::File>>),
    Mp4(std::process::Child),
}

impl VideoSink {
    /// One picture of `size`, the last frame pushed, written at the end (`--out FILE.png`).
    pub fn still(out: &Path, size: [u32; 2]) -> VideoSink {
        VideoSink { kind: Sink::Still(out.to_path_buf(), None), size }
    }

    /// The size every frame has.
    pub fn size(&self) -> [u32; 2] {
        self.size
    }

    /// Open by the path's kind: `.mp4`/`.mov`/`.mkv`/`.webm` (through ffmpeg), `.gif`, `.png` (the last frame), or a folder.
    pub fn open(out: &Path, size: [u32; 2], fps: f64) -> Result<VideoSink> {
        Ok(VideoSink { kind: Self::open_kind(out, size, fps)?, size })
    }

    fn open_kind(out: &Path, size: [u32; 2], fps: f64) -> Result<Sink> {
        // an existing folder or a trailing slash is a folder, whatever dots its name has
        let folder = out.is_dir() || out.as_os_str().to_string_lossy().ends_with(std::path::MAIN_SEPARATOR);
        let ext = if folder { None } else { out.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase) };
        match ext.as_deref() {
            Some("mp4") | Some("mov") | Some("mkv") | Some("webm") => {
                if Command::new("ffmpeg").arg("-version").stdout(Stdio::null()).stderr(Stdio::null()).status().is_err()
                {
                    bail!(
                        "writing {} needs ffmpeg, which is not on PATH: install it (e.g. `apt-get install ffmpeg`), or render to a GIF (--out {}) or to PNG frames (--out {}/)",
                        out.display(),
                        out.with_extension("gif").display(),
                        out.with_extension("").display()
                    );
                }
                let child = Command::new("ffmpeg")
                    .args(["-loglevel", "error", "-y", "-f", "rawvideo", "-pix_fmt", "rgba", "-s"])
                    .arg(format!("{}x{}", size[0], size[1]))
                    .args(["-r", &format!("{fps}"), "-i", "-", "-pix_fmt", "yuv420p"])
                    .arg(out)
                    .stdin(Stdio::piped())
                    .spawn()
                    .context("cannot start ffmpeg")?;
                Ok(Sink::Mp4(child))
            }
            Some("gif") => {
                let f = std::fs::File::create(out).with_context(|| format!("cannot create {}", out.display()))?;
                let mut g = image::codecs::gif::GifEncoder::new_with_speed(std::io::BufWriter::new(f), 10);
                g.set_repeat(image::codecs::gif::Repeat::Infinite)?;
                Ok(Sink::Gif(g))
            }
            None => {
                std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
                // frames of an earlier render would mix with this one's
                super::frames::remove_own_frames(out, |name| super::frames::is_frame_name(name, 5, &["png"]))?;
                Ok(Sink::Frames(out.to_path_buf()))
            }
            // one picture: the last frame, written at the end
            Some("png") => Ok(Sink::Still(out.to_path_buf(), None)),
            Some(e) => bail!(
                "{}: unknown output kind `.{e}`: use .mp4, .gif, .png (the last frame) or a folder",
                out.display()
            ),
        }
    }

    /// Add frame `k`; a picture of another size than the video's is refused
    /// (raw frames of another size would garble every frame after it).
    pub fn push(&mut self, k: u64, img: image::RgbaImage, fps: f64) -> Result<()> {
        if img.dimensions() != (self.size[0], self.size[1]) {
            bail!(
                "frame {k} is {}×{} pixels, the video {}×{}: every frame must have the video's size",
                img.width(),
                img.height(),
                self.size[0],
                self.size[1]
            );
        }
        match &mut self.kind {
            Sink::Still(_, last) => *last = Some(img),
            Sink::Frames(dir) => {
                let p = dir.join(format!("frame_{k:05}.png"));
                img.save(&p).with_context(|| format!("cannot write {}", p.display()))?;
            }
            Sink::Gif(g) => {
                let delay = image::Delay::from_numer_denom_ms(1000, fps.round().max(1.0) as u32);
                g.encode_frame(image::Frame::from_parts(img, 0, 0, delay))?;
            }
            Sink::Mp4(child) => {
                child
                    .stdin
                    .as_mut()
                    .expect("ffmpeg's stdin")
                    .write_all(img.as_raw())
                    .context("ffmpeg stopped reading")?;
            }
        }
        Ok(())
    }

    /// Close the file (a still is written now).
    pub fn finish(self) -> Result<()> {
        if let Sink::Still(p, Some(img)) = &self.kind {
            img.save(p).with_context(|| format!("cannot write {}", p.display()))?;
        }
        if let Sink::Mp4(mut child) = self.kind {
            drop(child.stdin.take());
            let s = child.wait()?;
            if !s.success() {
                bail!("ffmpeg failed ({s})");
            }
        }
        Ok(())
    }
}

/// Whether a video at `out` can carry a sound track (an mp4, mov, mkv or webm).
pub fn carries_sound(out: &Path) -> bool {
    let ext = out.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
    matches!(ext.as_deref(), Some("mp4" | "mov" | "mkv" | "webm"))
}

/// Put the WAV file `wav` into the video at `video` as its sound track,
/// from the first frame (through ffmpeg; the pictures are copied, not
/// encoded again). The video is replaced only once ffmpeg has succeeded.
pub fn add_sound(video: &Path, wav: &Path) -> Result<()> {
    let webm = video.extension().is_some_and(|e| e.eq_ignore_ascii_case("webm"));
    // beside it, of its own kind (ffmpeg picks the container by the name)
    let ext = video.extension().map(|e| e.to_string_lossy().into_owned()).unwrap_or_default();
    let stem = video.file_stem().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let tmp = video.with_file_name(format!(".{stem}.sound.{ext}"));
    let out = Command::new("ffmpeg")
        .args(["-loglevel", "error", "-y", "-i"])
        .arg(video)
        .arg("-i")
        .arg(wav)
        .args(["-map", "0:v:0", "-map", "1:a:0", "-c:v", "copy"])
        .args(if webm { ["-c:a", "libopus", "-b:a", "160k"] } else { ["-c:a", "aac", "-b:a", "192k"] })
        .arg(&tmp)
        .output()
        .context("cannot start ffmpeg to add the sound")?;
    if !out.status.success() {
        let _ = std::fs::remove_file(&tmp);
        bail!(
            "ffmpeg could not add {} to {} ({}): {}; the video and the WAV file are both kept as they were",
            wav.display(),
            video.display(),
            out.status,
            String::from_utf8_lossy(&out.stderr).trim()
        );
    }
    std::fs::rename(&tmp, video).with_context(|| format!("cannot replace {}", video.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A frame of another size is refused, not written as garbled raw video.
    #[test]
    fn every_frame_has_the_videos_size() {
        let dir = std::env::temp_dir().join(format!("phyxel-video-size-{}/", std::process::id()));
        let mut v = VideoSink::open(&dir, [32, 16], 30.0).unwrap();
        v.push(0, image::RgbaImage::new(32, 16), 30.0).unwrap();
        let e = v.push(1, image::RgbaImage::new(16, 8), 30.0).unwrap_err().to_string();
        assert!(e.contains("16×8") && e.contains("32×16"), "{e}");
        v.finish().unwrap();
        assert!(dir.join("frame_00000.png").exists() && !dir.join("frame_00001.png").exists());
        let _ = std::fs::remove_dir_all(&dir);
    }
}
