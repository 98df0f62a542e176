//! `phyxel.Simulation` of a volume (docs/model.md#volumes-the-3d-dpcm):
//! a `VolumeSession` behind a lock, its displacements as (D, H, W, 3)
//! NumPy arrays, steps without the GIL.

use std::sync::{Arc, MutexGuard};

use numpy::{PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray2};
use phyxel_session::{BackendChoice, Placement, VolumeSession};
use pyo3::prelude::*;

use crate::guarded::Guarded;
use crate::model::Model;
use crate::simulation::{diverged, in_chunks, markers_of, source_kind, stats_json, Access, Given, Held};
use crate::{anyhow_error, value_error};

struct Inner {
    session: VolumeSession,
    held: Option<(Held, u64)>,
    /// The renderer of the last `render`, kept for the next one of its size.
    renderer: Option<phyxel_gpu::render::volume::VolumeRenderer>,
}

#[pyclass(module = "phyxel._phyxel")]
pub struct NativeVolume {
    inner: Guarded<Inner>,
    size: [usize; 3],
}

impl NativeVolume {
    fn lock(&self, py: Python<'_>) -> MutexGuard<'_, Inner> {
        self.inner.lock(py)
    }

    /// A (D, H, W, 3) array of the values `read` gives.
    fn array<'py>(&self, py: Python<'py>, read: impl Fn(&VolumeSession, &mut Vec<f32>)) -> PyResult<Bound<'py, PyAny>> {
        let [w, h, d] = self.size;
        let mut v = Vec::new();
        read(&self.lock(py).session, &mut v);
        Ok(PyArray1::from_vec(py, v).reshape([d, h, w, 3])?.into_any())
    }
}

