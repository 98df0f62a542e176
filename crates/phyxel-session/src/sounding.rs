//! A sounding coat coupled to the coat you see (docs/audio.md#a-seen-coat-and-a-heard-one):
//! a second, small coat stepped at audio rate, whose markers are the seen
//! coat's, resampled to its rate. What is heard is listened to on it.

use anyhow::{bail, Context, Result};
use phyxel::markers::Marker;
use phyxel::model::{Model, Origin, SoundingSpec};
use phyxel::{Backend, Coefficients};

use crate::{BackendChoice, Placement, Simulation};

/// The sounding coat and what it needs to follow the seen one.
pub struct Sounding {
    pub(crate) model: Model,
    pub(crate) origin: Origin,
    pub(crate) coef: Coefficients,
    pub(crate) sim: Simulation,
    /// Sounding steps per step of the seen coat.
    ratio: u32,
    /// Where the sounding coat's origin lies in the seen coat's world.
    offset: [f32; 2],
    /// The markers of the seen coat's last step, in the sounding coat's world.
    before: Vec<Marker>,
    now: Vec<Marker>,
    frame: [Vec<Marker>; 1],
}

impl Sounding {
    /// The sounding coat `spec` names, for a seen coat of `seen` loaded from `origin`.
    pub fn open(spec: &SoundingSpec, origin: &Origin, seen: &Coefficients) -> Result<Sounding> {
        // a path relative to the seen model's file, else a preset name or a path as given
        let named = match origin.base_dir().map(|d| d.join(&spec.model)) {
            Some(p) if p.exists() => p.to_string_lossy().into_owned(),
            _ => spec.model.clone(),
        };
        let loaded = crate::load(&named, None, false)
            .with_context(|| format!("{origin}: the sounding coat `audio.sounding.model = \"{}\"`", spec.model))?;
        let (model, sorigin, coef) = (loaded.model, loaded.origin, loaded.coef);
        if loaded.volume.is_some() {
            bail!("{origin}: the sounding coat {sorigin} is a volume; a sounding coat is a 2D coat");
        }
        if model.audio.as_ref().is_some_and(|a| a.sounding.is_some()) {
            bail!("{origin}: the sounding coat {sorigin} names a sounding coat of its own; one level only");
        }
        let ratio = seen.tech / coef.tech;
        let whole = ratio.round();
        if whole < 1.0 || (ratio - whole).abs() > 1e-6 * whole {
            bail!(
                "{origin}: the sounding coat {sorigin} steps at {:.3} Hz, the seen coat at {:.3} Hz: the sounding \
                 rate must be a whole multiple of the seen one (e.g. 48000 Hz over 1000 Hz)",
                1.0 / coef.tech,
                1.0 / seen.tech
            );
        }
        let sim = Placement::new(BackendChoice::Cpu).resolve()?.start(coef.clone())?;
        Ok(Sounding {
            model,
            origin: sorigin,
            coef,
            sim,
            ratio: whole as u32,
            offset: spec.offset,
            before: Vec::new(),
            now: Vec::new(),
            frame: [Vec::new()],
        })
    }

    /// Sounding steps per step of the seen coat.
    pub fn ratio(&self) -> u32 {
        self.ratio
    }

    pub fn model(&self) -> &Model {
        &self.model
    }

    pub fn origin(&self) -> &Origin {
        &self.origin
    }

    pub fn coefficients(&self) -> &Coefficients {
        &self.coef
    }

    pub fn simulation(&self) -> &Simulation {
        &self.sim
    }

    /// Take the sounding coat's steps for one step of the seen coat, whose
    /// markers were `seen`; `each` hears every sounding step.
    ///
    /// The markers are resampled by a first-order hold: sounding step
    /// `s = 1 … N` of this seen step puts each marker at
    /// `before + (now − before)·s/N`, from where it was at the seen coat's
    /// last step to where it is at this one. A live marker cannot be
    /// interpolated toward a place it has not sent yet, so the sounding
    /// coat follows one seen step (1 ms at 1 kHz) behind. A marker that has
    /// just appeared stands where it is; one that has left is gone at once.
    pub fn follow(
        &mut self,
        seen: &[Marker],
        mut each: impl FnMut(&Simulation, &Coefficients) -> std::result::Result<(), String>,
    ) -> Result<(), SoundingError> {
        std::mem::swap(&mut self.before, &mut self.now);
        self.now.clear();
        let [dx, dy] = self.offset;
        self.now.extend(seen.iter().map(|m| Marker { x: m.x - dx, y: m.y - dy, ..*m }));
        let n = self.ratio;
        let mut heard = Ok(());
        for s in 1..=n {
            let f = s as f32 / n as f32;
            let frame = &mut self.frame[0];
            frame.clear();
            frame.extend(self.now.iter().map(|m| match self.before.iter().find(|b| b.id == m.id) {
                Some(b) => Marker { x: b.x + (m.x - b.x) * f, y: b.y + (m.y - b.y) * f, z: lerp(b.z, m.z, f), ..*m },
                None => *m,
            }));
            let refs = [frame.as_slice()];
            self.sim.step_many(&refs).map_err(SoundingError::Diverged)?;
            if let Err(e) = each(&self.sim, &self.coef) {
                heard = Err(e);
            }
        }
        heard.map_err(SoundingError::Heard)
    }

    /// Back to the sounding coat's start, with no marker.
    pub fn reset(&mut self) {
        self.sim.reset();
        self.before.clear();
        self.now.clear();
    }

    /// The sounding coat's phyxel under the seen coat's world point (x, y).
    pub fn phyxel_at(&self, x: f32, y: f32) -> Option<[usize; 2]> {
        self.coef.calibration.phyxel_at(x - self.offset[0], y - self.offset[1])
    }

    /// Where the sounding coat's phyxel (i, j) lies in the seen coat's world.
    pub fn world_of(&self, i: usize, j: usize) -> [f32; 2] {
        let c = &self.coef.calibration;
        [c.x(i) + self.offset[0], c.y(j) + self.offset[1]]
    }

    /// The markers of the sounding coat's last step.
    pub fn markers(&self) -> &[Marker] {
        &self.frame[0]
    }
}

fn lerp(a: Option<f32>, b: Option<f32>, f: f32) -> Option<f32> {
    match (a, b) {
        (Some(a), Some(b)) => Some(a + (b - a) * f),
        (_, b) => b,
    }
}

/// What went wrong while the sounding coat followed.
#[derive(Debug)]
pub enum SoundingError {
    Diverged(phyxel::simulation::SimulationError),
    Heard(String),
}
