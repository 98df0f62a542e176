//! Live parameters: the model values that may change while a simulation
//! runs (from OSC `/phyxel/param/<name>`, later the app's sliders), each
//! checked before it is applied: a name that is not here, a value out of its
//! range or a change that would make the model unstable is refused, and the
//! running model is left as it was.

use super::{Model, Origin};
use crate::coefficients::Coefficients;

/// One tunable value: its dotted name (the TOML key) and what it is — in
/// words with its unit, and the paper's symbol — for front ends' labels.
#[derive(Debug, Clone, Copy)]
pub struct LiveParam {
    pub name: &'static str,
    /// The symbol and unit, as `phyxel params` lists them.
    pub doc: &'static str,
    /// What it is, in words.
    pub label: &'static str,
    /// The formula's symbol (docs/model.md).
    pub symbol: &'static str,
    /// Its unit ("" for a pure number).
    pub unit: &'static str,
    /// How the kernel takes it each step.
    pub per_step: PerStep,
}

pub use super::PerStep;

const fn param(
    name: &'static str,
    doc: &'static str,
    label: &'static str,
    symbol: &'static str,
    unit: &'static str,
    per_step: PerStep,
) -> LiveParam {
    LiveParam { name, doc, label, symbol, unit, per_step }
}

/// Every parameter that may change live. The grid, the topology's shape, the
/// maps and the rest length are fixed for a run: they change the state's
/// layout or meaning, so they need a new run.
pub const LIVE_PARAMS: &[LiveParam] = &[
    param("ground.stiffness", "k0, N/m", "ground stiffness", "k0", "N/m", PerStep::Stiffness),
    param("ground.viscosity", "b0, N·s/m", "ground viscosity", "b0", "N·s/m", PerStep::Viscosity),
    param("ground.threshold", "plastic threshold S, world units", "plastic threshold", "S", "m", PerStep::Same),
    param("ground.recovery", "plastic recovery per step, [0, 1]", "plastic recovery", "r", "per step", PerStep::Same),
    param("neighbours.stiffness", "Kn, N/m", "link stiffness", "Kn", "N/m", PerStep::Stiffness),
    param("neighbours.viscosity", "Zn, N·s/m", "link viscosity", "Zn", "N·s/m", PerStep::Viscosity),
    param("neighbours.diagonal_weight", "weight of diagonal links", "diagonal link weight", "w", "", PerStep::Same),
    param("neighbours.slope_threshold", "slope threshold s, world units", "slope threshold", "s", "m", PerStep::Same),
    param("markers.radius", "marker threshold R, world units", "marker radius", "R", "m", PerStep::Same),
    param("markers.stiffness", "Km, N/m", "marker stiffness", "Km", "N/m", PerStep::Stiffness),
    param("markers.viscosity", "Zm, N·s/m", "marker viscosity", "Zm", "N·s/m", PerStep::Viscosity),
    param("markers.flattening", "vertical flattening f", "vertical flattening", "f", "", PerStep::Same),
    param(
        "markers.height_offset",
        "height of 2D markers above the rest surface",
        "2D marker height",
        "h",
        "m",
        PerStep::Same,
    ),
];

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ParamError {
    #[error("unknown parameter `{0}` (live parameters: {list})", list = LIVE_PARAMS.iter().map(|p| p.name).collect::<Vec<_>>().join(", "))]
    Unknown(String),
    #[error("`{name}` must be a finite number, got {value}")]
    NonFinite { name: String, value: f64 },
    #[error("{0}")]
    OutOfRange(String),
    #[error("`{name}` = {value} would make the model unstable: {why}")]
    Unstable { name: String, value: f64, why: String },
}

impl ParamError {
    /// A short class name for counters.
    pub fn class(&self) -> &'static str {
        match self {
            ParamError::Unknown(_) => "unknown",
            ParamError::NonFinite { .. } | ParamError::OutOfRange(_) => "out_of_range",
            ParamError::Unstable { .. } => "unstable",
        }
    }
}

/// The live parameters whose values differ from `a` to `b`, with their
/// values in `b` (in the order of [`LIVE_PARAMS`]).
pub fn differences(a: &Model, b: &Model) -> Vec<(String, f64)> {
    LIVE_PARAMS
        .iter()
        .filter_map(|p| match (get(a, p.name), get(b, p.name)) {
            (Ok(x), Ok(y)) if x.to_bits() != y.to_bits() => Some((p.name.to_string(), y)),
            _ => None,
        })
        .collect()
}

