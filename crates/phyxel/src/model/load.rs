//! Parsing and validating a model description, with errors that name the
//! file, the key and the line.

use std::fmt;
use std::path::{Path, PathBuf};

use super::{default_step, Edge, Model, TopologyKind};

/// Where a model's text came from, for error messages and relative paths.
#[derive(Debug, Clone, PartialEq)]
pub enum Origin {
    /// A built-in preset, by name.
    BuiltIn(String),
    /// A file on disk.
    File(PathBuf),
    /// Text a program gave (a Python dict or string): how to call it in messages.
    Given(String),
}

impl Origin {
    /// The folder that relative map paths are resolved against.
    pub fn base_dir(&self) -> Option<&Path> {
        match self {
            Origin::BuiltIn(_) => None,
            Origin::File(p) => p.parent(),
            // relative map paths are the working folder's
            Origin::Given(_) => None,
        }
    }
}

impl fmt::Display for Origin {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Origin::BuiltIn(name) => write!(f, "built-in preset '{name}'"),
            Origin::File(p) => write!(f, "{}", p.display()),
            Origin::Given(what) => f.write_str(what),
        }
    }
}

/// A model that could not be read or is not valid.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    #[error("cannot read {path}: {err}")]
    Io { path: PathBuf, err: std::io::Error },
    #[error("{source_name}:{line}: {message}")]
    Syntax { source_name: String, line: usize, message: String },
    #[error("{source_name}:{line}: `{key}` {message}")]
    Invalid { source_name: String, line: usize, key: String, message: String },
    #[error("{source_name}: map `{key}`: {message}")]
    Map { source_name: String, key: String, message: String },
    #[error("no built-in preset named '{0}' (run `phyxel presets` for the list)")]
    UnknownPreset(String),
    #[error("{source_name}: a {width}×{height} grid needs about {} of memory, but only {} is available", human_bytes(*need), human_bytes(*available))]
    TooLarge { source_name: String, width: usize, height: usize, need: u64, available: u64 },
}

/// A byte count for people: `1.9 GiB`.
pub fn human_bytes(b: u64) -> String {
    let units = ["bytes", "KiB", "MiB", "GiB", "TiB", "PiB"];
    let mut v = b as f64;
    let mut k = 0;
    while v >= 1024.0 && k + 1 < units.len() {
        v /= 1024.0;
        k += 1;
    }
    if k == 0 {
        format!("{b} bytes")
    } else {
        format!("{v:.1} {}", units[k])
    }
}

/// The memory this process may still take: `MemAvailable` of
/// `/proc/meminfo`, or `None` where the system does not say.
pub fn available_memory() -> Option<u64> {
    let info = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = info.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024)
}

impl ModelError {
    /// The key the error is about, if any.
    pub fn key(&self) -> Option<&str> {
        match self {
            ModelError::Invalid { key, .. } | ModelError::Map { key, .. } => Some(key),
            _ => None,
        }
    }
    /// The 1-based line the error is about, if known.
    pub fn line(&self) -> Option<usize> {
        match self {
            ModelError::Invalid { line, .. } | ModelError::Syntax { line, .. } => Some(*line),
            _ => None,
        }
    }
}

/// One failed check: a dotted key path and what is wrong with it.
struct Violation {
    key: String,
    message: String,
}

impl Model {
    /// Parse and validate a model from TOML text.
    pub fn from_toml(text: &str, source: &Origin) -> Result<Model, ModelError> {
        let mut model: Model = toml::from_str(text).map_err(|e| {
            let line = e.span().map(|s| line_of(text, s.start)).unwrap_or(1);
            ModelError::Syntax { source_name: source.to_string(), line, message: e.message().trim().to_string() }
        })?;
        // `[time] rate` sets the step (given both, `check` holds them to agree)
        if let Some(r) = model.time.rate {
            if model.time.step == default_step() && r > 0.0 && r.is_finite() {
                model.time.step = 1.0 / r;
            }
        }
        if model.name.is_empty() {
            model.name = match source {
                Origin::BuiltIn(n) => n.clone(),
                Origin::Given(_) => "model".into(),
                Origin::File(p) => p.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default(),
            };
        }
        if let Some(v) = model.check().into_iter().next() {
            let line = key_line(text, &v.key).unwrap_or(1);
            return Err(ModelError::Invalid { source_name: source.to_string(), line, key: v.key, message: v.message });
        }
        if model.compare.is_some() {
            if let Err(message) = model.variants() {
                let line = key_line(text, "compare.values").unwrap_or(1);
                return Err(ModelError::Invalid {
                    source_name: source.to_string(),
                    line,
                    key: "compare.values".into(),
                    message,
                });
            }
        }
        Ok(model)
    }

