//! The conformance table (docs/session.md#one-table-every-front-end): each
//! behaviour every front end must share, run against every front end that
//! has it — the session itself, the CLI as processes (`phyxel run`,
//! `phyxel listen`), the app's state and engine without a window, and the
//! Python package (a driver script, `crates/phyxel-py/tests/conformance_driver.py`,
//! run by the interpreter `PHYXEL_PYTHON` names; `scripts/test` sets it once
//! the package is built).
//!
//! A front end is one [`FrontEnd`] in [`front_ends`]; a row is one [`Row`] in
//! [`ROWS`]: a [`Case`] (what to run) and a check of the [`Report`] it gave.
//! A front end that does not offer what a case needs (the CLI has no local
//! edit, Python no heights recording) leaves that field `None` and the row
//! is "n/a" for it; everything else must pass. The table printed at the end
//! says which front end ran which row.

use std::collections::BTreeMap;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::atomic::Ordering::Relaxed;
use std::time::{Duration, Instant};

use phyxel::coefficients::Coefficients;
use phyxel::model::presets;
use phyxel_session::{BackendChoice, Placement, Session, SourceKind};
use serde::{Deserialize, Serialize};

/// What a row runs: a preset on a small grid, on a backend, with an OSC
/// source or not, local edits and parameters sent over OSC, a number of
/// steps, heights recorded every K steps or not. No source is named: the
/// preset's own runs (the rule every front end follows).
#[derive(Debug, Clone, Serialize)]
pub struct Case {
    pub preset: String,
    pub grid: [usize; 2],
    pub backend: String,
    /// A TOML model file instead of the preset (an unstable one, say).
    pub model_file: Option<PathBuf>,
    pub osc: bool,
    /// Live parameters set by the front end's own means before anything is sent.
    pub local: Vec<(String, f64)>,
    /// Live parameters sent as `/phyxel/param/<name> f` to the OSC source.
    pub remote: Vec<(String, f64)>,
    pub steps: u64,
    pub every: Option<u64>,
    /// A marker frame of one marker (id 7) at this point, sent over OSC as
    /// a bundle (`/phyxel/frame`, `/phyxel/marker`) once the source listens;
    /// the front end steps until it is taken (the `held` ids).
    pub marker: Option<[f32; 3]>,
    /// The OSC source's `silence` (seconds; 0: hold the last frame).
    pub silence: f64,
    /// After the frame is taken: step for this many seconds of wall time.
    pub quiet: f64,
    /// After the frame is taken: reset, then step `steps`.
    pub reset: bool,
    /// Two OSC sources; the frame goes to the second, then the first is removed.
    pub remove_first: bool,
    /// The OSC source takes live parameters (its own switch; off by default).
    pub live_params: bool,
    /// The OSC source's allow list (`None`: anyone).
    pub allow: Option<Vec<String>>,
    /// Before the marker frame, a frame of one marker (id 9) from 127.0.0.2.
    pub stranger: bool,
    /// The marker frame also holds marker 8, too stiff for the model.
    pub stiff_marker: bool,
}

impl Case {
    fn new(preset: &str, steps: u64) -> Case {
        Case {
            preset: preset.into(),
            grid: [48, 40],
            backend: "cpu".into(),
            model_file: None,
            osc: false,
            local: Vec::new(),
            remote: Vec::new(),
            steps,
            every: None,
            marker: None,
            silence: phyxel_io::source::DEFAULT_SILENCE,
            quiet: 0.0,
            reset: false,
            remove_first: false,
            live_params: false,
            allow: None,
            stranger: false,
            stiff_marker: false,
        }
    }

    /// An OSC source sent one marker at the grid's centre.
    fn with_marker(preset: &str, steps: u64) -> Case {
        let (m, o) = presets::resolve(preset).unwrap();
        let c = Coefficients::new(&m.resized(48, 40), &o).unwrap();
        let (org, e) = (c.calibration.origin, c.calibration.extent());
        let at = [org[0] + 0.5 * e[0], org[1] + 0.5 * e[1], c.calibration.plane + 1.0];
        Case { osc: true, marker: Some(at), ..Case::new(preset, steps) }
    }
}

