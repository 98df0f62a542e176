//! The fast CPU backend: rayon over bands of rows, each band computed by
//! the row kernels of [`rows`] compiled for the widest SIMD the CPU has,
//! chosen once at run time (AVX-512, AVX2, or the baseline).
//!
//! Results are bit-identical whatever the thread count: every phyxel is
//! computed by the same code from the same inputs in the same order, and
//! marker forces are summed in one order that depends only on the markers
//! (by their first row, then by id; not on where a band starts).
//!
//! **Temporal blocking.** One step streams ~20 bytes per phyxel through
//! memory, so a plain step is bound by memory bandwidth, not arithmetic.
//! When several steps' markers are known ahead ([`Backend::step_many`]),
//! the grouped kernel of [`wavefront`] advances each band of rows `T` steps
//! in one walk down it, its intermediate rows kept in cache; the result is
//! bit-identical to `T` single steps.

pub mod form;
mod rows;
mod splat;
mod wavefront;

/// Columns per vector of the widest instruction set (AVX-512): the
/// wavefront's rows are padded to it and start on 64-byte boundaries.
const LANES: usize = 16;

use rayon::prelude::*;

use std::cell::RefCell;
use std::sync::Arc;

use super::{Backend, GridMismatch, SimulationError, State};
use crate::coefficients::Coefficients;
use crate::markers::{ActiveMarker, Marker};
use crate::simulation::reading::MarkerSet;

/// The instruction set the kernels run with.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Isa {
    Avx512,
    Avx2,
    Baseline,
}

impl Isa {
    /// The widest one this CPU supports (`PHYXEL_ISA=avx2|baseline` lowers it).
    pub fn detect() -> Isa {
        let cap = std::env::var("PHYXEL_ISA").unwrap_or_default().to_ascii_lowercase();
        #[cfg(target_arch = "x86_64")]
        {
            let avx512 = is_x86_feature_detected!("avx512f")
                && is_x86_feature_detected!("avx512vl")
                && is_x86_feature_detected!("avx512bw")
                && is_x86_feature_detected!("avx512dq");
            let avx2 = is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma");
            if avx512 && cap != "avx2" && cap != "baseline" {
                return Isa::Avx512;
            }
            if avx2 && cap != "baseline" {
                return Isa::Avx2;
            }
        }
        let _ = cap;
        Isa::Baseline
    }

    pub fn name(self) -> &'static str {
        match self {
            Isa::Avx512 => "avx512",
            Isa::Avx2 => "avx2",
            Isa::Baseline => "baseline",
        }
    }
}

/// The fast CPU simulation.
pub struct CpuSimulation {
    coef: Coefficients,
    params: rows::Params,
    state: State,
    /// Scratch: heights and rest lengths at n+1 (and heights at n for blocks).
    z_next: Vec<f32>,
    zp_next: Vec<f32>,
    l_next: Vec<f32>,
    /// Each step's markers, placed on the grid for the splat.
    steps: Vec<splat::StepMarkers>,
    /// The marker sets of the steps of a temporal block.
    block_sets: Vec<MarkerSet>,
    rows_per_band: usize,
    /// Steps per temporal block (1: no blocking).
    block_steps: usize,
    /// Bands per thread in a temporal block (`PHYXEL_BANDS`, default 1).
    bands_per_thread: usize,
    isa: Isa,
    /// The simulation's own threads. Every entry point runs inside
    /// `pool.install`, so a run of many steps wakes the workers once, not
    /// once per step (a wake-up costs tens of µs on a small VM).
    pool: Arc<rayon::ThreadPool>,
    /// A grid this small is stepped on the calling thread: handing a step
    /// to the pool and back costs more than the step (a sounding model at
    /// audio rate, 64² phyxels, is stepped one sample at a time).
    inline: bool,
}

/// Grids of at most this many phyxels step on the calling thread (128²:
/// about 8 µs a step on one core, where a hand-over to the pool costs ~5 µs).
const INLINE_PHYXELS: usize = 128 * 128;

