//! A volume model per step (docs/model.md#volumes-the-3d-dpcm): one
//! layer's 2D coefficients, which every layer shares (calibration, ground,
//! markers, the columns' maps, the in-plane links), and what the third
//! dimension adds — the layers, the links between them, the six faces,
//! the absorbing bands and the stability bound of the 3D stencil.

use crate::coefficients::{Coefficients, Stability};
use crate::geometry::Stencil;
use crate::markers::Marker;
use crate::model::{Edge, Model, ModelError, Motion, Origin, TopologyKind};
use crate::simulation::{group_mask, GroupedLinks};

/// One link of a volume's stencil, from phyxel (i, j, k) to (i+di, j+dj, k+dk).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Link3 {
    pub di: i32,
    pub dj: i32,
    pub dk: i32,
    pub w: f32,
    /// The layer stencil's link it is (its per-link weights: a stochastic
    /// topology, a Kn map), `None` for a link between layers.
    pub layer_link: Option<usize>,
}

/// The classes of the grouped form, in the order they are summed.
pub const AXIS: u8 = 1;
pub const DIAGONAL: u8 = 2;
pub const VERTICAL: u8 = 4;
pub const VERTICAL_EDGES: u8 = 8;
pub const CORNERS: u8 = 16;

/// The grouped form of a volume's links, where it applies (the rule of
/// 2D's [`GroupedLinks`], per layer, docs/model.md#links-in-3d).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Grouped3 {
    /// The classes present (`AXIS | DIAGONAL | …`).
    pub mask: u8,
    /// The weight of each class, in the order of the bits.
    pub w: [f32; 5],
    pub everywhere: bool,
    /// The free faces the stencil reaches (west, east, south, north, bottom, top).
    pub free: [bool; 6],
    pub size: [usize; 3],
}

impl Grouped3 {
    /// Whether the stencil links layers.
    pub fn vertical(&self) -> bool {
        self.mask & (VERTICAL | VERTICAL_EDGES | CORNERS) != 0
    }

    /// Whether phyxel (i, j, k) is summed in the grouped form: everywhere,
    /// or (in a grid wide enough) wherever it lies on no free face.
    pub fn at(&self, i: usize, j: usize, k: usize) -> bool {
        let [w, h, d] = self.size;
        let on = [i == 0, i + 1 == w, j == 0, j + 1 == h, k == 0, k + 1 == d.max(1)];
        self.everywhere || (w >= GroupedLinks::MIN_INTERIOR_WIDTH && !(0..6).any(|f| self.free[f] && on[f]))
    }

    /// The force of the links on one component of potential `yi`, from the
    /// potentials `y(di, dj, dk)` of its neighbours, class by class in the
    /// order of docs/model.md#links-in-3d.
    #[inline(always)]
    pub fn force(&self, yi: f32, y: impl Fn(i32, i32, i32) -> f32) -> f32 {
        let m = self.mask;
        let mut f = None::<f32>;
        let mut add = |v: f32| f = Some(f.map_or(v, |a| a + v));
        let axis = |k| (y(-1, 0, k) + y(1, 0, k)) + (y(0, 1, k) + y(0, -1, k));
        let diagonal = |k| (y(-1, 1, k) + y(1, 1, k)) + (y(-1, -1, k) + y(1, -1, k));
        if m & AXIS != 0 {
            add(self.w[0] * (axis(0) - 4.0 * yi));
        }
        if m & DIAGONAL != 0 {
            add(self.w[1] * (diagonal(0) - 4.0 * yi));
        }
        if m & VERTICAL != 0 {
            add(self.w[2] * ((y(0, 0, -1) + y(0, 0, 1)) - 2.0 * yi));
        }
        if m & VERTICAL_EDGES != 0 {
            add(self.w[3] * ((axis(-1) + axis(1)) - 8.0 * yi));
        }
        if m & CORNERS != 0 {
            add(self.w[4] * ((diagonal(-1) + diagonal(1)) - 8.0 * yi));
        }
        f.unwrap_or(0.0)
    }
}

/// Everything a volume kernel needs, per step.
#[derive(Debug, Clone, PartialEq)]
pub struct VolumeCoefficients {
    /// One layer's coefficients (W × H): calibration (the top layer's
    /// plane), ground, markers, per-column maps, in-plane links.
    pub layer: Coefficients,
    /// Layers D and their pitch dz.
    pub depth: usize,
    pub dz: f32,
    pub motion: Motion,
    /// Every link, in stencil order: the layer's, then those between layers.
    pub links: Vec<Link3>,
    /// West, east, south, north, bottom, top.
    pub faces: [Edge; 6],
    /// Per-phyxel Z0 where an absorbing face adds its band (columns' maps included).
    pub z0: Option<Vec<f32>>,
    /// Per-phyxel mobility (1 mobile, 0 solid) where `maps.solid` marks
    /// phyxels (the columns' mask included), docs/model.md#masks-in-3d.
    pub mobile: Option<Vec<f32>>,
    pub grouped: Option<Grouped3>,
    /// A custom stencil links layers (`neighbours.stencil_3d`): its
    /// stability bound is Gershgorin's.
    pub custom_across: bool,
}

