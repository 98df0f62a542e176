//! `phyxel.Simulation`'s native part: a session (phyxel-session) behind a
//! lock, its fields as NumPy arrays, long work without the GIL.

use std::sync::{Arc, Mutex, MutexGuard};

use numpy::ndarray::ArrayView2;
use numpy::{PyArray2, PyArray3, PyArrayMethods, PyReadonlyArray2};
use phyxel::markers::MarkerSource;
use phyxel::{Backend, Marker};
use phyxel_gpu::render::{Palette, Renderer};
use phyxel_io::source::{SourceSpec, Timing, Transport};
use phyxel_session::{
    BackendChoice, Look, OutputKind, OutputSpec, Placement, RenderMode, Session, Simulation, SourceKind, StepError,
};
use pyo3::prelude::*;

use crate::guarded::Guarded;
use crate::model::Model;
use crate::{anyhow_error, value_error, Diverged};

/// Markers a program sets between steps: one set held until set again, or
/// one set per step of a batch (the last held after it).
#[derive(Default)]
pub(crate) struct Given {
    /// The frames, and the source-clock step the first one is for.
    pub(crate) frames: Vec<Vec<Marker>>,
    pub(crate) first: u64,
}

#[derive(Clone)]
pub(crate) struct Held {
    pub(crate) given: Arc<Mutex<Given>>,
    pub(crate) dt: f64,
}

impl MarkerSource for Held {
    fn markers_at(&mut self, t: f64, out: &mut Vec<Marker>) {
        let g = self.given.lock().unwrap_or_else(|e| e.into_inner());
        out.clear();
        let step = (t / self.dt).round() as u64;
        let k = (step.saturating_sub(g.first) as usize).min(g.frames.len().saturating_sub(1));
        if let Some(f) = g.frames.get(k) {
            out.extend_from_slice(f);
        }
    }
}

struct Inner {
    session: Session,
    /// The markers given to `step`, and the session step their source's clock started at.
    held: Option<(Held, u64)>,
    renderer: Option<Renderer>,
}

/// One output as Python sees it: what, sent, dropped, errors, the last error, the shared file.
type OutputRow = (String, u64, u64, u64, Option<String>, Option<String>);

/// Take `n` steps as a coat and a volume both do: in chunks of about a
/// tenth of a second without the GIL ([`Guarded::in_chunks`]), then
/// `progress(done, n)` and a look at Ctrl-C between them.
pub(crate) fn in_chunks<T: Send>(
    py: Python<'_>,
    guarded: &Guarded<T>,
    n: u64,
    progress: Option<&Bound<'_, PyAny>>,
    step: impl FnMut(&mut T, u64) -> PyResult<()>,
) -> PyResult<()> {
    guarded.in_chunks(py, n, step, |done, n| {
        if let Some(p) = progress {
            p.call1((done, n))?;
        }
        Ok(())
    })
}

#[pyclass(module = "phyxel._phyxel")]
pub struct NativeSimulation {
    inner: Guarded<Inner>,
    grid: [usize; 2],
}

impl NativeSimulation {
    fn lock(&self, py: Python<'_>) -> MutexGuard<'_, Inner> {
        self.inner.lock(py)
    }

    fn field<'py>(
        slf: &Bound<'py, Self>,
        read: impl Fn(&Simulation, &mut Vec<f32>),
        view: impl Fn(&phyxel::CpuSimulation) -> &[f32],
        borrow: bool,
    ) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let py = slf.py();
        let this = slf.borrow();
        let [w, h] = this.grid;
        let g = this.lock(py);
        if let (true, Simulation::Cpu(c)) = (borrow, g.session.simulation()) {
            let data = view(c);
            let a = ArrayView2::from_shape((h, w), data).map_err(value_error)?;
            // SAFETY: the CPU state's buffers are allocated once, at the
            // simulation's grid size, and never reallocated while this object
            // lives (a grid change is refused: see `set`); the array keeps this
            // object alive as its base. Their contents change at the next step,
            // as documented: the view is read-only and valid until then.
            let arr = unsafe { PyArray2::borrow_from_array(&a, slf.clone().into_any()) };
            drop(g);
            arr.getattr("flags")?.setattr("writeable", false)?;
            return Ok(arr);
        }
        let mut v = Vec::new();
        read(g.session.simulation(), &mut v);
        drop(g);
        numpy::PyArray1::from_vec(py, v).reshape([h, w])
    }
}

