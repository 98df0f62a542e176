//! Marker forces, splatted per row over only the phyxels each marker can
//! reach (its footprint), never markers × phyxels: each row visits only the
//! markers whose footprint covers it, each over its own window of columns.

use std::ops::Range;

use rayon::prelude::*;

use crate::geometry::Calibration;
use crate::markers::ActiveMarker;
use crate::simulation::law;

/// Each step's markers as the splat reads them ([`StepMarkers`]), for the
/// steps of a block; many markers are placed a step per thread.
pub fn place_steps(sets: &[&[ActiveMarker]], calibration: &Calibration, steps: &mut Vec<StepMarkers>) {
    steps.resize_with(steps.len().max(sets.len()), Default::default);
    let steps = &mut steps[..sets.len()];
    // below some thousands of markers a step is placed faster than threads wake
    if sets.iter().map(|s| s.len()).sum::<usize>() >= PARALLEL_PLACING {
        steps.par_iter_mut().zip(sets.par_iter()).for_each(|(st, m)| st.place(m, calibration));
    } else {
        steps.iter_mut().zip(sets.iter()).for_each(|(st, m)| st.place(m, calibration));
    }
}

/// Markers in a block from which [`place_steps`] places its steps in parallel.
const PARALLEL_PLACING: usize = 8192;

/// What the splat needs of one marker in one step, gathered once per step
/// into one half cache line (the row loop then reads the markers in order
/// of their first row, not scattered over the whole set).
#[derive(Clone, Copy, Debug, Default)]
#[repr(C, align(32))]
struct Footprint {
    px: f32,
    py: f32,
    pz: f32,
    inv_flattening: f32,
    radius: f32,
    km: f32,
    zm: f32,
    /// The marker's height velocity.
    dzm: f32,
}

impl Footprint {
    /// The marker's force on the phyxel at world x, `dy` from the marker's
    /// row, with heights `z` and `zp` at n and n−1 over a plane at `plane`.
    #[inline(always)]
    fn force(&self, x: f32, dy: f32, plane: f32, z: f32, zp: f32) -> f32 {
        let dz = plane + z - self.pz;
        law::marker(x - self.px, dy, dz, self.inv_flattening, self.radius, self.km, self.zm, z - zp, self.dzm)
    }

    fn of(m: &ActiveMarker) -> Footprint {
        Footprint {
            px: m.p[0],
            py: m.p[1],
            pz: m.p[2],
            inv_flattening: 1.0 / m.flattening,
            radius: m.radius,
            km: m.km,
            zm: m.zm,
            dzm: m.dz(),
        }
    }
}

/// Columns per chunk of the splat's windows: half an AVX-512 vector, so
/// that a window wastes few lanes at a footprint's ends (a marker of radius
/// 10 reaches 21 columns: 3 chunks, where 16-lane chunks would take 32).
/// The chunks are computed two by two as 16 lanes, which cost fewer
/// instructions per lane (measured: a tenth faster at 10,000 markers).
const SPAN: usize = 8;

/// Where one marker reaches: its rows (from its first grid row `top` to
/// the row before `end`) and its window of `chunks` chunks of [`SPAN`]
/// columns from column `first`, which holds every column the marker can
/// reach on any of its rows. Every row of a marker gets the same window (the footprint's
/// bounding box, not its circle row by row): then the lists need no square
/// root per row, and all markers of one radius run the chunk loop the same
/// number of times, which the branch predictor learns. The box evaluates
/// some 10 % more lanes than the circle's rows would; a mispredicted loop
/// exit per marker row cost more than that.
#[derive(Clone, Copy, Debug)]
struct Reach {
    top: u32,
    end: u32,
    /// The window's first column (a grid side is at most 65,536 phyxels).
    first: u16,
    chunks: u16,
}

