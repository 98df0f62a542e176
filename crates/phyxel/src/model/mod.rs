//! The model description: what a preset file says, in physical units.
//!
//! Everything here is plain data (serde). [`load`] parses and validates it
//! with errors that name the file, the key and the line;
//! [`crate::coefficients::Coefficients`] converts it once to the
//! dimensionless per-step coefficients of the CORDIS-ANIMA scheme that every
//! kernel runs.

mod load;
pub mod maps;
pub mod params;
pub mod presets;

pub use load::{available_memory, human_bytes, ModelError, Origin};

use serde::{Deserialize, Serialize};

use crate::markers::script::PathSpec;

/// A whole DPCM model: grid, time, ground, neighbours, markers, boundary,
/// maps and (optionally) scripted marker paths.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Model {
    /// Short name (defaults to the file stem).
    #[serde(default)]
    pub name: String,
    /// One paragraph saying what the preset shows.
    #[serde(default)]
    pub description: String,
    pub grid: Grid,
    #[serde(default)]
    pub time: Time,
    #[serde(default)]
    pub ground: Ground,
    #[serde(default)]
    pub neighbours: Neighbours,
    #[serde(default)]
    pub markers: MarkerDefaults,
    #[serde(default)]
    pub boundary: Boundary,
    #[serde(default)]
    pub maps: Maps,
    /// How heights are stored between steps (float32, or quantised as in the paper's Fig. 6).
    #[serde(default)]
    pub storage: Storage,
    /// How a volume's phyxels move (docs/model.md#volumes-the-3d-dpcm).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub volume: Option<VolumeSection>,
    /// How previews of this preset look best (the CLI's defaults).
    #[serde(default)]
    pub preview: Preview,
    /// How the model sounds: its listening points and channels (docs/audio.md).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub audio: Option<AudioSection>,
    /// The upstream scene (`smoke`, `boats`, …) whose markers this preset is
    /// made for: `run` and `render` step it when no other source is given.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub upstream: Option<String>,
    /// Variants of this model shown side by side (one key, several values).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub compare: Option<Compare>,
    /// Scripted marker paths, so a preset runs without outside input.
    #[serde(default, rename = "path", skip_serializing_if = "Vec::is_empty")]
    pub paths: Vec<PathSpec>,
}

/// Grid size and its calibration in the world (docs/model.md: phyxel (i, j) sits at
/// `(x0 + (i + 0.5)·dx, y0 + (j + 0.5)·dy, zp)`). A third size makes a
/// volume (docs/model.md#volumes-the-3d-dpcm).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "GridText", into = "GridText")]
pub struct Grid {
    /// `[W, H]` in phyxels.
    pub size: [usize; 2],
    /// World position `(x0, y0)` of the grid's corner.
    pub origin: [f32; 2],
    /// World width and height of the grid. Defaults to one world unit per phyxel.
    pub extent: Option<[f32; 2]>,
    /// Height `zp` of the phyxels' fixed points (a volume's top layer).
    pub plane: f32,
    /// A volume's layers D (`size`'s third value); `None` for the 2D coat.
    pub depth: Option<usize>,
    /// A volume's world thickness d (`extent`'s third value); one unit per layer when absent.
    pub thickness: Option<f32>,
}

/// `[grid]` as written: `size` and `extent` take two values for a coat, three for a volume.
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct GridText {
    size: Vec<usize>,
    #[serde(default)]
    origin: [f32; 2],
    #[serde(default, skip_serializing_if = "Option::is_none")]
    extent: Option<Vec<f32>>,
    #[serde(default)]
    plane: f32,
}