/// The markers of an `(N, 3)`, `(N, 4)` or `(N, 8)` float64 array: id, x,
/// y, then z, radius, stiffness, viscosity, flattening (NaN or a missing
/// column: not given), sorted by id.
pub(crate) fn markers_of(a: &PyReadonlyArray2<'_, f64>) -> PyResult<Vec<Marker>> {
    let a = a.as_array();
    let cols = a.ncols();
    if ![3, 4, 8].contains(&cols) {
        return Err(value_error(format!("markers: expected 3, 4 or 8 columns, got {cols}")));
    }
    let given = |v: f64| (!v.is_nan()).then_some(v);
    let mut out = Vec::with_capacity(a.nrows());
    for (k, row) in a.rows().into_iter().enumerate() {
        let mut r = [f64::NAN; 8];
        for (c, v) in row.iter().enumerate() {
            r[c] = *v;
        }
        let id = r[0];
        if !(id.is_finite() && id >= 0.0 && id.fract() == 0.0 && id < (1u64 << 24) as f64) {
            return Err(value_error(format!(
                "markers[{k}]: the id must be a whole number from 0 to 2^24 - 1, got {id}"
            )));
        }
        if !(r[1].is_finite() && r[2].is_finite()) || r[3].is_infinite() {
            return Err(value_error(format!(
                "markers[{k}] (id {id}): the position must be finite, got ({}, {}, {})",
                r[1], r[2], r[3]
            )));
        }
        let m = Marker {
            id: id as u32,
            x: r[1] as f32,
            y: r[2] as f32,
            z: given(r[3]).map(|z| z as f32),
            radius: given(r[4]).map(|v| v as f32),
            stiffness: given(r[5]),
            viscosity: given(r[6]),
            flattening: given(r[7]).map(|v| v as f32),
        };
        if m.has_params() {
            m.params().validate().map_err(|e| value_error(format!("markers[{k}] (id {id}): {e}")))?;
        }
        out.push(m);
    }
    out.sort_by_key(|m| m.id);
    if let Some(w) = out.windows(2).find(|w| w[0].id == w[1].id) {
        return Err(value_error(format!("markers: the id {} is given twice", w[0].id)));
    }
    Ok(out)
}

/// Who may send to a network source, and whether its live parameters count.
pub(crate) struct Access {
    pub allow: Option<Vec<String>>,
    pub params: bool,
}

/// A network source's counters as JSON (docs/sources.md#counters), or None.
pub(crate) fn stats_json(sources: &phyxel_session::Sources, key: u32) -> Option<String> {
    serde_json::to_string(&sources.handle(key)?.stats()?).ok()
}