/// The canonical name of a parameter: `ground/stiffness` (an OSC address's
/// tail) and `ground.stiffness` are the same.
pub fn canonical(name: &str) -> String {
    name.trim_matches('/').replace('/', ".")
}

/// Where a live parameter is kept in a model: the one list of names and fields.
enum Slot<'a> {
    F64(&'a mut f64),
    F32(&'a mut f32),
}

fn slot<'a>(m: &'a mut Model, name: &str) -> Option<Slot<'a>> {
    use Slot::{F32, F64};
    Some(match name {
        "ground.stiffness" => F64(&mut m.ground.stiffness),
        "ground.viscosity" => F64(&mut m.ground.viscosity),
        "ground.threshold" => F32(&mut m.ground.threshold),
        "ground.recovery" => F32(&mut m.ground.recovery),
        "neighbours.stiffness" => F64(&mut m.neighbours.stiffness),
        "neighbours.viscosity" => F64(&mut m.neighbours.viscosity),
        "neighbours.diagonal_weight" => F32(&mut m.neighbours.diagonal_weight),
        "neighbours.slope_threshold" => F32(&mut m.neighbours.slope_threshold),
        "markers.radius" => F32(&mut m.markers.radius),
        "markers.stiffness" => F64(&mut m.markers.stiffness),
        "markers.viscosity" => F64(&mut m.markers.viscosity),
        "markers.flattening" => F32(&mut m.markers.flattening),
        "markers.height_offset" => F32(&mut m.markers.height_offset),
        _ => return None,
    })
}

/// The value of a live parameter.
pub fn get(model: &Model, name: &str) -> Result<f64, ParamError> {
    let n = canonical(name);
    match slot(&mut model.clone(), &n) {
        Some(Slot::F64(v)) => Ok(*v),
        Some(Slot::F32(v)) => Ok(*v as f64),
        None => Err(ParamError::Unknown(n)),
    }
}

/// A copy of `model` with a live parameter set and checked for its range,
/// not yet for stability (see [`with_param`]).
pub fn set(model: &Model, name: &str, value: f64) -> Result<Model, ParamError> {
    let n = canonical(name);
    let mut m = model.clone();
    match slot(&mut m, &n) {
        None => return Err(ParamError::Unknown(n)),
        Some(_) if !value.is_finite() => return Err(ParamError::NonFinite { name: n, value }),
        Some(Slot::F64(v)) => *v = value,
        Some(Slot::F32(v)) => *v = value as f32,
    }
    m.validate().map_err(ParamError::OutOfRange)?;
    Ok(m)
}

/// Set a live parameter on a copy of `model` and return the copy with its
/// coefficients, or why the change is refused. `model` itself never changes.
pub fn with_param(model: &Model, source: &Origin, name: &str, value: f64) -> Result<(Model, Coefficients), ParamError> {
    let m = set(model, name, value)?;
    let coef = Coefficients::new(&m, source).map_err(|e| ParamError::OutOfRange(e.to_string()))?;
    let s = coef.stability();
    if !s.is_stable() {
        return Err(ParamError::Unstable { name: canonical(name), value, why: s.refusal() });
    }
    Ok((m, coef))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::presets;

    #[test]
    fn changes_are_checked_before_they_apply() {
        let (m, src) = presets::resolve("ripples").unwrap();
        let (m2, c) = with_param(&m, &src, "/ground/viscosity", m.ground.viscosity * 2.0).unwrap();
        assert_eq!(m2.ground.viscosity, m.ground.viscosity * 2.0);
        assert!(c.stability().is_stable());
        assert!(matches!(with_param(&m, &src, "grid.size", 3.0), Err(ParamError::Unknown(_))));
        assert!(matches!(with_param(&m, &src, "ground.recovery", 2.0), Err(ParamError::OutOfRange(_))));
        assert!(matches!(with_param(&m, &src, "ground.stiffness", f64::NAN), Err(ParamError::NonFinite { .. })));
        let e = with_param(&m, &src, "ground.stiffness", 1e12).unwrap_err();
        assert!(matches!(e, ParamError::Unstable { .. }), "{e}");
        for p in LIVE_PARAMS {
            assert!(get(&m, p.name).is_ok(), "{}", p.name);
        }
    }
}
