//! The fast CPU backend: rayon over bands of rows, each band computed by
//! the row kernels of [`rows`] compiled for the widest SIMD the CPU has,
//! chosen once at run time (AVX-512, AVX2, or the baseline).
//!
//! Results are bit-identical whatever the thread count: every phyxel is
//! computed by the same code from the same inputs in the same order, and
//! marker forces are summed in marker-id order.

mod rows;
mod splat;

use rayon::prelude::*;

use super::{Backend, SimulationError, State};
use crate::markers::Marker;
use crate::model::Coefficients;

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
    /// Scratch: heights and rest lengths at n+1.
    z_next: Vec<f32>,
    l_next: Vec<f32>,
    bins: Vec<Vec<u32>>,
    rows_per_band: usize,
    isa: Isa,
    pool: Option<rayon::ThreadPool>,
}

impl CpuSimulation {
    /// A simulation at rest on the global rayon pool (all cores).
    pub fn new(coef: Coefficients) -> CpuSimulation {
        CpuSimulation::with_threads(coef, None)
    }

    /// A simulation at rest on `threads` threads (`None`: all cores).
    pub fn with_threads(coef: Coefficients, threads: Option<usize>) -> CpuSimulation {
        let pool = threads.map(|t| rayon::ThreadPoolBuilder::new().num_threads(t.max(1)).build().expect("cannot start threads"));
        let threads = pool.as_ref().map_or_else(rayon::current_num_threads, |p| p.current_num_threads());
        let h = coef.height();
        // enough bands to balance the threads, few enough to amortise each band's setup
        let rows_per_band = (h / (threads * 8)).clamp(2, 64);
        let n = coef.width() * coef.height();
        let plastic = coef.ground.law == crate::model::GroundLaw::Plastic;
        CpuSimulation {
            params: rows::Params::new(&coef),
            state: State::at_rest(&coef),
            z_next: vec![0.0; n],
            l_next: if plastic { vec![0.0; n] } else { Vec::new() },
            bins: Vec::new(),
            rows_per_band,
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

    pub fn threads(&self) -> usize {
        self.pool.as_ref().map_or_else(rayon::current_num_threads, |p| p.current_num_threads())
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
                .map(|(b, (oz, ol))| run_band(isa, &ctx, b * rpb, oz, ol, &bins[b]).map(|k| b * rpb * w + k))
                .min()
        };
        let bad = match &self.pool {
            Some(p) => p.install(work),
            None => work(),
        };
        let step = self.state.step + 1;
        if let Some(k) = bad.flatten() {
            return Err(SimulationError { step, i: k % w, j: k / w, value: self.z_next[k] });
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
    match isa {
        // SAFETY: `Isa::detect` only returns these when the CPU has the features.
        #[cfg(target_arch = "x86_64")]
        Isa::Avx512 => unsafe { band_avx512(ctx, j0, oz, ol, bin) },
        #[cfg(target_arch = "x86_64")]
        Isa::Avx2 => unsafe { band_avx2(ctx, j0, oz, ol, bin) },
        _ => rows::band(ctx, j0, oz, ol, bin),
    }
}

// No fused multiply-add is written anywhere, and Rust never contracts
// `a * b + c` on its own, so the three builds give the same bits.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512vl,avx512bw,avx512dq,avx2,fma")]
unsafe fn band_avx512(ctx: &rows::Ctx, j0: usize, oz: &mut [f32], ol: &mut [f32], bin: &[u32]) -> Option<usize> {
    rows::band(ctx, j0, oz, ol, bin)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn band_avx2(ctx: &rows::Ctx, j0: usize, oz: &mut [f32], ol: &mut [f32], bin: &[u32]) -> Option<usize> {
    rows::band(ctx, j0, oz, ol, bin)
}

impl Backend for CpuSimulation {
    fn coefficients(&self) -> &Coefficients {
        &self.coef
    }

    fn set_markers(&mut self, markers: &[Marker]) {
        self.state.markers.update(markers, &self.coef);
    }

    fn step(&mut self) -> Result<(), SimulationError> {
        self.step_inner()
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