/// The source `add_source` names for `model` (a coat's or a volume's).
pub(crate) fn source_kind(
    kind: &str,
    model: &phyxel::model::Model,
    name: Option<String>,
    looped: bool,
    interpolate: bool,
    silence: Option<f64>,
    access: Access,
) -> PyResult<SourceKind> {
    let network = matches!(kind, "udp" | "osc" | "tcp");
    if !network && (access.allow.is_some() || access.params) {
        return Err(value_error(format!("allow and params are for network sources (udp, osc, tcp), not {kind}")));
    }
    let need = |what: &str| name.clone().ok_or_else(|| value_error(format!("a {kind} source needs {what}")));
    let k = match kind {
        "own" => SourceKind::own(model).map_err(anyhow_error)?,
        "paths" | "script" => SourceKind::Script,
        "upstream" => SourceKind::upstream(need("a scene name")?),
        "file" => SourceKind::File {
            path: need("a path")?.into(),
            looped,
            timing: if interpolate { Timing::Interpolate } else { Timing::Hold },
        },
        "udp" | "osc" | "tcp" => {
            let t = match kind {
                "udp" => Transport::Udp,
                "osc" => Transport::Osc,
                _ => Transport::Tcp,
            };
            let mut spec = SourceSpec::new(t, &need("an address")?);
            spec.timing = if interpolate { Timing::Interpolate } else { Timing::Hold };
            if let Some(q) = silence {
                if !(q >= 0.0 && q.is_finite()) {
                    return Err(value_error(format!("silence = {q}: seconds, 0 or more")));
                }
                spec.silence = q;
            }
            spec.allow = access.allow;
            spec.params = access.params;
            // checked here so the message names the argument, before a port is bound
            spec.allow_list().map_err(value_error)?;
            SourceKind::Network { spec }
        }
        _ => {
            return Err(value_error(format!(
                "`{kind}` is not a source kind: one of own, paths, upstream, file, udp, osc, tcp"
            )))
        }
    };
    Ok(k)
}

/// `Diverged` with where it happened as attributes (`k` for a volume's layer).
pub(crate) fn diverged(message: String, step: u64, at: &[(&str, usize)], value: f32) -> PyErr {
    let err = Diverged::new_err(message);
    Python::attach(|py| {
        let v = err.value(py);
        let _ = v.setattr("step", step);
        for (name, x) in at {
            let _ = v.setattr(*name, *x);
        }
        let _ = v.setattr("value", value);
    });
    err
}

fn step_error(e: StepError) -> PyErr {
    match e {
        StepError::Diverged(d) => diverged(d.to_string(), d.step, &[("i", d.i), ("j", d.j)], d.value),
        e @ StepError::Recording(_) => value_error(e),
    }
}

/// A listening point as the Python side passes it: `(i, j, quantity, gain,
/// channel)`, or `(-1, id, "force", gain, channel)` for a marker.
type PointTuple = (i64, i64, String, f64, Option<usize>);

#[pymethods]
impl NativeSimulation {
    #[new]
    #[pyo3(signature = (model, backend = "auto", threads = None, force = false, own_source = true))]
    fn new(
        py: Python<'_>,
        model: &Model,
        backend: &str,
        threads: Option<usize>,
        force: bool,
        own_source: bool,
    ) -> PyResult<Self> {
        let choice: BackendChoice = backend.parse().map_err(value_error)?;
        Placement::check_threads(threads).map_err(value_error)?;
        let coef = model.checked(force)?;
        let grid = [coef.width(), coef.height()];
        let (m, origin) = (model.model.clone(), model.origin.clone());
        let placement = Placement::new(choice).with_threads(threads);
        let mut session = py.detach(move || Session::new(m, origin, coef, placement)).map_err(anyhow_error)?;
        if own_source {
            // the rule of every front end: the model's own markers, unless others come before the first step
            session.start_own_source().map_err(anyhow_error)?;
        }
        Ok(NativeSimulation { inner: Guarded::new(Inner { session, held: None, renderer: None }), grid })
    }