impl VolumeCoefficients {
    /// Convert a validated volume model (`[grid] size = [W, H, D]`).
    pub fn new(model: &Model, source: &Origin) -> Result<VolumeCoefficients, ModelError> {
        let depth = model.grid.depth.unwrap_or(1);
        let need = Self::memory_estimate(model);
        if let Some(available) = crate::model::available_memory() {
            if need > available {
                return Err(ModelError::TooLarge {
                    source_name: format!("{source} (a volume of {depth} layers)"),
                    width: model.grid.width(),
                    height: model.grid.height(),
                    need,
                    available,
                });
            }
        }
        let faces = model.boundary.face_edges();
        // the layer: a coat of the same grid, ground, markers and maps,
        // with the in-plane part of the stencil and no band of its own
        let mut flat = model.clone();
        flat.grid.depth = None;
        flat.grid.thickness = None;
        flat.volume = None;
        flat.boundary.faces = None;
        let in_plane_periodic = faces[..4].iter().all(|&e| e == Edge::Periodic);
        flat.boundary.edge = if in_plane_periodic { Edge::Periodic } else { Edge::Fixed };
        // a custom stencil's links within a layer (dk = 0) join the layer's
        flat.neighbours.stencil_3d = None;
        let custom_3d = model.neighbours.stencil_3d.clone().unwrap_or_default();
        if model.neighbours.topology == TopologyKind::Custom {
            let mut plane = model.neighbours.stencil.clone().unwrap_or_default();
            plane.extend(custom_3d.iter().filter(|e| e[2] == 0.0).map(|e| [e[0], e[1], e[3]]));
            flat.neighbours.stencil = Some(plane);
        }
        flat.neighbours.topology = match model.neighbours.topology {
            TopologyKind::Faces => TopologyKind::Axis,
            TopologyKind::Edges | TopologyKind::All => TopologyKind::Moore,
            t => t,
        };
        let layer = Coefficients::new(&flat, source)?;
        let (w, h) = (layer.width(), layer.height());
        let n = &model.neighbours;
        let wd = n.diagonal_weight;
        let wc = n.corner_weight.unwrap_or(wd);

        let mut links: Vec<Link3> = layer
            .links
            .stencil
            .links
            .iter()
            .enumerate()
            .map(|(l, k)| Link3 { di: k.di, dj: k.dj, dk: 0, w: k.w, layer_link: Some(l) })
            .collect();
        let kind = model.neighbours.topology;
        if kind.is_3d() {
            for dk in [1, -1] {
                links.push(Link3 { di: 0, dj: 0, dk, w: 1.0, layer_link: None });
            }
        }
        if matches!(kind, TopologyKind::Edges | TopologyKind::All) {
            for dk in [1, -1] {
                for &(di, dj) in &Stencil::DIRS[..4] {
                    links.push(Link3 { di, dj, dk, w: wd, layer_link: None });
                }
            }
        }
        if kind == TopologyKind::All {
            for dk in [1, -1] {
                for &(di, dj) in &Stencil::DIRS[4..] {
                    links.push(Link3 { di, dj, dk, w: wc, layer_link: None });
                }
            }
        }

        // a custom stencil's links across layers, mirrored (the larger weight kept)
        let layer_links = links.len();
        for e in custom_3d.iter().filter(|e| e[2] != 0.0) {
            let (di, dj, dk) = (e[0] as i32, e[1] as i32, e[2] as i32);
            for (a, b, c) in [(di, dj, dk), (-di, -dj, -dk)] {
                match links[layer_links..].iter_mut().find(|l| (l.di, l.dj, l.dk) == (a, b, c)) {
                    Some(l) => l.w = l.w.max(e[3]),
                    None => links.push(Link3 { di: a, dj: b, dk: c, w: e[3], layer_link: None }),
                }
            }
        }
        let across = links.len() > layer_links && kind == TopologyKind::Custom;

        // the grouped form: whole classes, one weight each, no slope
        // threshold, no per-link weights (and no custom links across layers)
        let st = &layer.links.stencil;
        let plane_mask = group_mask(st);
        let grouped = if across
            || layer.links.slope > 0.0
            || layer.fields.link_k.is_some()
            || (plane_mask == 0 && !st.links.is_empty())
            || links.is_empty()
        {
            None
        } else {
            let dw = st.dir_weights();
            let mut mask = 0u8;
            if plane_mask & 0x0F != 0 {
                mask |= AXIS;
            }
            if plane_mask & 0xF0 != 0 {
                mask |= DIAGONAL;
            }
            if kind.is_3d() {
                mask |= VERTICAL;
            }
            if matches!(kind, TopologyKind::Edges | TopologyKind::All) {
                mask |= VERTICAL_EDGES;
            }
            if kind == TopologyKind::All {
                mask |= CORNERS;
            }
            let vertical = mask & (VERTICAL | VERTICAL_EDGES | CORNERS) != 0;
            // the faces the stencil reaches
            let reached = if vertical { &faces[..] } else { &faces[..4] };
            let lanes = GroupedLinks::MIN_INTERIOR_WIDTH - 2;
            Some(Grouped3 {
                mask,
                w: [dw[0], dw[4], 1.0, wd, wc],
                everywhere: !reached.contains(&Edge::Free) && w >= lanes && h >= 2,
                free: std::array::from_fn(|f| faces[f] == Edge::Free && (f < 4 || vertical)),
                size: [w, h, depth],
            })
        };

        // absorbing faces: the ground viscosity rises toward the nearest one
        let z0 = if faces.contains(&Edge::Absorbing) {
            let band = model.boundary.band;
            let edge_z = model.boundary.band_viscosity.map_or(0.3, |b| (b * model.time.step / model.time.mass) as f32);
            let mut z0 = vec![0.0f32; w * h * depth];
            for k in 0..depth {
                for j in 0..h {
                    for i in 0..w {
                        let dist = [i, w - 1 - i, j, h - 1 - j, k, depth - 1 - k];
                        let d = (0..6)
                            .filter(|&f| faces[f] == Edge::Absorbing)
                            .map(|f| dist[f])
                            .min()
                            .unwrap_or(usize::MAX);
                        let c = j * w + i;
                        let mut v = layer.fields.z0.as_ref().map_or(layer.ground.z0, |z| z[c]);
                        if d < band {
                            let s = (band - d) as f32 / band as f32;
                            v += edge_z * s * s;
                        }
                        z0[(k * h + j) * w + i] = v;
                    }
                }
            }
            Some(z0)
        } else {
            None
        };

        let mobile = solid_map(model, source, &layer, depth)?;

        Ok(VolumeCoefficients {
            custom_across: across,
            mobile,
            layer,
            depth,
            dz: model.grid.layer_pitch(),
            motion: model.volume.unwrap_or_default().motion,
            links,
            faces,
            z0,
            grouped,
        })
    }

