//! Marker forces, splatted per row over only the phyxels each marker can
//! reach (its footprint), never markers × phyxels: each row visits only the
//! markers whose footprint covers it, each over its own span of columns.

use std::ops::Range;

use crate::geometry::Placement;
use crate::markers::ActiveMarker;
use crate::simulation::law;

/// For each band of `rows` rows and each step's marker set, the indices
/// (in marker order) of the markers whose footprint reaches the band or
/// `halo` rows around it.
pub fn bin_by_band(
    sets: &[&[ActiveMarker]],
    placement: &Placement,
    rows: usize,
    halo: usize,
    bands: &mut Vec<Vec<Vec<u32>>>,
) {
    let n = placement.height.div_ceil(rows);
    bands.resize_with(n, Vec::new);
    for band in bands.iter_mut() {
        band.resize_with(sets.len(), Vec::new);
        band.iter_mut().for_each(Vec::clear);
    }
    for (s, markers) in sets.iter().enumerate() {
        for (k, m) in markers.iter().enumerate() {
            let r = placement.rows_within(m.p[1], m.radius);
            if r.is_empty() {
                continue;
            }
            let (b0, b1) = (r.start.saturating_sub(halo) / rows, ((r.end - 1 + halo) / rows).min(n - 1));
            for band in &mut bands[b0..=b1] {
                band[s].push(k as u32);
            }
        }
    }
}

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

/// Columns per chunk of the splat: half an AVX-512 vector, because the
/// square root costs the same per lane at either width, so narrower chunks
/// waste fewer lanes at a footprint's ends.
const SPAN: usize = 8;

/// One marker's reach on one row: its footprint and the window of `chunks`
/// chunks of [`SPAN`] columns from column `first` that holds every column
/// the marker can reach on any row. Every row of a marker gets the same
/// window (the footprint's bounding box, not its circle row by row): then
/// all markers of one radius run the chunk loop the same number of times,
/// which the branch predictor learns, and the lists need no square root
/// per row. The bounding box evaluates some 10 % more lanes than the
/// circle's rows rounded to chunks would; a mispredicted loop exit per
/// marker row cost more than that.
#[derive(Clone, Copy, Debug)]
struct Reach {
    footprint: u32,
    /// The window's first column (a grid side is at most 65,536 phyxels).
    first: u16,
    chunks: u16,
}

/// The markers of each row of a band, as one flat list (row `j0 + r` owns
/// `items[start[r]..start[r + 1]]`), in marker order, each with its window
/// of columns: everything the splat computes once per marker, computed
/// here, away from the row kernel.
#[derive(Default)]
pub struct RowLists {
    footprints: Vec<Footprint>,
    start: Vec<u32>,
    items: Vec<Reach>,
    /// Where each row's next reach goes, while building.
    fill: Vec<u32>,
    /// Where the next footprint first reaching each row goes, while building.
    first_row: Vec<u32>,
    /// Each binned marker's rows in the band, while building.
    spans: Vec<(u32, u32)>,
}

impl RowLists {
    /// Sort a band's markers into its rows `j0 .. j0 + rows`, for rows of
    /// `n` columns (at least W: the wavefront pads its rows).
    pub fn build(&mut self, markers: &[ActiveMarker], placement: &Placement, bin: &[u32], j0: usize, rows: usize) {
        let clip = |m: &ActiveMarker| {
            let r = placement.rows_within(m.p[1], m.radius);
            let lo = r.start.max(j0);
            lo..r.end.min(j0 + rows).max(lo)
        };
        // the rows' counts come from the markers' row ranges alone, so each
        // reach is written straight into place; the footprints are ordered
        // by their first row, so that the rows walked in order read a
        // sliding window of them, not the whole set
        self.fill.clear();
        self.fill.resize(rows + 1, 0);
        self.first_row.clear();
        self.first_row.resize(rows + 1, 0);
        self.spans.clear();
        for &k in bin {
            let r = clip(&markers[k as usize]);
            if !r.is_empty() {
                // a difference array: +1 where the range opens, −1 (wrapping) where it closes
                self.fill[r.start - j0] = self.fill[r.start - j0].wrapping_add(1);
                self.fill[r.end - j0] = self.fill[r.end - j0].wrapping_sub(1);
                self.first_row[r.start - j0 + 1] += 1;
            }
            self.spans.push((r.start as u32, r.end as u32));
        }
        self.start.clear();
        self.start.push(0);
        let mut open = 0u32;
        for r in 0..rows {
            open = open.wrapping_add(self.fill[r]);
            self.start.push(self.start[r] + open);
            self.first_row[r + 1] += self.first_row[r];
        }
        self.fill.clear();
        self.fill.extend_from_slice(&self.start[..rows]);
        self.items.clear();
        self.items.resize(self.start[rows] as usize, Reach { footprint: 0, first: 0, chunks: 0 });
        self.footprints.clear();
        self.footprints.resize(self.first_row[rows] as usize, Footprint::default());
        let w = placement.width;
        for (&k, &(r0, r1)) in bin.iter().zip(&self.spans) {
            let (m, r) = (&markers[k as usize], r0 as usize..r1 as usize);
            if r.is_empty() {
                continue;
            }
            let f = self.first_row[r.start - j0];
            self.first_row[r.start - j0] += 1;
            self.footprints[f as usize] = Footprint::of(m);
            let (first, chunks) = window(m, placement, w);
            let reach = Reach { footprint: f, first, chunks };
            for j in r {
                let slot = &mut self.fill[j - j0];
                self.items[*slot as usize] = reach;
                *slot += 1;
            }
        }
    }

