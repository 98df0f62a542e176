//! `phyxel.Model`: a model description, loaded and checked as the CLI does.

use phyxel::coefficients::Coefficients;
use phyxel::model::{presets, Model as Description, Origin};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};

use crate::value_error;

/// A DPCM model: grid, time, ground, neighbours, markers, maps, preview
/// (docs/model.md). Made by `Model.preset`, `Model.from_toml` or
/// `Model.from_dict`; checked as `phyxel check` checks it.
#[pyclass(module = "phyxel", frozen)]
#[derive(Clone)]
pub struct Model {
    pub model: Description,
    pub origin: Origin,
}

impl Model {
    /// The model's coefficients, refused when unstable unless `force`.
    pub fn checked(&self, force: bool) -> PyResult<Coefficients> {
        let force = phyxel_session::open::Force::python(force);
        let (coef, _) = phyxel_session::open::checked(&self.model, &self.origin, force)
            .map_err(|e| value_error(format!("{e:#}")))?;
        Ok(coef)
    }

    /// A volume's coefficients, refused when unstable unless `force`.
    pub fn checked_volume(&self, force: bool) -> PyResult<phyxel::volume::VolumeCoefficients> {
        let force = phyxel_session::open::Force::python(force);
        let (coef, _) = phyxel_session::open::checked_volume(&self.model, &self.origin, force)
            .map_err(|e| value_error(format!("{e:#}")))?;
        Ok(coef)
    }

    fn made(model: Description, origin: Origin, force: bool) -> PyResult<Model> {
        let m = Model { model, origin };
        if m.model.grid.is_volume() {
            m.checked_volume(force)?;
        } else {
            m.checked(force)?;
        }
        Ok(m)
    }
}

#[pymethods]
impl Model {
    /// A built-in preset by name (`phyxel.presets()` lists them).
    #[staticmethod]
    #[pyo3(signature = (name, force = false))]
    fn preset(name: &str, force: bool) -> PyResult<Model> {
        let m = presets::built_in(name).map_err(value_error)?;
        Model::made(m, Origin::BuiltIn(name.into()), force)
    }

    /// A model from TOML: a path to a `.toml` file, or the TOML text itself.
    #[staticmethod]
    #[pyo3(signature = (path_or_text, force = false))]
    fn from_toml(path_or_text: &str, force: bool) -> PyResult<Model> {
        let looks_like_text = path_or_text.contains('\n') || path_or_text.contains('=');
        if !looks_like_text {
            let (m, origin) = presets::resolve(path_or_text).map_err(value_error)?;
            return Model::made(m, origin, force);
        }
        let origin = Origin::Given("the TOML text".into());
        let m = Description::from_toml(path_or_text, &origin).map_err(value_error)?;
        Model::made(m, origin, force)
    }

    /// A model from a dict shaped as the TOML file is (`{"grid": {"size": [64, 64]}, ...}`).
    #[staticmethod]
    #[pyo3(signature = (d, force = false))]
    fn from_dict(d: &Bound<'_, PyDict>, force: bool) -> PyResult<Model> {
        let value = to_toml(d.as_any(), "")?;
        let text = toml::to_string(&value).map_err(value_error)?;
        let origin = Origin::Given("the dict".into());
        let m = Description::from_toml(&text, &origin).map_err(|e| dict_error(e, &text))?;
        Model::made(m, origin, force)
    }

    /// The model as TOML text (what `Model.from_toml` reads back).
    fn to_toml(&self) -> PyResult<String> {
        toml::to_string(&self.model).map_err(value_error)
    }

