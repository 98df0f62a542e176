//! The conformance table's cases, reports and rows, and the helpers a
//! front end runs a case with (see mod.rs).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::Ordering::Relaxed;
use std::time::{Duration, Instant};

use phyxel::coefficients::Coefficients;
use phyxel::model::presets;
use phyxel_session::{BackendChoice, Placement, SourceKind};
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

pub(super) type Check = fn(&Case, &Report, &Report) -> Option<Result<(), String>>;

/// One behaviour: the case, and the check of a front end's report (with the
/// session's own report beside it); `None` from the check: n/a.
pub struct Row {
    pub name: &'static str,
    pub case: fn() -> Case,
    pub check: Check,
}

pub(super) fn ok(cond: bool, why: impl FnOnce() -> String) -> Option<Result<(), String>> {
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
pub(super) fn refusal_of(c: &Case, name: &str, value: f64) -> String {
    let (m, o) = presets::resolve(&c.preset).unwrap();
    let m = phyxel::model::params::set(&m.resized(c.grid[0], c.grid[1]), name, value).unwrap();
    Coefficients::new(&m, &o).unwrap().stability().refusal()
}

pub(super) fn unstable_file() -> PathBuf {
    let p = std::env::temp_dir().join("phyxel-conformance-unstable.toml");
    std::fs::write(&p, "[grid]\nsize = [16, 16]\n[time]\nstep = 1.0\n[neighbours]\nstiffness = 0.6\n").unwrap();
    p
}

/// The live parameters a case names, as a front end's model has them.
pub(super) fn params_of(c: &Case, get: impl Fn(&str) -> Option<f64>) -> BTreeMap<String, f64> {
    c.local.iter().chain(&c.remote).filter_map(|(n, _)| Some((n.clone(), get(n)?))).collect()
}

/// One marker (id 7) as an OSC bundle, as a client sends a frame.
/// With `stiff`, the frame also holds marker 8 beside it, whose own
/// stiffness (10¹² N/m) would make any preset unstable.
pub(super) fn send_marker(to: &str, at: [f32; 3], stiff: bool) {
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

pub(super) fn osc_kind(c: &Case) -> SourceKind {
    let mut spec = phyxel_io::source::SourceSpec::new(phyxel_io::source::Transport::Osc, "127.0.0.1:0");
    spec.silence = c.silence;
    spec.params = c.live_params;
    spec.allow = c.allow.clone();
    SourceKind::Network { spec }
}

/// The stranger's frame (one marker, id 9, sent from 127.0.0.2), then the
/// wait until the source has counted it, one way or the other (where the
/// front end shows its counters).
pub(super) fn send_stranger(to: &str, counters: Option<&phyxel_io::source::Counters>) {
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

pub(super) fn ids(markers: &[phyxel::Marker]) -> Vec<u32> {
    markers.iter().map(|m| m.id).collect()
}

/// Call `step_and_look` until it says done, at most 10 s.
pub(super) fn until(mut step_and_look: impl FnMut() -> bool) {
    let t = Instant::now();
    while !step_and_look() && t.elapsed() < Duration::from_secs(10) {
        std::thread::sleep(Duration::from_millis(1));
    }
}

pub(super) fn send_params(to: &str, params: &[(String, f64)]) {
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

pub(super) fn max_abs(u: &[f32]) -> f64 {
    u.iter().fold(0.0f32, |a, v| a.max(v.abs())) as f64
}

pub(super) fn temp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("phyxel-conformance-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

pub(super) fn frames_in(dir: &Path) -> Vec<u64> {
    let index: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("index.json")).unwrap())
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
    index["frames"].as_array().unwrap().iter().map(|f| f["step"].as_u64().unwrap()).collect()
}

pub(super) fn preset_arg(c: &Case) -> String {
    c.model_file.as_ref().map_or_else(|| c.preset.clone(), |p| p.to_str().unwrap().to_string())
}

pub(super) fn backend_of(c: &Case) -> BackendChoice {
    c.backend.parse().unwrap()
}
