//! The front ends the conformance table runs against: the session, the
//! CLI as processes, the app without a window, and Python (see mod.rs).

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Command, Stdio};
use std::sync::atomic::Ordering::Relaxed;
use std::time::{Duration, Instant};

use phyxel::model::presets;
use phyxel_session::{Placement, Session, SourceKind};

use super::table::*;

// ── the session ───────────────────────────────────────────────────────

pub(super) struct SessionFrontEnd;

impl FrontEnd for SessionFrontEnd {
    fn name(&self) -> &'static str {
        "session"
    }

    fn run(&self, c: &Case) -> Option<Report> {
        let grid = c.model_file.is_none().then_some(c.grid);
        let mut s = match Session::open(&preset_arg(c), grid, false, Placement::new(backend_of(c))) {
            Ok(s) => s,
            Err(e) => return Some(Report { open_refused: Some(format!("{e:#}")), ..Report::default() }),
        };
        // the sources first (the preset's own unless the case names OSC
        // ones), so that a local edit comes after they were opened
        let named = if c.osc { vec![osc_kind(c); 1 + c.remove_first as usize] } else { Vec::new() };
        let handles: Vec<_> = SourceKind::at_start(s.model(), named).iter().map(|k| s.add_source(k).unwrap()).collect();
        let mut refused = Vec::new();
        for (n, v) in &c.local {
            if let Err(e) = s.set_param(n, *v) {
                refused.push(format!("{e:#}"));
            }
        }
        let (mut held, mut after, mut key, mut not_allowed) = (None, None, None, None);
        if c.osc {
            let h = handles.last().unwrap();
            send_params(h.local.as_deref().unwrap(), &c.remote);
            let counters = h.counters.clone().unwrap();
            let t = Instant::now();
            while counters.params_applied.load(Relaxed) + counters.params_refused.load(Relaxed) < c.remote.len() as u64
                && t.elapsed() < Duration::from_secs(10)
            {
                std::thread::sleep(Duration::from_millis(2));
            }
            if c.stranger {
                send_stranger(h.local.as_deref().unwrap(), Some(&counters));
            }
            not_allowed = Some(counters.clone());
            if let Some(at) = c.marker {
                send_marker(h.local.as_deref().unwrap(), at, c.stiff_marker);
                until(|| {
                    s.step(1).unwrap();
                    !s.markers().is_empty()
                });
                held = Some(ids(s.markers()));
                key = Some(h.key);
                if c.quiet > 0.0 {
                    let t = Instant::now();
                    while t.elapsed().as_secs_f64() < c.quiet {
                        s.step(1).unwrap();
                        std::thread::sleep(Duration::from_millis(1));
                    }
                }
                if c.reset {
                    s.reset();
                }
                if c.remove_first {
                    assert!(s.remove_source(handles[0].key));
                }
            }
        }
        let dir = temp("session");
        if let Some(k) = c.every {
            let r = s.open_heights_recording(&dir, phyxel::output::FrameFormat::Npy, k).unwrap();
            s.record_heights(Some(r)).unwrap();
        }
        s.step(c.steps).unwrap();
        if c.marker.is_some() {
            after = Some(ids(s.markers()));
        }
        let frames = c.every.map(|_| {
            if s.steps_done() % c.every.unwrap() != 0 {
                s.write_frame_now().unwrap();
            }
            s.finish_recording().unwrap();
            frames_in(&dir)
        });
        let mut u = Vec::new();
        s.deformation(&mut u);
        Some(Report {
            open_refused: None,
            backend: Some(if s.simulation().is_gpu() { "gpu" } else { "cpu" }.into()),
            params: Some(params_of(c, |n| s.param(n))),
            refused: Some(refused),
            frames,
            steps: Some(s.steps_done()),
            max_abs_u: Some(max_abs(&u)),
            auto_range: s.auto_range().range().map(f64::from),
            held,
            after,
            key,
            not_allowed: not_allowed.map(|c: std::sync::Arc<phyxel_io::source::Counters>| c.not_allowed.load(Relaxed)),
        })
    }
}

// ── the CLI, as processes ─────────────────────────────────────────────