/// One step's markers as the splat reads them, placed once for every band
/// and level: each reaching marker's footprint and [`Reach`], ordered by
/// first row, then by marker order; and per grid row, where its starting
/// markers begin and how many markers end there.
///
/// Summing in that order does not depend on where a band starts (a
/// marker's first row is its own), so results stay the same whatever the
/// thread count. (Binning per band, then sorting each band's markers, had
/// computed each marker's reach once per band and step, and half again
/// to bin it: a tenth of a 10,000-marker run.)
#[derive(Default)]
pub struct StepMarkers {
    footprints: Vec<Footprint>,
    reaches: Vec<Reach>,
    /// The markers whose rows start at row j: `starts[j]..starts[j + 1]`.
    starts: Vec<u32>,
    /// How many markers' rows end at each row (the row after their last).
    ending: Vec<u32>,
    /// The most rows any marker reaches.
    tallest: u32,
    /// The reaching markers (marker, reach), while placing.
    found: Vec<(u32, Reach)>,
    fill: Vec<u32>,
}

impl StepMarkers {
    /// Place one step's markers on the grid.
    pub fn place(&mut self, markers: &[ActiveMarker], calibration: &Calibration) {
        let h = calibration.height;
        self.found.clear();
        self.starts.clear();
        self.starts.resize(h + 1, 0);
        self.ending.clear();
        self.ending.resize(h + 1, 0);
        self.tallest = 0;
        for (k, m) in markers.iter().enumerate() {
            let rows = calibration.rows_within(m.p[1], m.radius);
            if rows.is_empty() {
                continue;
            }
            let (first, chunks) = window(m, calibration, calibration.width);
            if chunks > 0 {
                self.found.push((k as u32, Reach { top: rows.start as u32, end: rows.end as u32, first, chunks }));
                self.starts[rows.start + 1] += 1;
                self.ending[rows.end] += 1;
                self.tallest = self.tallest.max(rows.len() as u32);
            }
        }
        for j in 0..h {
            self.starts[j + 1] += self.starts[j];
        }
        // a counting sort by first row, in marker order within a row
        let n = self.found.len();
        self.footprints.clear();
        self.footprints.resize(n, Footprint::default());
        self.reaches.clear();
        self.reaches.resize(n, Reach { top: 0, end: 0, first: 0, chunks: 0 });
        self.fill.clear();
        self.fill.extend_from_slice(&self.starts[..h]);
        for &(k, reach) in &self.found {
            let slot = &mut self.fill[reach.top as usize];
            self.footprints[*slot as usize] = Footprint::of(&markers[k as usize]);
            self.reaches[*slot as usize] = reach;
            *slot += 1;
        }
    }
}

/// The markers reaching the row being computed, for a walk down the rows
/// of a band (one per band and level: the walks of a wavefront's levels
/// advance side by side).
///
/// The walk keeps the list of markers reaching its row in the order of
/// [`StepMarkers`]: at each row it drops the markers that ended (a stable
/// compaction) and appends those that start. The list is a few hundred
/// bytes, in cache, where a list of every marker of every row, built ahead
/// for all the levels of a wavefront, took megabytes and pushed the
/// wavefront's own rows out of the cache.
#[derive(Default)]
pub struct RowLists {
    /// The band's first row.
    j0: usize,
    /// The markers reaching row `j0 + at − 1`, as (index, end row), in
    /// order (the end row copied from the reach, so that dropping the ended
    /// ones reads only this list).
    active: Vec<(u32, u32)>,
    at: usize,
}

impl RowLists {
    /// Start a walk down the band whose first row is `j0`.
    pub fn start(&mut self, j0: usize) {
        self.j0 = j0;
        self.active.clear();
        self.at = 0;
    }

    /// Walk the active list on to band row `r` (rows are visited in order;
    /// a row before the last one starts again).
    fn advance(&mut self, step: &StepMarkers, r: usize) {
        let h = step.starts.len() - 1;
        if r + 1 < self.at {
            self.active.clear();
            self.at = 0;
        }
        if self.at == 0 && self.j0 + r < h {
            // the markers from above the walk's first row that still reach it
            let j = (self.j0 + r) as u32;
            let above = step.starts[j.saturating_sub(step.tallest) as usize]..step.starts[j as usize];
            let reaches = &step.reaches;
            self.active.extend(above.filter(|&i| reaches[i as usize].end > j).map(|i| (i, reaches[i as usize].end)));
            self.at = r;
        }
        while self.at <= r && self.j0 + self.at < h {
            let row = (self.j0 + self.at) as u32;
            if step.ending[row as usize] > 0 {
                // a stable compaction without branches: every entry is written, the kept ones advance
                let mut kept = 0;
                for i in 0..self.active.len() {
                    let a = self.active[i];
                    self.active[kept] = a;
                    kept += (a.1 > row) as usize;
                }
                self.active.truncate(kept);
            }
            let new = step.starts[row as usize]..step.starts[row as usize + 1];
            self.active.extend(new.map(|i| (i, step.reaches[i as usize].end)));
            self.at += 1;
        }
        if self.j0 + r >= h {
            self.active.clear();
        }
    }
}

