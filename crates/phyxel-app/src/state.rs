//! What the application shows and edits, apart from any drawing: the mode,
//! the model and its stability, the look, the transport, the stroke (engraving by hand), the
//! calibration. Every edit goes through here, so the tests can drive the
//! app without a window; the UI only reads this and calls its methods.

use crate::history::{Change, History};
use phyxel::coefficients::{Coefficients, Stability};
use phyxel::model::{params, presets, GroundLaw, Model, Origin, TopologyKind};
use phyxel::output::ColorMap;
use phyxel::pacing::Pacing;
use phyxel::Marker;
use phyxel_gpu::render::{Look, Palette, RenderMode};
use serde::{Deserialize, Serialize};

/// The two modes of the paper's §7.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum AppMode {
    /// The simulation running, every parameter tuned live (§7.2).
    #[default]
    Simulation,
    /// The grid placed against the markers in 3D (§7.1).
    Calibration,
}

/// The colouring of the colour-map mode: a named map, or a two-colour
/// axis. Written in a scene file as the map's name or `axis`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(try_from = "String", into = "String")]
pub enum Colouring {
    Map(ColorMap),
    Axis,
}

impl Colouring {
    /// Every choice, in the order the app lists them.
    pub fn all() -> impl Iterator<Item = Colouring> {
        ColorMap::ALL.into_iter().map(Colouring::Map).chain([Colouring::Axis])
    }

    pub fn name(self) -> &'static str {
        match self {
            Colouring::Map(m) => m.name(),
            Colouring::Axis => "axis",
        }
    }
}

impl TryFrom<String> for Colouring {
    type Error = String;
    fn try_from(s: String) -> Result<Colouring, String> {
        match s.as_str() {
            "axis" => Ok(Colouring::Axis),
            _ => s.parse().map(Colouring::Map).map_err(|e: phyxel::output::look::UnknownName| format!("{e}, or axis")),
        }
    }
}

impl From<Colouring> for String {
    fn from(c: Colouring) -> String {
        c.name().into()
    }
}

/// The look of the view, as saved in a scene file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LookSettings {
    pub mode: RenderMode,
    /// A named colour map, or `axis` for the two colours below.
    pub colormap: Colouring,
    /// The two-colour axis (low, high), RGB 0–255.
    pub axis: [[u8; 3]; 2],
    /// ± deformation shown; 0 sets it from the field.
    pub range: f32,
    pub light: [f32; 3],
    pub camera: [f32; 3],
    /// Markers drawn as spheres of their radius.
    pub overlay: bool,
}

impl Default for LookSettings {
    fn default() -> Self {
        LookSettings::from_look(&Look { range: 0.0, ..Look::default() })
    }
}

impl LookSettings {
    fn from_look(l: &Look) -> LookSettings {
        let (colormap, axis) = match l.palette {
            Palette::Named(m) => (Colouring::Map(m), [[255, 255, 255], [0, 0, 0]]),
            Palette::Axis(lo, hi) => (Colouring::Axis, [lo, hi]),
        };
        LookSettings {
            mode: l.mode,
            colormap,
            axis,
            range: l.range,
            light: l.light,
            camera: l.camera,
            overlay: l.overlay,
        }
    }

    /// A preset's preview hints over the defaults ([`Look::for_preview`]).
    pub fn for_model(m: &Model) -> LookSettings {
        LookSettings::from_look(&Look::for_preview(&m.preview))
    }

    /// The renderer's look (the range as given; the view fills in an automatic one).
    pub fn look(&self) -> Look {
        let palette = match self.colormap {
            Colouring::Map(c) => Palette::Named(c),
            Colouring::Axis => Palette::Axis(self.axis[0], self.axis[1]),
        };
        let mut look = Look { palette, range: self.range, overlay: self.overlay, ..Look::default() };
        look.set_mode(self.mode);
        look.light = self.light;
        look.camera = self.camera;
        look
    }
}

/// The mouse or pen as a stroke: drag to engrave by hand.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct StrokeSettings {
    pub enabled: bool,
    /// The marker's radius R (world units); the wheel changes it.
    pub radius: f32,
    /// How deep the marker presses at full pressure (world units); shift + wheel.
    pub depth: f32,
}