impl TryFrom<GridText> for Grid {
    type Error = String;
    fn try_from(g: GridText) -> Result<Grid, String> {
        let (size, depth) = match g.size[..] {
            [w, h] => ([w, h], None),
            [w, h, d] => ([w, h], Some(d)),
            _ => return Err(format!("grid.size must be [W, H] (a coat) or [W, H, D] (a volume), got {:?}", g.size)),
        };
        let (extent, thickness) = match g.extent.as_deref() {
            None => (None, None),
            Some(&[w, h]) => (Some([w, h]), None),
            Some(&[w, h, d]) if depth.is_some() => (Some([w, h]), Some(d)),
            Some(e) => {
                return Err(format!(
                    "grid.extent must have one value per size ({} here), got {e:?}",
                    if depth.is_some() { "[w, h] or [w, h, d]" } else { "[w, h]" }
                ))
            }
        };
        Ok(Grid { size, origin: g.origin, extent, plane: g.plane, depth, thickness })
    }
}

impl From<Grid> for GridText {
    fn from(g: Grid) -> GridText {
        let size = g.size.iter().copied().chain(g.depth).collect();
        let extent = match (g.extent, g.thickness) {
            (Some([w, h]), Some(d)) => Some(vec![w, h, d]),
            (Some([w, h]), None) => Some(vec![w, h]),
            (None, Some(d)) => Some(vec![g.size[0] as f32, g.size[1] as f32, d]),
            (None, None) => None,
        };
        GridText { size, origin: g.origin, extent, plane: g.plane }
    }
}

impl Grid {
    pub fn width(&self) -> usize {
        self.size[0]
    }
    pub fn height(&self) -> usize {
        self.size[1]
    }
    pub fn extent(&self) -> [f32; 2] {
        self.extent.unwrap_or([self.size[0] as f32, self.size[1] as f32])
    }
    /// Phyxel pitch `(dx, dy)` in world units.
    pub fn pitch(&self) -> [f32; 2] {
        let e = self.extent();
        [e[0] / self.size[0] as f32, e[1] / self.size[1] as f32]
    }
    /// Whether the grid is a volume (a third size, even of 1).
    pub fn is_volume(&self) -> bool {
        self.depth.is_some()
    }
    /// A volume's layer pitch dz (one unit per layer by default).
    pub fn layer_pitch(&self) -> f32 {
        let d = self.depth.unwrap_or(1);
        self.thickness.unwrap_or(d as f32) / d as f32
    }
}

/// Time step and phyxel mass.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Time {
    /// Sampling period `Tech` in seconds.
    #[serde(default = "default_step")]
    pub step: f64,
    /// Mass of one phyxel in kg.
    #[serde(default = "one")]
    pub mass: f64,
    /// Steps a second (Hz), for a sounding model at audio rate: sets `step`
    /// to `1/rate` (docs/audio.md). Given with `step`, the two must agree.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rate: Option<f64>,
}

/// How a parameter in physical units becomes the value a step uses
/// (docs/model.md#time): stiffnesses times T²/m, viscosities times T/m.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PerStep {
    Stiffness,
    Viscosity,
    /// Used as it is.
    Same,
}

impl PerStep {
    /// The per-step value of `v` in a model of step `t` (s) and phyxel mass `m` (kg).
    pub fn of(self, v: f64, t: f64, m: f64) -> f64 {
        v * self.scale(t, m)
    }

    /// What a value is multiplied by: T²/m, T/m or 1 — computed here alone,
    /// for the coefficients every kernel runs and for the live parameters.
    pub fn scale(self, t: f64, m: f64) -> f64 {
        match self {
            PerStep::Stiffness => t * t / m,
            PerStep::Viscosity => t / m,
            PerStep::Same => 1.0,
        }
    }
}

impl Default for Time {
    fn default() -> Self {
        Time { step: default_step(), mass: 1.0, rate: None }
    }
}

/// `[audio]`: the listening points a front end plays or writes when asked
/// for sound (docs/audio.md).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AudioSection {
    /// Output channels (1 mono, 2 stereo, …).
    #[serde(default = "one_channel")]
    pub channels: usize,
    /// The listening points, `[[audio.listen]]`.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub listen: Vec<crate::audio::ListenSpec>,
    /// A sounding coat the same markers drive, heard in this coat's stead
    /// (docs/audio.md#a-seen-coat-and-a-heard-one).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sounding: Option<SoundingSpec>,
}