pub(super) struct CliFrontEnd;

impl CliFrontEnd {
    fn phyxel() -> Command {
        Command::new(env!("CARGO_BIN_EXE_phyxel"))
    }

    /// `phyxel listen` with an OSC source: the parameters sent once it says where it listens.
    fn listen(c: &Case) -> Report {
        let stats = temp("cli-listen").with_extension("json");
        let used = temp("cli-listen").with_extension("csv");
        let grid = format!("{}x{}", c.grid[0], c.grid[1]);
        let mut child = Self::phyxel()
            .args(["listen", "--osc", "127.0.0.1:0", "--preset", &c.preset, "--grid", &grid, "--seconds", "3"])
            .args(["--fast", "--backend", &c.backend, "--stats-json", stats.to_str().unwrap()])
            .args(["--silence", &c.silence.to_string(), "--used-markers", used.to_str().unwrap()])
            .args(c.live_params.then_some("--live-params"))
            .args(c.allow.iter().flat_map(|a| ["--allow".to_string(), a.join(",")]))
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let out = child.stdout.take().unwrap();
        let mut sent = false;
        let mut log = String::new();
        for line in BufReader::new(out).lines() {
            let line = line.unwrap();
            if let (false, Some(addr)) = (sent, line.strip_prefix("listening: ").and_then(|l| l.rsplit(" on ").next()))
            {
                send_params(addr, &c.remote);
                if c.stranger {
                    send_stranger(addr, None);
                    std::thread::sleep(Duration::from_millis(200));
                }
                if let Some(at) = c.marker {
                    send_marker(addr, at, c.stiff_marker);
                }
                sent = true;
            }
            log.push_str(&line);
            log.push('\n');
        }
        let status = child.wait().unwrap();
        assert!(status.success() && sent, "phyxel listen: {log}");
        let j: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&stats).unwrap()).unwrap();
        let params = params_of(c, |n| j["parameters"][n].as_f64());
        // the marker sets the run took, in order: the first with markers, and the last
        let sets = marker_sets(&std::fs::read_to_string(&used).unwrap());
        let marked = c.marker.is_some();
        Report {
            backend: j["backend"].as_str().map(|b| b.split(' ').next().unwrap().to_string()),
            params: Some(params),
            steps: j["steps"].as_u64(),
            held: marked.then(|| sets.iter().find(|s| !s.is_empty()).cloned().unwrap_or_default()),
            after: marked.then(|| sets.last().cloned().unwrap_or_default()),
            not_allowed: j["sources"][0]["not_allowed"].as_u64(),
            ..Report::default()
        }
    }

    /// `phyxel run`, frames as .npy: the last one's largest |u|.
    fn run(c: &Case) -> Report {
        let dir = temp("cli-run");
        let grid = format!("{}x{}", c.grid[0], c.grid[1]);
        let every = c.every.unwrap_or(c.steps).to_string();
        let mut cmd = Self::phyxel();
        cmd.args(["run", "--preset", &preset_arg(c), "--steps", &c.steps.to_string(), "--every", &every]);
        if c.model_file.is_none() {
            cmd.args(["--grid", &grid]);
        }
        let o =
            cmd.args(["--format", "npy", "--backend", &c.backend, "--out", dir.to_str().unwrap()]).output().unwrap();
        let (stdout, stderr) = (String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
        if !o.status.success() {
            return Report { open_refused: Some(stderr.into_owned()), ..Report::default() };
        }
        // "phyxel: ripples (48×40 phyxels, 45 steps, cpu (avx2, 2 threads)), frames …"
        let backend = stdout.lines().find(|l| l.starts_with("phyxel: ")).and_then(|l| {
            let after = l.split(" steps, ").nth(1)?;
            Some(after.split(|ch: char| !ch.is_alphanumeric()).next()?.to_lowercase())
        });
        let frames = frames_in(&dir);
        let index: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("index.json")).unwrap()).unwrap();
        let last = index["frames"].as_array().unwrap().last().unwrap()["file"].as_str().unwrap().to_string();
        let u = read_npy_f32(&dir.join(last));
        Report {
            backend,
            frames: c.every.map(|_| frames.clone()),
            steps: frames.last().copied(),
            max_abs_u: Some(max_abs(&u)),
            ..Report::default()
        }
    }
}

