//! Markers: as a source gives them ([`Marker`]) and as the kernels take
//! them ([`ActiveMarker`], the model's defaults filled in), and the sources
//! that produce them without outside input (scripted paths, CSV motion
//! files). The set the engine keeps each step is the reading pass's
//! (`crate::simulation::reading`).

pub mod csv;
pub mod script;

/// A marker as a source gives it, in world units. Per-marker parameters
/// override the model's marker defaults (physical units).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Marker {
    pub id: u32,
    pub x: f32,
    pub y: f32,
    /// World height; `None` for a 2D marker, which takes `zp + L0 + zm`.
    pub z: Option<f32>,
    pub radius: Option<f32>,
    pub stiffness: Option<f64>,
    pub viscosity: Option<f64>,
    pub flattening: Option<f32>,
}

impl Marker {
    pub fn new_2d(id: u32, x: f32, y: f32) -> Marker {
        Marker { id, x, y, z: None, radius: None, stiffness: None, viscosity: None, flattening: None }
    }
    pub fn new_3d(id: u32, x: f32, y: f32, z: f32) -> Marker {
        Marker { z: Some(z), ..Marker::new_2d(id, x, y) }
    }
    pub fn with_radius(mut self, r: f32) -> Marker {
        self.radius = Some(r);
        self
    }

    /// The parameters this marker carries.
    pub fn params(&self) -> MarkerParams {
        MarkerParams {
            radius: self.radius,
            stiffness: self.stiffness,
            viscosity: self.viscosity,
            flattening: self.flattening,
        }
    }

    /// Whether it carries any parameter of its own.
    pub fn has_params(&self) -> bool {
        !self.params().is_empty()
    }
}

/// A marker's own interaction parameters, each optional: what a source
/// sends beside a position, or what a sources file gives a source's markers
/// (docs/model.md#markers--defaults-of-the-marker-interaction). Units are the model's: R in world units, Km in
/// N/m, Zm in N·s/m, f dimensionless.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MarkerParams {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub radius: Option<f32>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stiffness: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub viscosity: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub flattening: Option<f32>,
}

impl MarkerParams {
    /// The parameter names, as every format spells them.
    pub const NAMES: [&'static str; 4] = ["radius", "stiffness", "viscosity", "flattening"];

    pub fn is_empty(&self) -> bool {
        *self == MarkerParams::default()
    }

    /// The value named `name` (one of [`MarkerParams::NAMES`]).
    pub fn get(&self, name: &str) -> Option<f64> {
        match name {
            "radius" => self.radius.map(f64::from),
            "stiffness" => self.stiffness,
            "viscosity" => self.viscosity,
            "flattening" => self.flattening.map(f64::from),
            _ => None,
        }
    }

    /// Set the value named `name`; `false` for a name that is not a parameter.
    pub fn set(&mut self, name: &str, v: Option<f64>) -> bool {
        match name {
            "radius" => self.radius = v.map(|v| v as f32),
            "stiffness" => self.stiffness = v,
            "viscosity" => self.viscosity = v,
            "flattening" => self.flattening = v.map(|v| v as f32),
            _ => return false,
        }
        true
    }

    /// Refuse what the model cannot take: R and f must be finite and > 0,
    /// Km and Zm finite and ≥ 0. The error names the parameter.
    pub fn validate(&self) -> Result<(), String> {
        let positive = |n: &str, v: Option<f64>| match v {
            Some(v) if !(v.is_finite() && v > 0.0) => Err(format!("marker {n} must be finite and > 0, got {v}")),
            _ => Ok(()),
        };
        let non_negative = |n: &str, v: Option<f64>| match v {
            Some(v) if !(v.is_finite() && v >= 0.0) => Err(format!("marker {n} must be finite and ≥ 0, got {v}")),
            _ => Ok(()),
        };
        positive("radius", self.get("radius"))?;
        non_negative("stiffness", self.stiffness)?;
        non_negative("viscosity", self.viscosity)?;
        positive("flattening", self.get("flattening"))
    }

    /// Give `m` the parameters it does not carry itself: what a marker
    /// sends wins over a table's values.
    pub fn fill(&self, m: &mut Marker) {
        m.radius = m.radius.or(self.radius);
        m.stiffness = m.stiffness.or(self.stiffness);
        m.viscosity = m.viscosity.or(self.viscosity);
        m.flattening = m.flattening.or(self.flattening);
    }
}

/// A marker as the simulation pass sees it: position at n and n−1 and
/// per-step coefficients.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActiveMarker {
    pub id: u32,
    pub p: [f32; 3],
    pub prev: [f32; 3],
    /// Distance threshold R (world units).
    pub radius: f32,
    /// Per-step stiffness Km.
    pub km: f32,
    /// Per-step viscosity Zm.
    pub zm: f32,
    /// Flattening f.
    pub flattening: f32,
}

impl ActiveMarker {
    /// The marker's height velocity, `z[n] − z[n−1]`.
    pub fn dz(&self) -> f32 {
        self.p[2] - self.prev[2]
    }
}

/// What a marker feels (docs/model.md#what-a-marker-feels), computed by the
/// backends (`crate::simulation::reaction`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Reaction {
    /// The marker's id (as its source gave it).
    pub id: u32,
    /// The force the phyxels exert on the marker along the plane's normal,
    /// in newtons: minus the sum of the marker forces it applied, each a
    /// per-step force times m/Tech². Positive pushes the marker up, away
    /// from the plane.
    pub force: f32,
    /// The deepest penetration, `max(R − d)` over the phyxels it touches
    /// (world units; `d` is the flattened distance of the law), 0 when none.
    pub depth: f32,
    /// How many phyxel tips are within R (`d < R`).
    pub contacts: u32,
}

/// Anything that says where the markers are at a time: a script, a motion
/// file, a network source, an upstream scene.
pub trait MarkerSource {
    /// The markers at time `t` (seconds since the start), into `out` (cleared first).
    fn markers_at(&mut self, t: f64, out: &mut Vec<Marker>);
    /// Whether the source feels the coat (a two-way coupling,
    /// docs/upstream.md#two-way-coupling): a session then steps it one
    /// step at a time and hands it what its markers felt after each.
    fn feels(&self) -> bool {
        false
    }
    /// What its markers felt in the last step (their own ids, sorted by id).
    fn feel(&mut self, _felt: &[Reaction]) {}
    /// The simulation was reset: forget the markers received so far (a
    /// network source's last frame), so that they stop pressing until
    /// the sender speaks again.
    fn forget(&mut self) {}
}
