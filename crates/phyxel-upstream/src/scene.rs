//! The scene description: a mass-interaction model as data (TOML), in
//! physical units (kg, m, s, N/m, N·s/m) like the DPCM's presets. Masses
//! come one by one, as generated bodies, or from emitters; interactions are
//! explicit links, thresholded pairwise rules between groups (found with a
//! spatial hash at run time), drivers on scripted paths and the gesture.

use phyxel::markers::script::PathSpec;
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    #[serde(default)]
    pub name: String,
    #[serde(default)]
    pub description: String,
    /// 2: masses move in the DPCM's plane (x, y) and become 2D markers;
    /// 3: x, y and the height z, 3D markers.
    pub dims: u8,
    /// The built-in DPCM preset this scene is made to be coated by (its
    /// coordinates are that preset's world units).
    #[serde(default)]
    pub pairing: Option<String>,
    pub time: Time,
    #[serde(default)]
    pub fields: Fields,
    #[serde(default, rename = "mass")]
    pub masses: Vec<MassSpec>,
    #[serde(default, rename = "body")]
    pub bodies: Vec<BodySpec>,
    #[serde(default, rename = "emitter")]
    pub emitters: Vec<EmitterSpec>,
    #[serde(default, rename = "link")]
    pub links: Vec<LinkSpec>,
    #[serde(default, rename = "pairwise")]
    pub pairwise: Vec<PairwiseSpec>,
    #[serde(default, rename = "driver")]
    pub drivers: Vec<DriverSpec>,
    #[serde(default)]
    pub gesture: Option<GestureSpec>,
    #[serde(default)]
    pub markers: MarkerSpec,
    /// Masses that feel the coat (a two-way coupling; none by default, the
    /// paper's chain is one-way).
    #[serde(default)]
    pub coupling: Option<CouplingSpec>,
}

/// A two-way coupling (docs/upstream.md#two-way-coupling): each step the
/// reaction the phyxels exert on a coupled mass's marker (newtons, along
/// the plane's normal, `z`) times `gain` is added to the mass's forces.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CouplingSpec {
    #[serde(default = "one")]
    pub gain: f64,
    /// Mass names or group names (a body's masses are its group); every
    /// one must be a marker.
    pub masses: Vec<String>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Time {
    /// Step in seconds (the paper's models run at gesture rate, ≥ 1 kHz).
    pub step: f64,
}

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Fields {
    /// Acceleration on every mobile mass (m/s²).
    #[serde(default)]
    pub gravity: [f64; 3],
    /// Acceleration of emitted masses, fading with their age (hot smoke rising).
    #[serde(default)]
    pub buoyancy: [f64; 3],
    /// Time constant (s) of that fading; 0 keeps it constant.
    #[serde(default)]
    pub buoyancy_decay: f64,
    /// Linear drag towards the wind's velocity (N·s/m per mass).
    #[serde(default)]
    pub drag: f64,
    #[serde(default)]
    pub wind: Wind,
    /// A half-space the masses rest on (the ground under a creature, a seabed).
    #[serde(default)]
    pub floor: Option<Floor>,
}

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Wind {
    /// Uniform wind velocity (m/s).
    #[serde(default)]
    pub velocity: [f64; 3],
    /// Amplitude (m/s) of a divergence-free swirl added to it.
    #[serde(default)]
    pub swirl: f64,
    /// Size (m) of the swirl's eddies.
    #[serde(default = "one")]
    pub wavelength: f64,
    /// Seconds for the swirl to change.
    #[serde(default = "one")]
    pub period: f64,
    #[serde(default)]
    pub seed: u64,
}