    pub fn width(&self) -> usize {
        self.layer.width()
    }
    pub fn height(&self) -> usize {
        self.layer.height()
    }
    /// Phyxels in the block.
    pub fn len(&self) -> usize {
        self.width() * self.height() * self.depth
    }
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// World height of layer k at rest: the top layer lies in the plane.
    #[inline(always)]
    pub fn layer_z(&self, k: usize) -> f32 {
        self.layer.calibration.plane - (self.depth - 1 - k) as i32 as f32 * self.dz
    }

    /// Elastic and viscous weight of link `l` at phyxel (i, j).
    pub fn link_weight(&self, l: usize, i: usize, j: usize) -> (f32, f32) {
        let link = &self.links[l];
        match (link.layer_link, &self.layer.fields.link_k, &self.layer.fields.link_z) {
            (Some(ll), Some(k), Some(z)) => {
                let c = j * self.width() + i;
                (k[ll][c], z[ll][c])
            }
            _ => (link.w, link.w),
        }
    }

    /// Mobility of phyxel p: 1, or 0 for a solid one.
    #[inline(always)]
    pub fn mobile_at(&self, p: usize) -> f32 {
        match &self.mobile {
            Some(m) => m[p],
            None => {
                let c = p % (self.width() * self.height());
                self.layer.fields.mobile.as_ref().map_or(1.0, |m| m[c])
            }
        }
    }

    /// Per-step Z0 of phyxel p (index `(k·H + j)·W + i`).
    #[inline(always)]
    pub fn z0_at(&self, p: usize) -> f32 {
        match &self.z0 {
            Some(z) => z[p],
            None => {
                let c = p % (self.width() * self.height());
                self.layer.fields.z0.as_ref().map_or(self.layer.ground.z0, |z| z[c])
            }
        }
    }

