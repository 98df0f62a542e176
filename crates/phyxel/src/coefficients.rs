//! Physical units → the dimensionless per-step coefficients of the
//! CORDIS-ANIMA scheme (`K = k·Tech²/m`, `Z = b·Tech/m`), the per-phyxel
//! fields from maps and boundaries, and the stability margin (docs/model.md#stability).

use std::path::Path;

use crate::geometry::topology::stochastic_keep;
use crate::geometry::{Calibration, Stencil};
use crate::markers::{ActiveMarker, Marker};
use crate::model::{maps, Edge, GroundLaw, Model, ModelError, Origin, PerStep, TopologyKind};

/// Per-step ground coefficients (uniform part; maps live in [`Fields`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GroundCoefficients {
    pub law: GroundLaw,
    pub k0: f32,
    pub z0: f32,
    pub rest_length: f32,
    pub threshold: f32,
    pub recovery: f32,
}

/// Per-step neighbour coefficients and the stencil.
#[derive(Debug, Clone, PartialEq)]
pub struct LinkCoefficients {
    pub kn: f32,
    pub zn: f32,
    /// Slope threshold (0: off).
    pub slope: f32,
    pub stencil: Stencil,
    /// `(probability, seed)` of a stochastic topology.
    pub stochastic: Option<(f32, u64)>,
}

/// Per-step defaults of the marker interaction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MarkerCoefficients {
    pub radius: f32,
    pub km: f32,
    pub zm: f32,
    pub flattening: f32,
    /// World height given to 2D markers: `zp + L0 + zm`.
    pub height_2d: f32,
    /// `Tech²/m` and `Tech/m`, to convert per-marker overrides.
    k_scale: f64,
    z_scale: f64,
}

impl MarkerCoefficients {
    /// A source's marker with the model's defaults filled in, per step.
    pub fn resolve(&self, m: &Marker) -> ActiveMarker {
        let p = [m.x, m.y, m.z.unwrap_or(self.height_2d)];
        ActiveMarker {
            id: m.id,
            p,
            prev: p,
            radius: m.radius.unwrap_or(self.radius),
            km: m.stiffness.map_or(self.km, |k| (k * self.k_scale) as f32),
            zm: m.viscosity.map_or(self.zm, |b| (b * self.z_scale) as f32),
            flattening: m.flattening.unwrap_or(self.flattening),
        }
    }
}

/// The levels of a quantised storage (docs/model.md, "Initialisation and
/// precision"; the paper's Fig. 6): `z ← lo + clamp(round((z − lo)/step), 0, max)·step`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Quantiser {
    /// The lowest level (absolute height).
    pub lo: f32,
    /// The distance between two levels, and its inverse (one product per phyxel).
    pub step: f32,
    pub inv: f32,
    /// The highest level's index, `2^bits − 1`.
    pub max: f32,
}

impl Quantiser {
    fn new(s: &crate::model::Storage, rest_length: f32) -> Option<Quantiser> {
        if s.bits >= 32 {
            return None;
        }
        let max = ((1u32 << s.bits) - 1) as f32;
        let step = (s.range[1] - s.range[0]) / max;
        Some(Quantiser { lo: rest_length + s.range[0], step, inv: 1.0 / step, max })
    }

    /// The stored value of a height; ties round to even, as WGSL's `round`.
    #[inline]
    pub fn apply(&self, z: f32) -> f32 {
        let k = ((z - self.lo) * self.inv).round_ties_even().clamp(0.0, self.max);
        self.lo + k * self.step
    }
}

/// Per-phyxel fields (row-major, index `j·W + i`); `None` means uniform.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Fields {
    /// Per-step K0 of each phyxel.
    pub k0: Option<Vec<f32>>,
    /// Per-step Z0 of each phyxel (maps and absorbing band).
    pub z0: Option<Vec<f32>>,
    /// Plastic threshold of each phyxel.
    pub threshold: Option<Vec<f32>>,
    /// 1 for a mobile phyxel, 0 for a solid one (mask).
    pub mobile: Option<Vec<f32>>,
    /// Per directed link of the stencil (same order): elastic and viscous
    /// link weights at every phyxel (stochastic topology, Kn map).
    pub link_k: Option<Vec<Vec<f32>>>,
    pub link_z: Option<Vec<Vec<f32>>>,
    /// Starting offset of each phyxel from the rest length (`maps.relief`):
    /// a starting state, not a coefficient of the step.
    pub relief: Option<Vec<f32>>,
}