/// `[audio.sounding]`: the coat that is heard, beside the coat that is seen.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SoundingSpec {
    /// A built-in preset's name, or a TOML file (relative to this one).
    pub model: String,
    /// Where the sounding coat's origin lies in this coat's world: a marker
    /// at (x, y) here is at (x − dx, y − dy) there.
    #[serde(default)]
    pub offset: [f32; 2],
}

fn one_channel() -> usize {
    1
}

pub(crate) fn default_step() -> f64 {
    0.001
}
fn one() -> f64 {
    1.0
}
fn one_f32() -> f32 {
    1.0
}

/// The law between a phyxel's mobile mass and its fixed point.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum GroundLaw {
    Elastic,
    Viscous,
    #[default]
    ViscoElastic,
    /// Elasto-plastic with hysteresis: the rest length follows the phyxel
    /// beyond a threshold, so tracks stay.
    Plastic,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Ground {
    #[serde(default)]
    pub law: GroundLaw,
    /// k0 in N/m (elastic, visco-elastic and plastic laws).
    #[serde(default)]
    pub stiffness: f64,
    /// b0 in N·s/m (viscous, visco-elastic and plastic laws).
    #[serde(default)]
    pub viscosity: f64,
    /// Rest length `L0` (world units).
    #[serde(default)]
    pub rest_length: f32,
    /// Plastic threshold `S` (world units): beyond it the rest length moves.
    #[serde(default)]
    pub threshold: f32,
    /// Plastic recovery per step, `L ← L + r·(L0 − L)`; 0 keeps tracks forever.
    #[serde(default)]
    pub recovery: f32,
}

impl Default for Ground {
    fn default() -> Self {
        Ground {
            law: GroundLaw::ViscoElastic,
            stiffness: 0.0,
            viscosity: 0.0,
            rest_length: 0.0,
            threshold: 0.0,
            recovery: 0.0,
        }
    }
}

/// The neighbour topology (which phyxels are linked).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum TopologyKind {
    /// No links between phyxels (the paper's plastic soils).
    None,
    /// The 4 nearest neighbours.
    Axis,
    /// The 4 diagonal neighbours.
    Diagonal,
    /// All 8 neighbours.
    #[default]
    Moore,
    /// Every phyxel within Euclidean distance `radius`.
    Radius,
    /// Each undirected link of `base` kept with `probability` (from `seed`).
    Stochastic,
    /// An explicit stencil of weights.
    Custom,
    /// A volume's 6 face neighbours (±x, ±y, ±z).
    Faces,
    /// A volume's faces and its 12 edge neighbours (18).
    Edges,
    /// A volume's 26 neighbours: faces, edges and corners.
    All,
}

impl TopologyKind {
    /// Whether the topology links a volume's layers (it needs a volume).
    pub fn is_3d(self) -> bool {
        matches!(self, TopologyKind::Faces | TopologyKind::Edges | TopologyKind::All)
    }
}

/// `[volume]`: how a volume's phyxels move.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct VolumeSection {
    #[serde(default)]
    pub motion: Motion,
}

/// A volume's phyxels: free 3-vector displacements, or pins along z.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Motion {
    #[default]
    Free,
    /// Each phyxel slides along z only and feels the 2D marker law: a
    /// volume of depth 1 of pins is the 2D coat.
    Pins,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Neighbours {
    #[serde(default)]
    pub topology: TopologyKind,
    /// Kn in N/m.
    #[serde(default)]
    pub stiffness: f64,
    /// Zn in N·s/m.
    #[serde(default)]
    pub viscosity: f64,
    /// Weight of diagonal links (axis links weigh 1); a volume's edge links.
    #[serde(default = "one_f32")]
    pub diagonal_weight: f32,
    /// A volume's corner links (default: `diagonal_weight`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub corner_weight: Option<f32>,
    /// Reach of the `radius` topology, in phyxels.
    #[serde(default)]
    pub radius: Option<f32>,
    /// Base topology of the `stochastic` one (axis, diagonal or moore).
    #[serde(default)]
    pub base: Option<TopologyKind>,
    /// Probability that a link of the stochastic topology exists.
    #[serde(default)]
    pub probability: Option<f32>,
    /// Seed of the stochastic topology.
    #[serde(default)]
    pub seed: Option<u64>,
    /// Custom stencil: `[[di, dj, weight], ...]`; mirrored entries are added
    /// so that links stay symmetric.
    #[serde(default)]
    pub stencil: Option<Vec<[f32; 3]>>,
    /// A volume's custom links across layers (docs/model.md#links-in-3d):
    /// `[[di, dj, dk, weight], ...]`, mirrored as `stencil` is.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stencil_3d: Option<Vec<[f32; 4]>>,
    /// Slope threshold `s` (world units): the elastic term only acts beyond
    /// it (granular, sand-like). 0 disables it.
    #[serde(default)]
    pub slope_threshold: f32,
}