#[pymethods]
impl NativeVolume {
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
        let coef = model.checked_volume(force)?;
        let size = [coef.width(), coef.height(), coef.depth];
        let (m, origin) = (model.model.clone(), model.origin.clone());
        let placement = Placement::new(choice).with_threads(threads);
        let mut session = py.detach(move || VolumeSession::new(m, origin, coef, placement)).map_err(anyhow_error)?;
        if own_source {
            session.start_own_source().map_err(anyhow_error)?;
        }
        Ok(NativeVolume { inner: Guarded::new(Inner { session, held: None, renderer: None }), size })
    }

    /// Take `n` steps, `markers` (an (N, 3|4|8) float64 array: id, x, y, z, …)
    /// held for them and after; without the GIL, Ctrl-C between chunks.
    #[pyo3(signature = (n, markers = None, progress = None))]
    fn step(
        &self,
        py: Python<'_>,
        n: u64,
        markers: Option<PyReadonlyArray2<'_, f64>>,
        progress: Option<Bound<'_, PyAny>>,
    ) -> PyResult<u64> {
        let given = markers.as_ref().map(markers_of).transpose()?;
        let mut g = self.lock(py);
        if let Some(frame) = &given {
            // the marker rule, for the volume's own margin (docs/model.md#stability)
            let coef = g.session.coefficients();
            let room = coef.marker_room();
            for m in frame {
                coef.check_marker(m, room).map_err(|why| {
                    value_error(format!("markers: the marker with id {}: its own parameters: {why}", m.id))
                })?;
            }
        }
        if let Some(frame) = given {
            if g.held.is_none() {
                let held = Held { given: Arc::default(), dt: g.session.coefficients().layer.tech };
                g.session.add_marker_source(Box::new(held.clone())).map_err(anyhow_error)?;
                let at = g.session.steps_done();
                g.held = Some((held, at));
            }
            let (held, at) = g.held.as_ref().expect("just set");
            let first = g.session.steps_done() - at;
            *held.given.lock().unwrap_or_else(|e| e.into_inner()) = Given { frames: vec![frame], first };
        }
        drop(g);
        in_chunks(py, &self.inner, n, progress.as_ref(), |g, k| {
            let s = &mut g.session;
            py.detach(|| s.step(k))
                .map_err(|e| diverged(e.to_string(), e.step, &[("i", e.i), ("j", e.j), ("k", e.k)], e.value))
        })?;
        Ok(self.lock(py).session.steps_done())
    }

    /// Start a source, as a coat's `add_source` does: its key, and the address a network source listens on.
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

    /// Stop every source now: ports closed.
    fn close(&self, py: Python<'_>) {
        let mut g = self.lock(py);
        let keys: Vec<u32> = g.session.sources().handles().map(|h| h.key).collect();
        for k in keys {
            g.session.remove_source(k);
        }
        g.held = None;
    }

    fn remove_source(&self, py: Python<'_>, key: u32) -> bool {
        self.lock(py).session.remove_source(key)
    }

    fn reset(&self, py: Python<'_>) {
        let mut g = self.lock(py);
        g.session.reset();
        g.held = None;
    }

    /// Every phyxel's displacement `u − L0`, (D, H, W, 3).
    fn displacement<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        self.array(py, |s, v| s.displacement(v))
    }

    /// Every phyxel's plastic rest displacement `L − L0`, (D, H, W, 3).
    fn rest<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        self.array(py, |s, v| s.simulation().state().plastic_memory(s.coefficients(), v))
    }

    fn track_reactions(&self, py: Python<'_>, on: bool) {
        self.lock(py).session.track_reactions(on);
    }

    /// What each marker of the last step feels: (N, 6) id, fx, fy, fz (N), depth, contacts.
    fn reactions<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let g = self.lock(py);
        let rows: Vec<Vec<f64>> = g
            .session
            .simulation()
            .reactions()
            .iter()
            .map(|r| {
                vec![
                    r.id as f64,
                    r.force[0] as f64,
                    r.force[1] as f64,
                    r.force[2] as f64,
                    r.depth as f64,
                    r.contacts as f64,
                ]
            })
            .collect();
        if rows.is_empty() {
            return Ok(PyArray2::zeros(py, [0, 6], false));
        }
        PyArray2::from_vec2(py, &rows).map_err(value_error)
    }

    /// The surface at density ½ (docs/model.md#the-material-and-its-surface):
    /// vertices (N, 3) and normals (N, 3) float32 in world units, faces (M, 3) uint32.
    fn mesh<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>, Bound<'py, PyAny>)> {
        let g = self.lock(py);
        let sim = g.session.simulation();
        let grid = phyxel::volume::surface::density(sim.coefficients(), sim.state());
        drop(g);
        let m = py.detach(move || phyxel::volume::surface::surface(&grid, 0.5));
        let flat = |v: &[[f32; 3]]| v.iter().flatten().copied().collect::<Vec<f32>>();
        let (nv, nf) = (m.positions.len(), m.triangles.len());
        let vertices = PyArray1::from_vec(py, flat(&m.positions)).reshape([nv, 3])?.into_any();
        let normals = PyArray1::from_vec(py, flat(&m.normals)).reshape([nv, 3])?.into_any();
        let faces = PyArray1::from_vec(py, m.triangles.iter().flatten().copied().collect::<Vec<u32>>())
            .reshape([nf, 3])?
            .into_any();
        Ok((vertices, faces, normals))
    }

    /// The volume drawn (docs/gpu.md#drawing-a-volume): an RGBA uint8 (H, W, 4) array.
    #[allow(clippy::too_many_arguments)] // Python's keyword arguments
    #[pyo3(signature = (view = "surface", size = (640, 480), channel = None, range = None, camera = None, slice = None))]
    fn render<'py>(
        &self,
        py: Python<'py>,
        view: &str,
        size: (u32, u32),
        channel: Option<&str>,
        range: Option<f32>,
        camera: Option<(f32, f32, f32)>,
        slice: Option<(String, f32)>,
    ) -> PyResult<Bound<'py, PyAny>> {
        use phyxel::output::{VolumeChannel, VolumeView};
        use phyxel_gpu::render::volume::{VolumeLook, VolumeRenderer};
        if !(8..=8192).contains(&size.0) || !(8..=8192).contains(&size.1) {
            return Err(value_error(format!("size: 8 to 8192 pixels a side, got {}x{}", size.0, size.1)));
        }
        let pick = |what: &str, name: &str, all: &[&str]| -> PyResult<usize> {
            all.iter()
                .position(|n| *n == name)
                .ok_or_else(|| value_error(format!("{what} `{name}`: one of {}", all.join(", "))))
        };
        let mut look = VolumeLook {
            view: VolumeView::ALL[pick("view", view, &["surface", "raymarch", "slice"])?],
            ..VolumeLook::default()
        };
        let channels =
            [VolumeChannel::Magnitude, VolumeChannel::X, VolumeChannel::Y, VolumeChannel::Z, VolumeChannel::Density];
        look.channel = match channel {
            Some(c) => channels[pick("channel", c, &["magnitude", "x", "y", "z", "density"])?],
            None if look.view == VolumeView::Surface => VolumeChannel::Density,
            None => VolumeChannel::Magnitude,
        };
        if let Some(r) = range {
            if !(r > 0.0 && r.is_finite()) {
                return Err(value_error(format!("range must be > 0, got {r}")));
            }
            look.range = r;
        }
        if let Some((yaw, pitch, d)) = camera {
            look.camera = [yaw, pitch, d];
        }
        if let Some((axis, at)) = slice {
            if !(0.0..=1.0).contains(&at) {
                return Err(value_error(format!("slice: where it cuts is 0 to 1 across the block, got {at}")));
            }
            look.slice = (pick("slice axis", &axis, &["x", "y", "z"])? as u8, at);
        }
        let mut g = self.lock(py);
        let coef = g.session.coefficients().clone();
        let state = g.session.simulation().state().clone();
        let markers = g.session.markers().to_vec();
        let renderer = g.renderer.take();
        let (img, renderer) = py
            .detach(move || -> anyhow::Result<(image::RgbaImage, VolumeRenderer)> {
                let mut r = match renderer {
                    Some(r) if r.size() == [size.0, size.1] => r,
                    _ => {
                        let gpu = phyxel_gpu::Gpu::new(phyxel_gpu::AdapterChoice::Any)?;
                        VolumeRenderer::new(gpu, &coef, [size.0, size.1])
                    }
                };
                r.set_markers_of(&markers, &coef);
                let img = r.render_state(&state, &look);
                Ok((img, r))
            })
            .map_err(anyhow_error)?;
        g.renderer = Some(renderer);
        drop(g);
        let (w, h) = img.dimensions();
        Ok(PyArray1::from_vec(py, img.into_raw()).reshape([h as usize, w as usize, 4])?.into_any())
    }

    #[getter]
    fn steps(&self, py: Python<'_>) -> u64 {
        self.lock(py).session.steps_done()
    }

    /// (W, H, D).
    #[getter]
    fn size(&self) -> (usize, usize, usize) {
        (self.size[0], self.size[1], self.size[2])
    }

    #[getter]
    fn time(&self, py: Python<'_>) -> f64 {
        let g = self.lock(py);
        g.session.steps_done() as f64 * g.session.coefficients().layer.tech
    }

    #[getter]
    fn backend(&self, py: Python<'_>) -> String {
        self.lock(py).session.simulation().describe()
    }
}