/// A marker's window on a row `w` columns wide: its first column and its
/// number of chunks. The columns the marker can reach
/// ([`Calibration::columns_within`]: `|i − cx| < R` and a twentieth of a
/// column) are at most `⌊2·(R + 0.05)⌋ + 1`; the window is that many
/// columns rounded up to whole chunks (any wider window gives the same
/// bits: the law is exactly 0 beyond R), moved inside the row where it
/// would stick out (and cut to the row when the row is narrower).
fn window(m: &ActiveMarker, calibration: &Calibration, w: usize) -> (u16, u16) {
    let reached = calibration.columns_within(m.p[0], m.radius);
    if reached.is_empty() {
        return (0, 0);
    }
    // the same count for every marker of one radius (what the branch
    // predictor learns), unless rounding gave this one a column more
    // (saturating: a marker wider than the grid gets the whole row)
    let widest = ((2.0 * (m.radius / calibration.pitch[0] + 0.05)) as usize).saturating_add(1);
    let cols = widest.max(reached.len());
    let chunks = cols.min(w.div_ceil(SPAN) * SPAN).div_ceil(SPAN);
    // inside the row: the reached columns ⊂ [first, first + chunks·SPAN) whenever it fits
    let first = reached.start.min(w.saturating_sub(chunks * SPAN));
    (first as u16, chunks as u16)
}

/// Add the marker forces of `step` on row j (the row `r` of the walk `lists`) into
/// `force` (zero where no marker reaches), from the heights of that row at
/// n and n−1; `xs` holds the world x of each column. All four slices have
/// one length, at least W; a window that runs past it (a row narrower than
/// the window) is computed column by column there. Returns the columns any
/// marker touched (empty when none), so that the caller re-zeroes only those.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub fn row_forces(
    force: &mut [f32],
    xs: &[f32],
    z: &[f32],
    zp: &[f32],
    j: usize,
    calibration: &Calibration,
    step: &StepMarkers,
    lists: &mut RowLists,
    r: usize,
) -> Range<usize> {
    let n = force.len();
    assert!(xs.len() == n && z.len() == n && zp.len() == n);
    let (y, plane) = (calibration.y(j), calibration.plane);
    lists.advance(step, r);
    let (mut first, mut end) = (usize::MAX, 0);
    for &(a, _) in &lists.active {
        let (reach, m) = (&step.reaches[a as usize], &step.footprints[a as usize]);
        let x0 = reach.first as usize;
        let x1 = x0 + reach.chunks as usize * SPAN;
        (first, end) = (first.min(x0), end.max(x1));
        let dy = y - m.py;
        if x1 <= n {
            // small windows with their count known to the compiler, so that
            // their chunks are computed side by side (their square roots overlap)
            match reach.chunks {
                1 => window_forces::<1>(force, xs, z, zp, m, dy, plane, x0),
                2 => window_forces::<2>(force, xs, z, zp, m, dy, plane, x0),
                3 => window_forces::<3>(force, xs, z, zp, m, dy, plane, x0),
                4 => window_forces::<4>(force, xs, z, zp, m, dy, plane, x0),
                c => {
                    // larger markers: two chunks at a time, then the last one
                    for x0 in (x0..).step_by(2 * SPAN).take(c as usize / 2) {
                        window_forces::<2>(force, xs, z, zp, m, dy, plane, x0);
                    }
                    if c % 2 == 1 {
                        window_forces::<1>(force, xs, z, zp, m, dy, plane, x1 - SPAN);
                    }
                }
            }
        } else {
            // a row narrower than the window: column by column
            for k in x0..n {
                force[k] += m.force(xs[k], dy, plane, z[k], zp[k]);
            }
        }
    }
    if first < end {
        first.min(n)..end.min(n)
    } else {
        0..0
    }
}