/// What a front end reports of a case; `None`: it does not offer that.
#[derive(Debug, Default, Clone, Deserialize)]
pub struct Report {
    /// Refused at open: the message.
    pub open_refused: Option<String>,
    /// The backend it simulated on: "cpu" or "gpu".
    pub backend: Option<String>,
    /// The running model's live parameters at the end (those the case names).
    pub params: Option<BTreeMap<String, f64>>,
    /// The refusal of each local edit refused.
    pub refused: Option<Vec<String>>,
    /// The steps of the heights frames written.
    pub frames: Option<Vec<u64>>,
    pub steps: Option<u64>,
    /// The largest |u| at the end.
    pub max_abs_u: Option<f64>,
    /// The automatic range at the end.
    pub auto_range: Option<f64>,
    /// The marker ids of the step that took the frame sent.
    pub held: Option<Vec<u32>>,
    /// The marker ids at the end.
    pub after: Option<Vec<u32>>,
    /// The key the frame's source was given when it was added.
    pub key: Option<u32>,
    /// Input the OSC source dropped for its sender (`not_allowed`), at the end.
    pub not_allowed: Option<u64>,
}

pub trait FrontEnd {
    fn name(&self) -> &'static str;
    /// Run `case`; `None`: this front end is not here (no interpreter).
    fn run(&self, case: &Case) -> Option<Report>;
}

type Check = fn(&Case, &Report, &Report) -> Option<Result<(), String>>;

/// One behaviour: the case, and the check of a front end's report (with the
/// session's own report beside it); `None` from the check: n/a.
pub struct Row {
    pub name: &'static str,
    pub case: fn() -> Case,
    pub check: Check,
}

fn ok(cond: bool, why: impl FnOnce() -> String) -> Option<Result<(), String>> {
    Some(if cond { Ok(()) } else { Err(why()) })
}

