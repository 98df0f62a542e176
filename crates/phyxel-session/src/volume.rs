//! A volume in a session (docs/model.md#volumes-the-3d-dpcm): the same
//! decisions as a coat's — the model checked for stability and refused
//! unless forced ([`crate::open::checked_volume`]), the backend chosen
//! here, the markers taken from the same sources on the same clock — for
//! a block of phyxels, on the CPU or the GPU by the coat's rule
//! ([`Placement::start_volume`]). What a volume does not have yet is
//! refused here, once, in words: sources that feel the block (a two-way
//! coupling).

use anyhow::{bail, Context, Result};
use phyxel::markers::{Marker, MarkerSource};
use phyxel::model::{Model, Origin};
use phyxel::pacing::{Pacer, Pacing};
use phyxel::volume::{VolumeBackend, VolumeCoefficients, VolumeError};

use crate::backend::Placement;
use crate::sources::{open, SourceHandle, SourceKind, Sources};
use phyxel_io::source::Shared;

/// A volume running: its kernel, its sources, the markers of its last step.
pub struct VolumeSession {
    model: Model,
    origin: Origin,
    sim: Box<dyn VolumeBackend + Send>,
    sources: Sources,
    markers: Vec<Marker>,
    /// The pace of a live loop (`phyxel listen`), as a coat's session keeps it.
    pacer: Pacer,
    /// Whether the markers' reactions are computed.
    reactions_on: bool,
    /// What of the stability margin one marker may take (the marker rule's bound).
    marker_room: f64,
}

impl VolumeSession {
    /// A volume at rest where `placement` says (the coat's rule: auto takes
    /// a hardware GPU that holds it, else the CPU).
    pub fn new(model: Model, origin: Origin, coef: VolumeCoefficients, placement: Placement) -> Result<VolumeSession> {
        let sim = placement.start_volume(coef).with_context(|| format!("{origin}: the volume's kernel"))?;
        let pacer = Pacer::new(Pacing::AsFastAsPossible, sim.coefficients().layer.tech, 0);
        let marker_room = sim.coefficients().marker_room();
        Ok(VolumeSession {
            model,
            origin,
            sim,
            sources: Sources::default(),
            markers: Vec::new(),
            pacer,
            reactions_on: false,
            marker_room,
        })
    }

    pub fn model(&self) -> &Model {
        &self.model
    }
    pub fn origin(&self) -> &Origin {
        &self.origin
    }
    pub fn simulation(&self) -> &dyn VolumeBackend {
        self.sim.as_ref()
    }
    pub fn coefficients(&self) -> &VolumeCoefficients {
        self.sim.coefficients()
    }
    /// The markers of the last step.
    pub fn markers(&self) -> &[Marker] {
        &self.markers
    }
    pub fn steps_done(&self) -> u64 {
        self.sim.steps_done()
    }

    /// Add a marker source (a script, a file, an upstream scene, a network
    /// port): its markers, already 3D points, press on the block.
    pub fn add_source(&mut self, kind: &SourceKind) -> Result<SourceHandle> {
        let (coef, room) = (self.sim.coefficients(), self.marker_room);
        crate::sources::check_marker_tables(kind, |m| coef.check_marker(m, room))?;
        self.named_a_source();
        let (src, h) = open(kind, &self.model, &Shared::default())?;
        if src.feels() {
            bail!(
                "{}: {} feels what it presses (a two-way coupling), which a volume does not give back yet",
                self.origin,
                kind.describe()
            );
        }
        let t = self.sim.steps_done() as f64 * self.sim.coefficients().layer.tech;
        self.sources.insert(src, h, t)
    }

    /// Add any marker source a program hands in (Python's held markers),
    /// its clock starting now; its key.
    pub fn add_marker_source(&mut self, source: Box<dyn MarkerSource + Send>) -> Result<u32> {
        self.named_a_source();
        let t = self.sim.steps_done() as f64 * self.sim.coefficients().layer.tech;
        Ok(self.sources.insert(source, SourceHandle::bare(0, None), t)?.key)
    }

