//! The mass-interaction engine, in the DPCM's own time scheme:
//! `x[n+1] = 2x[n] − x[n−1] + F/M`, with forces in per-step units
//! (`K = k·T²`, `Z = b·T`) and velocities as backward differences
//! `x[n] − x[n−1]`. Interactions act along the line between two masses
//! (or between a mass and a kinematic point: a driver, the gesture), equal
//! and opposite, so internal forces conserve momentum.

use std::collections::HashMap;

use phyxel::markers::script::Script;
use phyxel::markers::MarkerSource;
use phyxel::Marker;

use crate::scene::{LinkKind, Scene, Shape};

type V = [f64; 3];

fn sub(a: V, b: V) -> V {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
fn dot(a: V, b: V) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
fn scale(a: V, s: f64) -> V {
    [a[0] * s, a[1] * s, a[2] * s]
}
fn add_to(a: &mut V, b: V) {
    a[0] += b[0];
    a[1] += b[1];
    a[2] += b[2];
}

/// A link in per-step units.
#[derive(Debug, Clone)]
struct Link {
    a: usize,
    b: usize,
    kind: LinkKind,
    k: f64,
    z: f64,
    k3: f64,
    rest: f64,
    threshold: f64,
    break_at: f64,
    broken: bool,
}

#[derive(Debug, Clone)]
struct Rule {
    ga: u16,
    gb: u16,
    threshold: f64,
    k: f64,
    z: f64,
    rest: f64,
}

/// A kinematic point tied to a mass.
#[derive(Debug, Clone)]
struct Tie {
    mass: usize,
    k: f64,
    z: f64,
    point: Option<V>,
    prev: Option<V>,
    /// The last force the tie put on its mass, in newtons.
    force: V,
}

struct Emitter {
    group: u16,
    position: V,
    spread: V,
    velocity: V,
    velocity_spread: V,
    rate: f64,
    lifetime: f64,
    kill_below: Option<f64>,
    mass: f64,
    max: usize,
    rng: u64,
    owed: f64,
    alive: usize,
}

mod coupling;
mod report;
pub use coupling::CouplingStability;
pub use report::Stability;

/// One run of a scene.
pub struct Engine {
    pub name: String,
    dims: usize,
    dt: f64,
    step: u64,
    pos: Vec<V>,
    prev: Vec<V>,
    force: Vec<V>,
    inv_mass: Vec<f64>,
    group: Vec<u16>,
    id: Vec<u32>,
    born: Vec<f64>,
    emitter_of: Vec<u16>,
    /// Masses before this index come from the scene and never vanish.
    n_static: usize,
    next_id: u32,
    group_names: Vec<String>,
    links: Vec<Link>,
    rules: Vec<Rule>,
    drivers: Vec<(Tie, Script)>,
    gesture: Option<(Tie, Option<Script>)>,
    device_gesture: Option<V>,
    emitters: Vec<Emitter>,
    gravity: V,
    buoyancy: V,
    buoyancy_decay: f64,
    drag: f64,
    wind: crate::wind::Wind,
    floor: Option<(f64, f64, f64)>,
    is_marker_group: Vec<bool>,
    markers_named: bool,
    marker_radius: Option<f32>,
    /// The coupling: its gain, which masses feel the coat, and what each
    /// felt last (N along z), applied at every step until the next reactions.
    coupling_gain: f64,
    coupled: Vec<bool>,
    felt: Vec<f64>,
    // scratch and diagnostics
    hash: crate::hash::SpatialHash,
    wind_at: Vec<V>,
    rule_of: Vec<u16>,
    /// Whether a group takes part in some pairwise rule.
    in_rule: Vec<bool>,
    /// The spatial hash's cell: the largest pairwise threshold.
    cell: f64,
    members: Vec<u32>,
    lambda: Vec<[f64; 2]>,
    pub active_pairs: usize,
    pub peak_margin_used: f64,
    last_margin_used: f64,
    track: bool,
}

/// Steps between two samples of the stability margin.
const STABILITY_EVERY: u64 = 8;
/// Steps between two samples of the wind at a mass.
const WIND_EVERY: u64 = 8;

#[derive(Debug, thiserror::Error)]
#[error("scene `{scene}`: `{key}` {message}")]
pub struct BuildError {
    pub scene: String,
    pub key: String,
    pub message: String,
}

impl Engine {
    pub fn new(scene: &Scene) -> Result<Engine, BuildError> {
        let err = |key: String, message: String| BuildError { scene: scene.name.clone(), key, message };
        let dims = scene.dims as usize;
        let dt = scene.time.step;
        let (kc, zc) = (dt * dt, dt);
        let to_v = |p: &[f64]| -> V {
            let mut v = [p[0], p[1], p.get(2).copied().unwrap_or(0.0)];
            if dims == 2 {
                v[2] = 0.0;
            }
            v
        };
        let mut e = Engine {
            name: scene.name.clone(),
            dims,
            dt,
            step: 0,
            pos: vec![],
            prev: vec![],
            force: vec![],
            inv_mass: vec![],
            group: vec![],
            id: vec![],
            born: vec![],
            emitter_of: vec![],
            n_static: 0,
            next_id: 0,
            group_names: vec![],
            links: vec![],
            rules: vec![],
            drivers: vec![],
            gesture: None,
            device_gesture: None,
            emitters: vec![],
            gravity: to_v(&scene.fields.gravity),
            buoyancy: to_v(&scene.fields.buoyancy),
            buoyancy_decay: scene.fields.buoyancy_decay,
            drag: scene.fields.drag,
            wind: crate::wind::Wind::new(&scene.fields.wind, dims),
            floor: scene.fields.floor.as_ref().map(|f| (f.height, f.stiffness * kc, f.viscosity * zc)),
            is_marker_group: vec![],
            markers_named: !scene.markers.groups.is_empty(),
            marker_radius: scene.markers.radius,
            coupling_gain: scene.coupling.as_ref().map_or(0.0, |c| c.gain),
            coupled: vec![],
            felt: vec![],
            hash: Default::default(),
            wind_at: vec![],
            rule_of: vec![],
            in_rule: vec![],
            cell: 0.0,
            members: vec![],
            lambda: vec![],
            active_pairs: 0,
            peak_margin_used: 0.0,
            last_margin_used: 0.0,
            track: true,
        };
        let mut names: HashMap<String, usize> = HashMap::new();
        for m in &scene.masses {
            let g = e.group_of(m.group.as_deref().unwrap_or(&m.name));
            let i = e.push_mass(to_v(&m.position), if m.fixed { 0.0 } else { 1.0 / m.mass }, g, u16::MAX);
            if names.insert(m.name.clone(), i).is_some() {
                return Err(err("mass".into(), format!("two masses are named `{}`", m.name)));
            }
        }
        for b in &scene.bodies {
            let g = e.group_of(b.group.as_deref().unwrap_or(&b.name));
            let c = to_v(&b.center);
            let (sa, ca) = b.angle.to_radians().sin_cos();
            let place = |u: f64, v: f64| [c[0] + u * ca - v * sa, c[1] + u * sa + v * ca, c[2]];
            let first = e.pos.len();
            let mut ks = Vec::new();
            match b.shape {
                Shape::Chain => {
                    let n = b.count[0];
                    for k in 0..n {
                        let u = -b.size[0] / 2.0 + b.size[0] * k as f64 / (n - 1) as f64;
                        ks.push(e.push_mass(place(u, 0.0), 1.0 / b.mass, g, u16::MAX));
                    }
                    for k in 1..n {
                        e.links.push(e.visco(ks[k - 1], ks[k], b.stiffness * kc, b.viscosity * zc));
                    }
                }
                Shape::Ring => {
                    let n = b.count[0];
                    for k in 0..n {
                        let a = std::f64::consts::TAU * k as f64 / n as f64;
                        ks.push(e.push_mass(
                            place(0.5 * b.size[0] * a.cos(), 0.5 * b.size[0] * a.sin()),
                            1.0 / b.mass,
                            g,
                            u16::MAX,
                        ));
                    }
                    for k in 0..n {
                        e.links.push(e.visco(ks[k], ks[(k + 1) % n], b.stiffness * kc, b.viscosity * zc));
                        // across the ring, so it keeps its shape
                        if n > 3 && k < n / 2 {
                            e.links.push(e.visco(ks[k], ks[k + n / 2], b.stiffness * kc, b.viscosity * zc));
                        }
                    }
                }
                Shape::Grid => {
                    let [nx, ny] = b.count;
                    for j in 0..ny {
                        for i in 0..nx {
                            let u = -b.size[0] / 2.0 + b.size[0] * i as f64 / (nx - 1) as f64;
                            let v = -b.size[1] / 2.0 + b.size[1] * j as f64 / (ny - 1) as f64;
                            ks.push(e.push_mass(place(u, v), 1.0 / b.mass, g, u16::MAX));
                        }
                    }
                    let at = |i: usize, j: usize| ks[j * nx + i];
                    for j in 0..ny {
                        for i in 0..nx {
                            let (k, z) = (b.stiffness * kc, b.viscosity * zc);
                            if i + 1 < nx {
                                e.links.push(e.visco(at(i, j), at(i + 1, j), k, z));
                            }
                            if j + 1 < ny {
                                e.links.push(e.visco(at(i, j), at(i, j + 1), k, z));
                            }
                            if i + 1 < nx && j + 1 < ny {
                                e.links.push(e.visco(at(i, j), at(i + 1, j + 1), k, z));
                                e.links.push(e.visco(at(i + 1, j), at(i, j + 1), k, z));
                            }
                        }
                    }
                }
            }
            for (k, i) in (first..e.pos.len()).enumerate() {
                if names.insert(format!("{}.{k}", b.name), i).is_some() {
                    return Err(err("body".into(), format!("the name `{}.{k}` is taken twice", b.name)));
                }
            }
        }
        e.n_static = e.pos.len();
        let find = |key: String, n: &str| names.get(n).copied().ok_or_else(|| err(key, format!("no mass named `{n}`")));
        for (k, l) in scene.links.iter().enumerate() {
            let a = find(format!("link[{k}].a"), &l.a)?;
            let b = find(format!("link[{k}].b"), &l.b)?;
            let d = sub(e.pos[a], e.pos[b]);
            e.links.push(Link {
                a,
                b,
                kind: l.kind,
                k: if l.kind == LinkKind::Damper { 0.0 } else { l.stiffness * kc },
                z: if l.kind == LinkKind::Spring { 0.0 } else { l.viscosity * zc },
                k3: if l.kind == LinkKind::Nonlinear { l.cubic * kc } else { 0.0 },
                rest: l.length.unwrap_or(dot(d, d).sqrt()),
                threshold: l.threshold.unwrap_or(f64::INFINITY),
                break_at: l.break_at.unwrap_or(f64::INFINITY),
                broken: false,
            });
        }
        for p in &scene.pairwise {
            let (ga, gb) = (e.group_of(&p.a), e.group_of(&p.b));
            e.rules.push(Rule {
                ga,
                gb,
                threshold: p.threshold,
                k: p.stiffness * kc,
                z: p.viscosity * zc,
                rest: p.length.unwrap_or(p.threshold),
            });
        }
        for (k, d) in scene.drivers.iter().enumerate() {
            let m = find(format!("driver[{k}].mass"), &d.mass)?;
            let tie =
                Tie { mass: m, k: d.stiffness * kc, z: d.viscosity * zc, point: None, prev: None, force: [0.0; 3] };
            e.drivers.push((tie, Script::new(std::slice::from_ref(&d.path), [[0.0; 2], [1.0; 2]])));
        }
        if let Some(g) = &scene.gesture {
            let m = find("gesture.mass".into(), &g.mass)?;
            let tie =
                Tie { mass: m, k: g.stiffness * kc, z: g.viscosity * zc, point: None, prev: None, force: [0.0; 3] };
            let script = g.path.as_ref().map(|p| Script::new(std::slice::from_ref(p), [[0.0; 2], [1.0; 2]]));
            e.gesture = Some((tie, script));
        }
        for em in &scene.emitters {
            let g = e.group_of(&em.group);
            let v3 = |p: &[f64]| if p.is_empty() { [0.0; 3] } else { to_v(p) };
            e.emitters.push(Emitter {
                group: g,
                position: to_v(&em.position),
                spread: v3(&em.spread),
                velocity: v3(&em.velocity),
                velocity_spread: v3(&em.velocity_spread),
                rate: em.rate,
                lifetime: em.lifetime,
                kill_below: em.kill_below,
                mass: em.mass,
                max: em.max,
                rng: em.seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ 0xD1B5_4A32_D192_ED03,
                owed: 0.0,
                alive: 0,
            });
        }
        // which rule joins two groups (the first one given), looked up once per pair of masses
        let ng = e.group_names.len();
        e.rule_of = vec![u16::MAX; ng * ng];
        for (k, r) in e.rules.iter().enumerate().rev() {
            e.rule_of[r.ga as usize * ng + r.gb as usize] = k as u16;
            e.rule_of[r.gb as usize * ng + r.ga as usize] = k as u16;
        }
        e.in_rule = (0..ng).map(|g| e.rule_of[g * ng..(g + 1) * ng].iter().any(|&r| r != u16::MAX)).collect();
        e.cell = e.rules.iter().map(|r| r.threshold).fold(0.0, f64::max);
        e.is_marker_group = (0..e.group_names.len())
            .map(|g| scene.markers.groups.is_empty() || scene.markers.groups.contains(&e.group_names[g]))
            .collect();
        for g in &scene.markers.groups {
            if !e.group_names.contains(g) {
                return Err(err("markers.groups".into(), format!("no mass, body or emitter is in group `{g}`")));
            }
        }
        if let Some(c) = &scene.coupling {
            e.couple(c, &names).map_err(|(key, message)| err(key, message))?;
        }
        Ok(e)
    }

    fn group_of(&mut self, name: &str) -> u16 {
        match self.group_names.iter().position(|g| g == name) {
            Some(g) => g as u16,
            None => {
                self.group_names.push(name.to_string());
                (self.group_names.len() - 1) as u16
            }
        }
    }

    fn push_mass(&mut self, p: V, inv_mass: f64, group: u16, emitter: u16) -> usize {
        self.pos.push(p);
        self.prev.push(p);
        self.force.push([0.0; 3]);
        self.wind_at.push([f64::NAN; 3]);
        self.inv_mass.push(inv_mass);
        self.group.push(group);
        self.id.push(self.next_id);
        self.next_id = self.next_id.wrapping_add(1);
        self.born.push(self.time());
        self.emitter_of.push(emitter);
        self.coupled.push(false);
        self.felt.push(0.0);
        self.pos.len() - 1
    }

    fn visco(&self, a: usize, b: usize, k: f64, z: f64) -> Link {
        let d = sub(self.pos[a], self.pos[b]);
        Link {
            a,
            b,
            kind: LinkKind::ViscoElastic,
            k,
            z,
            k3: 0.0,
            rest: dot(d, d).sqrt(),
            threshold: f64::INFINITY,
            break_at: f64::INFINITY,
            broken: false,
        }
    }

    pub fn dims(&self) -> usize {
        self.dims
    }
    pub fn time_step(&self) -> f64 {
        self.dt
    }
    pub fn steps_done(&self) -> u64 {
        self.step
    }
    /// Time of the next step (seconds).
    pub fn time(&self) -> f64 {
        self.step as f64 * self.dt
    }
    pub fn mass_count(&self) -> usize {
        self.pos.len()
    }
    pub fn positions(&self) -> &[[f64; 3]] {
        &self.pos
    }
    /// Explicit links and the pairwise interactions active at the last step.
    pub fn interaction_count(&self) -> usize {
        self.links.iter().filter(|l| !l.broken).count() + self.active_pairs
    }
    pub fn broken_links(&self) -> usize {
        self.links.iter().filter(|l| l.broken).count()
    }
    /// Drive the gesture from a device (mouse, OSC/UDP bridge); `None`
    /// hands it back to its default path.
    pub fn set_gesture(&mut self, p: Option<V>) {
        self.device_gesture = p.map(|mut p| {
            if self.dims == 2 {
                p[2] = 0.0;
            }
            p
        });
    }

    /// The force the gesture's link puts on its mass (N); a haptic device
    /// renders the opposite.
    pub fn gesture_force(&self) -> Option<V> {
        self.gesture.as_ref().map(|(t, _)| t.force)
    }

    /// Where the gesture point is.
    pub fn gesture_point(&self) -> Option<V> {
        self.gesture.as_ref().and_then(|(t, _)| t.point)
    }

    /// Move a mass at rest to `p` (tests and tools).
    pub fn place(&mut self, i: usize, p: V) {
        self.pos[i] = p;
        self.prev[i] = p;
    }

    /// Give mass `i` a velocity (m/s) by setting its previous position.
    pub fn kick(&mut self, i: usize, v: V) {
        self.prev[i] = sub(self.pos[i], scale(v, self.dt));
    }

    /// The markers: the masses of the marker groups (by default every
    /// mobile mass; a fixed point only when its group is named), ids
    /// stable for a mass's life.
    pub fn markers(&self, out: &mut Vec<Marker>) {
        out.clear();
        for i in 0..self.pos.len() {
            let listed = self.is_marker_group[self.group[i] as usize];
            if !listed || (self.inv_mass[i] == 0.0 && !self.markers_named) {
                continue;
            }
            let p = self.pos[i];
            let mut m = if self.dims == 3 {
                Marker::new_3d(self.id[i], p[0] as f32, p[1] as f32, p[2] as f32)
            } else {
                Marker::new_2d(self.id[i], p[0] as f32, p[1] as f32)
            };
            m.radius = self.marker_radius;
            out.push(m);
        }
    }

    /// One step.
    pub fn step(&mut self) {
        let t = self.time();
        let n = self.pos.len();
        // the stability margin is sampled every few steps: it changes slowly
        // and costs as much as the forces in a dense scene
        self.track = self.step % STABILITY_EVERY == 0;
        self.lambda.clear();
        self.lambda.resize(n, [0.0; 2]);
        for f in &mut self.force {
            *f = [0.0; 3];
        }
        self.fields(t);
        if self.coupling_gain > 0.0 {
            let dt2 = self.dt * self.dt;
            for i in 0..n {
                if self.coupled[i] {
                    self.force[i][2] += self.felt[i] * dt2;
                }
            }
        }
        self.links_step();
        self.pairwise_step();
        self.ties_step(t);
        // integrate: x[n+1] = 2x[n] − x[n−1] + F/M
        let mut worst = 0.0f64;
        for i in 0..n {
            let w = self.inv_mass[i];
            if w == 0.0 {
                continue;
            }
            let x = self.pos[i];
            let mut next = [0.0; 3];
            for c in 0..3 {
                next[c] = 2.0 * x[c] - self.prev[i][c] + self.force[i][c] * w;
            }
            if self.dims == 2 {
                next[2] = 0.0;
            }
            self.prev[i] = x;
            self.pos[i] = next;
            let [lk, lz] = self.lambda[i];
            worst = worst.max((lk + 2.0 * lz) * w);
        }
        if self.track {
            self.last_margin_used = worst / 4.0;
            self.peak_margin_used = self.peak_margin_used.max(worst / 4.0);
        }
        self.step += 1;
        self.emit();
    }

    fn fields(&mut self, t: f64) {
        let dt2 = self.dt * self.dt;
        let up = if self.dims == 3 { 2 } else { 1 };
        for i in 0..self.pos.len() {
            if self.inv_mass[i] == 0.0 {
                continue;
            }
            let m = 1.0 / self.inv_mass[i];
            let mut a = self.gravity;
            if self.emitter_of[i] != u16::MAX {
                let age = t - self.born[i];
                let fade = if self.buoyancy_decay > 0.0 { (-age / self.buoyancy_decay).exp() } else { 1.0 };
                add_to(&mut a, scale(self.buoyancy, fade));
            }
            add_to(&mut self.force[i], scale(a, m * dt2));
            if self.drag > 0.0 {
                // the wind changes over seconds: each mass samples it every few steps
                if (self.step + i as u64) % WIND_EVERY == 0 || !self.wind_at[i][0].is_finite() {
                    self.wind_at[i] = self.wind.velocity(self.pos[i], t);
                }
                let w = self.wind_at[i];
                let dv = sub(sub(self.pos[i], self.prev[i]), scale(w, self.dt));
                add_to(&mut self.force[i], scale(dv, -self.drag * self.dt));
                self.lambda[i][1] += self.drag * self.dt;
            }
            if let Some((h, k, z)) = self.floor {
                let depth = h - self.pos[i][up];
                if depth > 0.0 {
                    let v = self.pos[i][up] - self.prev[i][up];
                    self.force[i][up] += k * depth - z * v;
                    self.lambda[i][0] += k;
                    self.lambda[i][1] += z;
                }
            }
        }
    }

    /// The force on `a` of a link from `b` (per-step units), or `None` when it does not act.
    #[allow(clippy::too_many_arguments)]
    fn pair_force(pa: V, qa: V, pb: V, qb: V, k: f64, z: f64, k3: f64, rest: f64) -> V {
        let d = sub(pa, pb);
        let dv = sub(sub(pa, qa), sub(pb, qb));
        if rest == 0.0 {
            // a zero-length link pulls along the whole offset (ties, gestures)
            return [-k * d[0] - z * dv[0], -k * d[1] - z * dv[1], -k * d[2] - z * dv[2]];
        }
        let dist = dot(d, d).sqrt();
        if dist < 1e-12 {
            return scale(dv, -z);
        }
        let u = scale(d, 1.0 / dist);
        let s = dist - rest;
        let f = -(k * s + k3 * s * s * s) - z * dot(dv, u);
        scale(u, f)
    }

    fn links_step(&mut self) {
        for l in &mut self.links {
            if l.broken {
                continue;
            }
            let (a, b) = (l.a, l.b);
            let d = sub(self.pos[a], self.pos[b]);
            let dist = dot(d, d).sqrt();
            match l.kind {
                LinkKind::Conditional if dist >= l.threshold => continue,
                LinkKind::Breakable if dist > l.break_at => {
                    l.broken = true;
                    continue;
                }
                _ => {}
            }
            let f = Self::pair_force(self.pos[a], self.prev[a], self.pos[b], self.prev[b], l.k, l.z, l.k3, l.rest);
            add_to(&mut self.force[a], f);
            add_to(&mut self.force[b], scale(f, -1.0));
            let s = dist - l.rest;
            let keff = l.k + 3.0 * l.k3 * s * s;
            for (i, other) in [(a, b), (b, a)] {
                let c = if self.inv_mass[other] > 0.0 { 2.0 } else { 1.0 };
                self.lambda[i][0] += c * keff;
                self.lambda[i][1] += c * l.z;
            }
        }
    }

    fn pairwise_step(&mut self) {
        self.active_pairs = 0;
        if self.rules.is_empty() {
            return;
        }
        let ng = self.group_names.len();
        let mut members = std::mem::take(&mut self.members);
        members.clear();
        members.extend((0..self.pos.len() as u32).filter(|&i| self.in_rule[self.group[i as usize] as usize]));
        self.hash.close_pairs(&self.pos, &members, self.cell, self.dims);
        self.members = members;
        for k in 0..self.hash.pairs.len() {
            let (i, j) = self.hash.pairs[k];
            let (i, j) = (i as usize, j as usize);
            let r = self.rule_of[self.group[i] as usize * ng + self.group[j] as usize];
            if r == u16::MAX {
                continue;
            }
            let r = &self.rules[r as usize];
            let d = sub(self.pos[i], self.pos[j]);
            if dot(d, d) >= r.threshold * r.threshold {
                continue;
            }
            self.active_pairs += 1;
            let f = Self::pair_force(self.pos[i], self.prev[i], self.pos[j], self.prev[j], r.k, r.z, 0.0, r.rest);
            add_to(&mut self.force[i], f);
            add_to(&mut self.force[j], scale(f, -1.0));
            if !self.track {
                continue;
            }
            let (ci, cj) =
                (if self.inv_mass[j] > 0.0 { 2.0 } else { 1.0 }, if self.inv_mass[i] > 0.0 { 2.0 } else { 1.0 });
            self.lambda[i][0] += ci * r.k;
            self.lambda[i][1] += ci * r.z;
            self.lambda[j][0] += cj * r.k;
            self.lambda[j][1] += cj * r.z;
        }
    }

    fn ties_step(&mut self, t: f64) {
        let dims = self.dims;
        let dt2 = self.dt * self.dt;
        let mut scratch = Vec::new();
        let mut target = |script: &mut Script, mass_z: f64| -> Option<V> {
            script.markers_at(t, &mut scratch);
            scratch
                .first()
                .map(|m| [m.x as f64, m.y as f64, if dims == 3 { m.z.map_or(mass_z, |z| z as f64) } else { 0.0 }])
        };
        let mut ties: Vec<(&mut Tie, Option<V>)> = Vec::new();
        for (tie, script) in &mut self.drivers {
            let p = target(script, self.pos[tie.mass][2]);
            ties.push((tie, p));
        }
        if let Some((tie, script)) = &mut self.gesture {
            let p = match (self.device_gesture, script) {
                (Some(p), _) => Some(p),
                (None, Some(s)) => target(s, self.pos[tie.mass][2]),
                (None, None) => None,
            };
            ties.push((tie, p));
        }
        for (tie, p) in ties {
            tie.prev = tie.point.or(p);
            tie.point = p;
            let (Some(p), Some(q)) = (tie.point, tie.prev) else {
                tie.force = [0.0; 3];
                continue;
            };
            let m = tie.mass;
            let f = Self::pair_force(self.pos[m], self.prev[m], p, q, tie.k, tie.z, 0.0, 0.0);
            add_to(&mut self.force[m], f);
            self.lambda[m][0] += tie.k;
            self.lambda[m][1] += tie.z;
            tie.force = scale(f, 1.0 / dt2);
        }
    }

    fn emit(&mut self) {
        let t = self.time();
        let up = if self.dims == 3 { 2 } else { 1 };
        // vanish: old or fallen emitted masses (scene masses stay)
        let mut i = self.n_static;
        while i < self.pos.len() {
            let e = &self.emitters[self.emitter_of[i] as usize];
            let old = e.lifetime > 0.0 && t - self.born[i] > e.lifetime;
            let fallen = e.kill_below.is_some_and(|h| self.pos[i][up] < h);
            if old || fallen || !self.pos[i].iter().all(|v| v.is_finite()) {
                self.emitters[self.emitter_of[i] as usize].alive -= 1;
                self.remove(i);
            } else {
                i += 1;
            }
        }
        for k in 0..self.emitters.len() {
            self.emitters[k].owed += self.emitters[k].rate * self.dt;
            while self.emitters[k].owed >= 1.0 {
                self.emitters[k].owed -= 1.0;
                if self.emitters[k].alive >= self.emitters[k].max {
                    continue;
                }
                let e = &mut self.emitters[k];
                let mut r = || {
                    e.rng = e.rng.wrapping_add(0x9E37_79B9_7F4A_7C15);
                    let mut z = e.rng;
                    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
                    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
                    ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
                };
                let mut p = e.position;
                let mut v = e.velocity;
                for c in 0..3 {
                    p[c] += e.spread[c] * r();
                    v[c] += e.velocity_spread[c] * r();
                }
                let (g, inv) = (e.group, 1.0 / e.mass);
                e.alive += 1;
                let i = self.push_mass(p, inv, g, k as u16);
                self.kick(i, v);
                if self.dims == 2 {
                    self.pos[i][2] = 0.0;
                    self.prev[i][2] = 0.0;
                }
            }
        }
    }

    fn remove(&mut self, i: usize) {
        self.pos.swap_remove(i);
        self.prev.swap_remove(i);
        self.force.swap_remove(i);
        self.wind_at.swap_remove(i);
        self.inv_mass.swap_remove(i);
        self.group.swap_remove(i);
        self.id.swap_remove(i);
        self.born.swap_remove(i);
        self.emitter_of.swap_remove(i);
        self.coupled.swap_remove(i);
        self.felt.swap_remove(i);
    }
}