impl CpuSimulation {
    /// A simulation at rest on the global rayon pool (all cores).
    pub fn new(coef: Coefficients) -> CpuSimulation {
        CpuSimulation::with_threads(coef, None)
    }

    /// A simulation at rest on `threads` threads (`None`: all cores).
    pub fn with_threads(coef: Coefficients, threads: Option<usize>) -> CpuSimulation {
        let threads = threads.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get())).max(1);
        let pool = Arc::new(
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .thread_name(|k| format!("phyxel-cpu-{k}"))
                .start_handler(|_| {
                    super::flush_subnormals();
                })
                .build()
                .expect("cannot start the simulation threads"),
        );
        let h = coef.height();
        // enough bands to balance the threads, few enough to amortise each band's setup
        let rows_per_band = (h / (threads * 8)).clamp(2, 64);
        let n = coef.width() * coef.height();
        let plastic = coef.ground.law == crate::model::GroundLaw::Plastic;
        let block_steps =
            std::env::var("PHYXEL_BLOCK").ok().and_then(|v| v.parse().ok()).unwrap_or(DEFAULT_BLOCK).max(1);
        CpuSimulation {
            params: rows::Params::new(&coef),
            state: State::at_rest(&coef),
            z_next: vec![0.0; n],
            zp_next: Vec::new(),
            l_next: if plastic { vec![0.0; n] } else { Vec::new() },
            steps: Vec::new(),
            block_sets: Vec::new(),
            rows_per_band,
            block_steps,
            bands_per_thread: std::env::var("PHYXEL_BANDS").ok().and_then(|v| v.parse().ok()).unwrap_or(1usize).max(1),
            isa: Isa::detect(),
            pool,
            inline: n <= INLINE_PHYXELS,
            coef,
        }
    }

    /// Run the kernels with a lower instruction set (tests compare them).
    pub fn set_isa(&mut self, isa: Isa) {
        self.isa = isa.min_with(Isa::detect());
    }

    pub fn isa(&self) -> Isa {
        self.isa
    }

    /// Steps per temporal block in [`Backend::step_many`] (1 disables blocking).
    pub fn set_block_steps(&mut self, t: usize) {
        self.block_steps = t.max(1);
    }

    pub fn block_steps(&self) -> usize {
        self.block_steps
    }

    /// Step on the calling thread (`true`), or always on the pool's
    /// threads; by default small grids step inline ([`INLINE_PHYXELS`]).
    /// The same bits either way (the tests hold them so).
    pub fn set_inline(&mut self, on: bool) {
        self.inline = on;
    }

    pub fn threads(&self) -> usize {
        self.pool.current_num_threads()
    }

    /// Heights at step n.
    pub fn heights(&self) -> &[f32] {
        &self.state.z
    }
    /// Heights at step n−1.
    pub fn previous_heights(&self) -> &[f32] {
        &self.state.zp
    }
    /// Rest lengths L (the plastic memory).
    pub fn rest_lengths(&self) -> &[f32] {
        &self.state.l
    }
    /// The markers of the current step, as the kernel sees them.
    pub fn markers(&self) -> &MarkerSet {
        &self.state.markers
    }

    /// What the markers of the last step feel in the state now (when asked for).
    /// Run steps (then what the markers feel) on the pool's threads, or
    /// on this one for a small grid, with subnormals flushed as on the pool's.
    fn on_threads(
        &mut self,
        steps: impl FnOnce(&mut Self) -> Result<(), SimulationError> + Send,
    ) -> Result<(), SimulationError> {
        if self.inline {
            let old = super::flush_subnormals();
            let r = steps(self);
            self.react();
            super::restore_subnormals(old);
            return r;
        }
        let pool = self.pool.clone();
        pool.install(|| {
            let r = steps(self);
            self.react();
            r
        })
    }

    fn react(&mut self) {
        let st = &mut self.state;
        st.reactions.after_steps(&self.coef, &st.z, &st.zp, st.markers.as_slice());
    }

    fn step_inner(&mut self) -> Result<(), SimulationError> {
        let w = self.coef.width();
        let step = self.state.step + 1;
        let bad = if wavefront::eligible(&self.params, &self.coef) {
            let markers = std::mem::take(&mut self.state.markers);
            let bad = self.wave(&[markers.as_slice()]);
            self.state.markers = markers;
            bad
        } else {
            self.bands()
        };
        if bad {
            let k = self.z_next.iter().position(|v| !v.is_finite()).unwrap_or(0);
            return Err(SimulationError { step, i: k % w, j: k / w, value: self.z_next[k] });
        }
        if let Some(q) = self.coef.quantiser {
            let rpb = self.rows_per_band;
            if self.inline {
                self.z_next.iter_mut().for_each(|z| *z = q.apply(*z));
            } else {
                self.z_next.par_chunks_mut(w * rpb).for_each(|c| c.iter_mut().for_each(|z| *z = q.apply(*z)));
            }
        }
        // rotate: n−1 ← n ← n+1 (the old n−1 buffer becomes scratch)
        std::mem::swap(&mut self.state.zp, &mut self.state.z);
        std::mem::swap(&mut self.state.z, &mut self.z_next);
        if self.params.plastic {
            std::mem::swap(&mut self.state.l, &mut self.l_next);
        }
        self.state.step = step;
        Ok(())
    }

    /// One step of any model on the row kernels of [`rows`], into the
    /// scratch buffers. Returns whether a value became non-finite.
    fn bands(&mut self) -> bool {
        let w = self.coef.width();
        let rpb = self.rows_per_band;
        let sets = [self.state.markers.as_slice()];
        splat::place_steps(&sets, &self.coef.calibration, &mut self.steps);
        let ctx = rows::Ctx {
            w,
            h: self.coef.height(),
            z: &self.state.z,
            zp: &self.state.zp,
            l: &self.state.l,
            calibration: &self.coef.calibration,
            p: &self.params,
            fields: &self.coef.fields,
        };
        let isa = self.isa;
        let step = &self.steps[0];
        let mut l_chunks: Vec<&mut [f32]> =
            if self.params.plastic { self.l_next.chunks_mut(w * rpb).collect() } else { Vec::new() };
        l_chunks.resize_with(self.z_next.len().div_ceil(w * rpb), || &mut []);
        let z_next = &mut self.z_next;
        if self.inline {
            return z_next
                .chunks_mut(w * rpb)
                .zip(l_chunks)
                .enumerate()
                .fold(false, |bad, (b, (oz, ol))| bad | run_band(isa, &ctx, b * rpb, oz, ol, step).is_some());
        }
        z_next
            .par_chunks_mut(w * rpb)
            .zip(l_chunks.into_par_iter())
            .enumerate()
            .map(|(b, (oz, ol))| run_band(isa, &ctx, b * rpb, oz, ol, step).is_some())
            .reduce(|| false, |a, b| a | b)
    }

    /// Advance the wavefront kernel by `sets.len()` steps, the markers of
    /// each given, into the scratch buffers (and the heights at n+T−1 into
    /// `zp_next` when T > 1). Returns whether a value became non-finite.
    fn wave(&mut self, sets: &[&[ActiveMarker]]) -> bool {
        let t = sets.len();
        let (w, h) = (self.coef.width(), self.coef.height());
        // one band per thread amortises the rows each band recomputes of
        // its neighbours; a single step recomputes none, so smaller bands balance better
        let band_rows =
            if t == 1 { self.rows_per_band } else { h.div_ceil(self.threads() * self.bands_per_thread).max(1) };
        splat::place_steps(sets, &self.coef.calibration, &mut self.steps);
        let nb = h.div_ceil(band_rows);
        let chunk = w * band_rows;
        let mut l_chunks: Vec<&mut [f32]> =
            if self.params.plastic { self.l_next.chunks_mut(chunk).collect() } else { Vec::new() };
        l_chunks.resize_with(nb, || &mut []);
        let mut zp_chunks: Vec<Option<&mut [f32]>> = Vec::new();
        if t > 1 {
            if self.zp_next.len() != w * h {
                self.zp_next = vec![0.0; w * h];
            }
            zp_chunks.extend(self.zp_next.chunks_mut(chunk).map(Some));
        }
        zp_chunks.resize_with(nb, || None);
        let pass = wavefront::Pass {
            w,
            h,
            z: &self.state.z,
            zp: &self.state.zp,
            l: &self.state.l,
            calibration: &self.coef.calibration,
            p: &self.params,
            sets,
            splat: splat::row_forces_for(self.isa),
        };
        let (isa, steps, z_next) = (self.isa, &self.steps[..t], &mut self.z_next);
        if self.inline {
            return z_next.chunks_mut(chunk).zip(zp_chunks).zip(l_chunks).enumerate().fold(
                false,
                |bad, (b, ((z, zp), l))| {
                    bad | run_wave(isa, &pass, wavefront::Out { a: b * band_rows, z, zp, l }, steps)
                },
            );
        }
        z_next
            .par_chunks_mut(chunk)
            .zip(zp_chunks.into_par_iter())
            .zip(l_chunks.into_par_iter())
            .enumerate()
            .map(|(b, ((z, zp), l))| run_wave(isa, &pass, wavefront::Out { a: b * band_rows, z, zp, l }, steps))
            .reduce(|| false, |a, b| a | b)
    }

    fn step_many_inner(&mut self, frames: &[&[Marker]]) -> Result<(), SimulationError> {
        let blocked =
            self.block_steps > 1 && wavefront::eligible(&self.params, &self.coef) && wavefront::blocks(&self.coef);
        if !blocked {
            for f in frames {
                self.set_markers(f);
                self.step_inner()?;
            }
            return Ok(());
        }
        // blocks of even size: 17 steps (an output's tick at 60 Hz of a
        // 1 kHz model) go as 9 + 8, not as 16 and one step left unblocked
        let blocks = frames.len().div_ceil(self.block_steps);
        for block in frames.chunks(frames.len().div_ceil(blocks.max(1)).max(1)) {
            self.step_block(block)?;
        }
        Ok(())
    }

    /// Advance `frames.len()` steps in one pass of the wavefront kernel.
    fn step_block(&mut self, frames: &[&[Marker]]) -> Result<(), SimulationError> {
        let t = frames.len();
        // the marker sets of every step of the block, each following the one
        // before (buffers kept from block to block)
        let mut sets = std::mem::take(&mut self.block_sets);
        sets.resize_with(t, MarkerSet::new);
        for (i, f) in frames.iter().enumerate() {
            let (done, next) = sets.split_at_mut(i);
            next[0].follow(done.last().unwrap_or(&self.state.markers), f, &self.coef);
        }
        let slices: Vec<&[ActiveMarker]> = sets.iter().map(MarkerSet::as_slice).collect();
        let bad = self.wave(&slices);
        if bad {
            self.block_sets = sets;
            // redo the block one step at a time: it stops at the exact step
            // and phyxel, keeping the last finite state
            for f in frames {
                self.set_markers(f);
                self.step_inner()?;
            }
            return Ok(());
        }
        if t > 1 {
            std::mem::swap(&mut self.state.zp, &mut self.zp_next);
        } else {
            std::mem::swap(&mut self.state.zp, &mut self.state.z);
        }
        std::mem::swap(&mut self.state.z, &mut self.z_next);
        if self.params.plastic {
            std::mem::swap(&mut self.state.l, &mut self.l_next);
        }
        if let Some(last) = sets.last_mut() {
            std::mem::swap(&mut self.state.markers, last);
        }
        self.block_sets = sets;
        self.state.step += t as u64;
        Ok(())
    }
}

