//! `phyxel.upstream.Scene`: a mass-interaction scene stepped from Python,
//! its masses as markers to coat.

use numpy::{PyArray2, PyArrayMethods};
use phyxel::Marker;
use pyo3::prelude::*;

use crate::guarded::Guarded;
use crate::value_error;

/// An upstream scene (smoke, boats, vehicles, …, or a scene file), stepped
/// at its own time step (docs/upstream.md).
#[pyclass(module = "phyxel.upstream")]
pub struct Scene {
    engine: Guarded<phyxel_upstream::Engine>,
    name: String,
    pairing: Option<String>,
}

#[pymethods]
impl Scene {
    /// A built-in scene by name (`phyxel.scenes()`), or a scene file's path.
    #[new]
    fn new(name: &str) -> PyResult<Self> {
        let s = phyxel_upstream::scenes::resolve(name).map_err(value_error)?;
        let engine = phyxel_upstream::Engine::new(&s).map_err(value_error)?;
        Ok(Scene { engine: Guarded::new(engine), name: s.name.clone(), pairing: s.pairing.clone() })
    }

    /// Take `n` of the scene's steps: without the GIL, Ctrl-C between chunks
    /// of about a tenth of a second.
    #[pyo3(signature = (n = 1))]
    fn step(&self, py: Python<'_>, n: u64) -> PyResult<u64> {
        let work = |e: &mut phyxel_upstream::Engine, k: u64| {
            py.detach(|| (0..k).for_each(|_| e.step()));
            Ok(())
        };
        self.engine.in_chunks(py, n, work, |_, _| Ok(()))?;
        Ok(self.engine.lock(py).steps_done())
    }

    /// Step until the scene's time reaches `t` seconds (a finite time; one
    /// already past takes no step).
    fn advance_to(&self, py: Python<'_>, t: f64) -> PyResult<u64> {
        if !t.is_finite() {
            return Err(value_error(format!("advance_to: t must be a finite time in seconds, got {t}")));
        }
        let n = {
            let e = self.engine.lock(py);
            let dt = e.time_step();
            // the steps whose end time is at most t (to a nanosecond)
            (((t + 1e-9) / dt).floor() as u64).saturating_sub(e.steps_done())
        };
        self.step(py, n)
    }

    /// The masses that mark the coat, as an (N, 8) marker array: id, x, y,
    /// z (NaN in a 2D scene), radius, stiffness, viscosity, flattening (NaN: the model's).
    fn markers<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let e = self.engine.lock(py);
        let mut out: Vec<Marker> = Vec::new();
        e.markers(&mut out);
        let opt = |v: Option<f64>| v.unwrap_or(f64::NAN);
        let rows: Vec<f64> = out
            .iter()
            .flat_map(|m| {
                [
                    m.id as f64,
                    m.x as f64,
                    m.y as f64,
                    opt(m.z.map(f64::from)),
                    opt(m.radius.map(f64::from)),
                    opt(m.stiffness),
                    opt(m.viscosity),
                    opt(m.flattening.map(f64::from)),
                ]
            })
            .collect();
        numpy::PyArray1::from_vec(py, rows).reshape([out.len(), 8])
    }

    /// Every mass's position (N, 3), world units.
    #[getter]
    fn positions<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let e = self.engine.lock(py);
        let flat: Vec<f64> = e.positions().iter().flat_map(|p| *p).collect();
        numpy::PyArray1::from_vec(py, flat).reshape([e.mass_count(), 3])
    }

    /// Lead the scene's gesture (the digger's handle) to a point, or let go (`None`).
    fn set_gesture(&self, py: Python<'_>, point: Option<(f64, f64, f64)>) {
        let mut e = self.engine.lock(py);
        e.set_gesture(point.map(|(x, y, z)| [x, y, z]));
    }

    #[getter]
    fn name(&self) -> String {
        self.name.clone()
    }

    /// The preset this scene is made to be coated by.
    #[getter]
    fn pairing(&self) -> Option<String> {
        self.pairing.clone()
    }

    #[getter]
    fn time_step(&self, py: Python<'_>) -> f64 {
        self.engine.lock(py).time_step()
    }

    #[getter]
    fn time(&self, py: Python<'_>) -> f64 {
        self.engine.lock(py).time()
    }

    fn __repr__(&self, py: Python<'_>) -> String {
        let e = self.engine.lock(py);
        let n = e.mass_count();
        format!("Scene({:?}, {n} mass{}, t = {:.3} s)", self.name, if n == 1 { "" } else { "es" }, e.time())
    }
}