/// The marker sets of a `--used-markers` log (`t,id,…` rows, a set per t;
/// `t,,,…` an emptied set), as ids.
fn marker_sets(csv: &str) -> Vec<Vec<u32>> {
    let mut sets: Vec<(String, Vec<u32>)> = Vec::new();
    for line in csv.lines().skip(1) {
        let mut f = line.split(',');
        let (t, id) = (f.next().unwrap().to_string(), f.next().unwrap_or(""));
        if sets.last().is_none_or(|(u, _)| *u != t) {
            sets.push((t, Vec::new()));
        }
        if !id.is_empty() {
            sets.last_mut().unwrap().1.push(id.parse().unwrap());
        }
    }
    sets.into_iter().map(|(_, s)| s).collect()
}

/// A little-endian f32 .npy file's values (the header skipped).
fn read_npy_f32(p: &Path) -> Vec<f32> {
    let b = std::fs::read(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    let header = u16::from_le_bytes([b[8], b[9]]) as usize;
    b[10 + header..].chunks_exact(4).map(|c| f32::from_le_bytes(c.try_into().unwrap())).collect()
}

impl FrontEnd for CliFrontEnd {
    fn name(&self) -> &'static str {
        "cli"
    }

    fn run(&self, c: &Case) -> Option<Report> {
        if !c.local.is_empty() || c.reset || c.remove_first {
            return Some(Report::default()); // no local edit, reset or removal on a command line
        }
        Some(if c.osc { Self::listen(c) } else { Self::run(c) })
    }
}

// ── the app's state and engine, without a window ──────────────────────

pub(super) struct AppFrontEnd;