/// Add one marker's forces over the `C` chunks from column `x0`.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn window_forces<const C: usize>(
    force: &mut [f32],
    xs: &[f32],
    z: &[f32],
    zp: &[f32],
    m: &Footprint,
    dy: f32,
    plane: f32,
    x0: usize,
) {
    // one bounds check for the window, none per chunk
    let span = x0..x0 + C * SPAN;
    let (force, xs, z, zp) = (&mut force[span.clone()], &xs[span.clone()], &z[span.clone()], &zp[span]);
    // chunks two by two: a 16-lane loop is one AVX-512 vector, and a wide
    // vector costs fewer instructions per lane (then one last half)
    for x0 in (0..).step_by(2 * SPAN).take(C / 2) {
        lanes::<{ 2 * SPAN }>(&mut force[x0..], &xs[x0..], &z[x0..], &zp[x0..], m, dy, plane);
    }
    if C % 2 == 1 {
        let x0 = (C - 1) * SPAN;
        lanes::<SPAN>(&mut force[x0..], &xs[x0..], &z[x0..], &zp[x0..], m, dy, plane);
    }
}

/// One marker's forces on the first `L` lanes of a row's slices.
#[inline(always)]
fn lanes<const L: usize>(force: &mut [f32], xs: &[f32], z: &[f32], zp: &[f32], m: &Footprint, dy: f32, plane: f32) {
    let (fo, xc, zc, zpc) = (&mut force[..L], &xs[..L], &z[..L], &zp[..L]);
    // a plain lane loop: the compiler vectorises it whole (sqrt and selects included)
    for k in 0..L {
        fo[k] += m.force(xc[k], dy, plane, zc[k], zpc[k]);
    }
}

/// [`row_forces`] as compiled for one instruction set.
pub type RowForces = unsafe fn(
    &mut [f32],
    &[f32],
    &[f32],
    &[f32],
    usize,
    &Calibration,
    &StepMarkers,
    &mut RowLists,
    usize,
) -> Range<usize>;

/// [`row_forces`] for an instruction set this CPU has.
pub fn row_forces_for(isa: super::Isa) -> RowForces {
    match isa {
        #[cfg(target_arch = "x86_64")]
        super::Isa::Avx512 => row_forces_avx512,
        #[cfg(target_arch = "x86_64")]
        super::Isa::Avx2 => row_forces_avx2,
        _ => row_forces_baseline,
    }
}