impl Default for StrokeSettings {
    fn default() -> Self {
        StrokeSettings { enabled: true, radius: 0.0, depth: 0.0 }
    }
}

/// The id a stroke's marker takes: the session's.
pub use phyxel_session::sources::STROKE_ID;

/// What an edit of the model came to.
#[derive(Debug, Clone, PartialEq)]
pub enum Edit {
    /// Applied; the coefficients to hand to the simulation.
    Applied(Box<Coefficients>),
    /// Refused: the model would be unstable. Kept in `pending` until confirmed or dropped.
    Unstable(String),
    /// Refused: a value out of its range, or a model that cannot be built.
    Invalid(String),
}

/// An edit held back because it would make the model unstable.
#[derive(Debug, Clone, PartialEq)]
pub struct Pending {
    pub what: String,
    pub model: Model,
    pub why: String,
}

/// Everything the app shows and edits.
#[derive(Debug, Clone)]
pub struct AppState {
    pub mode: AppMode,
    /// The preset (or file) the model came from.
    pub preset: String,
    pub model: Model,
    pub source: Origin,
    /// The model's stability, kept current with every edit.
    pub stability: Stability,
    pub look: LookSettings,
    pub paused: bool,
    /// How fast the simulation runs against the wall clock (the session's pacing).
    pub speed: Pacing,
    pub stroke: StrokeSettings,
    /// An unstable edit awaiting "apply anyway".
    pub pending: Option<Pending>,
    /// Which variant of a `[compare]` preset the view shows.
    pub variant: usize,
    /// The model as the preset or scene file gave it: each parameter's default.
    pub original: Model,
    /// Undo and redo of the edits since.
    pub history: History,
}

impl AppState {
    /// The state for a preset (a built-in name or a TOML file).
    pub fn new(preset: &str) -> anyhow::Result<AppState> {
        let (model, source) = presets::resolve(preset)?;
        // the one stability rule (the app opens no unstable file; its edits are held instead)
        let (coef, _) = phyxel_session::open::checked(&model, &source, phyxel_session::open::Force::never())?;
        let mut s = AppState {
            mode: AppMode::Simulation,
            preset: preset.to_string(),
            look: LookSettings::for_model(&model),
            stability: coef.stability(),
            original: model.clone(),
            model,
            source,
            paused: false,
            speed: Pacing::default(),
            stroke: StrokeSettings::default(),
            pending: None,
            variant: 0,
            history: History::default(),
        };
        s.fit_stroke();
        Ok(s)
    }

    /// Switch to another preset: a new model, its look; the mode and the transport stay.
    pub fn load_preset(&mut self, preset: &str) -> anyhow::Result<Coefficients> {
        let (model, source) = presets::resolve(preset)?;
        self.load_model(preset, model, source)
    }

    /// Take a model (from a preset or a scene file).
    pub fn load_model(&mut self, name: &str, model: Model, source: Origin) -> anyhow::Result<Coefficients> {
        let (coef, _) = phyxel_session::open::checked(&model, &source, phyxel_session::open::Force::never())?;
        self.preset = name.to_string();
        self.look = LookSettings::for_model(&model);
        self.stability = coef.stability();
        self.original = model.clone();
        self.model = model;
        self.source = source;
        self.pending = None;
        self.variant = 0;
        self.history.clear();
        self.fit_stroke();
        self.coefficients()
    }

    pub fn set_mode(&mut self, mode: AppMode) {
        self.mode = mode;
    }

    /// The model the simulation runs: the chosen variant of a `[compare]` preset.
    pub fn running_model(&self) -> Model {
        match self.model.variants() {
            Ok(v) if v.len() > 1 => v[self.variant.min(v.len() - 1)].1.clone(),
            _ => self.model.clone(),
        }
    }

    /// The coefficients of the running model.
    pub fn coefficients(&self) -> anyhow::Result<Coefficients> {
        Ok(Coefficients::new(&self.running_model(), &self.source)?)
    }