impl Fields {
    /// Whether the ground needs per-phyxel data.
    pub fn ground_mapped(&self) -> bool {
        self.k0.is_some() || self.z0.is_some() || self.threshold.is_some() || self.mobile.is_some()
    }
}

/// Everything a kernel needs, per step.
#[derive(Debug, Clone, PartialEq)]
pub struct Coefficients {
    pub calibration: Calibration,
    /// Time step Tech in seconds.
    pub tech: f64,
    /// A phyxel's mass m in kg (forces in newtons are per-step forces × m/Tech²).
    pub mass: f64,
    pub ground: GroundCoefficients,
    pub links: LinkCoefficients,
    pub markers: MarkerCoefficients,
    pub edge: Edge,
    pub fields: Fields,
    /// Heights rounded to levels after every step (`storage.bits` < 32).
    pub quantiser: Option<Quantiser>,
    /// Kn multiplier of each phyxel (for links to outside phyxels).
    kn_map: Option<Vec<f32>>,
    /// Largest marker stiffness and viscosity the preset's paths use.
    max_marker: (f32, f32),
    /// Largest marker stiffness Km itself (a volume's free phyxel feels
    /// `Km·max(1, 1/f)`, docs/model.md#maps-storage-stability-memory).
    max_km: f32,
}

/// The stability margin (docs/model.md#stability): stable when `λK + 2·λZ < 4`.
#[derive(Debug, Clone, PartialEq)]
pub struct Stability {
    pub lambda_k: f64,
    pub lambda_z: f64,
    /// `4 − (λK + 2·λZ)`: positive when stable.
    pub margin: f64,
    /// What each parameter adds to `λK + 2·λZ`, by its key in the model.
    pub terms: Vec<(&'static str, f64)>,
}

impl Stability {
    pub fn is_stable(&self) -> bool {
        self.margin > 0.0
    }
    /// The parameter contributing most: the one to lower.
    pub fn culprit(&self) -> &'static str {
        self.terms.iter().max_by(|a, b| a.1.total_cmp(&b.1)).map_or("time.step", |t| t.0)
    }
    /// One sentence for a refused model.
    pub fn refusal(&self) -> String {
        format!(
            "the model is unstable: λK + 2·λZ = {:.4} ≥ 4 (margin {:.4}); lower `{}` (it adds {:.4}) or `time.step` (every term scales with it)",
            self.lambda_k + 2.0 * self.lambda_z,
            self.margin,
            self.culprit(),
            self.terms.iter().find(|t| t.0 == self.culprit()).map_or(0.0, |t| t.1)
        )
    }
}