macro_rules! row_forces_with {
    ($name:ident $(, $features:literal)?) => {
        $(#[cfg(target_arch = "x86_64")] #[target_feature(enable = $features)])?
        #[allow(clippy::too_many_arguments)]
        unsafe fn $name(
            force: &mut [f32],
            xs: &[f32],
            z: &[f32],
            zp: &[f32],
            j: usize,
            calibration: &Calibration,
            step: &StepMarkers,
            lists: &mut RowLists,
            r: usize,
        ) -> Range<usize> {
            row_forces(force, xs, z, zp, j, calibration, step, lists, r)
        }
    };
}
row_forces_with!(row_forces_avx512, "avx512f,avx512vl,avx512bw,avx512dq,avx2,fma");
row_forces_with!(row_forces_avx2, "avx2,fma");
row_forces_with!(row_forces_baseline);

/// The world x of each column of a row `n` long (columns past W included, for padding).
pub fn column_xs(calibration: &Calibration, xs: &mut Vec<f32>, n: usize) {
    xs.clear();
    xs.extend((0..n).map(|i| calibration.x(i)));
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The chunked splat against every phyxel of the row evaluated one by
    /// one, for markers of every size, at the row's ends too.
    #[test]
    fn row_forces_match_every_phyxel_one_by_one() {
        // rows of many chunks, of several, of one, and narrower than one
        for w in [97, 53, 8, 5] {
            row_forces_match_one_by_one(w);
        }
    }

    /// A marker far wider than the grid (a radius of 10³⁰) reaches every
    /// phyxel, with no overflow in sizing its window.
    #[test]
    fn a_marker_wider_than_the_grid_reaches_every_phyxel() {
        let pl = Calibration { width: 21, height: 6, origin: [0.0, 0.0], pitch: [0.1, 0.1], plane: 0.0 };
        let p = [1.0, 0.3, 0.5];
        let m = ActiveMarker { id: 0, p, prev: p, radius: 1e30, km: 0.2, zm: 0.1, flattening: 1.0 };
        let mut step = StepMarkers::default();
        step.place(&[m], &pl);
        let (z, mut xs) = (vec![0.0; 21], Vec::new());
        column_xs(&pl, &mut xs, 21);
        let mut lists = RowLists::default();
        lists.start(0);
        for j in 0..6 {
            let mut force = vec![0.0; 21];
            let touched = row_forces(&mut force, &xs, &z, &z, j, &pl, &step, &mut lists, j);
            assert_eq!(touched, 0..21);
            for (i, f) in force.iter().enumerate() {
                let want = law::marker(pl.x(i) - p[0], pl.y(j) - p[1], -p[2], 1.0, 1e30, 0.2, 0.1, 0.0, 0.0);
                assert_eq!(f.to_bits(), want.to_bits(), "row {j}, column {i}");
            }
        }
    }

    fn row_forces_match_one_by_one(w: usize) {
        let pl = Calibration { width: w, height: 40, origin: [-0.3, 0.1], pitch: [0.05, 0.05], plane: 0.2 };
        let mut rng = 12345u64;
        let mut next = || {
            rng ^= rng << 13;
            rng ^= rng >> 7;
            rng ^= rng << 17;
            (rng >> 40) as f32 / (1u64 << 24) as f32
        };
        let markers: Vec<ActiveMarker> = (0..40)
            .map(|k| {
                let p = [-0.5 + 3.2 * next(), 0.1 + 2.0 * next(), 0.2 + 0.1 * next()];
                ActiveMarker {
                    id: k,
                    p,
                    prev: [p[0], p[1], p[2] + 0.01 * next()],
                    // windows of 1 to 7 chunks (up to 21 phyxels)
                    radius: 0.02 + 1.05 * next(),
                    km: 0.2,
                    zm: 0.1,
                    flattening: 0.5 + next(),
                }
            })
            .collect();
        let z: Vec<f32> = (0..w).map(|_| 0.05 * next()).collect();
        let zp: Vec<f32> = z.iter().map(|v| v - 0.001 * next()).collect();
        let mut xs = Vec::new();
        column_xs(&pl, &mut xs, w);
        let mut step = StepMarkers::default();
        step.place(&markers, &pl);
        let mut lists = RowLists::default();
        // walks from the first row and from within the grid (markers from
        // above it), rows in order, as the kernels walk them, then some
        // again out of order
        let walks = [0, 13].into_iter().flat_map(|j0| (j0..40).chain([20, 5, 6, 39]).map(move |j| (j0, j)));
        for (j0, j) in walks.filter(|&(j0, j)| j >= j0) {
            if j == j0 {
                lists.start(j0);
            }
            let mut force = vec![0.0; w];
            let touched = row_forces(&mut force, &xs, &z, &zp, j, &pl, &step, &mut lists, j - j0);
            // the caller re-zeroes only the touched columns: they must hold every force
            let outside = (0..w).find(|&i| force[i] != 0.0 && !touched.contains(&i));
            assert!(outside.is_none(), "row {j}: column {outside:?} has a force outside {touched:?}");
            // summed in the lists' order: by first row, then marker order
            let mut order: Vec<&ActiveMarker> = markers.iter().collect();
            order.sort_by_key(|m| pl.rows_within(m.p[1], m.radius).start);
            for i in 0..w {
                let mut f = 0.0f32;
                for m in &order {
                    let dz = pl.plane + z[i] - m.p[2];
                    let g = law::marker(
                        pl.x(i) - m.p[0],
                        pl.y(j) - m.p[1],
                        dz,
                        1.0 / m.flattening,
                        m.radius,
                        m.km,
                        m.zm,
                        z[i] - zp[i],
                        m.dz(),
                    );
                    f += g;
                }
                assert_eq!(force[i].to_bits(), f.to_bits(), "row {j}, column {i}: {} against {f}", force[i]);
            }
        }
    }
}