    /// The reaches of the band's row `r`.
    fn row(&self, r: usize) -> &[Reach] {
        &self.items[self.start[r] as usize..self.start[r + 1] as usize]
    }
}

/// A marker's window on a row `w` columns wide: its first column and its
/// number of chunks. The columns within `R` of the marker's centre,
/// `|i − cx| < R` in columns, widened by more than the rounding of `cx`
/// (any wider window gives the same bits: the law is exactly 0 beyond R),
/// are at most `⌊2·(R + margin)⌋ + 2`; the window is that many columns
/// rounded up to whole chunks, moved inside the row where it would stick
/// out (and cut to the row when the row is narrower than the window).
fn window(m: &ActiveMarker, placement: &Placement, w: usize) -> (u16, u16) {
    let inv_pitch = 1.0 / placement.pitch[0];
    // the marker's column, in columns from the centre of column 0
    let cx = (m.p[0] - placement.origin[0]) * inv_pitch - 0.5;
    let half = m.radius * inv_pitch;
    let margin = 0.05 + 1e-6 * (cx.abs() + half);
    let lo = (cx - half - margin).floor();
    let hi = (cx + half + margin).floor() + 1.0;
    // `!(a < b)` also catches a NaN; a marker wholly left or right of the grid reaches nothing
    if !(lo < w as f32 && 0.0 < hi && lo < hi) {
        return (0, 0);
    }
    // the same count for every marker of one radius (what the branch
    // predictor learns), unless rounding made this one's span a column wider
    let cols = ((2.0 * (half + margin)).floor() as usize + 2).max((hi - lo) as usize);
    let chunks = cols.min(w.div_ceil(SPAN) * SPAN).div_ceil(SPAN);
    // inside the row: [lo, hi) ⊂ [first, first + chunks·SPAN) whenever it fits
    let first = (lo.max(0.0) as usize).min(w.saturating_sub(chunks * SPAN));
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
    lists: &RowLists,
    r: usize,
) -> Range<usize> {
    let n = force.len();
    assert!(xs.len() == n && z.len() == n && zp.len() == n);
    let (y, plane) = (placement.y(j), placement.plane);
    let reaches = lists.row(r);
    let (mut first, mut end) = (usize::MAX, 0);
    for reach in reaches {
        let x0 = reach.first as usize;
        let x1 = x0 + reach.chunks as usize * SPAN;
        (first, end) = (first.min(x0), end.max(x1));
        let m = &lists.footprints[reach.footprint as usize];
        let dy = y - m.py;
        if x1 <= n {
            for x0 in (x0..x1).step_by(SPAN) {
                let (zc, zpc, xc) = (chunk(z, x0), chunk(zp, x0), chunk(xs, x0));
                let fo = chunk_mut(force, x0);
                // a plain lane loop: the compiler vectorises it whole (sqrt and selects included)
                for k in 0..SPAN {
                    fo[k] += m.force(xc[k], dy, plane, zc[k], zpc[k]);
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

#[inline(always)]
fn chunk(s: &[f32], x0: usize) -> &[f32; SPAN] {
    s[x0..x0 + SPAN].try_into().unwrap()
}

#[inline(always)]
fn chunk_mut(s: &mut [f32], x0: usize) -> &mut [f32; SPAN] {
    (&mut s[x0..x0 + SPAN]).try_into().unwrap()
}

/// [`row_forces`] as compiled for one instruction set.
pub type RowForces = unsafe fn(&mut [f32], &[f32], &[f32], &[f32], usize, &Placement, &RowLists, usize) -> Range<usize>;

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
            lists: &RowLists,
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
        // rows of several chunks, of one, and narrower than one
        for w in [53, 8, 5] {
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
                    radius: 0.02 + 0.6 * next(),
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
        for j in 0..40 {
            let mut force = vec![0.0; w];
            let touched = row_forces(&mut force, &xs, &z, &zp, j, &pl, &lists, j);
            // the caller re-zeroes only the touched columns: they must hold every force
            let outside = (0..w).find(|&i| force[i] != 0.0 && !touched.contains(&i));
            assert!(outside.is_none(), "row {j}: column {outside:?} has a force outside {touched:?}");
            for i in 0..w {
                let mut f = 0.0f32;
                for m in &markers {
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
