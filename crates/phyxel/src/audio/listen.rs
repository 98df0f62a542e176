//! Listening points: what a sounding model outputs at audio rate, one
//! sample per step (docs/audio.md).
//!
//! Each point is a phyxel (i, j) or a marker. A phyxel gives its
//! displacement `z − L0` or its velocity `(z[n] − z[n−1])·rate`; a marker
//! the contact force it feels (docs/model.md#what-a-marker-feels): the
//! excitation of a scrape, a roll or a strike. Every value passes a DC
//! blocker, as the mass-interaction family's observers do (a pressed
//! marker's steady push is no sound). Points mix to channels with gains.

use serde::{Deserialize, Serialize};

use crate::simulation::reaction::Reaction;

/// What a listening point outputs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Quantity {
    /// The phyxel's `z − L0` (world units), DC-blocked.
    #[default]
    Displacement,
    /// The phyxel's `(z[n] − z[n−1])·rate` (world units per second), DC-blocked.
    Velocity,
    /// The marker's contact force (N): what it would feel
    /// (docs/model.md#what-a-marker-feels), DC-blocked (a steady push is no sound).
    Force,
}

impl std::str::FromStr for Quantity {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "displacement" | "d" => Ok(Quantity::Displacement),
            "velocity" | "v" => Ok(Quantity::Velocity),
            "force" | "f" => Ok(Quantity::Force),
            _ => Err(format!("`{s}` is not a quantity to listen to: displacement, velocity or force")),
        }
    }
}

impl Quantity {
    pub fn name(self) -> &'static str {
        match self {
            Quantity::Displacement => "displacement",
            Quantity::Velocity => "velocity",
            Quantity::Force => "force",
        }
    }
}

/// Where a point listens.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Place {
    /// Phyxel (i, j).
    Phyxel(usize, usize),
    /// The marker of this id (silent while it is absent).
    Marker(u32),
}

/// One listening point of a model's `[[audio.listen]]`, or a front end's.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ListenSpec {
    /// The phyxel `[i, j]` listened to.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub phyxel: Option<[usize; 2]>,
    /// The marker (by id) whose contact force is listened to.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub marker: Option<u32>,
    /// `displacement` (default), `velocity` (phyxels) or `force` (markers).
    #[serde(default)]
    pub quantity: Quantity,
    /// The sample is the quantity times this.
    #[serde(default = "one")]
    pub gain: f64,
    /// The output channel it goes to (0-based); none: every channel.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub channel: Option<usize>,
}

fn one() -> f64 {
    1.0
}

impl ListenSpec {
    /// A phyxel's displacement, gain 1, on every channel.
    pub fn phyxel(i: usize, j: usize, quantity: Quantity) -> ListenSpec {
        ListenSpec { phyxel: Some([i, j]), marker: None, quantity, gain: 1.0, channel: None }
    }

    /// A marker's contact force, gain 1, on every channel.
    pub fn marker(id: u32) -> ListenSpec {
        ListenSpec { phyxel: None, marker: Some(id), quantity: Quantity::Force, gain: 1.0, channel: None }
    }

    /// Where it listens, checked against a grid of `w × h` and `channels`.
    pub fn place(&self, w: usize, h: usize, channels: usize) -> Result<Place, String> {
        if let Some(c) = self.channel {
            if c >= channels {
                return Err(format!("channel {c} of {channels} (channels count from 0)"));
            }
        }
        if !self.gain.is_finite() {
            return Err(format!("gain {} is not a finite number", self.gain));
        }
        match (self.phyxel, self.marker, self.quantity) {
            (Some(_), Some(_), _) => Err("a point is a phyxel or a marker, not both".into()),
            (None, None, _) => Err("a point needs `phyxel = [i, j]` or `marker = ID`".into()),
            (Some([i, j]), None, Quantity::Displacement | Quantity::Velocity) => {
                if i < w && j < h {
                    Ok(Place::Phyxel(i, j))
                } else {
                    Err(format!("phyxel [{i}, {j}] is outside the {w}×{h} grid"))
                }
            }
            (Some(_), None, Quantity::Force) => {
                Err("`force` is a marker's: listen to a phyxel's displacement or velocity".into())
            }
            (None, Some(id), Quantity::Force) => Ok(Place::Marker(id)),
            (None, Some(_), q) => Err(format!("a marker is heard by its contact force, not its {}", q.name())),
        }
    }
}