    /// Remove the source under `key`; false if there was none.
    pub fn sources(&self) -> &Sources {
        &self.sources
    }

    pub fn remove_source(&mut self, key: u32) -> bool {
        self.sources.remove(key)
    }

    /// The model's own source (its scripted paths or upstream scene), if it has one.
    pub fn start_own_source(&mut self) -> Result<Option<SourceHandle>> {
        let Some(kind) = SourceKind::of_model(&self.model) else { return Ok(None) };
        let h = self.add_source(&kind)?;
        self.sources.mark_own(h.key);
        Ok(Some(h))
    }

    /// Another source named before the first step replaces the model's own one.
    fn named_a_source(&mut self) {
        self.sources.another_named(self.sim.steps_done());
    }

    /// Step in real time at the model's time step, or as fast as possible.
    pub fn set_pacing(&mut self, pacing: Pacing) {
        self.pacer.set(pacing, self.sim.coefficients().layer.tech, self.sim.steps_done());
    }

    /// One turn of a real-time loop, as [`crate::Session::tick_or_wait`]:
    /// the steps due now (at most 64), else a sleep until the next is due
    /// (200 µs to `longest`). How many steps were taken.
    pub fn tick_or_wait(&mut self, longest: std::time::Duration) -> Result<u64, VolumeError> {
        let done = self.sim.steps_done();
        let n = self.pacer.due(done, 64);
        if n > 0 {
            self.step(n)?;
        } else {
            std::thread::sleep(self.pacer.pause(done, longest));
        }
        Ok(n)
    }

    /// The pacer's counters: steps forgiven, the most a step was late (s).
    pub fn lateness(&self) -> (u64, f64) {
        (self.pacer.forgiven(), self.pacer.max_late())
    }

    /// Back to the rest state; the sources start over as a coat's do.
    pub fn reset(&mut self) {
        self.pacer.restart(0);
        self.sim.reset();
        self.sources.restart(&self.model);
        self.markers.clear();
    }

    /// Compute what each marker feels after every step (asked again: what
    /// the last step felt stays).
    pub fn track_reactions(&mut self, on: bool) {
        if on != self.reactions_on {
            self.reactions_on = on;
            self.sim.set_reactions(on);
        }
    }

    /// Step `n` times, each with its sources' markers at that step's time
    /// (in batches, which a GPU encodes together).
    pub fn step(&mut self, n: u64) -> Result<(), VolumeError> {
        const BATCH: u64 = 64;
        let dt = self.sim.coefficients().layer.tech;
        let mut frames: Vec<Vec<Marker>> = Vec::new();
        let mut left = n;
        while left > 0 {
            let count = left.min(BATCH) as usize;
            frames.resize_with(count, Vec::new);
            let t0 = self.sim.steps_done();
            let (coef, room) = (self.sim.coefficients(), self.marker_room);
            for (k, f) in frames.iter_mut().enumerate() {
                self.sources.markers_at((t0 + k as u64) as f64 * dt, f);
                self.sources.leave_out_unstable(f, |m| coef.check_marker(m, room));
            }
            let refs: Vec<&[Marker]> = frames.iter().map(|f| f.as_slice()).collect();
            self.sim.step_many(&refs)?;
            if let Some(last) = frames.last() {
                self.markers.clone_from(last);
            }
            left -= count as u64;
        }
        Ok(())
    }

    /// The top layer's vertical displacement `uz − L0` (W × H): the carved
    /// surface seen from above.
    pub fn top_surface(&self, out: &mut Vec<f32>) {
        let c = self.sim.coefficients();
        let n = c.width() * c.height();
        let l0 = c.layer.ground.rest_length;
        let u = &self.sim.state().u[2];
        out.clear();
        out.extend(u[u.len() - n..].iter().map(|v| v - l0));
    }

    /// Every phyxel's displacement `u − L0`, as (D, H, W, 3) values.
    pub fn displacement(&self, out: &mut Vec<f32>) {
        self.sim.state().displacement(self.sim.coefficients(), out);
    }
}