impl Coefficients {
    /// Convert a validated model. `source` locates the map images.
    pub fn new(model: &Model, source: &Origin) -> Result<Coefficients, ModelError> {
        if model.grid.is_volume() {
            // a block of phyxels has its own coefficients (crate::volume)
            return Err(ModelError::Invalid {
                source_name: source.to_string(),
                line: 1,
                key: "grid.size".into(),
                message: "describes a volume (size = [W, H, D]): `phyxel run`, `listen`, `check`, `bench --3d` \
                          and Python run it as a volume; the app and `phyxel render` draw 2D coats only, for now"
                    .into(),
            });
        }
        let w = model.grid.width();
        let h = model.grid.height();
        // refuse a grid that cannot fit before allocating any of it (every
        // path — CLI flags, TOML, the app — comes through here)
        let need = model.memory_estimate();
        if let Some(available) = crate::model::available_memory() {
            if need > available {
                return Err(ModelError::TooLarge {
                    source_name: source.to_string(),
                    width: w,
                    height: h,
                    need,
                    available,
                });
            }
        }
        let (t, m) = (model.time.step, model.time.mass);
        // K = k·T²/m, Z = b·T/m: the one conversion (the live parameters' too)
        let (k_scale, z_scale) = (PerStep::Stiffness.scale(t, m), PerStep::Viscosity.scale(t, m));
        let kk = |k: f64| (k * k_scale) as f32;
        let zz = |b: f64| (b * z_scale) as f32;
        let g = &model.ground;
        let (k0, z0) = match g.law {
            GroundLaw::Elastic => (kk(g.stiffness), 0.0),
            GroundLaw::Viscous => (0.0, zz(g.viscosity)),
            GroundLaw::ViscoElastic | GroundLaw::Plastic => (kk(g.stiffness), zz(g.viscosity)),
        };
        let ground = GroundCoefficients {
            law: g.law,
            k0,
            z0,
            rest_length: g.rest_length,
            threshold: if g.law == GroundLaw::Plastic { g.threshold } else { f32::INFINITY },
            recovery: if g.law == GroundLaw::Plastic { g.recovery } else { 0.0 },
        };
        let n = &model.neighbours;
        let stencil = Stencil::from_neighbours(n);
        let links = LinkCoefficients {
            kn: kk(n.stiffness),
            zn: zz(n.viscosity),
            slope: n.slope_threshold,
            stencil,
            stochastic: (n.topology == TopologyKind::Stochastic)
                .then(|| (n.probability.unwrap_or(1.0), n.seed.unwrap_or(0))),
        };
        let mk = &model.markers;
        let pitch = model.grid.pitch();
        let calibration =
            Calibration { width: w, height: h, origin: model.grid.origin, pitch, plane: model.grid.plane };
        let markers = MarkerCoefficients {
            radius: mk.radius,
            km: kk(mk.stiffness),
            zm: zz(mk.viscosity),
            flattening: mk.flattening,
            height_2d: model.grid.plane + g.rest_length + mk.height_offset,
            k_scale,
            z_scale,
        };
        // under its centre a marker's stiffness is Km/f (d = |dz|/f there)
        let max_marker = model.paths.iter().fold((markers.km / markers.flattening, markers.zm), |acc, p| {
            let f = p.flattening.unwrap_or(markers.flattening);
            let km = p.stiffness.map_or(markers.km, kk);
            (acc.0.max(km / f), acc.1.max(p.viscosity.map_or(markers.zm, zz)))
        });
        let max_km = model.paths.iter().fold(markers.km, |acc, p| acc.max(p.stiffness.map_or(markers.km, kk)));

        // maps and boundary fields
        let src = source.to_string();
        let load = |key: &str, rel: &str| -> Result<Vec<f32>, ModelError> {
            let path = match source.base_dir() {
                Some(d) => d.join(rel),
                None => Path::new(rel).to_path_buf(),
            };
            // a built-in preset's map, also when a scene saved from it names it
            let grey = match (source, crate::model::presets::built_in_map(rel)) {
                (Origin::BuiltIn(_), Some(bytes)) => maps::load_grey_bytes(bytes, rel, w, h),
                (_, Some(bytes)) if !path.exists() => maps::load_grey_bytes(bytes, rel, w, h),
                _ => maps::load_grey(&path, w, h),
            };
            grey.map_err(|message| ModelError::Map { source_name: src.clone(), key: key.into(), message })
        };
        let scaled =
            |key: &str, spec: &Option<crate::model::MapSpec>, base: f32| -> Result<Option<Vec<f32>>, ModelError> {
                match spec {
                    None => Ok(None),
                    Some(s) => Ok(Some(
                        load(key, &s.image)?.into_iter().map(|g| base * (s.low + g * (s.high - s.low))).collect(),
                    )),
                }
            };
        let mut fields = Fields {
            k0: scaled("maps.ground_stiffness", &model.maps.ground_stiffness, ground.k0)?,
            z0: scaled("maps.ground_viscosity", &model.maps.ground_viscosity, ground.z0)?,
            threshold: scaled("maps.threshold", &model.maps.threshold, ground.threshold)?,
            mobile: match &model.maps.mask {
                None => None,
                Some(rel) => {
                    Some(load("maps.mask", rel)?.into_iter().map(|g| if g < 0.5 { 0.0 } else { 1.0 }).collect())
                }
            },
            link_k: None,
            link_z: None,
            relief: scaled("maps.relief", &model.maps.relief, 1.0)?,
        };
        let kn_map = scaled("maps.neighbour_stiffness", &model.maps.neighbour_stiffness, 1.0)?;
        if model.boundary.edge == Edge::Absorbing {
            let band = model.boundary.band;
            let edge_z = model.boundary.band_viscosity.map_or(DEFAULT_BAND_Z, zz);
            let z0f = fields.z0.get_or_insert_with(|| vec![ground.z0; w * h]);
            for j in 0..h {
                for i in 0..w {
                    let d = i.min(j).min(w - 1 - i).min(h - 1 - j);
                    if d < band {
                        // smooth ramp: quadratic from 0 inside to edge_z at the edge
                        let s = (band - d) as f32 / band as f32;
                        z0f[j * w + i] += edge_z * s * s;
                    }
                }
            }
        }
        let mut c = Coefficients {
            calibration,
            tech: t,
            mass: m,
            ground,
            links,
            markers,
            edge: model.boundary.edge,
            fields,
            quantiser: Quantiser::new(&model.storage, g.rest_length),
            kn_map,
            max_marker,
            max_km,
        };
        if c.links.stochastic.is_some() || c.kn_map.is_some() {
            let nl = c.links.stencil.links.len();
            let mut lk = vec![vec![0.0; w * h]; nl];
            let mut lz = vec![vec![0.0; w * h]; nl];
            for l in 0..nl {
                for j in 0..h {
                    for i in 0..w {
                        let (a, b) = c.link_weight(l, i as i64, j as i64);
                        lk[l][j * w + i] = a;
                        lz[l][j * w + i] = b;
                    }
                }
            }
            c.fields.link_k = Some(lk);
            c.fields.link_z = Some(lz);
        }
        Ok(c)
    }