impl Default for Neighbours {
    fn default() -> Self {
        Neighbours {
            topology: TopologyKind::Moore,
            stiffness: 0.0,
            viscosity: 0.0,
            diagonal_weight: 1.0,
            corner_weight: None,
            radius: None,
            base: None,
            probability: None,
            seed: None,
            stencil: None,
            stencil_3d: None,
            slope_threshold: 0.0,
        }
    }
}

/// Defaults of the marker interaction; a source or a path overrides them per marker.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MarkerDefaults {
    /// Distance threshold `R` (world units).
    #[serde(default = "one_f32")]
    pub radius: f32,
    /// Km in N/m.
    #[serde(default)]
    pub stiffness: f64,
    /// Zm in N·s/m.
    #[serde(default)]
    pub viscosity: f64,
    /// Vertical flattening `f` > 0 (1 = sphere).
    #[serde(default = "one_f32")]
    pub flattening: f32,
    /// `zm`: height of 2D markers above the rest surface.
    #[serde(default)]
    pub height_offset: f32,
}

impl Default for MarkerDefaults {
    fn default() -> Self {
        MarkerDefaults { radius: 1.0, stiffness: 0.0, viscosity: 0.0, flattening: 1.0, height_offset: 0.0 }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Edge {
    /// Outside neighbours held at the rest height `L0`.
    #[default]
    Fixed,
    /// No links across the edge.
    Free,
    /// The grid wraps around.
    Periodic,
    /// A sponge band whose ground viscosity rises smoothly to the edge.
    Absorbing,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Boundary {
    #[serde(default)]
    pub edge: Edge,
    /// Width of the absorbing band in phyxels.
    #[serde(default = "default_band")]
    pub band: usize,
    /// Extra ground viscosity (N·s/m) at the very edge of the absorbing band.
    #[serde(default)]
    pub band_viscosity: Option<f64>,
    /// A volume's faces that differ from `edge`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub faces: Option<Faces>,
}

/// `[boundary.faces]`: a volume's faces whose rule differs from `edge`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct Faces {
    /// x = 0
    pub west: Option<Edge>,
    pub east: Option<Edge>,
    /// y = 0
    pub south: Option<Edge>,
    pub north: Option<Edge>,
    /// the bottom layer, k = 0
    pub bottom: Option<Edge>,
    pub top: Option<Edge>,
}

impl Faces {
    /// The names, in the order of [`Boundary::face_edges`].
    pub const NAMES: [&'static str; 6] = ["west", "east", "south", "north", "bottom", "top"];
}

impl Boundary {
    /// Each face's rule: west, east, south, north, bottom, top.
    pub fn face_edges(&self) -> [Edge; 6] {
        let f = self.faces.unwrap_or_default();
        [f.west, f.east, f.south, f.north, f.bottom, f.top].map(|e| e.unwrap_or(self.edge))
    }
}

fn default_band() -> usize {
    16
}

impl Default for Boundary {
    fn default() -> Self {
        Boundary { edge: Edge::Fixed, band: default_band(), band_viscosity: None, faces: None }
    }
}

/// Preview hints of a preset: how it looks best (command-line options and
/// the app override them).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Preview {
    /// Symmetric range ±A (world units); automatic when absent.
    #[serde(default)]
    pub range: Option<f32>,
    /// A named colour map ([`ColorMap::ALL`](crate::output::ColorMap::ALL)).
    #[serde(default)]
    pub colormap: Option<crate::output::ColorMap>,
    /// The rendering method ([`RenderMode::ALL`](crate::output::RenderMode::ALL)).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mode: Option<crate::output::RenderMode>,
    /// Bump and displacement: direction towards the light.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub light: Option<[f32; 3]>,
    /// Displacement: the orbit camera (yaw°, pitch°, distance in half-diagonals).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub camera: Option<[f32; 3]>,
    /// Markers drawn as spheres of their radius over the picture.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub overlay: bool,
    /// Simulated seconds a render of this preset shows by default.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seconds: Option<f64>,
    /// A volume: how it is seen (docs/gpu.md#drawing-a-volume).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub view: Option<crate::output::VolumeView>,
    /// A volume: what colours it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub channel: Option<crate::output::VolumeChannel>,
}

/// How the heights are stored between two steps. The paper's first version
/// kept them in 8-bit textures clamped to [0, 1], and its balance state was
/// noisy (Fig. 6); float32 (the default) is exact at rest.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Storage {
    /// 32 (float32, no quantisation) or 2–16: heights rounded after every
    /// step to one of 2^bits levels spread over `range`.
    #[serde(default = "default_bits")]
    pub bits: u32,
    /// The deformations `z − L0` (world units) the levels span; values beyond clamp.
    #[serde(default = "default_storage_range")]
    pub range: [f32; 2],
}

fn default_bits() -> u32 {
    32
}
fn default_storage_range() -> [f32; 2] {
    [-0.5, 0.5]
}

impl Default for Storage {
    fn default() -> Self {
        Storage { bits: default_bits(), range: default_storage_range() }
    }
}

/// Variants of a model side by side: the same model with one key set to
/// each of `values` (for example `neighbours.topology = ["axis", "diagonal"]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Compare {
    /// A dotted key of the model, like `neighbours.topology` or `storage.bits`.
    pub key: String,
    /// The values the key takes, one variant each.
    pub values: Vec<toml::Value>,
    /// Captions of the variants (default: `key = value`).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub labels: Vec<String>,
}