/// Default steps per temporal block.
const DEFAULT_BLOCK: usize = 16;

impl Isa {
    pub(crate) fn min_with(self, other: Isa) -> Isa {
        let rank = |i: Isa| match i {
            Isa::Avx512 => 2,
            Isa::Avx2 => 1,
            Isa::Baseline => 0,
        };
        if rank(self) <= rank(other) {
            self
        } else {
            other
        }
    }
}

/// One band on the chosen instruction set.
fn run_band(
    isa: Isa,
    ctx: &rows::Ctx,
    j0: usize,
    oz: &mut [f32],
    ol: &mut [f32],
    step: &splat::StepMarkers,
) -> Option<usize> {
    // the thread's scratch is taken here, outside the `#[target_feature]`
    // functions: a closure inside them would be compiled without the features
    SCRATCH.with(|cell| {
        let sc = &mut *cell.borrow_mut();
        match isa {
            // SAFETY: `Isa::detect` only returns these when the CPU has the features.
            #[cfg(target_arch = "x86_64")]
            Isa::Avx512 => rows::band::<Avx512Rows>(ctx, j0, oz, ol, step, sc),
            #[cfg(target_arch = "x86_64")]
            Isa::Avx2 => rows::band::<Avx2Rows>(ctx, j0, oz, ol, step, sc),
            _ => rows::band::<rows::BaselineRows>(ctx, j0, oz, ol, step, sc),
        }
    })
}

