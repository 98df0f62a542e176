//! Scripted marker paths: lines, polylines, circles, Lissajous figures and
//! seeded random walks, so that a preset runs without outside input.

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::{Marker, MarkerSource};

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PathKind {
    Line,
    Polyline,
    Circle,
    Lissajous,
    RandomWalk,
}

/// What a line or polyline does at its end.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum PathEnd {
    /// Start again from the first point.
    #[default]
    Loop,
    /// Come back along the path.
    Bounce,
    /// The marker vanishes at the end.
    Once,
}

/// One scripted path (`[[path]]` in a preset), carrying `count` markers.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PathSpec {
    pub kind: PathKind,
    /// Line and polyline vertices (world units).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub points: Vec<[f32; 2]>,
    /// Centre of a circle or Lissajous figure.
    #[serde(default)]
    pub center: [f32; 2],
    /// Half-sizes of a circle (both equal) or Lissajous figure.
    #[serde(default)]
    pub amplitude: [f32; 2],
    /// Lissajous frequencies (Hz) along x and y.
    #[serde(default)]
    pub frequency: [f32; 2],
    /// Lissajous phase of x relative to y, in radians; start angle of a circle.
    #[serde(default)]
    pub phase: f32,
    /// Speed along lines, polylines, circles and random walks (world units per s).
    #[serde(default)]
    pub speed: f32,
    #[serde(default)]
    pub end: PathEnd,
    /// Random walk: seed and area `[[x0, y0], [x1, y1]]` (defaults to the grid).
    #[serde(default)]
    pub seed: u64,
    #[serde(default)]
    pub area: Option<[[f32; 2]; 2]>,
    /// Number of markers following each other on the path.
    #[serde(default = "one")]
    pub count: u32,
    /// Time (s) between successive markers on the path.
    #[serde(default)]
    pub spacing: f32,
    /// Active from `start` to `stop` seconds; absent outside.
    #[serde(default)]
    pub start: f32,
    #[serde(default)]
    pub stop: Option<f32>,
    /// First marker id (defaults to following the previous path's ids).
    #[serde(default)]
    pub id: Option<u32>,
    /// World height of a 3D marker; 2D when absent.
    #[serde(default)]
    pub z: Option<f32>,
    /// Vertical bobbing `[amplitude, frequency in Hz]` around `z` (which it
    /// needs): a floating or dipping marker that rings the surface.
    #[serde(default)]
    pub bob: Option<[f32; 2]>,
    /// `[height, seconds]`: the marker starts `height` above `z` (which it
    /// needs) and lowers to it over `seconds` along a half cosine, so that
    /// it sinks in gently instead of plunging (a plunge rings the whole
    /// surface for seconds).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub descend: Option<[f32; 2]>,
    /// Per-marker overrides of the model's marker defaults.
    #[serde(default)]
    pub radius: Option<f32>,
    #[serde(default)]
    pub stiffness: Option<f64>,
    #[serde(default)]
    pub viscosity: Option<f64>,
    #[serde(default)]
    pub flattening: Option<f32>,
}

fn one() -> u32 {
    1
}

impl PathSpec {
    /// A random-walk path over an area, as the benchmark uses.
    pub fn random_walk(seed: u64, area: [[f32; 2]; 2], speed: f32, radius: f32) -> PathSpec {
        PathSpec {
            kind: PathKind::RandomWalk,
            points: vec![],
            center: [0.0; 2],
            amplitude: [0.0; 2],
            frequency: [0.0; 2],
            phase: 0.0,
            speed,
            end: PathEnd::Loop,
            seed,
            area: Some(area),
            count: 1,
            spacing: 0.0,
            start: 0.0,
            stop: None,
            id: None,
            z: None,
            bob: None,
            descend: None,
            radius: Some(radius),
            stiffness: None,
            viscosity: None,
            flattening: None,
        }
    }