/// A greyscale image resampled onto the grid. Grey 0 maps to `low`, 255 to `high`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MapSpec {
    /// Path of a greyscale PNG, relative to the preset file.
    pub image: String,
    #[serde(default)]
    pub low: f32,
    #[serde(default = "one_f32")]
    pub high: f32,
}

/// Maps over the grid (docs/model.md, "Boundaries and maps").
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Maps {
    /// Solid mask: a phyxel whose grey is below 128 is solid (never moves).
    #[serde(default)]
    pub mask: Option<String>,
    /// Multiplier of K0.
    #[serde(default)]
    pub ground_stiffness: Option<MapSpec>,
    /// Multiplier of Z0.
    #[serde(default)]
    pub ground_viscosity: Option<MapSpec>,
    /// Multiplier of Kn (a link takes the mean of its two ends).
    #[serde(default)]
    pub neighbour_stiffness: Option<MapSpec>,
    /// Multiplier of the plastic threshold S.
    #[serde(default)]
    pub threshold: Option<MapSpec>,
    /// The coat's starting shape: each phyxel starts this far above (+) or
    /// below (−) the rest length, in world units, and plastic ground takes
    /// it as its rest (docs/model.md, "Boundaries and maps").
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub relief: Option<MapSpec>,
    /// A volume's solid phyxels, phyxel by phyxel (docs/model.md#masks-in-3d).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub solid: Option<SolidMap>,
}

/// The solid phyxels of a volume (docs/model.md#masks-in-3d).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum SolidMap {
    /// A `.npy` array of shape (D, H, W), in the block's own order (layer 0
    /// at the bottom, row 0 at the south): 0 (false) is solid, any other value mobile.
    Array(String),
    /// One greyscale image per layer, the bottom layer first, each
    /// resampled as `mask` is: grey below 128 is solid.
    Layers(Vec<String>),
}