    /// Read a model from a file.
    pub fn from_file(path: &Path) -> Result<Model, ModelError> {
        let text = std::fs::read_to_string(path).map_err(|err| ModelError::Io { path: path.to_path_buf(), err })?;
        Model::from_toml(&text, &Origin::File(path.to_path_buf()))
    }

    /// Validate ranges; returns every violation, in the order of the file's sections.
    pub fn validate(&self) -> Result<(), String> {
        match self.check().into_iter().next() {
            None => Ok(()),
            Some(v) => Err(format!("`{}` {}", v.key, v.message)),
        }
    }

    fn check(&self) -> Vec<Violation> {
        let mut v = Vec::new();
        let mut bad = |key: &str, message: String| v.push(Violation { key: key.to_string(), message });
        let g = &self.grid;
        if !g.size.iter().all(|s| super::GRID_SIDES.contains(s)) {
            bad("grid.size", format!("must be between 3 and 65536 phyxels on each side, got {:?}", g.size));
        }
        // a volume (docs/model.md#volumes-the-3d-dpcm)
        match g.depth {
            Some(d) if !(1..=65536).contains(&d) => {
                bad("grid.size", format!("a volume's depth must be 1 to 65536 layers, got {d}"))
            }
            Some(_) => {
                if let Some(t) = g.thickness {
                    if !(t > 0.0 && t.is_finite()) {
                        bad("grid.extent", format!("a volume's thickness must be positive and finite, got {t}"));
                    }
                }
                if self.storage.bits != 32 {
                    bad("storage.bits", "a volume keeps float32: drop [storage]".into());
                }
                if self.compare.is_some() {
                    bad("compare", "compares coats side by side; a volume has no [compare] yet".into());
                }
                if self.maps.relief.is_some() {
                    bad("maps.relief", "shapes a coat's starting heights; a volume starts at rest".into());
                }
                match &self.maps.solid {
                    Some(super::SolidMap::Layers(l)) if l.len() != g.depth.unwrap_or(1) => bad(
                        "maps.solid",
                        format!(
                            "names {} images for {} layers: one image a layer, the bottom first",
                            l.len(),
                            g.depth.unwrap_or(1)
                        ),
                    ),
                    Some(super::SolidMap::Array(f)) if !f.to_ascii_lowercase().ends_with(".npy") => bad(
                        "maps.solid",
                        format!("`{f}` is not a .npy file: give a (D, H, W) .npy array or a list of one image a layer"),
                    ),
                    _ => {}
                }
            }
            None => {
                if self.volume.is_some() {
                    bad("volume", "describes a volume: give the grid a depth, size = [W, H, D]".into());
                }
                if self.neighbours.topology.is_3d() {
                    bad(
                        "neighbours.topology",
                        format!(
                            "`{}` links the layers of a volume: give the grid a depth, size = [W, H, D]",
                            format!("{:?}", self.neighbours.topology).to_lowercase()
                        ),
                    );
                }
                if self.boundary.faces.is_some() {
                    bad("boundary.faces", "sets a volume's faces: a coat has one `edge` rule".into());
                }
                if self.maps.solid.is_some() {
                    bad("maps.solid", "marks a volume's solid phyxels: a coat's are `maps.mask`".into());
                }
            }
        }
        if let Some(c) = self.neighbours.corner_weight {
            if !(c >= 0.0 && c.is_finite()) {
                bad("neighbours.corner_weight", format!("must be ≥ 0, got {c}"));
            }
        }
        if g.is_volume() {
            let e = self.boundary.face_edges();
            for (a, axis) in ["west and east", "south and north", "bottom and top"].iter().enumerate() {
                if (e[2 * a] == Edge::Periodic) != (e[2 * a + 1] == Edge::Periodic) {
                    bad(
                        "boundary.faces",
                        format!("periodic faces come in pairs: {axis} must both be periodic or neither"),
                    );
                }
            }
        }
        if let Some(e) = g.extent {
            if !(e[0] > 0.0 && e[1] > 0.0 && e[0].is_finite() && e[1].is_finite()) {
                bad("grid.extent", format!("must be positive and finite, got {e:?}"));
            }
        }
        if !g.plane.is_finite() || !g.origin.iter().all(|x| x.is_finite()) {
            bad("grid.origin", "and grid.plane must be finite".into());
        }
        if !(self.time.step > 0.0 && self.time.step.is_finite()) {
            bad("time.step", format!("must be a positive number of seconds, got {}", self.time.step));
        }
        if let Some(r) = self.time.rate {
            if !(r > 0.0 && r.is_finite()) {
                bad("time.rate", format!("must be a positive number of steps a second (Hz), got {r}"));
            } else if (self.time.step * r - 1.0).abs() > 1e-9 {
                bad("time.rate", format!("is {r} Hz but time.step is {} s: give one of them", self.time.step));
            }
        }
        if let Some(a) = &self.audio {
            if let Some(sd) = &a.sounding {
                if !a.listen.is_empty() {
                    bad(
                        "audio.listen",
                        "is heard through its sounding coat (`audio.sounding`): the listening points are that \
                         coat's, in its model"
                            .into(),
                    );
                }
                if !sd.offset.iter().all(|v| v.is_finite()) {
                    bad("audio.sounding.offset", format!("must be finite, got {:?}", sd.offset));
                }
                if g.is_volume() {
                    bad("audio.sounding", "couples a sounding coat to a 2D coat; a volume has none yet".into());
                }
            }
            if !(1..=64).contains(&a.channels) {
                bad("audio.channels", format!("must be 1 to 64, got {}", a.channels));
            } else {
                let [w, h] = [self.grid.size[0], self.grid.size[1]];
                for (k, p) in a.listen.iter().enumerate() {
                    if let Err(e) = p.place(w, h, a.channels) {
                        bad("audio.listen", format!("point {}: {e}", k + 1));
                    }
                }
            }
        }
        if !(self.time.mass > 0.0 && self.time.mass.is_finite()) {
            bad("time.mass", format!("must be a positive mass in kg, got {}", self.time.mass));
        }
        let gr = &self.ground;
        non_negative(&mut bad, "ground.stiffness", gr.stiffness);
        non_negative(&mut bad, "ground.viscosity", gr.viscosity);
        if !gr.rest_length.is_finite() {
            bad("ground.rest_length", "must be finite".into());
        }
        // checked whatever the law, so that a live change to a visco-elastic
        // ground cannot store a value a later switch to plastic would use
        if !(gr.threshold >= 0.0 && gr.threshold.is_finite()) {
            bad("ground.threshold", format!("must be ≥ 0 and finite, got {}", gr.threshold));
        }
        if !(0.0..=1.0).contains(&gr.recovery) {
            bad("ground.recovery", format!("must lie in [0, 1] (a fraction per step), got {}", gr.recovery));
        }
        let n = &self.neighbours;
        non_negative(&mut bad, "neighbours.stiffness", n.stiffness);
        non_negative(&mut bad, "neighbours.viscosity", n.viscosity);
        if !(n.diagonal_weight >= 0.0 && n.diagonal_weight.is_finite()) {
            bad("neighbours.diagonal_weight", format!("must be ≥ 0, got {}", n.diagonal_weight));
        }
        if !(n.slope_threshold >= 0.0 && n.slope_threshold.is_finite()) {
            bad("neighbours.slope_threshold", format!("must be ≥ 0, got {}", n.slope_threshold));
        }
        match n.topology {
            TopologyKind::Radius => match n.radius {
                Some(r) if (1.0..=8.0).contains(&r) => {}
                Some(r) => bad("neighbours.radius", format!("must lie in [1, 8] phyxels, got {r}")),
                None => bad("neighbours.radius", "is required by the radius topology".into()),
            },
            TopologyKind::Stochastic => {
                match n.probability {
                    Some(p) if (0.0..=1.0).contains(&p) => {}
                    Some(p) => bad("neighbours.probability", format!("must lie in [0, 1], got {p}")),
                    None => bad("neighbours.probability", "is required by the stochastic topology".into()),
                }
                if !matches!(n.base, None | Some(TopologyKind::Axis | TopologyKind::Diagonal | TopologyKind::Moore)) {
                    bad("neighbours.base", "must be axis, diagonal or moore".into());
                }
            }
            TopologyKind::Custom if n.stencil.is_none() && n.stencil_3d.is_some() => {}
            TopologyKind::Custom => match &n.stencil {
                None => bad("neighbours.stencil", "is required by the custom topology".into()),
                Some(s) => {
                    for e in s {
                        let (di, dj, w) = (e[0], e[1], e[2]);
                        if di.fract() != 0.0
                            || dj.fract() != 0.0
                            || di.abs() > 8.0
                            || dj.abs() > 8.0
                            || (di == 0.0 && dj == 0.0)
                        {
                            bad(
                                "neighbours.stencil",
                                format!("offsets must be whole phyxels within 8, not (0, 0); got ({di}, {dj})"),
                            );
                            break;
                        }
                        if !(w >= 0.0 && w.is_finite()) {
                            bad("neighbours.stencil", format!("weights must be ≥ 0, got {w}"));
                            break;
                        }
                    }
                }
            },
            _ => {}
        }
        if let Some(s3) = &n.stencil_3d {
            if !g.is_volume() {
                bad(
                    "neighbours.stencil_3d",
                    "links the layers of a volume: a coat's custom links are `stencil`".into(),
                );
            } else if n.topology != TopologyKind::Custom {
                bad("neighbours.stencil_3d", "is for topology = \"custom\"".into());
            }
            for e in s3 {
                let whole = e[..3].iter().all(|o| o.fract() == 0.0 && o.abs() <= 8.0);
                if !whole || e[..3].iter().all(|&o| o == 0.0) {
                    bad(
                        "neighbours.stencil_3d",
                        format!(
                            "offsets must be whole phyxels within 8, not (0, 0, 0); got ({}, {}, {})",
                            e[0], e[1], e[2]
                        ),
                    );
                    break;
                }
                if !(e[3] >= 0.0 && e[3].is_finite()) {
                    bad("neighbours.stencil_3d", format!("weights must be ≥ 0, got {}", e[3]));
                    break;
                }
            }
        }
        let m = &self.markers;
        if !(m.radius > 0.0 && m.radius.is_finite()) {
            bad("markers.radius", format!("must be positive, got {}", m.radius));
        }
        non_negative(&mut bad, "markers.stiffness", m.stiffness);
        non_negative(&mut bad, "markers.viscosity", m.viscosity);
        if !(m.flattening > 0.0 && m.flattening.is_finite()) {
            bad("markers.flattening", format!("must be > 0 (1 = sphere), got {}", m.flattening));
        }
        if !m.height_offset.is_finite() {
            bad("markers.height_offset", "must be finite".into());
        }
        let b = &self.boundary;
        let edges = b.face_edges();
        let sides = [g.size[0], g.size[1], g.depth.unwrap_or(usize::MAX)];
        let smallest = (0..3)
            .filter(|&a| edges[2 * a] == Edge::Absorbing || edges[2 * a + 1] == Edge::Absorbing)
            .map(|a| sides[a])
            .min();
        if let Some(smallest) = smallest {
            if b.band == 0 || 2 * b.band >= smallest {
                bad("boundary.band", format!("must be ≥ 1 and less than half the grid, got {}", b.band));
            }
            if let Some(z) = b.band_viscosity {
                non_negative(&mut bad, "boundary.band_viscosity", z);
            }
        }
        if let Some(r) = self.preview.range {
            if !(r > 0.0 && r.is_finite()) {
                bad("preview.range", format!("must be > 0, got {r}"));
            }
        }
        if let Some(s) = self.preview.seconds {
            if !(s > 0.0 && s.is_finite()) {
                bad("preview.seconds", format!("must be > 0, got {s}"));
            }
        }
        let m = &self.maps;
        for (key, spec) in [
            ("maps.ground_stiffness", &m.ground_stiffness),
            ("maps.ground_viscosity", &m.ground_viscosity),
            ("maps.neighbour_stiffness", &m.neighbour_stiffness),
            ("maps.threshold", &m.threshold),
            ("maps.relief", &m.relief),
        ] {
            if let Some(s) = spec {
                if !(s.low.is_finite() && s.high.is_finite()) {
                    bad(key, format!("needs finite `low` and `high`, got {} and {}", s.low, s.high));
                }
            }
        }
        let st = &self.storage;
        if !(st.bits == 32 || (2..=16).contains(&st.bits)) {
            bad("storage.bits", format!("must be 32 (float) or 2 to 16, got {}", st.bits));
        }
        if !(st.range[0] < st.range[1] && st.range.iter().all(|x| x.is_finite())) {
            bad("storage.range", format!("must be [low, high] with low < high, got {:?}", st.range));
        }
        if let Some(u) = &self.upstream {
            if !self.paths.is_empty() {
                bad("upstream", format!("names the scene `{u}` that makes the markers: drop the [[path]] sections"));
            }
        }
        if let Some(c) = &self.compare {
            if c.values.len() < 2 {
                bad("compare.values", format!("needs at least two values to compare, got {}", c.values.len()));
            }
            if !c.labels.is_empty() && c.labels.len() != c.values.len() {
                bad(
                    "compare.labels",
                    format!("needs one label per value ({}), got {}", c.values.len(), c.labels.len()),
                );
            }
            if c.key.starts_with("grid") || c.key == "compare" || c.key.starts_with("compare.") {
                bad("compare.key", format!("`{}` cannot vary: the variants share the grid", c.key));
            }
        }
        for (i, p) in self.paths.iter().enumerate() {
            if let Err((field, msg)) = p.check() {
                bad(&format!("path[{i}].{field}"), msg);
            }
        }
        v
    }
}