impl FrontEnd for AppFrontEnd {
    fn name(&self) -> &'static str {
        "app"
    }

    fn run(&self, c: &Case) -> Option<Report> {
        use phyxel_app::engine::{Command as Cmd, Simulator};
        use phyxel_app::state::{AppState, Edit};
        let mut state = match AppState::new(&preset_arg(c)) {
            Ok(s) => s,
            Err(e) => return Some(Report { open_refused: Some(format!("{e:#}")), ..Report::default() }),
        };
        if c.model_file.is_none() {
            let (m, o) = presets::resolve(&c.preset).unwrap();
            state.load_model(&c.preset, m.resized(c.grid[0], c.grid[1]), o).unwrap();
        }
        let placement = Placement::new(backend_of(c));
        let sim =
            Simulator::start(state.running_model(), state.source.clone(), state.coefficients().unwrap(), placement)
                .unwrap();
        sim.send(Cmd::Pause(true));
        // the sources it starts with, opened as the app opens them
        let open = |kind: &SourceKind| {
            let key = sim.opener().reserve().unwrap();
            let (src, h) = sim.opener().open(kind, key).unwrap();
            sim.send(Cmd::AddSource(src, Box::new(h.clone())));
            h
        };
        let named = if c.osc { vec![osc_kind(c); 1 + c.remove_first as usize] } else { Vec::new() };
        let handles: Vec<_> = SourceKind::at_start(&state.model, named).iter().map(open).collect();
        let mut refused = Vec::new();
        for (n, v) in &c.local {
            match state.set_param(n, *v) {
                Edit::Applied(coef) => {
                    sim.send(Cmd::Model(Box::new(state.running_model()), state.source.clone(), coef))
                }
                Edit::Unstable(why) => refused.push(why),
                Edit::Invalid(why) => refused.push(why),
            }
        }
        let wait = |ok: &dyn Fn(&phyxel_app::engine::Snapshot) -> bool| {
            let t = Instant::now();
            loop {
                if let Some(f) = sim.frame().filter(|f| ok(f)) {
                    return f;
                }
                assert!(t.elapsed() < Duration::from_secs(60), "the app's simulation did not get there");
                std::thread::sleep(Duration::from_millis(2));
            }
        };
        let (mut held, mut key, mut not_allowed) = (None, None, None);
        if c.osc {
            let h = handles.last().unwrap();
            send_params(h.local.as_deref().unwrap(), &c.remote);
            let counters = h.counters.clone().unwrap();
            let t = Instant::now();
            while counters.params_applied.load(Relaxed) + counters.params_refused.load(Relaxed) < c.remote.len() as u64
                && t.elapsed() < Duration::from_secs(10)
            {
                std::thread::sleep(Duration::from_millis(2));
            }
            if c.stranger {
                send_stranger(h.local.as_deref().unwrap(), Some(&counters));
            }
            not_allowed = Some(counters.clone());
            if let Some(at) = c.marker {
                send_marker(h.local.as_deref().unwrap(), at, c.stiff_marker);
                // step by step, as the paused app's "step" button does, until it shows
                let mut taken = Vec::new();
                until(|| {
                    let before = sim.frame().map_or(0, |f| f.steps);
                    sim.send(Cmd::Step);
                    let f = wait(&|f| f.steps > before);
                    taken = ids(&f.markers);
                    !taken.is_empty()
                });
                held = Some(taken);
                key = Some(h.key);
                if c.quiet > 0.0 {
                    sim.send(Cmd::Pause(false));
                    std::thread::sleep(Duration::from_secs_f64(c.quiet));
                    sim.send(Cmd::Pause(true));
                    // a frame published after the quiet, not one from before it
                    let before = sim.frame().map_or(0, |f| f.steps);
                    sim.send(Cmd::Step);
                    wait(&|f| f.steps > before);
                }
                if c.reset {
                    sim.send(Cmd::Reset);
                    wait(&|f| f.steps == 0);
                }
                if c.remove_first {
                    sim.send(Cmd::RemoveSource(handles[0].key));
                }
            }
        }
        let dir = temp("app");
        if let Some(k) = c.every {
            sim.send(Cmd::RecordHeights(Some((dir.clone(), phyxel::output::FrameFormat::Npy, k))));
        }
        let from = sim.frame().map_or(0, |f| f.steps);
        sim.send(Cmd::RunFor(c.steps));
        let f = wait(&|f| f.steps >= from + c.steps);
        if c.every.is_some() {
            sim.send(Cmd::RecordHeights(None));
        }
        // what the panels show: the edited model, with what the sources changed
        for (n, v) in sim.take_live_changes() {
            state.take_live(&n, v);
        }
        sim.send(Cmd::Step); // a publish after the recording stopped
        let last = wait(&|g| g.steps > f.steps);
        drop(sim);
        Some(Report {
            open_refused: None,
            backend: Some(f.backend.split(' ').next().unwrap().to_string()),
            params: Some(params_of(c, |n| phyxel::model::params::get(&state.model, n).ok())),
            refused: Some(refused),
            frames: c.every.map(|_| frames_in(&dir)),
            steps: Some(f.steps),
            max_abs_u: f.deformation.as_ref().map(|u| max_abs(u)),
            auto_range: f.auto_range.or(last.auto_range).map(f64::from),
            held,
            after: c.marker.map(|_| ids(&f.markers)),
            key,
            not_allowed: not_allowed.map(|c: std::sync::Arc<phyxel_io::source::Counters>| c.not_allowed.load(Relaxed)),
        })
    }
}

// ── Python ────────────────────────────────────────────────────────────

pub(super) struct PythonFrontEnd {
    pub(super) python: Option<String>,
}

impl FrontEnd for PythonFrontEnd {
    fn name(&self) -> &'static str {
        "python"
    }

    fn run(&self, c: &Case) -> Option<Report> {
        let python = self.python.as_ref()?;
        let driver = Path::new(env!("CARGO_MANIFEST_DIR")).join("../phyxel-py/tests/conformance_driver.py");
        let o = Command::new(python).arg(&driver).arg(serde_json::to_string(c).unwrap()).output().unwrap();
        assert!(o.status.success(), "the Python driver failed on {c:?}:\n{}", String::from_utf8_lossy(&o.stderr));
        Some(
            serde_json::from_slice(&o.stdout)
                .unwrap_or_else(|e| panic!("the Python driver's report: {e}\n{}", String::from_utf8_lossy(&o.stdout))),
        )
    }
}