    /// A live parameter's value (see `phyxel::model::params::LIVE_PARAMS`).
    pub fn param(&self, name: &str) -> f64 {
        params::get(&self.model, name).unwrap_or(f64::NAN)
    }

    /// Set a live parameter: applied when the model stays stable, else held
    /// in `pending` with the reason (the UI warns before anything changes).
    pub fn set_param(&mut self, name: &str, value: f64) -> Edit {
        match params::set(&self.model, name, value) {
            Ok(m) => self.edit_model(name, |into| *into = m),
            Err(e) => Edit::Invalid(e.to_string()),
        }
    }

    /// A live parameter a source changed (already checked and running): the
    /// edited model shows it. Not an edit of the history: the source made it.
    pub fn take_live(&mut self, name: &str, value: f64) {
        if let Ok(m) = params::set(&self.model, name, value) {
            if let Ok(c) = Coefficients::new(&m, &self.source) {
                self.stability = c.stability();
            }
            self.model = m;
        }
    }

    /// Any other edit of the model (ground law, topology, calibration, …),
    /// checked like a file: range, then stability.
    pub fn edit_model(&mut self, what: &str, f: impl FnOnce(&mut Model)) -> Edit {
        let mut m = self.model.clone();
        f(&mut m);
        if let Err(e) = m.validate() {
            return Edit::Invalid(e);
        }
        match Coefficients::new(&m, &self.source) {
            Err(e) => Edit::Invalid(e.to_string()),
            Ok(c) if !c.stability().is_stable() => self.hold(what.to_string(), m, c.stability().refusal()),
            Ok(_) => self.commit(what, m),
        }
    }

    /// A live parameter's value in the model as loaded (its "reset" value).
    pub fn default_param(&self, name: &str) -> f64 {
        params::get(&self.original, name).unwrap_or(f64::NAN)
    }

    /// Put a live parameter back to its value in the model as loaded.
    pub fn reset_param(&mut self, name: &str) -> Edit {
        // its own step of the history, even right after an edit of the same value
        match params::set(&self.model, name, self.default_param(name)) {
            Ok(m) => self.edit_model(&format!("{name} (reset)"), |into| *into = m),
            Err(e) => Edit::Invalid(e.to_string()),
        }
    }

    /// Go back one edit of the model (Ctrl+Z); `None` when there is none.
    /// (A source's mapping is undone by the app's core, which holds the sources.)
    pub fn undo(&mut self) -> Option<Edit> {
        self.walk_history(false)
    }

    /// Do again the edit last undone (Ctrl+Shift+Z).
    pub fn redo(&mut self) -> Option<Edit> {
        self.walk_history(true)
    }

    fn walk_history(&mut self, redo: bool) -> Option<Edit> {
        let now = Change::Model(Box::new(self.model.clone()));
        let present = |c: &Change| matches!(c, Change::Model(_)).then(|| now.clone());
        let (_, c) = if redo { self.history.redo(present) } else { self.history.undo(present) }?;
        self.restore(c)
    }

    /// Take back a model the history gave.
    pub fn restore(&mut self, c: Change) -> Option<Edit> {
        match c {
            Change::Model(m) => Some(self.replace(*m)),
            Change::Mapping { .. } => None,
        }
    }

    pub fn set_ground_law(&mut self, law: GroundLaw) -> Edit {
        self.edit_model("ground.law", |m| m.ground.law = law)
    }

    pub fn set_topology(&mut self, t: TopologyKind) -> Edit {
        self.edit_model("neighbours.topology", |m| {
            m.neighbours.topology = t;
            match t {
                TopologyKind::Radius if m.neighbours.radius.is_none() => m.neighbours.radius = Some(2.0),
                TopologyKind::Stochastic => {
                    m.neighbours.probability.get_or_insert(0.5);
                    m.neighbours.base.get_or_insert(TopologyKind::Moore);
                }
                TopologyKind::Custom if m.neighbours.stencil.is_none() => {
                    m.neighbours.stencil = Some(vec![[1.0, 0.0, 1.0], [0.0, 1.0, 1.0]]);
                }
                _ => {}
            }
        })
    }

    /// Apply the held unstable edit anyway (the user confirmed).
    pub fn apply_pending(&mut self) -> Option<Edit> {
        let p = self.pending.take()?;
        Some(self.commit(&p.what, p.model))
    }