impl std::str::FromStr for ListenSpec {
    type Err = String;
    /// `I,J[:QUANTITY[:GAIN[:CHANNEL]]]` or `marker=ID[:GAIN[:CHANNEL]]`, as
    /// the CLI's `--listen` takes it.
    fn from_str(s: &str) -> Result<Self, String> {
        let mut parts = s.split(':');
        let at = parts.next().unwrap_or_default();
        let mut spec = if let Some(id) = at.strip_prefix("marker=") {
            ListenSpec::marker(id.parse().map_err(|_| format!("`{id}` is not a marker id"))?)
        } else {
            let (i, j) =
                at.split_once(',').ok_or_else(|| format!("`{at}`: a phyxel is `I,J`, a marker `marker=ID`"))?;
            let p = |v: &str| v.trim().parse::<usize>().map_err(|_| format!("`{v}` is not a column or row index"));
            let mut spec = ListenSpec::phyxel(p(i)?, p(j)?, Quantity::Displacement);
            if let Some(q) = parts.clone().next().filter(|q| q.parse::<f64>().is_err()) {
                spec.quantity = q.parse()?;
                parts.next();
            }
            spec
        };
        if let Some(g) = parts.next() {
            spec.gain = g.parse().map_err(|_| format!("`{g}` is not a gain"))?;
        }
        if let Some(c) = parts.next() {
            spec.channel = Some(c.parse().map_err(|_| format!("`{c}` is not a channel"))?);
        }
        if let Some(rest) = parts.next() {
            return Err(format!("`{rest}`: a point is I,J[:QUANTITY[:GAIN[:CHANNEL]]] or marker=ID[:GAIN[:CHANNEL]]"));
        }
        Ok(spec)
    }
}

/// A first-order DC blocker, `y = x − x₁ + a·y₁`, its corner at
/// [`DC_CORNER`] Hz: what the family's observers put after a mass.
#[derive(Debug, Clone, Copy, Default)]
struct DcBlocker {
    x1: f64,
    y1: f64,
}

/// The DC blocker's corner frequency (Hz).
pub const DC_CORNER: f64 = 20.0;

impl DcBlocker {
    fn next(&mut self, x: f64, a: f64) -> f64 {
        let y = x - self.x1 + a * self.y1;
        (self.x1, self.y1) = (x, y);
        y
    }
}

/// Listening points at work: one frame of `channels` samples a step.
#[derive(Debug, Clone)]
pub struct Listener {
    points: Vec<(Place, ListenSpec, DcBlocker)>,
    channels: usize,
    rate: f64,
    /// The DC blockers' pole, `1 − 2π·fc/rate`.
    pole: f64,
}

impl Listener {
    /// Points on a `w × h` grid at `rate` Hz, mixed to `channels`; an
    /// error names the point and what is wrong with it.
    pub fn new(specs: &[ListenSpec], w: usize, h: usize, channels: usize, rate: f64) -> Result<Listener, String> {
        if !(1..=64).contains(&channels) {
            return Err(format!("{channels} channels: 1 to 64"));
        }
        if !(rate.is_finite() && rate > 0.0) {
            return Err(format!("rate {rate} Hz"));
        }
        if specs.is_empty() {
            return Err("no listening point".into());
        }
        let points = specs
            .iter()
            .enumerate()
            .map(|(k, s)| {
                s.place(w, h, channels)
                    .map(|p| (p, s.clone(), DcBlocker::default()))
                    .map_err(|e| format!("listening point {}: {e}", k + 1))
            })
            .collect::<Result<_, _>>()?;
        let pole = (1.0 - 2.0 * std::f64::consts::PI * DC_CORNER / rate).clamp(0.0, 1.0);
        Ok(Listener { points, channels, rate, pole })
    }

    pub fn channels(&self) -> usize {
        self.channels
    }

    /// The points, as given.
    pub fn specs(&self) -> impl Iterator<Item = &ListenSpec> {
        self.points.iter().map(|(_, s, _)| s)
    }

    pub fn rate(&self) -> f64 {
        self.rate
    }

    /// Whether a point listens to a marker (then the backend must compute reactions).
    pub fn needs_reactions(&self) -> bool {
        self.points.iter().any(|(p, _, _)| matches!(p, Place::Marker(_)))
    }

