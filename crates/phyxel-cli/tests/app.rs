//! The interactive app as a user starts it: in a real window under Xvfb on
//! Mesa's software Vulkan, each mode opened on a fixed scene (a fixed number
//! of steps, then paused) and its screenshot compared with a golden image
//! within a tolerance, as wgpu's examples test themselves. Without a
//! display the app says so; `phyxel` with no arguments falls back to the
//! headless run. `PHYXEL_UPDATE_GOLDEN=1` rewrites the references.
//!
//! The tests start their own Xvfb when `DISPLAY` is not set; where there is
//! no Xvfb they are skipped with a notice, or fail under `PHYXEL_REQUIRE_GPU=1`
//! (as `.ci/run` sets).

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("phyxel-app-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// An X display for the test: the one in `DISPLAY`, or an Xvfb of our own.
struct Display {
    name: String,
    xvfb: Option<Child>,
}

impl Drop for Display {
    fn drop(&mut self) {
        if let Some(x) = &mut self.xvfb {
            let _ = x.kill();
            let _ = x.wait();
        }
    }
}

fn display(test: &str) -> Option<Display> {
    if let Ok(d) = std::env::var("DISPLAY") {
        if !d.is_empty() {
            return Some(Display { name: d, xvfb: None });
        }
    }
    // Xvfb picks a free display itself and writes its number on stdout
    // (-displayfd): two tests choosing numbers by hand could pick the same
    // one at once, share one server, and the first to end killed it under
    // the other's window (winit's X connection lost, a panic)
    let started = Command::new("Xvfb")
        .args(["-displayfd", "1", "-screen", "0", "1920x1200x24", "-nolisten", "tcp"])
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn();
    let mut child = match started {
        Ok(c) => c,
        Err(e) => {
            if std::env::var("PHYXEL_REQUIRE_GPU").is_ok_and(|v| v == "1") {
                panic!("PHYXEL_REQUIRE_GPU=1 but Xvfb cannot start: {e} (apt-get install xvfb)");
            }
            eprintln!("NOTICE: app screenshot tests skipped: no DISPLAY and no Xvfb ({e}, for {test})");
            return None;
        }
    };
    let mut line = String::new();
    let out = child.stdout.take().expect("Xvfb's stdout");
    std::io::BufRead::read_line(&mut std::io::BufReader::new(out), &mut line).expect("Xvfb's display number");
    let n: u32 = line.trim().parse().unwrap_or_else(|_| panic!("Xvfb said `{line}`, not its display number"));
    let sock = PathBuf::from(format!("/tmp/.X11-unix/X{n}"));
    let t = Instant::now();
    while !sock.exists() && t.elapsed() < Duration::from_secs(10) {
        std::thread::sleep(Duration::from_millis(50));
    }
    Some(Display { name: format!(":{n}"), xvfb: Some(child) })
}

/// Run `phyxel app ARGS --screenshot FILE` on the display, in a window of
/// 1100×680; the picture.
fn screenshot(d: &Display, dir: &Path, args: &[&str]) -> image::RgbaImage {
    screenshot_at(d, dir, args, "1100x680")
}

/// The same in a window of `size` points.
fn screenshot_at(d: &Display, dir: &Path, args: &[&str], size: &str) -> image::RgbaImage {
    let shot = dir.join("shot.png");
    let xdg = dir.join("xdg");
    std::fs::create_dir_all(&xdg).unwrap();
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&xdg, std::fs::Permissions::from_mode(0o700)).unwrap();
    }
    let mut child = Command::new(env!("CARGO_BIN_EXE_phyxel"))
        .arg("app")
        .args(args)
        .args(["--backend", "cpu", "--size", size, "--after", "5", "--screenshot"])
        .arg(&shot)
        .env("DISPLAY", &d.name)
        .env_remove("WAYLAND_DISPLAY")
        .env("XDG_RUNTIME_DIR", &xdg)
        .current_dir(dir)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start phyxel app");
    let t = Instant::now();
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            let out = child.wait_with_output().unwrap();
            assert!(
                status.success() && shot.exists(),
                "phyxel app {args:?} failed ({status}): {}{}",
                String::from_utf8_lossy(&out.stdout),
                String::from_utf8_lossy(&out.stderr)
            );
            break;
        }
        if t.elapsed() > Duration::from_secs(240) {
            let _ = child.kill();
            panic!("phyxel app {args:?} did not write its screenshot within 240 s");
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    image::open(&shot).unwrap().to_rgba8()
}

/// Within a window's tolerance ([`phyxel_gpu::golden::Tolerance::WINDOW`]).
fn check(name: &str, img: &image::RgbaImage) {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/golden").join(format!("{name}.png"));
    if let Err(e) = phyxel_gpu::golden::check(&path, img, phyxel_gpu::golden::Tolerance::WINDOW) {
        panic!("{e}");
    }
}

#[test]
fn simulation_mode_on_the_lake_matches_its_reference() {
    let Some(d) = display("sim") else { return };
    let dir = tmp("sim");
    let img = screenshot(&d, &dir, &["--preset", "lake-boats", "--steps", "1500"]);
    check("app-simulation", &img);
}

#[test]
fn calibration_mode_on_the_smoke_matches_its_reference() {
    let Some(d) = display("calib") else { return };
    let dir = tmp("calib");
    let img = screenshot(&d, &dir, &["--preset", "smoke-coating", "--calibration", "--steps", "2000"]);
    check("app-calibration", &img);
}

/// The layouts a laptop and a desktop give: at 1000×700 the right panel
/// starts folded and the grid is fitted whole (letterboxed) in the view,
/// with the colour bar and the hint to engrave; at 1920×1080 both panels
/// are open and the view keeps its fitted grid.
#[test]
fn at_1000x700_and_1920x1080_the_grid_fits_the_view_whole() {
    for (size, name) in [("1000x700", "app-1000x700"), ("1920x1080", "app-1920x1080")] {
        // a display each: a second window on the display the first just left
        // met a winit race there (BadWindow in XGetGeometry)
        let Some(d) = display(name) else { return };
        let dir = tmp(name);
        let img = screenshot_at(&d, &dir, &["--preset", "ripples", "--steps", "600"], size);
        let (w, h) = size.split_once('x').map(|(w, h)| (w.parse::<u32>().unwrap(), h.parse::<u32>().unwrap())).unwrap();
        assert_eq!((img.width(), img.height()), (w, h), "the window has the size asked");
        check(name, &img);
    }
}

#[test]
fn without_a_display_the_app_says_so_and_the_default_runs_headless() {
    let dir = tmp("headless");
    let headless = |args: &[&str]| {
        Command::new(env!("CARGO_BIN_EXE_phyxel"))
            .args(args)
            .env_remove("DISPLAY")
            .env_remove("WAYLAND_DISPLAY")
            .current_dir(&dir)
            .output()
            .unwrap()
    };
    // a screenshot needs the window: one line says so
    let o = headless(&["app", "--screenshot", "a.png"]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("no display") && err.lines().count() == 1, "{err}");
    // `phyxel app` falls back to its preset headless, as the README says;
    // `phyxel` alone (`cargo run --release`) to the headless default
    for (args, gif) in [(&["app", "--preset", "pinscreen", "--steps", "200"][..], "pinscreen"), (&[][..], "ripples")] {
        let o = headless(args);
        let out = String::from_utf8_lossy(&o.stdout);
        assert!(o.status.success(), "{out}{}", String::from_utf8_lossy(&o.stderr));
        assert!(out.lines().next().unwrap().contains("no display"), "{out}");
        assert!(dir.join(format!("out/{gif}/animation.gif")).exists(), "{out}");
    }
}