    /// Drop the held edit.
    pub fn drop_pending(&mut self) {
        self.pending = None;
    }

    /// Calibration: move the grid by (dx, dy) world units.
    pub fn move_grid(&mut self, dx: f32, dy: f32) -> Edit {
        self.edit_model("grid.origin", |m| {
            m.grid.origin[0] += dx;
            m.grid.origin[1] += dy;
        })
    }

    /// Calibration: drag corner `corner` (0: the origin's, then counter-
    /// clockwise) towards world point `to`, the opposite corner fixed; the
    /// extent scales uniformly (square phyxels stay square) by the pointer's
    /// position along the diagonal.
    pub fn resize_grid_from(&mut self, corner: usize, to: [f32; 2]) -> Edit {
        let g = &self.model.grid;
        let e = g.extent();
        let at = |k: usize| {
            let (fx, fy) = [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)][k % 4];
            [g.origin[0] + fx * e[0], g.origin[1] + fy * e[1]]
        };
        let (c, opp) = (at(corner), at(corner + 2));
        let d = [c[0] - opp[0], c[1] - opp[1]];
        let k = ((to[0] - opp[0]) * d[0] + (to[1] - opp[1]) * d[1]) / (d[0] * d[0] + d[1] * d[1]).max(1e-30);
        let k = k.max(0.01);
        let ne = [e[0] * k, e[1] * k];
        let corner_now = [opp[0] + d[0] * k, opp[1] + d[1] * k];
        self.edit_model("grid.extent", |m| {
            m.grid.extent = Some(ne);
            m.grid.origin = [opp[0].min(corner_now[0]), opp[1].min(corner_now[1])];
        })
    }

    /// Calibration: scale the grid's extent by `k` about its centre.
    pub fn resize_grid(&mut self, k: f32) -> Edit {
        self.edit_model("grid.extent", |m| {
            let e = m.grid.extent();
            let c = [m.grid.origin[0] + 0.5 * e[0], m.grid.origin[1] + 0.5 * e[1]];
            let ne = [e[0] * k, e[1] * k];
            m.grid.extent = Some(ne);
            m.grid.origin = [c[0] - 0.5 * ne[0], c[1] - 0.5 * ne[1]];
        })
    }

    /// Calibration: the grid set to cover the markers' bounding box, with a
    /// margin of twice the largest radius, keeping the phyxels square.
    pub fn fit_to_markers(&mut self, markers: &[Marker]) -> Edit {
        if markers.is_empty() {
            return Edit::Invalid("no markers to fit: start a source first".into());
        }
        let r = markers.iter().map(|m| m.radius.unwrap_or(self.model.markers.radius)).fold(0.0f32, f32::max);
        let (mut lo, mut hi) = ([f32::INFINITY; 2], [f32::NEG_INFINITY; 2]);
        for m in markers {
            lo = [lo[0].min(m.x), lo[1].min(m.y)];
            hi = [hi[0].max(m.x), hi[1].max(m.y)];
        }
        let margin = 2.0 * r;
        let (w, h) = (self.model.grid.width() as f32, self.model.grid.height() as f32);
        let need = [(hi[0] - lo[0]) + 2.0 * margin, (hi[1] - lo[1]) + 2.0 * margin];
        let pitch = (need[0] / w).max(need[1] / h).max(1e-6);
        let e = [pitch * w, pitch * h];
        let c = [0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1])];
        self.edit_model("grid", |m| {
            m.grid.extent = Some(e);
            m.grid.origin = [c[0] - 0.5 * e[0], c[1] - 0.5 * e[1]];
        })
    }

    /// The stroke's marker under a grid position given as fractions (0–1,
    /// y up), pressed with `pressure` (0–1).
    pub fn stroke_marker(&self, fx: f32, fy: f32, pressure: f32) -> Marker {
        let g = &self.model.grid;
        let e = g.extent();
        let (x, y) = (g.origin[0] + fx * e[0], g.origin[1] + fy * e[1]);
        let surface = g.plane + self.model.ground.rest_length;
        let z = surface + self.stroke.radius - self.stroke.depth * pressure.clamp(0.0, 1.0);
        Marker::new_3d(STROKE_ID, x, y, z).with_radius(self.stroke.radius)
    }

    /// Grow or shrink the stroke's radius (the wheel), or its depth (shift).
    pub fn scale_stroke(&mut self, steps: f32, depth: bool) {
        let k = 1.1f32.powf(steps);
        let pitch = self.model.grid.pitch()[0];
        if depth {
            self.stroke.depth = (self.stroke.depth * k).clamp(0.1 * pitch, self.stroke.radius * 2.0);
        } else {
            self.stroke.radius = (self.stroke.radius * k).clamp(pitch, 0.5 * self.model.grid.extent()[0]);
        }
    }

    /// Pressing one step further into the surface each way is enough for a
    /// marker of R: start at the model's radius, half of it deep.
    fn fit_stroke(&mut self) {
        let r = self.model.markers.radius.max(2.0 * self.model.grid.pitch()[0]);
        self.stroke.radius = r;
        self.stroke.depth = 0.5 * r;
    }

    /// Take an edited model, remembering the one before for undo.
    fn commit(&mut self, what: &str, m: Model) -> Edit {
        let before = self.model.clone();
        let e = self.replace(m);
        // recorded when the model was taken (replace keeps it otherwise) and changed
        if before != self.model {
            self.history.record(what, Change::Model(Box::new(before)));
        }
        e
    }

    /// Take a model as it is (an edit checked, or one the history gives back).
    fn replace(&mut self, m: Model) -> Edit {
        match Coefficients::new(&m, &self.source) {
            Ok(c) => {
                self.stability = c.stability();
                let grid_kept = m.grid.size == self.model.grid.size;
                self.model = m;
                self.pending = None;
                if !grid_kept {
                    self.fit_stroke();
                }
                match self.coefficients() {
                    Ok(c) => Edit::Applied(Box::new(c)),
                    Err(e) => Edit::Invalid(e.to_string()),
                }
            }
            Err(e) => Edit::Invalid(e.to_string()),
        }
    }

    fn hold(&mut self, what: String, model: Model, why: String) -> Edit {
        self.pending = Some(Pending { what, model, why: why.clone() });
        Edit::Unstable(why)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn state() -> AppState {
        AppState::new("ripples").unwrap()
    }

    #[test]
    fn starts_in_simulation_mode_on_the_preset_with_its_look() {
        let s = AppState::new("lake-boats").unwrap();
        assert_eq!(s.mode, AppMode::Simulation);
        assert_eq!(s.look.mode, RenderMode::Water);
        assert!(s.stability.is_stable());
        assert!(s.stroke.radius > 0.0 && s.stroke.depth > 0.0);
    }

    #[test]
    fn mode_switches_keep_the_model() {
        let mut s = state();
        let m = s.model.clone();
        s.set_mode(AppMode::Calibration);
        assert_eq!(s.mode, AppMode::Calibration);
        s.set_mode(AppMode::Simulation);
        assert_eq!((s.mode, &s.model), (AppMode::Simulation, &m));
    }

    #[test]
    fn a_stable_parameter_edit_applies_at_once() {
        let mut s = state();
        let before = s.stability.margin;
        match s.set_param("neighbours.stiffness", 40000.0) {
            Edit::Applied(c) => assert!((c.links.kn - 0.04).abs() < 1e-6),
            e => panic!("{e:?}"),
        }
        assert_eq!(s.param("neighbours.stiffness"), 40000.0);
        assert!(s.stability.margin < before, "a stiffer link uses more of the margin");
    }

    #[test]
    fn an_unstable_edit_is_held_until_confirmed() {
        let mut s = state();
        let m = s.model.clone();
        match s.set_param("neighbours.stiffness", 1e7) {
            Edit::Unstable(why) => assert!(why.contains("neighbours.stiffness"), "{why}"),
            e => panic!("{e:?}"),
        }
        assert_eq!(s.model, m, "nothing changed yet");
        assert!(s.pending.is_some());
        s.drop_pending();
        assert!(s.pending.is_none() && s.model == m);
        // held again, then applied anyway
        s.set_param("neighbours.stiffness", 1e7);
        assert!(matches!(s.apply_pending(), Some(Edit::Applied(_))));
        assert_eq!(s.param("neighbours.stiffness"), 1e7);
        assert!(!s.stability.is_stable());
    }

    #[test]
    fn out_of_range_edits_are_refused() {
        let mut s = state();
        assert!(matches!(s.set_param("markers.radius", -1.0), Edit::Invalid(_)));
        assert!(matches!(s.set_param("nope", 1.0), Edit::Invalid(_)));
        assert!(s.pending.is_none());
    }

    #[test]
    fn loading_presets_replaces_the_model_and_look() {
        let mut s = state();
        s.set_mode(AppMode::Calibration);
        s.load_preset("loose-soil-tracks").unwrap();
        assert_eq!(s.model.name, "loose-soil-tracks");
        assert_eq!(s.look.mode, RenderMode::Bump);
        assert_eq!(s.mode, AppMode::Calibration, "the mode stays");
        s.load_preset("quantisation").unwrap();
        assert_eq!(s.running_model().storage.bits, 8, "a [compare] preset runs its first variant");
        s.variant = 1;
        assert_eq!(s.running_model().storage.bits, 32);
        assert!(s.load_preset("no-such-preset").is_err());
        assert_eq!(s.model.name, "quantisation", "a failed load changes nothing");
    }

    #[test]
    fn law_and_topology_switches() {
        let mut s = state();
        assert!(matches!(s.set_ground_law(GroundLaw::Plastic), Edit::Applied(_)));
        assert_eq!(s.model.ground.law, GroundLaw::Plastic);
        assert!(matches!(s.set_topology(TopologyKind::Stochastic), Edit::Applied(_)));
        assert_eq!(s.model.neighbours.probability, Some(0.5));
        assert!(matches!(s.set_topology(TopologyKind::Radius), Edit::Applied(_)));
    }

    #[test]
    fn calibration_moves_resizes_and_fits_the_grid() {
        let mut s = state();
        let o = s.model.grid.origin;
        s.move_grid(0.5, -0.25);
        assert_eq!(s.model.grid.origin, [o[0] + 0.5, o[1] - 0.25]);
        let e = s.model.grid.extent();
        s.resize_grid(2.0);
        assert_eq!(s.model.grid.extent(), [2.0 * e[0], 2.0 * e[1]]);
        let markers = [Marker::new_2d(1, 10.0, 10.0), Marker::new_2d(2, 12.0, 11.0)];
        assert!(matches!(s.fit_to_markers(&markers), Edit::Applied(_)));
        let (g, r) = (&s.model.grid, s.model.markers.radius);
        let e = g.extent();
        for m in &markers {
            assert!(m.x - 2.0 * r >= g.origin[0] - 1e-4 && m.x + 2.0 * r <= g.origin[0] + e[0] + 1e-4);
            assert!(m.y - 2.0 * r >= g.origin[1] - 1e-4 && m.y + 2.0 * r <= g.origin[1] + e[1] + 1e-4);
        }
        assert!((g.pitch()[0] - g.pitch()[1]).abs() < 1e-6, "square phyxels");
        assert!(matches!(s.fit_to_markers(&[]), Edit::Invalid(_)));
    }

    #[test]
    fn the_stroke_presses_at_the_pointer() {
        let mut s = state();
        let m = s.stroke_marker(0.5, 0.25, 1.0);
        let e = s.model.grid.extent();
        assert_eq!((m.id, m.x, m.y), (STROKE_ID, 0.5 * e[0], 0.25 * e[1]));
        let surface = s.model.grid.plane + s.model.ground.rest_length;
        assert!((m.z.unwrap() - (surface + s.stroke.radius - s.stroke.depth)).abs() < 1e-6);
        let r = s.stroke.radius;
        s.scale_stroke(2.0, false);
        assert!(s.stroke.radius > r);
        let light = s.stroke_marker(0.5, 0.5, 0.0);
        assert!((light.z.unwrap() - (surface + s.stroke.radius)).abs() < 1e-6, "no pressure: it only touches");
    }
}
