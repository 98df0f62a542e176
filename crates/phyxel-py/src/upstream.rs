//! `phyxel.upstream.Scene`: a mass-interaction scene stepped from Python,
//! its masses as markers to coat.

use numpy::{PyArray2, PyArrayMethods};
use phyxel::Marker;
use pyo3::prelude::*;

use crate::value_error;

/// An upstream scene (smoke, boats, vehicles, …, or a scene file), stepped
/// at its own time step (docs/upstream.md).
#[pyclass(module = "phyxel.upstream")]
pub struct Scene {
    engine: std::sync::Mutex<phyxel_upstream::Engine>,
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
        Ok(Scene { engine: std::sync::Mutex::new(engine), name: s.name.clone(), pairing: s.pairing.clone() })
    }

    /// Take `n` of the scene's steps (without the GIL).
    #[pyo3(signature = (n = 1))]
    fn step(&self, py: Python<'_>, n: u64) -> u64 {
        let mut guard = self.engine.lock().unwrap_or_else(|e| e.into_inner());
        let e = &mut *guard;
        py.detach(|| {
            for _ in 0..n {
                e.step();
            }
        });
        e.steps_done()
    }

    /// Step until the scene's time reaches `t` seconds.
    fn advance_to(&self, py: Python<'_>, t: f64) -> u64 {
        let mut guard = self.engine.lock().unwrap_or_else(|e| e.into_inner());
        let e = &mut *guard;
        py.detach(|| {
            let dt = e.time_step();
            while (e.steps_done() + 1) as f64 * dt <= t + 1e-9 {
                e.step();
            }
        });
        e.steps_done()
    }

    /// The masses that mark the coat, as an (N, 8) marker array: id, x, y,
    /// z (NaN in a 2D scene), radius, stiffness, viscosity, flattening (NaN: the model's).
    fn markers<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let e = self.engine.lock().unwrap_or_else(|e| e.into_inner());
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
        let e = self.engine.lock().unwrap_or_else(|e| e.into_inner());
        let flat: Vec<f64> = e.positions().iter().flat_map(|p| *p).collect();
        numpy::PyArray1::from_vec(py, flat).reshape([e.mass_count(), 3])
    }

    /// Lead the scene's gesture (the digger's handle) to a point, or let go (`None`).
    fn set_gesture(&self, point: Option<(f64, f64, f64)>) {
        let mut e = self.engine.lock().unwrap_or_else(|e| e.into_inner());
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
    fn time_step(&self) -> f64 {
        self.engine.lock().unwrap_or_else(|e| e.into_inner()).time_step()
    }

    #[getter]
    fn time(&self) -> f64 {
        self.engine.lock().unwrap_or_else(|e| e.into_inner()).time()
    }

    fn __repr__(&self) -> String {
        let e = self.engine.lock().unwrap_or_else(|e| e.into_inner());
        format!("Scene({:?}, {} masses, t = {:.3} s)", self.name, e.mass_count(), e.time())
    }
}
