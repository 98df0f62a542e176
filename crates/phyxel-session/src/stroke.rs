//! A pointer's or device's marker between two samples.

use phyxel::Marker;

/// The stroke's marker between two pointer positions: a display samples
/// the pointer a few tens of times a second, the simulation steps a
/// thousand, so the marker glides from one sample to the next over about
/// the steps that separated them, and a drag engraves a line, not dots.
#[derive(Debug, Default, Clone)]
pub struct Stroke {
    from: Option<Marker>,
    to: Option<Marker>,
    /// Step the newest target arrived at, and the steps since the one before.
    since: u64,
    span: u64,
}

impl Stroke {
    /// A new sample (`None`: the pointer is up) arriving at `step`.
    pub fn aim(&mut self, target: Option<Marker>, step: u64) {
        let moved = match (&self.to, &target) {
            (Some(a), Some(b)) => (a.x, a.y, a.z, a.radius) != (b.x, b.y, b.z, b.radius),
            (None, None) => false,
            _ => true,
        };
        if !moved {
            return;
        }
        self.from = if target.is_some() { self.at(step).or(target) } else { None };
        self.span = step.saturating_sub(self.since).clamp(1, 1000);
        self.since = step;
        self.to = target;
    }

    /// The marker at `step`, if the pointer is down.
    pub fn at(&self, step: u64) -> Option<Marker> {
        let (a, b) = (self.from?, self.to?);
        let k = ((step.saturating_sub(self.since)) as f32 / self.span as f32).min(1.0);
        let lerp = |p: f32, q: f32| p + (q - p) * k;
        let z = match (a.z, b.z) {
            (Some(p), Some(q)) => Some(lerp(p, q)),
            (_, z) => z,
        };
        Some(Marker { x: lerp(a.x, b.x), y: lerp(a.y, b.y), z, ..b })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_stroke_glides_between_pointer_samples() {
        let mut s = Stroke::default();
        let a = Marker::new_2d(1, 0.0, 0.0);
        let b = Marker::new_2d(1, 1.0, 0.0);
        s.aim(Some(a), 0);
        assert_eq!(s.at(0).unwrap().x, 0.0);
        s.aim(Some(b), 100); // the pointer moved after 100 steps
        assert_eq!(s.at(150).unwrap().x, 0.5, "half way over as many steps again");
        assert_eq!(s.at(250).unwrap().x, 1.0);
        s.aim(None, 300);
        assert!(s.at(301).is_none(), "pen up: no marker");
    }
}