fn non_negative(bad: &mut impl FnMut(&str, String), key: &str, x: f64) {
    if !(x >= 0.0 && x.is_finite()) {
        bad(key, format!("must be ≥ 0 and finite, got {x}"));
    }
}

/// 1-based line of a byte offset.
fn line_of(text: &str, offset: usize) -> usize {
    text[..offset.min(text.len())].bytes().filter(|&b| b == b'\n').count() + 1
}

/// The line where a dotted key (`ground.stiffness`, `path[2].speed`) is
/// written; falls back to its table, then to nothing.
fn key_line(text: &str, key: &str) -> Option<usize> {
    use toml::de::{DeTable, DeValue};
    let doc = DeTable::parse(text).ok()?;
    let mut table = doc.get_ref();
    let mut best: Option<usize> = None;
    for part in key.split('.') {
        let (name, index) = match part.split_once('[') {
            Some((n, rest)) => (n, rest.trim_end_matches(']').parse::<usize>().ok()),
            None => (part, None),
        };
        // `path[i]` is written `[[path]]`
        let (k, value) = table.iter().find(|(k, _)| k.get_ref().as_ref() == name)?;
        best = Some(line_of(text, k.span().start));
        let mut value = value;
        if let Some(i) = index {
            if let DeValue::Array(items) = value.get_ref() {
                value = items.get(i)?;
                best = Some(line_of(text, value.span().start));
            }
        }
        match value.get_ref() {
            DeValue::Table(t) => table = t,
            _ => break,
        }
    }
    best
}