    /// Take `n` steps. `markers` (an (N, 3|4|8) float64 array, see the
    /// Python side) are held for all of them; `frames` (a list of such
    /// arrays) give each step its own, the last held after them. Without
    /// the GIL; Ctrl-C stops between chunks; `progress(done, n)` is called
    /// after each chunk.
    #[pyo3(signature = (n, markers = None, progress = None, frames = None))]
    fn step(
        &self,
        py: Python<'_>,
        n: u64,
        markers: Option<PyReadonlyArray2<'_, f64>>,
        progress: Option<Bound<'_, PyAny>>,
        frames: Option<Vec<PyReadonlyArray2<'_, f64>>>,
    ) -> PyResult<u64> {
        let given = match (&markers, &frames) {
            (Some(a), _) => Some(vec![markers_of(a)?]),
            (None, Some(f)) => {
                if f.len() as u64 != n {
                    return Err(value_error(format!("markers: {} steps' frames for {n} steps", f.len())));
                }
                Some(
                    f.iter()
                        .enumerate()
                        .map(|(k, a)| markers_of(a).map_err(|e| value_error(format!("frame {k}: {e}"))))
                        .collect::<PyResult<Vec<_>>>()?,
                )
            }
            (None, None) => None,
        };
        let mut g = self.lock(py);
        if let Some(frames) = &given {
            // the one rule for a marker's own parameters (docs/model.md#stability), before any step
            let coef = g.session.coefficients();
            let room = coef.marker_room();
            for (k, f) in frames.iter().enumerate() {
                for m in f {
                    coef.check_marker(m, room).map_err(|why| {
                        let frame = if frames.len() > 1 { format!("frame {k}: ") } else { String::new() };
                        value_error(format!("markers: {frame}the marker with id {}: its own parameters: {why}", m.id))
                    })?;
                }
            }
        }
        if let Some(frames) = given {
            if g.held.is_none() {
                let held = Held { given: Arc::default(), dt: g.session.coefficients().tech };
                g.session.add_marker_source(Box::new(held.clone())).map_err(anyhow_error)?;
                let at = g.session.steps_done();
                g.held = Some((held, at));
            }
            let (held, at) = g.held.as_ref().expect("just set");
            let first = g.session.steps_done() - at;
            *held.given.lock().unwrap_or_else(|e| e.into_inner()) = Given { frames, first };
        }
        drop(g);
        in_chunks(py, &self.inner, n, progress.as_ref(), |g, k| {
            let s = &mut g.session;
            py.detach(|| s.step(k)).map_err(step_error)
        })?;
        Ok(self.lock(py).session.steps_done())
    }

    /// Start a source: `kind` is "paths" (the preset's own), "upstream"
    /// (`name` a scene), "file" (`name` a .gms or .csv path), or "udp",
    /// "osc", "tcp" (`name` an address). Its key, and the address it
    /// listens on for a network source.
    /// A network source lets a silent sender's markers go after `silence`
    /// seconds (`None`: the default, 0: hold them).
    #[pyo3(signature = (kind, name = None, looped = false, interpolate = true, silence = None, allow = None, params = false))]
    #[allow(clippy::too_many_arguments)]
    fn add_source(
        &self,
        py: Python<'_>,
        kind: &str,
        name: Option<String>,
        looped: bool,
        interpolate: bool,
        silence: Option<f64>,
        allow: Option<Vec<String>>,
        params: bool,
    ) -> PyResult<(u32, Option<String>, Option<String>)> {
        let mut g = self.lock(py);
        let k = source_kind(kind, g.session.model(), name, looped, interpolate, silence, Access { allow, params })?;
        let h = g.session.add_source(&k).map_err(|e| value_error(format!("{}: {e:#}", k.describe())))?;
        Ok((h.key, h.local, h.exposure))
    }

    /// A network source's counters as JSON (docs/sources.md#counters), or None.
    fn source_stats(&self, py: Python<'_>, key: u32) -> Option<String> {
        stats_json(self.lock(py).session.sources(), key)
    }

    fn remove_source(&self, py: Python<'_>, key: u32) -> bool {
        self.lock(py).session.remove_source(key)
    }

    /// Start a live output (docs/output.md#live-output): `kind` "osc",
    /// "udp", "tcp" (`address` HOST:PORT) or "shm" (a name or path). Its index.
    #[pyo3(signature = (kind, address, rate = 60.0, heights = None, sample = "f32"))]
    fn add_output(
        &self,
        py: Python<'_>,
        kind: &str,
        address: String,
        rate: f64,
        heights: Option<(usize, usize)>,
        sample: &str,
    ) -> PyResult<usize> {
        let kind = match kind {
            "osc" => OutputKind::Osc(address),
            "udp" => OutputKind::Udp(address),
            "tcp" => OutputKind::Tcp(address),
            "shm" => OutputKind::Shm(address),
            _ => return Err(value_error(format!("`{kind}` is not an output kind: one of osc, udp, tcp, shm"))),
        };
        let spec = OutputSpec {
            rate,
            heights: heights.map(|(w, h)| [w, h]),
            sample: sample.parse().map_err(value_error)?,
            ..OutputSpec::new(kind)
        };
        let mut g = self.lock(py);
        g.session.add_output(spec).map_err(anyhow_error)?;
        Ok(g.session.outputs().len() - 1)
    }