fn one() -> f64 {
    1.0
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Floor {
    /// Height of the floor: z in 3D, y in 2D.
    pub height: f64,
    pub stiffness: f64,
    #[serde(default)]
    pub viscosity: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MassSpec {
    pub name: String,
    /// 2 or 3 numbers (a 2D scene ignores z).
    pub position: Vec<f64>,
    #[serde(default = "one")]
    pub mass: f64,
    /// A fixed point: it never moves.
    #[serde(default)]
    pub fixed: bool,
    #[serde(default)]
    pub group: Option<String>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Shape {
    /// `count[0]` masses in a line along x, `size[0]` long.
    Chain,
    /// `count[0]` masses on a circle of diameter `size[0]`.
    Ring,
    /// A `count[0] × count[1]` lattice `size` across (links along both axes and diagonals).
    Grid,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BodySpec {
    /// Masses are named `<name>.<k>` (k from 0, row by row for grids).
    pub name: String,
    pub shape: Shape,
    pub center: Vec<f64>,
    pub size: [f64; 2],
    pub count: [usize; 2],
    /// Rotation about the vertical axis (degrees).
    #[serde(default)]
    pub angle: f64,
    /// Each mass's mass (kg).
    #[serde(default = "one")]
    pub mass: f64,
    /// Visco-elastic links between neighbouring masses of the body (rest
    /// length: the initial distance).
    #[serde(default)]
    pub stiffness: f64,
    #[serde(default)]
    pub viscosity: f64,
    /// Group (default: the body's name).
    #[serde(default)]
    pub group: Option<String>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EmitterSpec {
    pub group: String,
    /// Centre of the emitting region and its half-size along each axis.
    pub position: Vec<f64>,
    #[serde(default)]
    pub spread: Vec<f64>,
    /// Initial velocity (m/s) and its random spread.
    #[serde(default)]
    pub velocity: Vec<f64>,
    #[serde(default)]
    pub velocity_spread: Vec<f64>,
    /// Masses per second.
    pub rate: f64,
    /// Seconds a mass lives (0: until `kill_below`).
    #[serde(default)]
    pub lifetime: f64,
    /// A mass vanishes below this height (z in 3D, y in 2D).
    #[serde(default)]
    pub kill_below: Option<f64>,
    #[serde(default = "one")]
    pub mass: f64,
    /// At most this many alive at once.
    #[serde(default = "max_default")]
    pub max: usize,
    #[serde(default)]
    pub seed: u64,
}

fn max_default() -> usize {
    10_000
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum LinkKind {
    /// `−k(d − l)` along the link.
    Spring,
    /// `−z·ḋ` along the link.
    Damper,
    /// Spring and damper.
    ViscoElastic,
    /// Visco-elastic while closer than `threshold`, nothing beyond (contact).
    Conditional,
    /// Visco-elastic until stretched past `break_at`, then gone for good.
    Breakable,
    /// `−k(d − l) − k3(d − l)³`, plus damping.
    Nonlinear,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinkSpec {
    pub a: String,
    pub b: String,
    pub kind: LinkKind,
    #[serde(default)]
    pub stiffness: f64,
    #[serde(default)]
    pub viscosity: f64,
    /// Rest length (default: the initial distance).
    #[serde(default)]
    pub length: Option<f64>,
    #[serde(default)]
    pub threshold: Option<f64>,
    #[serde(default)]
    pub break_at: Option<f64>,
    #[serde(default)]
    pub cubic: f64,
}

/// A conditional visco-elastic interaction between every pair of masses of
/// groups `a` and `b` closer than `threshold` (the paper's "viscous
/// interactions with spatial thresholds").
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PairwiseSpec {
    pub a: String,
    pub b: String,
    pub threshold: f64,
    #[serde(default)]
    pub stiffness: f64,
    #[serde(default)]
    pub viscosity: f64,
    /// Rest length (default: the threshold, so the spring only pushes apart).
    #[serde(default)]
    pub length: Option<f64>,
}

/// A point moving on a scripted path, tied to a mass (a tug, a vehicle's
/// engine). `z` of the path gives its height in 3D scenes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DriverSpec {
    pub mass: String,
    pub path: PathSpec,
    pub stiffness: f64,
    #[serde(default)]
    pub viscosity: f64,
}

/// The gesture: a point driven by a device (mouse, OSC/UDP bridge) or by
/// its default path, tied by a visco-elastic link to a mass, as a haptic
/// device drives such models.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GestureSpec {
    pub mass: String,
    pub stiffness: f64,
    #[serde(default)]
    pub viscosity: f64,
    /// The motion when no device drives the gesture.
    #[serde(default)]
    pub path: Option<PathSpec>,
}

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MarkerSpec {
    /// Masses of these groups are markers (default: every mobile mass).
    #[serde(default)]
    pub groups: Vec<String>,
    /// Marker radius R (default: the DPCM preset's).
    #[serde(default)]
    pub radius: Option<f32>,
}

#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    #[error("cannot read {path}: {err}")]
    Io { path: String, err: std::io::Error },
    #[error("{source_name}:{line}: {message}")]
    Syntax { source_name: String, line: usize, message: String },
    #[error("{source_name}: `{key}` {message}")]
    Invalid { source_name: String, key: String, message: String },
    #[error("no built-in scene named '{name}' (built-in: {built_in})")]
    Unknown { name: String, built_in: String },
}

impl Scene {
    pub fn from_toml(text: &str, source_name: &str) -> Result<Scene, SceneError> {
        let mut s: Scene = toml::from_str(text).map_err(|e| SceneError::Syntax {
            source_name: source_name.into(),
            line: e.span().map_or(1, |sp| text[..sp.start].matches('\n').count() + 1),
            message: e.message().trim().to_string(),
        })?;
        if s.name.is_empty() {
            s.name = source_name.trim_end_matches(".toml").rsplit('/').next().unwrap_or("").to_string();
        }
        if let Err((key, message)) = s.check() {
            return Err(SceneError::Invalid { source_name: source_name.into(), key, message });
        }
        Ok(s)
    }

    fn check(&self) -> Result<(), (String, String)> {
        let bad = |k: &str, m: String| Err((k.to_string(), m));
        if self.dims != 2 && self.dims != 3 {
            return bad("dims", format!("must be 2 or 3, got {}", self.dims));
        }
        if !(self.time.step > 0.0 && self.time.step <= 0.1) {
            return bad("time.step", format!("must be in (0, 0.1] s, got {}", self.time.step));
        }
        let pos_ok = |p: &[f64]| (p.len() == 2 || p.len() == 3) && p.iter().all(|v| v.is_finite());
        let nonneg = |v: f64| v >= 0.0 && v.is_finite();
        for (k, m) in self.masses.iter().enumerate() {
            if !pos_ok(&m.position) {
                return bad(&format!("mass[{k}].position"), "must be 2 or 3 finite numbers".into());
            }
            if !(m.mass > 0.0 && m.mass.is_finite()) {
                return bad(&format!("mass[{k}].mass"), format!("must be > 0 kg, got {}", m.mass));
            }
        }
        for (k, b) in self.bodies.iter().enumerate() {
            if !pos_ok(&b.center) {
                return bad(&format!("body[{k}].center"), "must be 2 or 3 finite numbers".into());
            }
            let need = if b.shape == Shape::Grid { [2, 2] } else { [2, 1] };
            if b.count[0] < need[0] || b.count[1] < need[1] || b.count[0] * b.count[1] > 100_000 {
                return bad(&format!("body[{k}].count"), format!("{:?} needs count ≥ {need:?}", b.shape));
            }
            if !(b.mass > 0.0) || !nonneg(b.stiffness) || !nonneg(b.viscosity) {
                return bad(&format!("body[{k}]"), "mass must be > 0, stiffness and viscosity ≥ 0".into());
            }
        }
        for (k, e) in self.emitters.iter().enumerate() {
            if !pos_ok(&e.position) {
                return bad(&format!("emitter[{k}].position"), "must be 2 or 3 finite numbers".into());
            }
            if !(e.rate > 0.0 && e.rate.is_finite()) || !nonneg(e.lifetime) || !(e.mass > 0.0) {
                return bad(&format!("emitter[{k}]"), "rate and mass must be > 0, lifetime ≥ 0".into());
            }
            if e.lifetime == 0.0 && e.kill_below.is_none() {
                return bad(
                    &format!("emitter[{k}].lifetime"),
                    "or kill_below is needed, or masses live forever".into(),
                );
            }
        }
        for (k, l) in self.links.iter().enumerate() {
            if !nonneg(l.stiffness) || !nonneg(l.viscosity) || !l.cubic.is_finite() {
                return bad(&format!("link[{k}]"), "stiffness and viscosity must be ≥ 0".into());
            }
            if l.kind == LinkKind::Conditional && !l.threshold.is_some_and(|t| t > 0.0) {
                return bad(&format!("link[{k}].threshold"), "a conditional link needs threshold > 0".into());
            }
            if l.kind == LinkKind::Breakable && !l.break_at.is_some_and(|t| t > 0.0) {
                return bad(&format!("link[{k}].break_at"), "a breakable link needs break_at > 0".into());
            }
        }
        for (k, p) in self.pairwise.iter().enumerate() {
            if !(p.threshold > 0.0 && p.threshold.is_finite()) || !nonneg(p.stiffness) || !nonneg(p.viscosity) {
                return bad(&format!("pairwise[{k}]"), "threshold must be > 0, stiffness and viscosity ≥ 0".into());
            }
        }
        for (k, d) in self.drivers.iter().enumerate() {
            if let Err((key, m)) = d.path.check() {
                return bad(&format!("driver[{k}].path.{key}"), m);
            }
        }
        if let Some(g) = &self.gesture {
            if let Some(Err((key, m))) = g.path.as_ref().map(PathSpec::check) {
                return bad(&format!("gesture.path.{key}"), m);
            }
        }
        Ok(())
    }
}