    pub fn width(&self) -> usize {
        self.calibration.width
    }

    /// The rest lengths a run starts from: plastic ground remembers the
    /// relief as its rest, any other law pulls back to `L0`.
    pub fn starting_rest_lengths(&self) -> Vec<f32> {
        if self.ground.law == crate::model::GroundLaw::Plastic {
            self.starting_heights()
        } else {
            vec![self.ground.rest_length; self.width() * self.height()]
        }
    }

    /// The heights a run starts from: the rest length, raised or lowered by
    /// the relief where the model has one (docs/model.md, "`[maps]`").
    pub fn starting_heights(&self) -> Vec<f32> {
        let l0 = self.ground.rest_length;
        match &self.fields.relief {
            Some(r) => r.iter().map(|d| l0 + d).collect(),
            None => vec![l0; self.width() * self.height()],
        }
    }
    pub fn height(&self) -> usize {
        self.calibration.height
    }

    /// Elastic and viscous weight of directed link `l` of the stencil at
    /// phyxel (i, j): the stencil weight, times the stochastic keep of the
    /// undirected link, times (elastic only) the mean Kn multiplier of its
    /// two ends. Symmetric by construction: both ends compute the same value.
    pub fn link_weight(&self, l: usize, i: i64, j: i64) -> (f32, f32) {
        let link = self.links.stencil.links[l];
        let (w, h) = (self.width() as i64, self.height() as i64);
        let (oi, oj) = (i + link.di as i64, j + link.dj as i64);
        let mut wk = link.w;
        let wz = link.w;
        if let Some((p, seed)) = self.links.stochastic {
            // the undirected link, named by its backward end and forward direction
            let (mut fi, mut fj, di, dj) =
                if link.is_forward() { (i, j, link.di, link.dj) } else { (oi, oj, -link.di, -link.dj) };
            if self.edge == Edge::Periodic {
                fi = fi.rem_euclid(w);
                fj = fj.rem_euclid(h);
            }
            if !stochastic_keep(seed, p, fi, fj, di, dj) {
                return (0.0, 0.0);
            }
        }
        if let Some(km) = &self.kn_map {
            let at = |a: i64, b: i64| -> Option<f32> {
                let (a, b) = if self.edge == Edge::Periodic { (a.rem_euclid(w), b.rem_euclid(h)) } else { (a, b) };
                (a >= 0 && a < w && b >= 0 && b < h).then(|| km[(b * w + a) as usize])
            };
            let here = at(i, j).unwrap_or(1.0);
            let there = at(oi, oj).unwrap_or(here);
            wk *= 0.5 * (here + there);
        }
        (wk, wz)
    }