    /// Append this step's frame to `out`, from the heights at n and n−1
    /// (row-major, `w` wide), the rest length `l0`, and the reactions of
    /// this step's markers (id order).
    pub fn sample(&mut self, z: &[f32], zp: &[f32], w: usize, l0: f32, reactions: &[Reaction], out: &mut Vec<f32>) {
        let start = out.len();
        out.resize(start + self.channels, 0.0);
        let frame = &mut out[start..];
        let mut mix = [0.0f64; 64];
        for (place, spec, dc) in &mut self.points {
            let v = match *place {
                Place::Phyxel(i, j) => {
                    let p = j * w + i;
                    let x = match spec.quantity {
                        Quantity::Velocity => (z[p] as f64 - zp[p] as f64) * self.rate,
                        _ => z[p] as f64 - l0 as f64,
                    };
                    dc.next(x, self.pole)
                }
                Place::Marker(id) => {
                    let f = reactions.binary_search_by_key(&id, |r| r.id).map_or(0.0, |k| reactions[k].force as f64);
                    // a pressed marker's steady push is no sound
                    dc.next(f, self.pole)
                }
            };
            let v = v * spec.gain;
            match spec.channel {
                Some(c) => mix[c] += v,
                None => mix[..self.channels].iter_mut().for_each(|m| *m += v),
            }
        }
        for (o, m) in frame.iter_mut().zip(mix) {
            *o = m as f32;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn points_parse_as_the_cli_takes_them() {
        let p: ListenSpec = "3,4".parse().unwrap();
        assert_eq!(p, ListenSpec::phyxel(3, 4, Quantity::Displacement));
        let p: ListenSpec = "3,4:velocity:0.5:1".parse().unwrap();
        assert_eq!((p.quantity, p.gain, p.channel), (Quantity::Velocity, 0.5, Some(1)));
        let p: ListenSpec = "3,4:2000".parse().unwrap();
        assert_eq!((p.quantity, p.gain), (Quantity::Displacement, 2000.0));
        let p: ListenSpec = "marker=7:0.01:0".parse().unwrap();
        assert_eq!((p.marker, p.quantity, p.gain, p.channel), (Some(7), Quantity::Force, 0.01, Some(0)));
        for bad in ["3", "a,b", "3,4:loud", "marker=x", "3,4:1:2:3:4"] {
            assert!(bad.parse::<ListenSpec>().is_err(), "{bad}");
        }
    }

    #[test]
    fn a_point_outside_the_grid_or_channels_is_refused_by_number() {
        let e = Listener::new(
            &[ListenSpec::phyxel(1, 1, Quantity::Displacement), ListenSpec::phyxel(9, 1, Quantity::Displacement)],
            8,
            8,
            1,
            48000.0,
        )
        .unwrap_err();
        assert!(e.contains("listening point 2") && e.contains("outside the 8×8 grid"), "{e}");
        let mut s = ListenSpec::phyxel(1, 1, Quantity::Displacement);
        s.channel = Some(2);
        assert!(Listener::new(&[s], 8, 8, 2, 48000.0).unwrap_err().contains("channel 2 of 2"));
        let s = ListenSpec { quantity: Quantity::Force, ..ListenSpec::phyxel(1, 1, Quantity::Displacement) };
        assert!(Listener::new(&[s], 8, 8, 1, 48000.0).unwrap_err().contains("marker's"));
    }

    /// A constant displacement is blocked (it decays away), a step's
    /// samples mix to their channels with their gains.
    #[test]
    fn dc_is_blocked_and_points_mix_to_channels() {
        let (w, l0) = (2, 0.0);
        let mut a = ListenSpec::phyxel(0, 0, Quantity::Displacement);
        a.channel = Some(0);
        let mut b = ListenSpec::phyxel(1, 0, Quantity::Displacement);
        b.gain = -2.0;
        let mut l = Listener::new(&[a, b], 2, 1, 2, 48000.0).unwrap();
        let (z, mut out) = ([1.0f32, 0.5], Vec::new());
        for _ in 0..48000 {
            l.sample(&z, &z, w, l0, &[], &mut out);
        }
        // the first frame: the step from 0 passes whole
        assert_eq!(&out[..2], &[1.0 - 1.0, -1.0]);
        let last = &out[out.len() - 2..];
        assert!(last[0].abs() < 1e-6 && last[1].abs() < 1e-6, "DC left after a second: {last:?}");
    }
}