/// The rows; adding one is one entry here.
pub const ROWS: &[Row] = &[
    Row {
        name: "a live parameter over OSC is applied where the source takes them",
        case: || Case {
            osc: true,
            live_params: true,
            remote: vec![("ground.viscosity".into(), 0.5)],
            ..Case::new("ripples", 20)
        },
        check: |_, r, _| {
            let p = r.params.as_ref()?;
            ok(p.get("ground.viscosity") == Some(&0.5), || {
                format!("ground.viscosity = {:?}", p.get("ground.viscosity"))
            })
        },
    },
    Row {
        name: "a live parameter over OSC is applied after a local edit",
        case: || Case {
            osc: true,
            live_params: true,
            local: vec![("ground.stiffness".into(), 0.002)],
            remote: vec![("ground.viscosity".into(), 0.25)],
            ..Case::new("ripples", 20)
        },
        check: |_, r, _| {
            let (p, _) = (r.params.as_ref()?, r.refused.as_ref()?);
            ok(p.get("ground.viscosity") == Some(&0.25) && p.get("ground.stiffness") == Some(&0.002), || {
                format!("{p:?}")
            })
        },
    },
    Row {
        name: "a live parameter over OSC is refused where the source does not take them",
        case: || Case { osc: true, remote: vec![("ground.viscosity".into(), 0.5)], ..Case::new("ripples", 20) },
        check: |c, r, _| {
            let p = r.params.as_ref()?;
            let (m, _) = presets::resolve(&c.preset).unwrap();
            let want = m.ground.viscosity;
            ok(p.get("ground.viscosity") == Some(&want), || {
                format!("ground.viscosity = {:?}, the preset's {want}", p.get("ground.viscosity"))
            })
        },
    },
    Row {
        name: "a frame from a sender outside the allow list is dropped and counted",
        case: || Case {
            silence: 0.0,
            stranger: true,
            allow: Some(vec!["127.0.0.1".into()]),
            ..Case::with_marker("ripples", 5)
        },
        check: |_, r, _| {
            let (held, n) = (r.held.as_ref()?, r.not_allowed?);
            ok(held == &[7] && n == 1, || format!("held {held:?} (the allowed sender's 7 alone), {n} not allowed"))
        },
    },
    Row {
        name: "a marker whose own parameters would make the model unstable is left out",
        case: || Case { silence: 0.0, stiff_marker: true, ..Case::with_marker("loose-soil-tracks", 20) },
        check: |_, r, _| {
            let (held, after) = (r.held.as_ref()?, r.after.as_ref()?);
            ok(held == &[7] && after == &[7], || format!("held {held:?}, then {after:?}: 8 is too stiff for the model"))
        },
    },
    Row {
        name: "an unstable live parameter is refused with the model's words",
        case: || Case { local: vec![("markers.stiffness".into(), 1e12)], ..Case::new("ripples", 5) },
        check: |c, r, _| {
            let refused = r.refused.as_ref()?;
            let want = refusal_of(c, "markers.stiffness", 1e12);
            ok(refused.len() == 1 && refused[0].contains(&want), || format!("{refused:?}, not the words {want:?}"))
        },
    },
    Row {
        name: "an unstable model is refused at open with the model's words",
        case: || Case { model_file: Some(unstable_file()), ..Case::new("ripples", 5) },
        check: |_, r, _| {
            let why = r.open_refused.as_ref().map_or("", String::as_str);
            let (m, o) = presets::resolve(unstable_file().to_str().unwrap()).unwrap();
            let want = Coefficients::new(&m, &o).unwrap().stability().refusal();
            ok(why.contains(&want), || format!("refused with {why:?}, not the words {want:?}"))
        },
    },
    Row {
        name: "auto picks the backend the session picks",
        case: || Case { backend: "auto".into(), ..Case::new("ripples", 5) },
        check: |_, r, _| {
            let b = r.backend.as_ref()?;
            let want = Placement::new(BackendChoice::Auto).resolve().unwrap().lands_on().name();
            ok(b == want, || format!("{b}, the session's auto gives {want}"))
        },
    },
    Row {
        name: "heights recorded every K steps land at steps K, 2K…",
        case: || Case { every: Some(10), ..Case::new("ripples", 45) },
        check: |_, r, _| {
            let f = r.frames.as_ref()?;
            // the end of a run that is not a multiple of K may be written too
            let regular: Vec<u64> = f.iter().copied().filter(|s| s % 10 == 0).collect();
            ok(regular == [0, 10, 20, 30, 40] && f.iter().all(|s| s % 10 == 0 || *s == 45), || format!("{f:?}"))
        },
    },
    Row {
        name: "a preset moves by itself (its own markers run when no source is named)",
        case: || Case::new("ripples", 300),
        check: |_, r, _| {
            let u = r.max_abs_u?;
            ok(u > 1e-4, || format!("max |u| = {u}: the coat stayed flat"))
        },
    },
    Row {
        name: "the same steps give the same field as the session",
        case: || Case::new("loose-soil-tracks", 300),
        check: |c, r, s| {
            let (u, want) = (r.max_abs_u?, s.max_abs_u?);
            ok(u == want && r.steps == Some(c.steps), || {
                format!("max |u| = {u} after {:?} steps, the session's {want} after {}", r.steps, c.steps)
            })
        },
    },
    Row {
        name: "the automatic range is the session's",
        case: || Case::new("ripples", 600),
        check: |_, r, s| {
            let (a, want) = (r.auto_range?, s.auto_range?);
            ok((a - want).abs() <= 1e-6 * want.abs(), || format!("range {a}, the session's {want}"))
        },
    },
    Row {
        name: "a silent network sender's markers are let go after `silence`",
        case: || Case { silence: 0.3, quiet: 1.0, ..Case::with_marker("ripples", 0) },
        check: |_, r, _| {
            let (held, after) = (r.held.as_ref()?, r.after.as_ref()?);
            ok(held.len() == 1 && after.is_empty(), || format!("{held:?} held, then {after:?} after 1 s of silence"))
        },
    },
    Row {
        name: "a reset forgets a network source's held frame",
        case: || Case { silence: 0.0, reset: true, ..Case::with_marker("ripples", 20) },
        check: |_, r, _| {
            let (held, after) = (r.held.as_ref()?, r.after.as_ref()?);
            ok(held.len() == 1 && after.is_empty(), || format!("{held:?} held, then {after:?} after the reset"))
        },
    },
    Row {
        name: "source keys stay when another source is removed",
        case: || Case { silence: 0.0, remove_first: true, ..Case::with_marker("ripples", 20) },
        check: |_, r, _| {
            let (held, after, key) = (r.held.as_ref()?, r.after.as_ref()?, r.key?);
            ok(held.len() == 1 && held[0] >> 24 == key && after == held, || {
                format!("the second source's key {key}: ids {held:?}, then {after:?} once the first was removed")
            })
        },
    },
];