/// Grid sides a model may have, in phyxels.
pub const GRID_SIDES: std::ops::RangeInclusive<usize> = 3..=65536;

impl Model {
    /// The description's title: its words before the first `: ` (or its
    /// first sentence), for one-line listings.
    pub fn title(&self) -> String {
        let d = self.description.split_whitespace().collect::<Vec<_>>().join(" ");
        match d.find(": ") {
            Some(k) => d[..k].to_string(),
            None => d.split(". ").next().unwrap_or("").trim_end_matches('.').to_string(),
        }
    }

    /// The models to show: the variants of `[compare]`, each with its
    /// caption, or this model alone (captioned by its name).
    pub fn variants(&self) -> Result<Vec<(String, Model)>, String> {
        let Some(c) = &self.compare else {
            return Ok(vec![(self.name.clone(), self.clone())]);
        };
        let mut base = self.clone();
        base.compare = None;
        let table = toml::Value::try_from(&base).map_err(|e| format!("cannot restate the model: {e}"))?;
        let mut out = Vec::with_capacity(c.values.len());
        for (k, value) in c.values.iter().enumerate() {
            let mut t = table.clone();
            set_dotted(&mut t, &c.key, value.clone())?;
            let mut m: Model = t.try_into().map_err(|e: toml::de::Error| {
                format!("value {value} does not fit `{}`: {}", c.key, e.message().trim())
            })?;
            m.validate().map_err(|e| format!("with `{} = {value}`: {e}", c.key))?;
            m.name = format!("{}-{}", self.name, k + 1);
            let label = c.labels.get(k).cloned().unwrap_or_else(|| format!("{} = {value}", c.key));
            out.push((label, m));
        }
        Ok(out)
    }

    /// A copy of this model on another grid size, keeping the world extent
    /// per phyxel and scaling scripted paths with the grid (used by tests
    /// and benchmarks to run presets small or large).
    ///
    /// A preset made for an upstream scene keeps its world instead (the
    /// scene's bodies move in world units) and changes its pitch.
    pub fn resized(&self, width: usize, height: usize) -> Model {
        let mut m = self.clone();
        // the pitch stays: an absorbing band keeps its width in phyxels,
        // narrowed where the grid is too small for it (under half a side)
        let half = width.min(height).saturating_sub(1) / 2;
        m.boundary.band = m.boundary.band.min(half).max(1);
        // listening points stay where they were on the coat, in proportion
        if let Some(a) = &mut m.audio {
            let [w0, h0] = [self.grid.size[0], self.grid.size[1]];
            for p in &mut a.listen {
                if let Some([i, j]) = &mut p.phyxel {
                    *i = (*i * width / w0.max(1)).min(width.saturating_sub(1));
                    *j = (*j * height / h0.max(1)).min(height.saturating_sub(1));
                }
            }
        }
        if self.upstream.is_some() {
            m.grid.size = [width, height];
            m.grid.extent = Some(self.grid.extent());
            return m;
        }
        let sx = width as f32 / self.grid.size[0] as f32;
        let sy = height as f32 / self.grid.size[1] as f32;
        let e = self.grid.extent();
        m.grid.size = [width, height];
        m.grid.extent = Some([e[0] * sx, e[1] * sy]);
        let o = self.grid.origin;
        for p in &mut m.paths {
            p.rescale(o, [sx, sy]);
        }
        m
    }
}

/// Set `a.b.c` in a TOML table, creating the tables on the way.
fn set_dotted(t: &mut toml::Value, key: &str, value: toml::Value) -> Result<(), String> {
    let mut cur = t;
    let parts: Vec<&str> = key.split('.').collect();
    for (n, part) in parts.iter().enumerate() {
        let table = cur.as_table_mut().ok_or_else(|| format!("`{key}`: `{part}` is not inside a table"))?;
        if n + 1 == parts.len() {
            table.insert(part.to_string(), value);
            return Ok(());
        }
        cur = table.entry(part.to_string()).or_insert_with(|| toml::Value::Table(Default::default()));
    }
    Err(format!("`{key}` is not a key"))
}