    /// Check the fields the kind needs; `Err((field, message))`.
    pub fn check(&self) -> Result<(), (&'static str, String)> {
        let finite2 = |p: &[f32; 2]| p[0].is_finite() && p[1].is_finite();
        match self.kind {
            PathKind::Line if self.points.len() != 2 => {
                return Err(("points", format!("a line needs exactly 2 points, got {}", self.points.len())))
            }
            PathKind::Polyline if self.points.len() < 2 => {
                return Err(("points", format!("a polyline needs at least 2 points, got {}", self.points.len())))
            }
            PathKind::Circle if !(self.amplitude[0] > 0.0) => {
                return Err(("amplitude", "a circle needs amplitude = [r, r] with r > 0".into()))
            }
            _ => {}
        }
        if !self.points.iter().all(finite2) || !finite2(&self.center) || !finite2(&self.amplitude) {
            return Err(("points", "coordinates must be finite".into()));
        }
        if !(self.speed >= 0.0 && self.speed.is_finite()) {
            return Err(("speed", format!("must be ≥ 0, got {}", self.speed)));
        }
        if matches!(self.kind, PathKind::Line | PathKind::Polyline | PathKind::RandomWalk | PathKind::Circle)
            && self.speed == 0.0
        {
            return Err(("speed", "must be > 0 for this kind of path".into()));
        }
        if let Some([a, f]) = self.bob {
            if self.z.is_none() {
                return Err(("bob", "needs the marker's height `z` to bob around".into()));
            }
            if !(a.is_finite() && f.is_finite() && f >= 0.0) {
                return Err(("bob", format!("must be [amplitude, frequency ≥ 0], got [{a}, {f}]")));
            }
        }
        if let Some([h, secs]) = self.descend {
            if self.z.is_none() {
                return Err(("descend", "needs the marker's height `z` to descend to".into()));
            }
            if !(h >= 0.0 && h.is_finite() && secs > 0.0 && secs.is_finite()) {
                return Err(("descend", format!("must be [height ≥ 0, seconds > 0], got [{h}, {secs}]")));
            }
        }
        if self.count == 0 || self.count > 100_000 {
            return Err(("count", format!("must lie in [1, 100000], got {}", self.count)));
        }
        if let Some(r) = self.radius {
            if !(r > 0.0 && r.is_finite()) {
                return Err(("radius", format!("must be > 0, got {r}")));
            }
        }
        if let Some(f) = self.flattening {
            if !(f > 0.0 && f.is_finite()) {
                return Err(("flattening", format!("must be > 0, got {f}")));
            }
        }
        Ok(())
    }

    /// Move the path with its grid when the grid is resized about `origin`.
    pub fn rescale(&mut self, origin: [f32; 2], s: [f32; 2]) {
        let map = |p: [f32; 2]| [origin[0] + (p[0] - origin[0]) * s[0], origin[1] + (p[1] - origin[1]) * s[1]];
        for p in &mut self.points {
            *p = map(*p);
        }
        self.center = map(self.center);
        self.amplitude = [self.amplitude[0] * s[0], self.amplitude[1] * s[1]];
        if let Some(a) = &mut self.area {
            *a = [map(a[0]), map(a[1])];
        }
        self.speed *= s[0].max(s[1]);
    }
}

/// A compiled path: positions as a function of time.
#[derive(Debug, Clone)]
struct Track {
    spec: PathSpec,
    first_id: u32,
    /// Vertices and cumulative arc length (lines, polylines, random walks).
    vertices: Vec<[f32; 2]>,
    arc: Vec<f32>,
    /// The path's length (the last arc length).
    total: f32,
    /// The segment the last position fell on, with its ends: a marker moves
    /// on to the same or the next one from step to step, so most positions
    /// need no search, and read only this track (not its vertices, which
    /// for thousands of paths lie all over the cache).
    segment: std::cell::Cell<Segment>,
}