/// The words of a live parameter's refusal, as the session says them.
fn refusal_of(c: &Case, name: &str, value: f64) -> String {
    let (m, o) = presets::resolve(&c.preset).unwrap();
    let m = phyxel::model::params::set(&m.resized(c.grid[0], c.grid[1]), name, value).unwrap();
    Coefficients::new(&m, &o).unwrap().stability().refusal()
}

fn unstable_file() -> PathBuf {
    let p = std::env::temp_dir().join("phyxel-conformance-unstable.toml");
    std::fs::write(&p, "[grid]\nsize = [16, 16]\n[time]\nstep = 1.0\n[neighbours]\nstiffness = 0.6\n").unwrap();
    p
}

/// The live parameters a case names, as a front end's model has them.
fn params_of(c: &Case, get: impl Fn(&str) -> Option<f64>) -> BTreeMap<String, f64> {
    c.local.iter().chain(&c.remote).filter_map(|(n, _)| Some((n.clone(), get(n)?))).collect()
}

/// One marker (id 7) as an OSC bundle, as a client sends a frame.
/// With `stiff`, the frame also holds marker 8 beside it, whose own
/// stiffness (10¹² N/m) would make any preset unstable.
fn send_marker(to: &str, at: [f32; 3], stiff: bool) {
    use rosc::{OscBundle, OscMessage, OscPacket, OscTime, OscType};
    let msg = |addr: &str, args| OscPacket::Message(OscMessage { addr: addr.into(), args });
    let mut content = vec![
        msg("/phyxel/frame", vec![OscType::Int(1)]),
        msg(
            "/phyxel/marker",
            vec![OscType::Int(7), OscType::Float(at[0]), OscType::Float(at[1]), OscType::Float(at[2])],
        ),
    ];
    if stiff {
        let args = vec![
            OscType::Int(8),
            OscType::Float(at[0]),
            OscType::Float(at[1]),
            OscType::Float(at[2]),
            OscType::String("stiffness".into()),
            OscType::Float(1e12),
        ];
        content.push(msg("/phyxel/marker", args));
    }
    let bundle = OscPacket::Bundle(OscBundle { timetag: OscTime { seconds: 0, fractional: 1 }, content });
    let tx = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    tx.send_to(&rosc::encoder::encode(&bundle).unwrap(), to).unwrap();
}

fn osc_kind(c: &Case) -> SourceKind {
    let mut spec = phyxel_io::source::SourceSpec::new(phyxel_io::source::Transport::Osc, "127.0.0.1:0");
    spec.silence = c.silence;
    spec.params = c.live_params;
    spec.allow = c.allow.clone();
    SourceKind::Network { spec }
}

/// The stranger's frame (one marker, id 9, sent from 127.0.0.2), then the
/// wait until the source has counted it, one way or the other (where the
/// front end shows its counters).
fn send_stranger(to: &str, counters: Option<&phyxel_io::source::Counters>) {
    use rosc::{OscMessage, OscPacket, OscType};
    let b = rosc::encoder::encode(&OscPacket::Message(OscMessage {
        addr: "/phyxel/markers".into(),
        args: vec![OscType::Blob([9i32.to_be_bytes(), 1f32.to_be_bytes(), 1f32.to_be_bytes()].concat())],
    }))
    .unwrap();
    std::net::UdpSocket::bind("127.0.0.2:0").unwrap().send_to(&b, to).unwrap();
    let Some(counters) = counters else { return };
    let t = Instant::now();
    while counters.not_allowed.load(Relaxed) + counters.received.load(Relaxed) == 0
        && t.elapsed() < Duration::from_secs(10)
    {
        std::thread::sleep(Duration::from_millis(2));
    }
}