    fn remove_output(&self, py: Python<'_>, index: usize) -> bool {
        self.lock(py).session.remove_output(index)
    }

    /// Stop every source and output now: ports closed, shared memory unmapped.
    fn close(&self, py: Python<'_>) {
        let mut g = self.lock(py);
        let keys: Vec<u32> = g.session.sources().handles().map(|h| h.key).collect();
        for k in keys {
            g.session.remove_source(k);
        }
        while g.session.remove_output(0) {}
        g.held = None;
    }

    /// Each output: (what, sent, dropped, errors, last error, shared file).
    fn outputs(&self, py: Python<'_>) -> Vec<OutputRow> {
        let g = self.lock(py);
        g.session
            .outputs()
            .iter()
            .map(|o| {
                let c = o.counters();
                let file = o.shm_file().map(|p| p.display().to_string());
                (o.spec().describe(), c.sent, c.dropped, c.errors, c.last_error, file)
            })
            .collect()
    }

    /// Take `n` steps hearing `points` (each `(i, j, quantity, gain,
    /// channel)` for a phyxel, `(-1, id, "force", gain, channel)` for a
    /// marker; `None`: the model's `[[audio.listen]]`), mixed to `channels`:
    /// an (n, channels) float32 array, a sample a step. The same points as
    /// the last call go on hearing where it stopped (their DC blockers too).
    #[pyo3(signature = (n, points = None, channels = None, progress = None))]
    fn listen<'py>(
        &self,
        py: Python<'py>,
        n: u64,
        points: Option<Vec<PointTuple>>,
        channels: Option<usize>,
        progress: Option<Bound<'_, PyAny>>,
    ) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let specs = match &points {
            None => None,
            Some(ps) => Some(
                ps.iter()
                    .enumerate()
                    .map(|(k, (a, b, q, gain, channel))| {
                        let quantity: phyxel::audio::Quantity =
                            q.parse().map_err(|e| value_error(format!("points[{k}]: {e}")))?;
                        let idx = |v: i64, what: &str| {
                            usize::try_from(v).map_err(|_| value_error(format!("points[{k}]: {what} {v} is negative")))
                        };
                        let base = if *a < 0 {
                            phyxel::audio::ListenSpec::marker(
                                u32::try_from(*b).map_err(|_| value_error(format!("points[{k}]: marker id {b}")))?,
                            )
                        } else {
                            phyxel::audio::ListenSpec::phyxel(idx(*a, "column")?, idx(*b, "row")?, quantity)
                        };
                        Ok(phyxel::audio::ListenSpec { quantity, gain: *gain, channel: *channel, ..base })
                    })
                    .collect::<PyResult<Vec<_>>>()?,
            ),
        };
        {
            let mut g = self.lock(py);
            let s = &mut g.session;
            let wanted_channels = channels.or(s.model().audio.as_ref().map(|a| a.channels)).unwrap_or(1);
            let same = s.listening().is_some_and(|l| {
                let l = l.listener();
                l.channels() == wanted_channels && specs.as_ref().is_none_or(|sp| l.specs().eq(sp.iter()))
            });
            if !same {
                match &specs {
                    Some(sp) => s.listen(sp, wanted_channels).map(|_| ()),
                    None => s.listen_as_the_model_says(),
                }
                .map_err(|e| value_error(format!("{e:#}")))?;
            }
            s.listening_mut().expect("listening").keep(true);
        }
        in_chunks(py, &self.inner, n, progress.as_ref(), |g, k| {
            let s = &mut g.session;
            py.detach(|| s.step(k)).map_err(step_error)
        })?;
        let mut g = self.lock(py);
        let mut out = Vec::new();
        let l = g.session.listening_mut().expect("listening");
        let ch = l.listener().channels();
        l.take(&mut out);
        // heard between two calls by `step` is not kept (it would grow without end)
        l.keep(false);
        let rows = out.len() / ch;
        numpy::PyArray1::from_vec(py, out).reshape([rows, ch])
    }

    /// Stop listening (steps batch again).
    fn stop_listening(&self, py: Python<'_>) -> PyResult<()> {
        self.lock(py).session.listen(&[], 1).map(|_| ()).map_err(anyhow_error)
    }

    fn track_reactions(&self, py: Python<'_>, on: bool) {
        self.lock(py).session.track_reactions(on);
    }

    /// What each marker felt in the last step: (id, force N, depth m, contacts) rows.
    fn reactions<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let g = self.lock(py);
        let rows: Vec<Vec<f64>> = g
            .session
            .reactions()
            .iter()
            .map(|r| vec![r.id as f64, r.force as f64, r.depth as f64, r.contacts as f64])
            .collect();
        if rows.is_empty() {
            return numpy::PyArray1::<f64>::zeros(py, 0, false).reshape([0, 4]);
        }
        PyArray2::from_vec2(py, &rows).map_err(value_error)
    }

    /// Change a live parameter (`phyxel.live_parameters()`), refused as the app refuses it.
    fn set(&self, py: Python<'_>, name: &str, value: f64) -> PyResult<()> {
        // the session's one rule, as for a source's `/phyxel/param` (no live parameter resizes the grid)
        self.lock(py).session.set_param(name, value).map_err(|e| value_error(format!("{e:#}")))
    }

    /// A live parameter's value in the running model (sources' changes included).
    fn get(&self, py: Python<'_>, name: &str) -> PyResult<f64> {
        let g = self.lock(py);
        g.session.param(name).ok_or_else(|| {
            let e = phyxel::model::params::get(g.session.model(), name).expect_err("no value: an unknown name");
            value_error(e)
        })
    }

    /// Start from the heights `z` (H, W) at rest: no velocity; the rest
    /// lengths, markers and step count stay.
    fn set_heights(&self, py: Python<'_>, z: PyReadonlyArray2<'_, f32>) -> PyResult<()> {
        let [w, h] = self.grid;
        let a = z.as_array();
        if a.shape() != [h, w] {
            return Err(value_error(format!("heights: expected shape ({h}, {w}), got {:?}", a.shape())));
        }
        if let Some(k) = a.iter().position(|v| !v.is_finite()) {
            return Err(value_error(format!("heights: a non-finite value at row {}, column {}", k / w, k % w)));
        }
        let v: Vec<f32> = a.iter().copied().collect();
        self.lock(py).session.simulation_mut().set_heights(&v).map_err(value_error)
    }

    /// Back to the rest state, time 0 (the markers given are kept, from step 0).
    fn reset(&self, py: Python<'_>) {
        let mut g = self.lock(py);
        g.session.reset();
        if let Some((h, at)) = &mut g.held {
            *at = 0;
            let mut given = h.given.lock().unwrap_or_else(|e| e.into_inner());
            if let Some(last) = given.frames.pop() {
                *given = Given { frames: vec![last], first: 0 };
            }
        }
    }

    /// The automatic range of pictures (docs/session.md#the-automatic-range):
    /// the session's once it has looked at a moving field, else `None`.
    #[getter]
    fn auto_range(&self, py: Python<'_>) -> Option<f32> {
        self.lock(py).session.auto_range().range()
    }

    #[getter]
    fn steps(&self, py: Python<'_>) -> u64 {
        self.lock(py).session.steps_done()
    }

    #[getter]
    fn time(&self, py: Python<'_>) -> f64 {
        self.lock(py).session.time()
    }

    #[getter]
    fn backend(&self, py: Python<'_>) -> String {
        self.lock(py).session.simulation().describe()
    }

    #[getter]
    fn grid(&self) -> (usize, usize) {
        (self.grid[0], self.grid[1])
    }

    #[getter]
    fn model(&self, py: Python<'_>) -> Model {
        let g = self.lock(py);
        Model { model: g.session.model().clone(), origin: g.session.origin().clone() }
    }

    /// The markers of the last step, as (id, x, y, z) rows (z NaN for a 2D marker).
    fn markers<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let g = self.lock(py);
        let rows: Vec<Vec<f64>> = g
            .session
            .markers()
            .iter()
            .map(|m| vec![m.id as f64, m.x as f64, m.y as f64, m.z.map_or(f64::NAN, |z| z as f64)])
            .collect();
        if rows.is_empty() {
            return numpy::PyArray1::<f64>::zeros(py, 0, false).reshape([0, 4]);
        }
        PyArray2::from_vec2(py, &rows).map_err(value_error)
    }

    /// Heights z (H, W): a read-only view of the CPU state (valid until the next step), a copy from the GPU.
    #[getter]
    fn heights<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyArray2<f32>>> {
        NativeSimulation::field(slf, |s, v| s.read_heights(v), |c| c.heights(), true)
    }

    /// Rest lengths L (the plastic memory): a view on the CPU, a copy from the GPU.
    #[getter]
    fn rest_lengths<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyArray2<f32>>> {
        NativeSimulation::field(slf, |s, v| s.read_rest_lengths(v), |c| c.rest_lengths(), true)
    }

    /// Deformation u = z − L0 (H, W), a new array.
    #[getter]
    fn deformation<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyArray2<f32>>> {
        NativeSimulation::field(slf, |s, v| s.read_deformation(v), |c| c.heights(), false)
    }

    /// Velocity Δz = z[n] − z[n−1] per step (H, W), a new array.
    #[getter]
    fn velocity<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyArray2<f32>>> {
        NativeSimulation::field(slf, |s, v| s.read_velocity(v), |c| c.heights(), false)
    }

    /// The picture of the present state: RGBA uint8 (height, width, 4).
    #[pyo3(signature = (mode = None, size = (640, 480), colormap = None, range = None))]
    fn render<'py>(
        &self,
        py: Python<'py>,
        mode: Option<&str>,
        size: (u32, u32),
        colormap: Option<&str>,
        range: Option<f32>,
    ) -> PyResult<Bound<'py, PyArray3<u8>>> {
        if !(8..=8192).contains(&size.0) || !(8..=8192).contains(&size.1) {
            return Err(value_error(format!("size: 8 to 8192 pixels a side, got {}x{}", size.0, size.1)));
        }
        let mut g = self.lock(py);
        let mut look = g.session.look().clone();
        if let Some(m) = mode {
            look.set_mode(m.parse::<RenderMode>().map_err(value_error)?);
        }
        if let Some(c) = colormap {
            look.palette = Palette::Named(c.parse().map_err(value_error)?);
        }
        if let Some(r) = range {
            if !(r > 0.0 && r.is_finite()) {
                return Err(value_error(format!("range must be > 0, got {r}")));
            }
            look.range = r;
        }
        g.session.set_look(look);
        let look: Look = g.session.look_now();
        let mut u = Vec::new();
        g.session.deformation(&mut u);
        let coef = g.session.coefficients().clone();
        let renderer = g.renderer.take();
        let (img, renderer) = py
            .detach(move || -> anyhow::Result<(image::RgbaImage, Renderer)> {
                let mut r = match renderer {
                    Some(r) if r.size() == [size.0, size.1] => r,
                    _ => {
                        let gpu = phyxel_gpu::Gpu::new(phyxel_gpu::AdapterChoice::Any)?;
                        Renderer::for_model(gpu, &coef, [size.0, size.1])
                    }
                };
                let img = r.render_field(&u, &look);
                Ok((img, r))
            })
            .map_err(anyhow_error)?;
        g.renderer = Some(renderer);
        drop(g);
        let (w, h) = img.dimensions();
        numpy::PyArray1::from_vec(py, img.into_raw()).reshape([h as usize, w as usize, 4])
    }
}