/// Segment k of a path (1 ≤ k < vertices): from vertex k − 1 to vertex k,
/// their arc lengths and positions.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct Segment {
    k: usize,
    a: [f32; 2],
    p: [f32; 2],
    q: [f32; 2],
}

/// Markers moving along scripted paths.
#[derive(Debug, Clone)]
pub struct Script {
    tracks: Vec<Track>,
    /// Each group's markers, when placed in parallel.
    groups: Vec<Vec<Marker>>,
}

impl Script {
    /// Compile paths; `grid_area` is the default area of random walks.
    pub fn new(paths: &[PathSpec], grid_area: [[f32; 2]; 2]) -> Script {
        let mut next_id = 0u32;
        let tracks = paths
            .iter()
            .map(|spec| {
                let first_id = spec.id.unwrap_or(next_id);
                next_id = first_id + spec.count;
                let vertices = match spec.kind {
                    PathKind::Line | PathKind::Polyline => spec.points.clone(),
                    PathKind::RandomWalk => random_waypoints(spec.seed, spec.area.unwrap_or(grid_area)),
                    _ => vec![],
                };
                let mut arc = vec![0.0f32];
                for w in vertices.windows(2) {
                    let d = ((w[1][0] - w[0][0]).powi(2) + (w[1][1] - w[0][1]).powi(2)).sqrt();
                    arc.push(arc.last().unwrap() + d);
                }
                let total = *arc.last().unwrap();
                let track = Track { spec: spec.clone(), first_id, vertices, arc, total, segment: Default::default() };
                if track.vertices.len() >= 2 {
                    track.segment.set(track.segment(1));
                }
                track
            })
            .collect();
        Script { tracks, groups: Vec::new() }
    }

    /// Number of markers when all paths are active.
    pub fn max_markers(&self) -> usize {
        self.tracks.iter().map(|t| t.spec.count as usize).sum()
    }
}

impl MarkerSource for Script {
    fn markers_at(&mut self, t: f64, out: &mut Vec<Marker>) {
        out.clear();
        if self.max_markers() < PARALLEL_TRACKS {
            self.tracks.iter().for_each(|tr| tr.markers_at(t, out));
            return;
        }
        // thousands of paths: groups of them on the rayon threads, each into
        // its own buffer (kept from frame to frame), joined in path order
        self.groups.resize_with(self.tracks.len().div_ceil(GROUP), Vec::new);
        self.tracks.par_chunks_mut(GROUP).zip(self.groups.par_iter_mut()).for_each(|(group, v)| {
            v.clear();
            group.iter().for_each(|tr| tr.markers_at(t, v));
        });
        self.groups.iter().for_each(|v| out.extend_from_slice(v));
    }
}

/// Markers from which [`Script`] places its paths' markers in parallel,
/// in groups of [`GROUP`] paths.
const PARALLEL_TRACKS: usize = 2048;
const GROUP: usize = 256;

impl Track {
    /// Push this path's markers at time `t`.
    fn markers_at(&self, t: f64, out: &mut Vec<Marker>) {
        let s = &self.spec;
        for k in 0..s.count {
            let tk = t as f32 - s.start - k as f32 * s.spacing;
            if tk < 0.0 || s.stop.is_some_and(|stop| t as f32 > stop) {
                continue;
            }
            let Some([x, y]) = self.position(tk) else {
                continue;
            };
            let z = match (s.z, s.bob) {
                (Some(z), Some([a, f])) => Some(z + a * (std::f32::consts::TAU * f * tk).sin()),
                (z, _) => z,
            };
            let z = match (z, s.descend) {
                (Some(z), Some([h, secs])) if tk < secs => {
                    Some(z + h * 0.5 * (1.0 + (std::f32::consts::PI * tk / secs).cos()))
                }
                (z, _) => z,
            };
            out.push(Marker {
                id: self.first_id + k,
                x,
                y,
                z,
                radius: s.radius,
                stiffness: s.stiffness,
                viscosity: s.viscosity,
                flattening: s.flattening,
            });
        }
    }
}