    /// The per-step coefficients and the stability margin, as `phyxel check` prints them.
    fn check<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let volume = if self.model.grid.is_volume() {
            Some(phyxel::volume::VolumeCoefficients::new(&self.model, &self.origin).map_err(value_error)?)
        } else {
            None
        };
        let c = match &volume {
            Some(v) => v.layer.clone(),
            None => Coefficients::new(&self.model, &self.origin).map_err(value_error)?,
        };
        let s = volume.as_ref().map_or_else(|| c.stability(), |v| v.stability());
        let d = PyDict::new(py);
        if let Some(v) = &volume {
            d.set_item("depth", v.depth)?;
            d.set_item("layer_pitch", v.dz)?;
        }
        d.set_item("stable", s.is_stable())?;
        d.set_item("margin", s.margin)?;
        d.set_item("lambda_k", s.lambda_k)?;
        d.set_item("lambda_z", s.lambda_z)?;
        let terms = PyDict::new(py);
        for (k, v) in &s.terms {
            terms.set_item(*k, *v)?;
        }
        d.set_item("terms", terms)?;
        if !s.is_stable() {
            d.set_item("refusal", s.refusal())?;
        }
        d.set_item("time_step", c.tech)?;
        d.set_item("grid", (c.width(), c.height()))?;
        d.set_item("pitch", (c.calibration.pitch[0], c.calibration.pitch[1]))?;
        d.set_item("k0", c.ground.k0)?;
        d.set_item("z0", c.ground.z0)?;
        d.set_item("rest_length", c.ground.rest_length)?;
        d.set_item("threshold", c.ground.threshold)?;
        d.set_item("kn", c.links.kn)?;
        d.set_item("zn", c.links.zn)?;
        d.set_item("links", volume.as_ref().map_or(c.links.stencil.links.len(), |v| v.links.len()))?;
        d.set_item("marker_radius", c.markers.radius)?;
        d.set_item("km", c.markers.km)?;
        d.set_item("zm", c.markers.zm)?;
        d.set_item("flattening", c.markers.flattening)?;
        Ok(d)
    }

    /// The same model on a `width`×`height` grid (its paths and extent scale with it).
    fn resized(&self, width: usize, height: usize) -> PyResult<Model> {
        let sides = phyxel::model::GRID_SIDES;
        if !(sides.contains(&width) && sides.contains(&height)) {
            return Err(value_error(format!(
                "each side of a grid must be {} to {} phyxels, got {width}x{height}",
                sides.start(),
                sides.end()
            )));
        }
        Ok(Model { model: self.model.resized(width, height), origin: self.origin.clone() })
    }

    #[getter]
    fn name(&self) -> String {
        self.model.name.clone()
    }

    #[getter]
    fn description(&self) -> String {
        self.model.description.clone()
    }

    /// `(width, height)` in phyxels.
    #[getter]
    fn grid(&self) -> (usize, usize) {
        (self.model.grid.width(), self.model.grid.height())
    }

    /// The time step, seconds.
    /// A volume's layers (`None` for a coat).
    #[getter]
    fn depth(&self) -> Option<usize> {
        self.model.grid.depth
    }

    #[getter]
    fn time_step(&self) -> f64 {
        self.model.time.step
    }

    /// The upstream scene this preset is coated from, if any.
    #[getter]
    fn upstream(&self) -> Option<String> {
        self.model.upstream.clone()
    }

    fn __repr__(&self) -> String {
        let (w, h) = self.grid();
        format!("Model({:?}, {w}×{h} phyxels, from {})", self.model.name, self.origin)
    }

    /// Equal when they describe the same model (wherever each came from).
    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        other.cast::<Model>().is_ok_and(|o| o.get().model == self.model)
    }

    fn __hash__(&self) -> u64 {
        use std::hash::{Hash, Hasher};
        let mut h = std::collections::hash_map::DefaultHasher::new();
        toml::to_string(&self.model).unwrap_or_default().hash(&mut h);
        h.finish()
    }

    fn __copy__(&self) -> Model {
        self.clone()
    }

    fn __deepcopy__(&self, _memo: &Bound<'_, PyAny>) -> Model {
        self.clone()
    }

    /// Pickled as its TOML text and where it came from (so that relative
    /// map paths still resolve).
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, (String, String, String))> {
        let m = slf.get();
        let (kind, value) = match &m.origin {
            Origin::BuiltIn(n) => ("preset", n.clone()),
            Origin::File(p) => ("file", p.display().to_string()),
            Origin::Given(g) => ("given", g.clone()),
        };
        let text = toml::to_string(&m.model).map_err(value_error)?;
        Ok((slf.getattr("_from_state")?, (text, kind.to_string(), value)))
    }

    /// A pickled model back (see `__reduce__`).
    #[staticmethod]
    fn _from_state(text: &str, kind: &str, value: String) -> PyResult<Model> {
        let origin = match kind {
            "preset" => Origin::BuiltIn(value),
            "file" => Origin::File(value.into()),
            _ => Origin::Given(value),
        };
        let model = Description::from_toml(text, &origin).map_err(value_error)?;
        Ok(Model { model, origin })
    }

    /// The model as a dict shaped as its TOML file is (what `Model.from_dict` reads back).
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let v = toml::Value::try_from(&self.model).map_err(value_error)?;
        to_python(py, &v)
    }

    /// `(x0, x1, y0, y1)`: the grid's edges in world units, for
    /// `imshow(field, extent=model.extent, origin="lower")`.
    #[getter]
    fn extent(&self) -> (f64, f64, f64, f64) {
        let (o, e) = (self.model.grid.origin, self.model.grid.extent());
        (o[0] as f64, (o[0] + e[0]) as f64, o[1] as f64, (o[1] + e[1]) as f64)
    }

    /// The world x of each column's phyxels, `(W,)` (centres: `x0 + (i + ½)·dx`).
    #[getter]
    fn x<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray1<f64>> {
        self.centres(py, 0)
    }

    /// The world y of each row's phyxels, `(H,)`, row 0 the southmost.
    #[getter]
    fn y<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray1<f64>> {
        self.centres(py, 1)
    }
}