    /// The stability margin (docs/model.md#stability).
    pub fn stability(&self) -> Stability {
        self.stability_with_markers(self.max_marker)
    }

    /// The margin when the stiffest marker delivered is `(Km/f, Zm)` per
    /// step (a live source's own parameters) rather than the model's.
    pub fn stability_with_markers(&self, marker: (f32, f32)) -> Stability {
        self.stability_of(marker, self.link_operator(), None)
    }

    /// The margin a single marker may take: the stability margin with no
    /// marker at all. A marker's `Km/f + 2·Zm` per step must stay below it
    /// (docs/model.md#stability); computed once per model by the caller of
    /// [`Coefficients::check_marker`].
    pub fn marker_room(&self) -> f64 {
        self.stability_with_markers((0.0, 0.0)).margin
    }

    /// The one rule for a marker that brings its own parameters (a network
    /// frame's, a file's, Python's `markers=`): the model with that marker
    /// must stay stable, as the model and a live parameter must. `room` is
    /// [`Coefficients::marker_room`]. The refusal is the model's own words,
    /// for the marker's values.
    pub fn check_marker(&self, m: &Marker, room: f64) -> Result<(), String> {
        if !m.has_params() {
            return Ok(());
        }
        let a = self.markers.resolve(m);
        let (kf, zm) = (a.km / a.flattening, a.zm);
        if room - (kf as f64 + 2.0 * zm as f64) > 0.0 {
            return Ok(());
        }
        Err(self.stability_with_markers((kf, zm)).refusal())
    }

    /// The largest eigenvalue of the model's link operator for a unit
    /// coefficient: exact within 3×3, else the Gershgorin bound.
    pub fn link_operator(&self) -> f64 {
        let st = &self.links.stencil;
        // any stencil within 3×3 has an exact stiffest mode; the shape
        // decides, not a float comparison of weight sums
        if st.reach() <= 1 {
            stiffest_mode_3x3(st.dir_weights())
        } else {
            2.0 * st.weight_sums().2 as f64 // Gershgorin
        }
    }

    /// The stiffest marker of the model and its paths, `(Km/f, Zm)` per
    /// step, and the largest Km alone.
    pub fn marker_extremes(&self) -> ((f32, f32), f32) {
        (self.max_marker, self.max_km)
    }

    /// The margin for a stiffest marker `(stiffness, Zm)` per step and a
    /// link operator whose largest eigenvalue for a unit coefficient is
    /// `link_operator` (a volume gives its own, [`crate::volume`]), and,
    /// where given, the largest per-step ground viscosity of any phyxel (a
    /// volume's absorbing faces) in place of the coat's own.
    pub fn stability_of(&self, marker: (f32, f32), link_operator: f64, ground_viscosity: Option<f32>) -> Stability {
        let max_of = |f: &Option<Vec<f32>>, uniform: f32| -> f64 {
            f.as_ref().map_or(uniform, |v| v.iter().copied().fold(0.0, f32::max)) as f64
        };
        let k0 = max_of(&self.fields.k0, self.ground.k0);
        let z0_ground = ground_viscosity.map_or_else(|| max_of(&self.fields.z0, self.ground.z0), |z| z as f64);
        let z0_map_free = self.ground.z0 as f64;
        let band = (z0_ground - z0_map_free).max(0.0);
        let kn_mul = self.kn_map.as_ref().map_or(1.0, |v| v.iter().copied().fold(0.0, f32::max)) as f64;
        let bound = |c: f64| -> f64 { c * link_operator };
        let links_k = bound(self.links.kn as f64 * kn_mul);
        let links_z = bound(self.links.zn as f64);
        let (km, zm) = marker;
        let terms = vec![
            ("ground.stiffness", k0),
            ("ground.viscosity", 2.0 * z0_map_free),
            ("boundary.band_viscosity", 2.0 * band),
            ("neighbours.stiffness", links_k),
            ("neighbours.viscosity", 2.0 * links_z),
            ("markers.stiffness", km as f64),
            ("markers.viscosity", 2.0 * zm as f64),
        ];
        let lambda_k = k0 + links_k + km as f64;
        let lambda_z = z0_ground + links_z + zm as f64;
        Stability { lambda_k, lambda_z, margin: 4.0 - (lambda_k + 2.0 * lambda_z), terms }
    }
}