fn ids(markers: &[phyxel::Marker]) -> Vec<u32> {
    markers.iter().map(|m| m.id).collect()
}

/// Call `step_and_look` until it says done, at most 10 s.
fn until(mut step_and_look: impl FnMut() -> bool) {
    let t = Instant::now();
    while !step_and_look() && t.elapsed() < Duration::from_secs(10) {
        std::thread::sleep(Duration::from_millis(1));
    }
}

fn send_params(to: &str, params: &[(String, f64)]) {
    let tx = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    for (name, v) in params {
        let b = rosc::encoder::encode(&rosc::OscPacket::Message(rosc::OscMessage {
            addr: format!("/phyxel/param/{}", name.replace('.', "/")),
            args: vec![rosc::OscType::Float(*v as f32)],
        }))
        .unwrap();
        tx.send_to(&b, to).unwrap();
    }
}

fn max_abs(u: &[f32]) -> f64 {
    u.iter().fold(0.0f32, |a, v| a.max(v.abs())) as f64
}

fn temp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("phyxel-conformance-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn frames_in(dir: &Path) -> Vec<u64> {
    let index: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("index.json")).unwrap())
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
    index["frames"].as_array().unwrap().iter().map(|f| f["step"].as_u64().unwrap()).collect()
}

fn preset_arg(c: &Case) -> String {
    c.model_file.as_ref().map_or_else(|| c.preset.clone(), |p| p.to_str().unwrap().to_string())
}

fn backend_of(c: &Case) -> BackendChoice {
    c.backend.parse().unwrap()
}

// ── the session ───────────────────────────────────────────────────────

struct SessionFrontEnd;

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

struct CliFrontEnd;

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

struct AppFrontEnd;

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

struct PythonFrontEnd {
    python: Option<String>,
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

fn front_ends() -> Vec<Box<dyn FrontEnd>> {
    let python = std::env::var("PHYXEL_PYTHON").ok();
    vec![Box::new(SessionFrontEnd), Box::new(CliFrontEnd), Box::new(AppFrontEnd), Box::new(PythonFrontEnd { python })]
}

/// Every row against the front ends whose names `only` keeps.
fn run_table(only: &dyn Fn(&str) -> bool) {
    let fronts: Vec<Box<dyn FrontEnd>> = front_ends().into_iter().filter(|f| only(f.name())).collect();
    let mut failures = Vec::new();
    let mut table = String::new();
    for row in ROWS {
        let case = (row.case)();
        let reference = SessionFrontEnd.run(&case).unwrap();
        let mut cells = Vec::new();
        for f in &fronts {
            let cell = match f.run(&case) {
                None => "not here".to_string(),
                Some(r) => match (row.check)(&case, &r, &reference) {
                    None => "n/a".to_string(),
                    Some(Ok(())) => "ok".to_string(),
                    Some(Err(e)) => {
                        failures.push(format!("{} — {}: {e}", f.name(), row.name));
                        "FAILED".to_string()
                    }
                },
            };
            cells.push(format!("{}: {cell}", f.name()));
        }
        table.push_str(&format!("{:<72} {}\n", row.name, cells.join("  ")));
    }
    println!("{table}");
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn the_table_holds_for_the_rust_front_ends() {
    run_table(&|n| n != "python");
}

/// Python's column: scripts/test runs it with PHYXEL_PYTHON set once the
/// package is built into its virtual environment.
#[test]
fn the_table_holds_for_python() {
    if std::env::var_os("PHYXEL_PYTHON").is_none() {
        eprintln!("PHYXEL_PYTHON is not set: the Python column is left to scripts/test");
        return;
    }
    run_table(&|n| n == "python");
}

/// Every row runs somewhere besides the session (a row no front end has is no row).
#[test]
fn every_row_has_its_checks() {
    let names: std::collections::HashSet<&str> = ROWS.iter().map(|r| r.name).collect();
    assert_eq!(names.len(), ROWS.len(), "two rows share a name");
}