impl Track {
    /// The segment (1 ≤ k < vertices) whose arc holds distance d: the
    /// first vertex beyond d, within the path's ends.
    fn segment_at(&self, d: f32) -> Segment {
        let last = self.arc.len() - 1;
        let holds = |k: usize, a: [f32; 2]| (k == 1 || a[0] <= d) && (k == last || a[1] > d);
        let s = self.segment.get();
        if holds(s.k, s.a) {
            return s;
        }
        let arc = &self.arc;
        let next = s.k + 1;
        let k = if next <= last && holds(next, [arc[next - 1], arc[next]]) {
            next
        } else {
            arc.partition_point(|&a| a <= d).clamp(1, last)
        };
        let s = self.segment(k);
        self.segment.set(s);
        s
    }

    fn segment(&self, k: usize) -> Segment {
        Segment { k, a: [self.arc[k - 1], self.arc[k]], p: self.vertices[k - 1], q: self.vertices[k] }
    }

    /// Position `t` seconds after the marker set off.
    fn position(&self, t: f32) -> Option<[f32; 2]> {
        let s = &self.spec;
        match s.kind {
            PathKind::Circle => {
                let r = s.amplitude[0];
                let a = s.phase + s.speed * t / r;
                Some([s.center[0] + r * a.cos(), s.center[1] + r * a.sin()])
            }
            PathKind::Lissajous => {
                let tau = std::f32::consts::TAU;
                Some([
                    s.center[0] + s.amplitude[0] * (tau * s.frequency[0] * t + s.phase).sin(),
                    s.center[1] + s.amplitude[1] * (tau * s.frequency[1] * t).sin(),
                ])
            }
            PathKind::Line | PathKind::Polyline | PathKind::RandomWalk => {
                let total = self.total;
                if self.vertices.is_empty() {
                    return None;
                }
                if total <= 0.0 {
                    return self.vertices.first().copied();
                }
                let mut d = s.speed * t;
                match s.end {
                    PathEnd::Loop => d = d.rem_euclid(total),
                    PathEnd::Bounce => {
                        d = d.rem_euclid(2.0 * total);
                        if d > total {
                            d = 2.0 * total - d;
                        }
                    }
                    PathEnd::Once if d > total => return None,
                    PathEnd::Once => {}
                }
                let Segment { a: [a0, a1], p, q, .. } = self.segment_at(d);
                let f = if a1 > a0 { (d - a0) / (a1 - a0) } else { 0.0 };
                Some([p[0] + f * (q[0] - p[0]), p[1] + f * (q[1] - p[1])])
            }
        }
    }
}

/// A closed random walk: waypoints that turn by a bounded random angle and
/// bounce inside the area, ending where they began so that looping is smooth.
fn random_waypoints(seed: u64, area: [[f32; 2]; 2]) -> Vec<[f32; 2]> {
    let mut rng = SplitMix(seed.wrapping_mul(0x2545_F491_4F6C_DD1D) ^ 0xD1B5_4A32_D192_ED03);
    let (lo, hi) = (area[0], area[1]);
    let size = [(hi[0] - lo[0]).abs(), (hi[1] - lo[1]).abs()];
    let step = 0.08 * size[0].min(size[1]).max(f32::MIN_POSITIVE);
    let mut p = [lo[0] + rng.unit() * size[0], lo[1] + rng.unit() * size[1]];
    let mut heading = rng.unit() * std::f32::consts::TAU;
    let mut pts = vec![p];
    for _ in 0..96 {
        heading += (rng.unit() - 0.5) * 1.6;
        let mut q = [p[0] + step * heading.cos(), p[1] + step * heading.sin()];
        for a in 0..2 {
            let (l, h) = (lo[a].min(hi[a]), lo[a].max(hi[a]));
            if q[a] < l || q[a] > h {
                q[a] = q[a].clamp(l, h);
                heading = if a == 0 { std::f32::consts::PI - heading } else { -heading };
            }
        }
        pts.push(q);
        p = q;
    }
    pts.push(pts[0]);
    pts
}

