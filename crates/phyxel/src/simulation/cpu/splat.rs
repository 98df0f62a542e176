//! Marker forces, splatted per row over only the phyxels each marker can
//! reach (its footprint), never markers × phyxels: each row visits only the
//! markers whose footprint covers it, each over its own span of columns.

use std::ops::Range;

use rayon::prelude::*;

use crate::geometry::Placement;
use crate::markers::ActiveMarker;
use crate::simulation::law;

/// For each band of `rows` rows and each step's marker set, the indices
/// (in marker order) of the markers whose footprint reaches the band or
/// `halo` rows around it. Many markers are binned a step per thread.
pub fn bin_by_band(
    sets: &[&[ActiveMarker]],
    placement: &Placement,
    rows: usize,
    halo: usize,
    bands: &mut Vec<Vec<Vec<u32>>>,
    steps: &mut Vec<Vec<Vec<u32>>>,
) {
    let n = placement.height.div_ceil(rows);
    bands.resize_with(n, Vec::new);
    for band in bands.iter_mut() {
        band.resize_with(sets.len(), Vec::new);
    }
    // each step's lists of every band swapped out into `steps` (kept from
    // call to call, so nothing is allocated), so that steps bin apart
    steps.resize_with(sets.len(), Vec::new);
    steps.iter_mut().for_each(|lists| lists.resize_with(n, Vec::new));
    let steps = &mut steps[..sets.len()];
    // the lists of step s and band b trade places: bands[b][s] ↔ steps[s][b]
    let trade = |bands: &mut [Vec<Vec<u32>>], steps: &mut [Vec<Vec<u32>>]| {
        for (s, lists) in steps.iter_mut().enumerate() {
            for (band, list) in bands.iter_mut().zip(lists.iter_mut()) {
                std::mem::swap(&mut band[s], list);
            }
        }
    };
    trade(bands, steps);
    let bin_step = |(lists, markers): (&mut Vec<Vec<u32>>, &&[ActiveMarker])| {
        lists.iter_mut().for_each(Vec::clear);
        for (k, m) in markers.iter().enumerate() {
            let r = placement.rows_within(m.p[1], m.radius);
            if r.is_empty() {
                continue;
            }
            let (b0, b1) = (r.start.saturating_sub(halo) / rows, ((r.end - 1 + halo) / rows).min(n - 1));
            for list in &mut lists[b0..=b1] {
                list.push(k as u32);
            }
        }
    };
    // below some thousands of markers a step bins faster than threads wake
    if sets.iter().map(|s| s.len()).sum::<usize>() >= PARALLEL_BINNING {
        steps.par_iter_mut().zip(sets.par_iter()).for_each(bin_step);
    } else {
        steps.iter_mut().zip(sets.iter()).for_each(bin_step);
    }
    trade(bands, steps);
}

/// Markers in a block from which [`bin_by_band`] bins its steps in parallel.
const PARALLEL_BINNING: usize = 8192;

/// What the splat needs of one marker in one step, gathered once per band
/// and step into one half cache line (the row loop then reads the markers
/// of a band in order, not scattered over the whole set).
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

/// Where one marker reaches in a band: its rows (from its first grid row
/// `top`, to the band row before `end`) and its window of `chunks` chunks
/// of [`SPAN`] columns from column `first`, which holds every column the
/// marker can reach on any of its rows. Every row of a marker gets the same window (the footprint's
/// bounding box, not its circle row by row): then the lists need no square
/// root per row, and all markers of one radius run the chunk loop the same
/// number of times, which the branch predictor learns. The box evaluates
/// some 10 % more lanes than the circle's rows would; a mispredicted loop
/// exit per marker row cost more than that.
#[derive(Clone, Copy, Debug)]
struct Reach {
    /// The marker's first row in the grid (above the band for some).
    top: u32,
    /// The band row after its last.
    end: u32,
    /// The window's first column (a grid side is at most 65,536 phyxels).
    first: u16,
    chunks: u16,
}