impl Model {
    fn centres<'py>(&self, py: Python<'py>, axis: usize) -> Bound<'py, numpy::PyArray1<f64>> {
        let g = &self.model.grid;
        let n = g.size[axis];
        let pitch = g.extent()[axis] as f64 / n as f64;
        let o = g.origin[axis] as f64;
        numpy::PyArray1::from_vec(py, (0..n).map(|i| o + (i as f64 + 0.5) * pitch).collect())
    }
}

/// A TOML value as Python's (tables as dicts, arrays as lists).
fn to_python<'py>(py: Python<'py>, v: &toml::Value) -> PyResult<Bound<'py, PyAny>> {
    use pyo3::IntoPyObjectExt;
    Ok(match v {
        toml::Value::String(s) => s.into_bound_py_any(py)?,
        toml::Value::Integer(i) => i.into_bound_py_any(py)?,
        toml::Value::Float(f) => f.into_bound_py_any(py)?,
        toml::Value::Boolean(b) => b.into_bound_py_any(py)?,
        toml::Value::Datetime(d) => d.to_string().into_bound_py_any(py)?,
        toml::Value::Array(a) => {
            let items: Vec<Bound<'py, PyAny>> = a.iter().map(|x| to_python(py, x)).collect::<PyResult<_>>()?;
            PyList::new(py, items)?.into_any()
        }
        toml::Value::Table(t) => {
            let d = PyDict::new(py);
            for (k, x) in t {
                d.set_item(k, to_python(py, x)?)?;
            }
            d.into_any()
        }
    })
}

/// A model error in a dict's terms: the key (`ground.stifness`), not the
/// line of the TOML text the dict was written as.
fn dict_error(e: phyxel::model::ModelError, text: &str) -> PyErr {
    use phyxel::model::ModelError;
    match e {
        ModelError::Syntax { line, message, .. } => {
            // the table the line is in
            let table = text
                .lines()
                .take(line)
                .filter_map(|l| l.trim().strip_prefix('[').and_then(|l| l.strip_suffix(']')))
                .last()
                .map(|t| t.trim_matches(['[', ']']).to_string());
            match table {
                Some(t) => value_error(format!("the dict: in `{t}`: {message}")),
                None => value_error(format!("the dict: {message}")),
            }
        }
        ModelError::Invalid { key, message, .. } => value_error(format!("the dict: `{key}` {message}")),
        e => value_error(e),
    }
}

/// A Python value as TOML (dicts, lists and tuples, str, bool, int, float).
fn to_toml(v: &Bound<'_, PyAny>, key: &str) -> PyResult<toml::Value> {
    let at = |what: &str| value_error(format!("`{}`: {what}", if key.is_empty() { "the model" } else { key }));
    if let Ok(d) = v.cast::<PyDict>() {
        let mut t = toml::Table::new();
        for (k, x) in d.iter() {
            let k: String = k.extract().map_err(|_| at("keys must be strings"))?;
            let path = if key.is_empty() { k.clone() } else { format!("{key}.{k}") };
            t.insert(k, to_toml(&x, &path)?);
        }
        return Ok(toml::Value::Table(t));
    }
    if v.is_instance_of::<PyBool>() {
        return Ok(toml::Value::Boolean(v.extract()?));
    }
    if v.is_instance_of::<PyInt>() {
        return Ok(toml::Value::Integer(v.extract().map_err(|_| at("an integer out of range"))?));
    }
    if v.is_instance_of::<PyFloat>() {
        return Ok(toml::Value::Float(v.extract()?));
    }
    if v.is_instance_of::<PyString>() {
        return Ok(toml::Value::String(v.extract()?));
    }
    if v.is_instance_of::<PyList>() || v.is_instance_of::<PyTuple>() {
        let items: Vec<Bound<'_, PyAny>> = v.try_iter()?.collect::<PyResult<_>>()?;
        let mut out = Vec::with_capacity(items.len());
        for (k, x) in items.iter().enumerate() {
            out.push(to_toml(x, &format!("{key}[{k}]"))?);
        }
        return Ok(toml::Value::Array(out));
    }
    // a NumPy scalar or array: as the Python value it stands for
    if v.hasattr("dtype")? && v.hasattr("tolist")? {
        return to_toml(&v.call_method0("tolist")?, key);
    }
    // anything else with a float value
    if let Ok(f) = v.extract::<f64>() {
        return Ok(toml::Value::Float(f));
    }
    Err(at(&format!("cannot be written in a model: {}", v.get_type().name()?)))
}
