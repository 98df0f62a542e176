//! The fast CPU backend: rayon over bands of rows, each band computed by
//! the row kernels of [`rows`] compiled for the widest SIMD the CPU has,
//! chosen once at run time (AVX-512, AVX2, or the baseline).
//!
//! Results are bit-identical whatever the thread count: every phyxel is
//! computed by the same code from the same inputs in the same order, and
//! marker forces are summed in marker-id order.
//!
//! **Temporal blocking.** One step streams ~20 bytes per phyxel through
//! memory, so a plain step is bound by memory bandwidth, not arithmetic.
//! When several steps' markers are known ahead ([`Backend::step_many`]),
//! each band of rows is copied with a halo of `T·reach` rows into a window
//! that stays in the core's L2 cache, advanced `T` steps there (the valid
//! rows shrinking by `reach` each step), and copied back. Each phyxel is
//! still computed by the same code from the same inputs, so the result is
//! bit-identical to `T` single steps.

mod rows;
mod splat;

use rayon::prelude::*;

use std::cell::RefCell;
use std::sync::Arc;

use super::{Backend, GridMismatch, SimulationError, State};
use crate::markers::{Marker, MarkerSet};
use crate::model::{Coefficients, Edge};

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
    bins: Vec<Vec<u32>>,
    rows_per_band: usize,
    /// Steps per temporal block (1: no blocking).
    block_steps: usize,
    isa: Isa,
    /// The simulation's own threads. Every entry point runs inside
    /// `pool.install`, so a run of many steps wakes the workers once, not
    /// once per step (a wake-up costs tens of µs on a small VM).
    pool: Arc<rayon::ThreadPool>,
}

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
            bins: Vec::new(),
            rows_per_band,
            block_steps,
            isa: Isa::detect(),
            pool,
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
    pub fn markers(&self) -> &crate::markers::MarkerSet {
        &self.state.markers
    }

    fn step_inner(&mut self) -> Result<(), SimulationError> {
        let w = self.coef.width();
        let rpb = self.rows_per_band;
        splat::bin_by_band(self.state.markers.as_slice(), &self.coef.placement, rpb, &mut self.bins);
        let ctx = rows::Ctx {
            w,
            h: self.coef.height(),
            row0: 0,
            z: &self.state.z,
            zp: &self.state.zp,
            l: &self.state.l,
            placement: &self.coef.placement,
            markers: self.state.markers.as_slice(),
            p: &self.params,
            fields: &self.coef.fields,
        };
        let isa = self.isa;
        let bins = &self.bins;
        let plastic = self.params.plastic;
        let mut l_chunks: Vec<&mut [f32]> =
            if plastic { self.l_next.chunks_mut(w * rpb).collect() } else { Vec::new() };
        l_chunks.resize_with(self.z_next.len().div_ceil(w * rpb), || &mut []);
        let work = || {
            self.z_next
                .par_chunks_mut(w * rpb)
                .zip(l_chunks.into_par_iter())
                .enumerate()
                .filter_map(|(b, (oz, ol))| run_band(isa, &ctx, b * rpb, oz, ol, &bins[b]).map(|k| b * rpb * w + k))
                .min()
        };
        let bad = work();
        let step = self.state.step + 1;
        if let Some(k) = bad {
            return Err(SimulationError { step, i: k % w, j: k / w, value: self.z_next[k] });
        }
        if let Some(q) = self.coef.quantiser {
            self.z_next.par_chunks_mut(w * rpb).for_each(|c| c.iter_mut().for_each(|z| *z = q.apply(*z)));
        }
        // rotate: n−1 ← n ← n+1 (the old n−1 buffer becomes scratch)
        std::mem::swap(&mut self.state.zp, &mut self.state.z);
        std::mem::swap(&mut self.state.z, &mut self.z_next);
        if plastic {
            std::mem::swap(&mut self.state.l, &mut self.l_next);
        }
        self.state.step = step;
        Ok(())
    }

    fn step_many_inner(&mut self, frames: &[&[Marker]]) -> Result<(), SimulationError> {
        let periodic = self.coef.edge == Edge::Periodic;
        for block in frames.chunks(self.block_steps) {
            match self.block_rows(block.len()) {
                Some(rows) if block.len() > 1 && !periodic && self.coef.quantiser.is_none() => {
                    self.step_block(block, rows)?
                }
                _ => {
                    for f in block {
                        self.set_markers(f);
                        self.step_inner()?;
                    }
                }
            }
        }
        Ok(())
    }

    /// Rows of the band a window advances, for `t` steps: as many as fit in
    /// the L2 budget with their halo, or `None` when blocking cannot pay.
    fn block_rows(&self, t: usize) -> Option<usize> {
        let r = self.params.reach;
        let arrays = if self.params.plastic { 5 } else { 3 };
        let per_row = self.coef.width() * 4 * arrays;
        let rows = window_bytes() / per_row;
        let band = rows.checked_sub(2 * t * r)?;
        // the halo is recomputed: below a band of 4·t·reach rows it costs more than it saves
        (band >= 4 * t * r && band < self.coef.height()).then_some(band)
    }

    /// Advance `frames.len()` ≥ 2 steps in L2-resident windows (see the module doc).
    fn step_block(&mut self, frames: &[&[Marker]], band_rows: usize) -> Result<(), SimulationError> {
        let t = frames.len();
        let (w, h) = (self.coef.width(), self.coef.height());
        let r = self.params.reach;
        let plastic = self.params.plastic;
        // the marker sets of every step of the block
        let mut sets: Vec<MarkerSet> = Vec::with_capacity(t);
        let mut ms = self.state.markers.clone();
        for f in frames {
            ms.update(f, &self.coef);
            sets.push(ms.clone());
        }
        // per band and step, the markers that reach its window
        let nb = h.div_ceil(band_rows);
        let mut lists: Vec<Vec<Vec<u32>>> = vec![vec![Vec::new(); t]; nb];
        for (s, set) in sets.iter().enumerate() {
            for (k, m) in set.as_slice().iter().enumerate() {
                let rr = self.coef.placement.rows_within(m.p[1], m.radius);
                if rr.is_empty() {
                    continue;
                }
                let b0 = rr.start.saturating_sub(t * r) / band_rows;
                let b1 = ((rr.end - 1 + t * r) / band_rows).min(nb - 1);
                for list in &mut lists[b0..=b1] {
                    list[s].push(k as u32);
                }
            }
        }
        if self.zp_next.len() != w * h {
            self.zp_next = vec![0.0; w * h];
        }
        let chunk = w * band_rows;
        let mut l_chunks: Vec<&mut [f32]> = if plastic { self.l_next.chunks_mut(chunk).collect() } else { Vec::new() };
        l_chunks.resize_with(nb, || &mut []);
        let isa = self.isa;
        let (state, params, coef) = (&self.state, &self.params, &self.coef);
        let work = || {
            self.z_next
                .par_chunks_mut(chunk)
                .zip(self.zp_next.par_chunks_mut(chunk))
                .zip(l_chunks.into_par_iter())
                .enumerate()
                .map(|(b, ((oz, ozp), ol))| {
                    let win = BlockWindow { isa, state, params, coef, sets: &sets, band_rows, t };
                    win.advance(b, oz, ozp, ol, &lists[b])
                })
                .reduce(|| false, |a, b| a | b)
        };
        let bad = work();
        if bad {
            // redo the block one step at a time: it stops at the exact step
            // and phyxel, keeping the last finite state
            for f in frames {
                self.set_markers(f);
                self.step_inner()?;
            }
            return Ok(());
        }
        std::mem::swap(&mut self.state.z, &mut self.z_next);
        std::mem::swap(&mut self.state.zp, &mut self.zp_next);
        if plastic {
            std::mem::swap(&mut self.state.l, &mut self.l_next);
        }
        self.state.markers = sets.pop().unwrap_or_default();
        self.state.step += t as u64;
        Ok(())
    }
}