    /// The largest eigenvalue of the volume's link operator for a unit
    /// coefficient: exact for a stencil of whole classes of one weight
    /// each (the largest of `Σ w·(1 − cos(θ·o))` over `θ ∈ {0, π}³`),
    /// else the Gershgorin bound `2·Σ w`.
    pub fn link_operator(&self) -> f64 {
        let st = &self.layer.links.stencil;
        let classes = !self.custom_across && (group_mask(st) != 0 || st.links.is_empty());
        if !classes {
            return 2.0 * self.links.iter().map(|l| l.w as f64).sum::<f64>();
        }
        use std::f64::consts::PI;
        let mut best = 0.0f64;
        for v in 0..8 {
            let th = [(v & 1) as f64 * PI, ((v >> 1) & 1) as f64 * PI, ((v >> 2) & 1) as f64 * PI];
            let l: f64 = self
                .links
                .iter()
                .map(|k| k.w as f64 * (1.0 - (th[0] * k.di as f64 + th[1] * k.dj as f64 + th[2] * k.dk as f64).cos()))
                .sum();
            best = best.max(l);
        }
        best
    }

    /// The stability margin (docs/model.md#maps-storage-stability-memory).
    pub fn stability(&self) -> Stability {
        let ((km_f, zm), km) = self.layer.marker_extremes();
        self.stability_for((self.marker_stiffness(km_f, km), zm))
    }

    /// A marker's stiffness term: `Km/f` for pins (the vertical law), and
    /// the larger of it and Km for free phyxels (pushed sideways too).
    fn marker_stiffness(&self, km_f: f32, km: f32) -> f32 {
        match self.motion {
            Motion::Pins => km_f,
            Motion::Free => km_f.max(km),
        }
    }

    /// The margin with a stiffest marker of `(stiffness, Zm)` per step.
    fn stability_for(&self, marker: (f32, f32)) -> Stability {
        // the absorbing faces' band, per phyxel, in place of the layer's
        let most = self.z0.as_ref().map(|z| z.iter().copied().fold(0.0f32, f32::max));
        self.layer.stability_of(marker, self.link_operator(), most)
    }

    /// The margin one marker may take (the coat's
    /// [`Coefficients::marker_room`] for a volume's operator and faces).
    pub fn marker_room(&self) -> f64 {
        self.stability_for((0.0, 0.0)).margin
    }

    /// The marker rule of a coat ([`Coefficients::check_marker`]) for a
    /// volume: a marker's own parameters must leave the volume stable.
    pub fn check_marker(&self, m: &Marker, room: f64) -> Result<(), String> {
        if !m.has_params() {
            return Ok(());
        }
        let a = self.layer.markers.resolve(m);
        let stiffness = self.marker_stiffness(a.km / a.flattening, a.km);
        if room - (stiffness as f64 + 2.0 * a.zm as f64) > 0.0 {
            return Ok(());
        }
        Err(self.stability_for((stiffness, a.zm)).refusal())
    }

    /// About how many bytes the volume takes (docs/model.md#maps-storage-stability-memory).
    pub fn memory_estimate(model: &Model) -> u64 {
        let n = model.grid.size[0] as u64 * model.grid.size[1] as u64 * model.grid.depth.unwrap_or(1) as u64;
        let per = match model.volume.unwrap_or_default().motion {
            Motion::Free => 18 * 4,
            Motion::Pins => 7 * 4,
        };
        n * per
    }
}

/// The per-phyxel mobility of `maps.solid` (docs/model.md#masks-in-3d),
/// times the columns' mask; `None` without one.
fn solid_map(
    model: &Model,
    source: &Origin,
    layer: &Coefficients,
    depth: usize,
) -> Result<Option<Vec<f32>>, ModelError> {
    use crate::model::{maps, SolidMap};
    let Some(spec) = &model.maps.solid else { return Ok(None) };
    let (w, h) = (layer.width(), layer.height());
    let err = |message: String| ModelError::Map { source_name: source.to_string(), key: "maps.solid".into(), message };
    let path = |rel: &str| match source.base_dir() {
        Some(d) => d.join(rel),
        None => std::path::PathBuf::from(rel),
    };
    let mut mobile = Vec::with_capacity(w * h * depth);
    match spec {
        SolidMap::Array(rel) => {
            let (shape, values) = maps::load_npy(&path(rel)).map_err(err)?;
            if shape != [depth, h, w] {
                return Err(err(format!("{rel} has shape {shape:?}; the block needs ({depth}, {h}, {w}), (D, H, W)")));
            }
            mobile.extend(values.iter().map(|&v| if v == 0.0 { 0.0 } else { 1.0 }));
        }
        SolidMap::Layers(files) => {
            for rel in files {
                let grey = maps::load_grey(&path(rel), w, h).map_err(err)?;
                mobile.extend(grey.iter().map(|&g| if g < 0.5 { 0.0 } else { 1.0 }));
            }
        }
    }
    if let Some(columns) = &layer.fields.mobile {
        for (p, m) in mobile.iter_mut().enumerate() {
            *m *= columns[p % (w * h)];
        }
    }
    Ok(Some(mobile))
}