/// One band of the wavefront kernel on the chosen instruction set.
fn run_wave(isa: Isa, pass: &wavefront::Pass, out: wavefront::Out, steps: &[splat::StepMarkers]) -> bool {
    WAVE.with(|cell| {
        let buf = &mut *cell.borrow_mut();
        match isa {
            // SAFETY: `Isa::detect` only returns these when the CPU has the features.
            #[cfg(target_arch = "x86_64")]
            Isa::Avx512 => wavefront::band::<Avx512Walks>(pass, out, steps, buf),
            #[cfg(target_arch = "x86_64")]
            Isa::Avx2 => wavefront::band::<Avx2Walks>(pass, out, steps, buf),
            _ => wavefront::band::<wavefront::BaselineWalks>(pass, out, steps, buf),
        }
    })
}

thread_local! {
    static SCRATCH: RefCell<rows::Scratch> = RefCell::new(rows::Scratch::default());
    static WAVE: RefCell<wavefront::Buffers> = RefCell::new(wavefront::Buffers::default());
}

// No fused multiply-add is written anywhere, and Rust never contracts
// `a * b + c` on its own, so the three builds give the same bits.
//
// Each kernel instance gets its own `#[target_feature]` function, called
// through the types below only once `Isa::detect` found the features.
macro_rules! kernels_with_features {
    ($rows:ident, $walks:ident, $features:literal) => {
        #[cfg(target_arch = "x86_64")]
        struct $rows;
        #[cfg(target_arch = "x86_64")]
        impl rows::BandRows for $rows {
            fn run<'a, const M: u8, const P: u8, const S: bool, G: rows::GroundRow<'a>, L: rows::LinkRow<'a>>(
                ctx: &rows::Ctx<'a>,
                j0: usize,
                oz: &mut [f32],
                ol: &mut [f32],
                step: &splat::StepMarkers,
                sc: &mut rows::Scratch,
            ) -> Option<usize> {
                #[target_feature(enable = $features)]
                unsafe fn with_features<
                    'a,
                    const M: u8,
                    const P: u8,
                    const S: bool,
                    G: rows::GroundRow<'a>,
                    L: rows::LinkRow<'a>,
                >(
                    ctx: &rows::Ctx<'a>,
                    j0: usize,
                    oz: &mut [f32],
                    ol: &mut [f32],
                    step: &splat::StepMarkers,
                    sc: &mut rows::Scratch,
                ) -> Option<usize> {
                    rows::band_rows::<M, P, S, G, L>(ctx, j0, oz, ol, step, sc)
                }
                // SAFETY: this type is used only where `Isa::detect` found the features
                unsafe { with_features::<M, P, S, G, L>(ctx, j0, oz, ol, step, sc) }
            }
        }
        #[cfg(target_arch = "x86_64")]
        struct $walks;
        #[cfg(target_arch = "x86_64")]
        impl wavefront::Walks for $walks {
            fn walk<'a, const M: u8, const P: u8, G: rows::GroundRow<'a>>(
                pass: &wavefront::Pass<'a>,
                out: wavefront::Out,
                steps: &[splat::StepMarkers],
                buf: &mut wavefront::Buffers,
            ) -> bool {
                #[target_feature(enable = $features)]
                unsafe fn with_features<'a, const M: u8, const P: u8, G: rows::GroundRow<'a>>(
                    pass: &wavefront::Pass<'a>,
                    out: wavefront::Out,
                    steps: &[splat::StepMarkers],
                    buf: &mut wavefront::Buffers,
                ) -> bool {
                    wavefront::walk::<M, P, G>(pass, out, steps, buf)
                }
                // SAFETY: this type is used only where `Isa::detect` found the features
                unsafe { with_features::<M, P, G>(pass, out, steps, buf) }
            }
        }
    };
}
kernels_with_features!(Avx512Rows, Avx512Walks, "avx512f,avx512vl,avx512bw,avx512dq,avx2,fma");
kernels_with_features!(Avx2Rows, Avx2Walks, "avx2,fma");

