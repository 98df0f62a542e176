//! The command line's sound (docs/audio.md) as a user runs it: WAV files
//! read back with `hound`, a video with its sound track read by ffprobe.

use std::path::PathBuf;
use std::process::Command;

use crate::common::{phyxel, text};

fn tmp(name: &str) -> PathBuf {
    crate::common::scratch("sound", name)
}

fn spec(path: &std::path::Path) -> (hound::WavSpec, u32) {
    let r = hound::WavReader::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    (r.spec(), r.duration())
}

#[test]
fn run_writes_the_listening_points_as_a_wav_file() {
    let d = tmp("run");
    let wav = d.join("m.wav");
    let o = phyxel(&[
        "run",
        "--preset",
        "struck-membrane",
        "--steps",
        "4800",
        "--audio",
        wav.to_str().unwrap(),
        "--audio-format",
        "24",
        "--out",
        d.join("frames").to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let (s, frames) = spec(&wav);
    assert_eq!((s.sample_rate, s.channels, s.bits_per_sample, frames), (48000, 2, 24, 4800), "{s:?}");
    // a point off the grid is refused before any step, naming it
    let o = phyxel(&["run", "--preset", "struck-membrane", "--steps", "10", "--audio", "x.wav", "--listen", "70,3"]);
    assert!(!o.status.success());
    assert!(text(&o).contains("70") && text(&o).contains("64"), "{}", text(&o));
    // a coupled preset is heard on its sounding coat: 48 samples a step of the seen one
    let wav = d.join("coupled.wav");
    let o = phyxel(&[
        "run",
        "--preset",
        "scrape-seen-and-heard",
        "--steps",
        "20",
        "--audio",
        wav.to_str().unwrap(),
        "--out",
        d.join("coupled").to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(text(&o).contains("heard on its sounding coat scraped-relief"), "{}", text(&o));
    assert_eq!(spec(&wav).1, 960);
}

#[test]
fn render_writes_the_sound_of_the_run_it_shows() {
    let d = tmp("render");
    let wav = d.join("r.wav");
    let frames = format!("{}/", d.join("frames").display());
    let o = phyxel(&[
        "render",
        "--preset",
        "struck-membrane",
        "--frames",
        "3",
        "--fps",
        "30",
        "--size",
        "64x64",
        "--audio",
        wav.to_str().unwrap(),
        "--out",
        &frames,
    ]);
    let t = text(&o);
    if !o.status.success() && t.contains("GPU adapter") {
        assert!(std::env::var("PHYXEL_REQUIRE_GPU").map_or(true, |v| v != "1"), "{t}");
        eprintln!("NOTICE: render skipped: {t}");
        return;
    }
    assert!(o.status.success(), "{t}");
    // three frames at 30 fps last 0.1 s: so does their sound
    assert_eq!(spec(&wav).1, 4800, "{t}");
    let o =
        phyxel(&["render", "--preset", "struck-membrane", "--timelapse", "3", "--audio", "x.wav", "--out", &frames]);
    assert!(text(&o).contains("time-lapse"), "{}", text(&o));
    // into a video, the sound is its track, as long as its pictures
    if Command::new("ffprobe").arg("-version").output().is_err() {
        eprintln!("NOTICE: no ffprobe: the video's sound track is not read back");
        return;
    }
    let mp4 = d.join("r.mp4");
    let o = phyxel(&[
        "render",
        "--preset",
        "struck-membrane",
        "--seconds",
        "0.5",
        "--fps",
        "20",
        "--size",
        "64x64",
        "--audio",
        wav.to_str().unwrap(),
        "--out",
        mp4.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let probe = Command::new("ffprobe")
        .args(["-v", "error", "-show_entries", "stream=codec_type,sample_rate,channels,duration", "-of", "csv=p=0"])
        .arg(&mp4)
        .output()
        .unwrap();
    let streams = String::from_utf8_lossy(&probe.stdout).to_string();
    eprintln!("{streams}");
    let audio = streams.lines().find(|l| l.starts_with("audio")).unwrap_or_else(|| panic!("no sound track: {streams}"));
    let f: Vec<&str> = audio.split(',').collect();
    assert_eq!((f[1], f[2]), ("48000", "2"), "{audio}");
    let seconds: f64 = f[3].parse().unwrap();
    assert!((seconds - 0.5).abs() < 0.03, "the sound lasts {seconds} s, the video 0.5 s");
}