/// The largest eigenvalue of the link operator of a 3×3 stencil of unit
/// coefficient, weights given in `Stencil::DIRS` order (E, W, N, S, NE, SW,
/// NW, SE). For a mode of wave numbers (u, v) it is
/// `2·[wE(1−cos u) + wN(1−cos v) + wNE(1−cos(u+v)) + wNW(1−cos(u−v))]`;
/// with one axis weight Ke and one diagonal weight Kd its maximum is
/// `max(8·Ke, 4·Ke + 8·Kd)` (docs/model.md#stability), otherwise it is found
/// by a scan and a local refinement, to ~1e-12 relative.
pub fn stiffest_mode_3x3(w: [f32; 8]) -> f64 {
    let (we, wn) = (w[0].max(w[1]) as f64, w[2].max(w[3]) as f64);
    let (wne, wnw) = (w[4].max(w[5]) as f64, w[6].max(w[7]) as f64);
    if we == wn && wne == wnw {
        return (8.0 * we).max(4.0 * we + 8.0 * wne);
    }
    let lambda = |u: f64, v: f64| {
        2.0 * (we * (1.0 - u.cos()) + wn * (1.0 - v.cos()) + wne * (1.0 - (u + v).cos()) + wnw * (1.0 - (u - v).cos()))
    };
    use std::f64::consts::PI;
    // λ(u, v) = λ(−u, −v): u in [0, π], v in [−π, π] covers every mode
    let n = 64;
    let (mut best, mut bu, mut bv) = (f64::MIN, 0.0, 0.0);
    for a in 0..=n {
        for b in 0..=2 * n {
            let (u, v) = (PI * a as f64 / n as f64, PI * (b as f64 / n as f64 - 1.0));
            let l = lambda(u, v);
            if l > best {
                (best, bu, bv) = (l, u, v);
            }
        }
    }
    // pattern search around the best grid point
    let mut h = PI / n as f64;
    while h > 1e-13 {
        let mut moved = false;
        for (du, dv) in [(h, 0.0), (-h, 0.0), (0.0, h), (0.0, -h), (h, h), (-h, -h), (h, -h), (-h, h)] {
            let l = lambda(bu + du, bv + dv);
            if l > best {
                (best, bu, bv) = (l, bu + du, bv + dv);
                moved = true;
            }
        }
        if !moved {
            h *= 0.5;
        }
    }
    best
}

/// Per-step ground viscosity at the very edge of an absorbing band, unless
/// the model gives one: strong enough to absorb, far from the limit of 4.
const DEFAULT_BAND_Z: f32 = 0.3;

// (here rather than beside the model: it counts the stencil's links)
impl super::Model {
    /// About how many bytes simulating this model takes: the state (heights
    /// at n, n−1 and n+1, two rest lengths), the per-phyxel fields its maps,
    /// absorbing band or per-link weights need (kept by the coefficients
    /// and again by a kernel), and a frame to read back or draw.
    pub fn memory_estimate(&self) -> u64 {
        let n = self.grid.size[0] as u64 * self.grid.size[1] as u64;
        let mut per_phyxel = 5 * 4 + 2 * 4;
        let m = &self.maps;
        let ground_maps =
            [m.mask.is_some(), m.ground_stiffness.is_some(), m.ground_viscosity.is_some(), m.threshold.is_some()];
        if m.relief.is_some() {
            per_phyxel += 4;
        }
        if ground_maps.iter().any(|&b| b) || self.boundary.edge == crate::model::Edge::Absorbing {
            // the coefficients' fields, and the kernel's four full ones
            per_phyxel += ground_maps.iter().filter(|&&b| b).count() as u64 * 4 + 16;
        }
        let per_link =
            self.neighbours.topology == crate::model::TopologyKind::Stochastic || m.neighbour_stiffness.is_some();
        if per_link {
            let links = Stencil::from_neighbours(&self.neighbours).links.len() as u64;
            per_phyxel += 2 * 4 * links + 4;
        }
        n * per_phyxel
    }
}