/// Default steps per temporal block.
const DEFAULT_BLOCK: usize = 8;
/// L2 budget of one window (the state rows of a band and its halo).
fn window_bytes() -> usize {
    std::env::var("PHYXEL_WINDOW_KB").ok().and_then(|v| v.parse::<usize>().ok()).map_or(1536 * 1024, |k| k * 1024)
}

/// A worker thread's window buffers, kept between blocks.
#[derive(Default)]
struct Window {
    z: Vec<f32>,
    zp: Vec<f32>,
    l: Vec<f32>,
    zn: Vec<f32>,
    ln: Vec<f32>,
}

thread_local! {
    static WINDOW: RefCell<Window> = RefCell::new(Window::default());
}

/// What one band of a temporal block needs.
struct BlockWindow<'a> {
    isa: Isa,
    state: &'a State,
    params: &'a rows::Params,
    coef: &'a Coefficients,
    sets: &'a [MarkerSet],
    band_rows: usize,
    t: usize,
}

impl BlockWindow<'_> {
    /// Advance band b by `t` steps in this thread's window and write its rows
    /// at n+t and n+t−1. Returns whether a value became non-finite.
    fn advance(&self, b: usize, oz: &mut [f32], ozp: &mut [f32], ol: &mut [f32], lists: &[Vec<u32>]) -> bool {
        let (w, h) = (self.coef.width(), self.coef.height());
        let r = self.params.reach;
        let plastic = self.params.plastic;
        let (a, end) = (b * self.band_rows, ((b + 1) * self.band_rows).min(h));
        let lo = a.saturating_sub(self.t * r);
        let hi = (end + self.t * r).min(h);
        WINDOW.with(|cell| {
            let mut guard = cell.borrow_mut();
            let win = &mut *guard;
            let n = (hi - lo) * w;
            for v in [&mut win.z, &mut win.zp, &mut win.zn] {
                v.resize(n, 0.0);
            }
            win.z.copy_from_slice(&self.state.z[lo * w..hi * w]);
            win.zp.copy_from_slice(&self.state.zp[lo * w..hi * w]);
            if plastic {
                win.l.resize(n, 0.0);
                win.ln.resize(n, 0.0);
                win.l.copy_from_slice(&self.state.l[lo * w..hi * w]);
            }
            #[allow(clippy::needless_range_loop)] // s names the step: its markers and its lists
            for s in 0..self.t {
                // rows still valid after s + 1 steps (the grid's own edges do not shrink)
                let lo_s = if lo == 0 { 0 } else { lo + (s + 1) * r };
                let hi_s = if hi == h { h } else { hi - (s + 1) * r };
                let ctx = rows::Ctx {
                    w,
                    h,
                    row0: lo,
                    z: &win.z,
                    zp: &win.zp,
                    l: &win.l,
                    placement: &self.coef.placement,
                    markers: self.sets[s].as_slice(),
                    p: self.params,
                    fields: &self.coef.fields,
                };
                let out_z = &mut win.zn[(lo_s - lo) * w..(hi_s - lo) * w];
                let out_l: &mut [f32] = if plastic { &mut win.ln[(lo_s - lo) * w..(hi_s - lo) * w] } else { &mut [] };
                if run_band(self.isa, &ctx, lo_s, out_z, out_l, &lists[s]).is_some() {
                    return true;
                }
                std::mem::swap(&mut win.zp, &mut win.z);
                std::mem::swap(&mut win.z, &mut win.zn);
                if plastic {
                    std::mem::swap(&mut win.l, &mut win.ln);
                }
            }
            let (x, y) = ((a - lo) * w, (end - lo) * w);
            oz.copy_from_slice(&win.z[x..y]);
            ozp.copy_from_slice(&win.zp[x..y]);
            if plastic {
                ol.copy_from_slice(&win.l[x..y]);
            }
            false
        })
    }
}