impl Backend for CpuSimulation {
    fn coefficients(&self) -> &Coefficients {
        &self.coef
    }

    fn set_coefficients(&mut self, coef: Coefficients) -> Result<(), GridMismatch> {
        State::check_grid(&self.coef, &coef)?;
        if coef.ground.law == crate::model::GroundLaw::Plastic && self.l_next.is_empty() {
            self.l_next = vec![0.0; self.state.z.len()];
        }
        self.params = rows::Params::new(&coef);
        self.coef = coef;
        Ok(())
    }

    fn set_markers(&mut self, markers: &[Marker]) {
        self.state.markers.update(markers, &self.coef);
    }

    fn step(&mut self) -> Result<(), SimulationError> {
        self.on_threads(|s| s.step_inner())
    }

    fn step_many(&mut self, frames: &[&[Marker]]) -> Result<(), SimulationError> {
        self.on_threads(|s| s.step_many_inner(frames))
    }

    fn steps_done(&self) -> u64 {
        self.state.step
    }

    fn read_heights(&self, out: &mut Vec<f32>) {
        out.clear();
        out.extend_from_slice(&self.state.z);
    }

    fn read_rest_lengths(&self, out: &mut Vec<f32>) {
        out.clear();
        out.extend_from_slice(&self.state.l);
    }

    fn read_velocity(&self, out: &mut Vec<f32>) {
        out.clear();
        out.extend(self.state.z.iter().zip(&self.state.zp).map(|(a, b)| a - b));
    }

    fn set_heights(&mut self, z: &[f32]) -> Result<(), crate::simulation::FieldMismatch> {
        self.state.set_heights(z)
    }

    fn reset(&mut self) {
        self.state.reset(&self.coef);
    }

    fn describe(&self) -> String {
        if self.inline {
            return format!("cpu ({}, on the calling thread: a small grid)", self.isa.name());
        }
        let n = self.threads();
        format!("cpu ({}, {n} thread{})", self.isa.name(), if n == 1 { "" } else { "s" })
    }

    fn set_reactions(&mut self, on: bool) {
        self.state.reactions.set(on);
    }

    fn reactions(&self) -> &[crate::simulation::Reaction] {
        &self.state.reactions.last
    }
}