/// A small deterministic generator (splitmix64); no dependency needed.
pub(crate) struct SplitMix(pub u64);

impl SplitMix {
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [0, 1).
    pub fn unit(&mut self) -> f32 {
        (self.next_u64() >> 40) as f32 / (1u64 << 24) as f32
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn line() -> PathSpec {
        PathSpec {
            kind: PathKind::Line,
            points: vec![[0.0, 0.0], [10.0, 0.0]],
            speed: 5.0,
            ..PathSpec::random_walk(0, [[0.0; 2]; 2], 1.0, 1.0)
        }
    }

    #[test]
    fn line_moves_at_speed_and_loops() {
        let mut s = Script::new(&[line()], [[0.0, 0.0], [10.0, 10.0]]);
        let mut out = vec![];
        s.markers_at(1.0, &mut out);
        assert!((out[0].x - 5.0).abs() < 1e-5);
        s.markers_at(2.5, &mut out);
        assert!((out[0].x - 2.5).abs() < 1e-4);
    }

    /// The remembered segment (with its ends) gives what a search from
    /// scratch gives, for distances that move on, jump back and run past
    /// both ends.
    #[test]
    fn segment_hint_matches_a_search() {
        let s = Script::new(&[PathSpec::random_walk(3, [[0.0, 0.0], [4.0, 3.0]], 2.0, 1.0)], [[0.0; 2]; 2]);
        let tr = &s.tracks[0];
        let last = tr.arc.len() - 1;
        let total = tr.arc[last];
        let mut d = -0.5f32;
        for k in 0..4000 {
            d = if k % 997 == 0 { total * (k % 7) as f32 / 7.0 } else { d + 0.013 * total * (k % 5) as f32 / 4.0 };
            let want = tr.arc.partition_point(|&a| a <= d).clamp(1, last);
            assert_eq!(tr.segment_at(d), tr.segment(want), "distance {d} of {total}");
        }
        assert_eq!(tr.segment_at(total + 1.0).k, last);
        assert_eq!(tr.segment_at(-1.0).k, 1);
    }

    /// Thousands of paths, placed in parallel groups, give every path's
    /// markers in path order, as one path at a time does.
    #[test]
    fn many_paths_give_their_markers_in_order() {
        let area = [[0.0, 0.0], [4.0, 3.0]];
        let paths: Vec<PathSpec> = (0..(PARALLEL_TRACKS as u64 + 500))
            .map(|k| PathSpec { count: 1 + (k % 3) as u32, spacing: 0.1, ..PathSpec::random_walk(k, area, 2.0, 0.1) })
            .collect();
        let mut s = Script::new(&paths, area);
        let mut out = vec![];
        for t in [0.0, 0.35, 7.0] {
            s.markers_at(t, &mut out);
            let mut one_by_one = vec![];
            s.tracks.iter().for_each(|tr| tr.markers_at(t, &mut one_by_one));
            assert!(out.len() > PARALLEL_TRACKS);
            assert_eq!(out, one_by_one, "at t = {t}");
            assert!(out.windows(2).all(|p| p[0].id < p[1].id));
        }
    }

    #[test]
    fn random_walk_stays_in_area() {
        let mut s = Script::new(&[PathSpec::random_walk(7, [[0.0, 0.0], [4.0, 3.0]], 2.0, 1.0)], [[0.0; 2]; 2]);
        let mut out = vec![];
        for k in 0..500 {
            s.markers_at(k as f64 * 0.05, &mut out);
            assert!(out[0].x >= 0.0 && out[0].x <= 4.0 && out[0].y >= 0.0 && out[0].y <= 3.0);
        }
    }
}