/// A band's markers, and the ones that reach the row being computed.
///
/// The markers are kept ordered by their first row, then by marker order;
/// each with its [`Reach`]. The row loop keeps the list of markers reaching
/// its row in that same order: at each row it drops the markers that ended
/// (a stable compaction) and appends those that start. Summing in that
/// order does not depend on where a band starts (a marker's first row is
/// its own, not clipped to the band), so results stay the same whatever the
/// thread count; and the list is a few hundred bytes per row, in cache,
/// where a list of every marker of every row, built ahead for all the
/// levels of a wavefront, took megabytes and pushed the wavefront's own
/// rows out of the cache.
#[derive(Default)]
pub struct RowLists {
    footprints: Vec<Footprint>,
    reaches: Vec<Reach>,
    /// The markers whose rows start at band row r: `first[r]..first[r + 1]`
    /// (at row 0: the markers from above the band too).
    first: Vec<u32>,
    /// How many markers' rows end at each band row.
    ending: Vec<u32>,
    /// The markers reaching row `at − 1`, as (index, end row), in order
    /// (the end row copied from the reach, so that dropping the ended ones
    /// reads only this list).
    active: Vec<(u32, u32)>,
    at: usize,
    /// The binned markers that reach the band: (marker, first band row, reach), while building.
    found: Vec<(u32, u32, Reach)>,
    fill: Vec<u32>,
    /// The markers coming into the band from above, while sorting them.
    from_above: Vec<(u32, Reach, Footprint)>,
}

impl RowLists {
    /// Take a band's markers, for its rows `j0 .. j0 + rows`.
    pub fn build(&mut self, markers: &[ActiveMarker], placement: &Placement, bin: &[u32], j0: usize, rows: usize) {
        self.found.clear();
        self.first.clear();
        self.first.resize(rows + 1, 0);
        self.ending.clear();
        self.ending.resize(rows + 1, 0);
        for &k in bin {
            let m = &markers[k as usize];
            let r = placement.rows_within(m.p[1], m.radius);
            let (lo, hi) = (r.start.max(j0), r.end.min(j0 + rows));
            let (first, chunks) = window(m, placement, placement.width);
            if lo < hi && chunks > 0 {
                let reach = Reach { top: r.start as u32, end: (hi - j0) as u32, first, chunks };
                self.found.push((k, (lo - j0) as u32, reach));
                self.first[lo - j0 + 1] += 1;
                self.ending[hi - j0] += 1;
            }
        }
        for r in 0..rows {
            self.first[r + 1] += self.first[r];
        }
        // a counting sort by first row in the band, in marker order within a row
        let n = self.first[rows] as usize;
        self.footprints.clear();
        self.footprints.resize(n, Footprint::default());
        self.reaches.clear();
        self.reaches.resize(n, Reach { top: 0, end: 0, first: 0, chunks: 0 });
        self.fill.clear();
        self.fill.extend_from_slice(&self.first[..rows]);
        for &(k, lo, reach) in &self.found {
            let slot = &mut self.fill[lo as usize];
            self.footprints[*slot as usize] = Footprint::of(&markers[k as usize]);
            self.reaches[*slot as usize] = reach;
            *slot += 1;
        }
        // the markers that come into the band from above: by their own first
        // row, then marker order (their place now), sorted in a buffer kept
        // from call to call (an unstable sort of unique keys allocates nothing)
        if rows > 0 {
            let r0 = self.first[0] as usize..self.first[1] as usize;
            let (f, r) = (&mut self.footprints[r0.clone()], &mut self.reaches[r0]);
            if !r.windows(2).all(|p| p[0].top <= p[1].top) {
                self.from_above.clear();
                self.from_above.extend(r.iter().zip(f.iter()).enumerate().map(|(i, (a, b))| (i as u32, *a, *b)));
                self.from_above.sort_unstable_by_key(|p| (p.1.top, p.0));
                for (i, &(_, a, b)) in self.from_above.iter().enumerate() {
                    (r[i], f[i]) = (a, b);
                }
            }
        }
        self.active.clear();
        self.at = 0;
    }

