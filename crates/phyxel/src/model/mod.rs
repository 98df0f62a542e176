//! The model description: what a preset file says, in physical units.
//!
//! Everything here is plain data (serde). [`load`] parses and validates it
//! with errors that name the file, the key and the line; [`Coefficients`]
//! converts it once to the dimensionless per-step coefficients of the
//! CORDIS-ANIMA scheme that both backends run.

mod coefficients;
mod load;
pub mod maps;
pub mod params;
pub mod presets;

pub use coefficients::{Coefficients, Fields, GroundCoefficients, LinkCoefficients, MarkerCoefficients, Stability};
pub use load::{ModelError, Source};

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
    /// How previews of this preset look best (the CLI's defaults).
    #[serde(default)]
    pub preview: Preview,
    /// Scripted marker paths, so a preset runs without outside input.
    #[serde(default, rename = "path", skip_serializing_if = "Vec::is_empty")]
    pub paths: Vec<PathSpec>,
}

/// Grid size and its calibration in the world (SPEC §1: phyxel (i, j) sits at
/// `(x0 + (i + 0.5)·dx, y0 + (j + 0.5)·dy, zp)`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Grid {
    /// `[W, H]` in phyxels.
    pub size: [usize; 2],
    /// World position `(x0, y0)` of the grid's corner.
    #[serde(default)]
    pub origin: [f32; 2],
    /// World width and height of the grid. Defaults to one world unit per phyxel.
    #[serde(default)]
    pub extent: Option<[f32; 2]>,
    /// Height `zp` of the phyxels' fixed points.
    #[serde(default)]
    pub plane: f32,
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
}

impl Default for Time {
    fn default() -> Self {
        Time { step: default_step(), mass: 1.0 }
    }
}

fn default_step() -> f64 {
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
    /// Weight of diagonal links (axis links weigh 1).
    #[serde(default = "one_f32")]
    pub diagonal_weight: f32,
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
            radius: None,
            base: None,
            probability: None,
            seed: None,
            stencil: None,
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
}

fn default_band() -> usize {
    16
}

impl Default for Boundary {
    fn default() -> Self {
        Boundary { edge: Edge::Fixed, band: default_band(), band_viscosity: None }
    }
}

/// Preview hints of a preset: the deformation range and colour map that
/// show it best (command-line options override them).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Preview {
    /// Symmetric range ±A (world units); automatic when absent.
    #[serde(default)]
    pub range: Option<f32>,
    /// A named colour map: pinscreen, grey, viridis, magma, diverging.
    #[serde(default)]
    pub colormap: Option<String>,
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

/// Maps over the grid (SPEC §1 "Boundaries and maps").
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
}

impl Model {
    /// A copy of this model on another grid size, keeping the world extent
    /// per phyxel and scaling scripted paths with the grid (used by tests
    /// and benchmarks to run presets small or large).
    pub fn resized(&self, width: usize, height: usize) -> Model {
        let mut m = self.clone();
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