impl Isa {
    fn min_with(self, other: Isa) -> Isa {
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
fn run_band(isa: Isa, ctx: &rows::Ctx, j0: usize, oz: &mut [f32], ol: &mut [f32], bin: &[u32]) -> Option<usize> {
    // the thread's scratch is taken here, outside the `#[target_feature]`
    // functions: a closure inside them would be compiled without the features
    SCRATCH.with(|cell| {
        let sc = &mut *cell.borrow_mut();
        match isa {
            // SAFETY: `Isa::detect` only returns these when the CPU has the features.
            #[cfg(target_arch = "x86_64")]
            Isa::Avx512 => unsafe { band_avx512(ctx, j0, oz, ol, bin, sc) },
            #[cfg(target_arch = "x86_64")]
            Isa::Avx2 => unsafe { band_avx2(ctx, j0, oz, ol, bin, sc) },
            _ => rows::band(ctx, j0, oz, ol, bin, sc),
        }
    })
}

thread_local! {
    static SCRATCH: RefCell<rows::Scratch> = RefCell::new(rows::Scratch::default());
}

// No fused multiply-add is written anywhere, and Rust never contracts
// `a * b + c` on its own, so the three builds give the same bits.
macro_rules! band_with_features {
    ($name:ident, $features:literal) => {
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = $features)]
        unsafe fn $name(
            ctx: &rows::Ctx,
            j0: usize,
            oz: &mut [f32],
            ol: &mut [f32],
            bin: &[u32],
            sc: &mut rows::Scratch,
        ) -> Option<usize> {
            rows::band(ctx, j0, oz, ol, bin, sc)
        }
    };
}
band_with_features!(band_avx512, "avx512f,avx512vl,avx512bw,avx512dq,avx2,fma");
band_with_features!(band_avx2, "avx2,fma");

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
        let pool = self.pool.clone();
        pool.install(|| self.step_inner())
    }

    fn step_many(&mut self, frames: &[&[Marker]]) -> Result<(), SimulationError> {
        let pool = self.pool.clone();
        pool.install(|| self.step_many_inner(frames))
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

    fn reset(&mut self) {
        self.state = State::at_rest(&self.coef);
    }

    fn describe(&self) -> String {
        format!("cpu ({}, {} threads)", self.isa.name(), self.threads())
    }
}