    /// Walk the active list on to band row `r` (rows are visited in order;
    /// a row before the last one restarts the walk).
    fn advance(&mut self, r: usize) {
        if r + 1 < self.at {
            self.active.clear();
            self.at = 0;
        }
        let rows = self.first.len() - 1;
        while self.at <= r && self.at < rows {
            let row = self.at as u32;
            if self.ending[row as usize] > 0 {
                // a stable compaction without branches: every entry is written, the kept ones advance
                let mut kept = 0;
                for i in 0..self.active.len() {
                    let a = self.active[i];
                    self.active[kept] = a;
                    kept += (a.1 > row) as usize;
                }
                self.active.truncate(kept);
            }
            let new = self.first[row as usize]..self.first[row as usize + 1];
            self.active.extend(new.map(|i| (i, self.reaches[i as usize].end)));
            self.at += 1;
        }
        if r >= rows {
            self.active.clear();
        }
    }
}

/// A marker's window on a row `w` columns wide: its first column and its
/// number of chunks. The columns the marker can reach
/// ([`Placement::columns_within`]: `|i − cx| < R` and a twentieth of a
/// column) are at most `⌊2·(R + 0.05)⌋ + 1`; the window is that many
/// columns rounded up to whole chunks (any wider window gives the same
/// bits: the law is exactly 0 beyond R), moved inside the row where it
/// would stick out (and cut to the row when the row is narrower).
fn window(m: &ActiveMarker, placement: &Placement, w: usize) -> (u16, u16) {
    let reached = placement.columns_within(m.p[0], m.radius);
    if reached.is_empty() {
        return (0, 0);
    }
    // the same count for every marker of one radius (what the branch
    // predictor learns), unless rounding gave this one a column more
    let widest = (2.0 * (m.radius / placement.pitch[0] + 0.05)) as usize + 1;
    let cols = widest.max(reached.len());
    let chunks = cols.min(w.div_ceil(SPAN) * SPAN).div_ceil(SPAN);
    // inside the row: the reached columns ⊂ [first, first + chunks·SPAN) whenever it fits
    let first = reached.start.min(w.saturating_sub(chunks * SPAN));
    (first as u16, chunks as u16)
}

/// Add the marker forces on row j (the band's row `r` of `lists`) into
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
    placement: &Placement,
    lists: &mut RowLists,
    r: usize,
) -> Range<usize> {
    let n = force.len();
    assert!(xs.len() == n && z.len() == n && zp.len() == n);
    let (y, plane) = (placement.y(j), placement.plane);
    lists.advance(r);
    let (mut first, mut end) = (usize::MAX, 0);
    for &(a, _) in &lists.active {
        let (reach, m) = (&lists.reaches[a as usize], &lists.footprints[a as usize]);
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
pub type RowForces =
    unsafe fn(&mut [f32], &[f32], &[f32], &[f32], usize, &Placement, &mut RowLists, usize) -> Range<usize>;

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
            placement: &Placement,
            lists: &mut RowLists,
            r: usize,
        ) -> Range<usize> {
            row_forces(force, xs, z, zp, j, placement, lists, r)
        }
    };
}
row_forces_with!(row_forces_avx512, "avx512f,avx512vl,avx512bw,avx512dq,avx2,fma");
row_forces_with!(row_forces_avx2, "avx2,fma");
row_forces_with!(row_forces_baseline);

/// The world x of each column of a row `n` long (columns past W included, for padding).
pub fn column_xs(placement: &Placement, xs: &mut Vec<f32>, n: usize) {
    xs.clear();
    xs.extend((0..n).map(|i| placement.x(i)));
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

    fn row_forces_match_one_by_one(w: usize) {
        let pl = Placement { width: w, height: 40, origin: [-0.3, 0.1], pitch: [0.05, 0.05], plane: 0.2 };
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
        let bin: Vec<u32> = (0..markers.len() as u32).collect();
        let mut lists = RowLists::default();
        lists.build(&markers, &pl, &bin, 0, 40);
        // rows in order, as the kernels walk them, then some again out of order
        for j in (0..40).chain([20, 5, 6, 39]) {
            let mut force = vec![0.0; w];
            let touched = row_forces(&mut force, &xs, &z, &zp, j, &pl, &mut lists, j);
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
