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

/// Columns per chunk of the splat: half an AVX-512 vector, because a
/// footprint row is some 17 columns wide and the square root costs the same
/// per lane at either width, so narrower chunks waste fewer lanes at its ends.
const SPAN: usize = 8;

/// One marker's reach on one row: its footprint and the chunks of
/// [`SPAN`] columns that hold the columns within `√(R² − dy²)` of it.
#[derive(Clone, Copy, Debug)]
struct Reach {
    footprint: u32,
    /// Chunks `first .. end` (a grid side is at most 65,536 phyxels, 8,192 chunks).
    first: u16,
    end: u16,
}

/// The markers of each row of a band, as one flat list (row `j0 + r` owns
/// `items[start[r]..start[r + 1]]`), in marker order, each with the chunks
/// of that row it reaches: everything the splat computes once per marker
/// and row, computed here, away from the row kernel.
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
    /// Sort a band's markers into its rows `j0 .. j0 + rows`.
    pub fn build(&mut self, markers: &[ActiveMarker], placement: &Placement, bin: &[u32], j0: usize, rows: usize) {
        let clip = |m: &ActiveMarker| {
            let r = placement.rows_within(m.p[1], m.radius);
            let lo = r.start.max(j0);
            lo..r.end.min(j0 + rows).max(lo)
        };
        // every row a marker's row range covers gets one reach (an empty one
        // where its circle misses the row), so the rows' counts come from
        // the ranges alone and each reach is written straight into place;
        // the footprints are ordered by their first row, so that the rows
        // walked in order read a sliding window of them, not the whole set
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
        self.items.resize(self.start[rows] as usize, Reach { footprint: 0, first: 0, end: 0 });
        self.footprints.clear();
        self.footprints.resize(self.first_row[rows] as usize, Footprint::default());
        let (w, inv_pitch) = (placement.width as f32, 1.0 / placement.pitch[0]);
        for (&k, &(r0, r1)) in bin.iter().zip(&self.spans) {
            let (m, r) = (&markers[k as usize], r0 as usize..r1 as usize);
            if r.is_empty() {
                continue;
            }
            let f = self.first_row[r.start - j0];
            self.first_row[r.start - j0] += 1;
            self.footprints[f as usize] = Footprint::of(m);
            // the marker's column, in columns from the centre of column 0
            let cx = (m.p[0] - placement.origin[0]) * inv_pitch - 0.5;
            for j in r {
                let dy = placement.y(j) - m.p[1];
                let r2 = m.radius * m.radius - dy * dy;
                // the columns this row of the footprint can reach, |i − cx| < √(R² − dy²)
                // in columns, widened by more than the rounding of cx and of the root
                // (any wider span gives the same bits: the law is exactly 0 beyond R)
                let (first, end) = if dy.abs() < m.radius && r2 > 0.0 {
                    let half = r2.sqrt() * inv_pitch;
                    let margin = 0.05 + 1e-6 * (cx.abs() + half);
                    // clamped into [0, W] (`max` and `min` drop a NaN), so the conversions cannot overflow
                    let lo = (cx - half - margin).max(0.0).min(w);
                    let hi = (cx + half + margin + 1.0).min(w).max(0.0);
                    if lo < hi {
                        // SAFETY: 0 ≤ lo < hi ≤ W ≤ 65,536, finite
                        let (lo, hi): (u32, u32) = unsafe { (lo.to_int_unchecked(), hi.to_int_unchecked()) };
                        let span = SPAN as u32;
                        ((lo / span) as u16, hi.div_ceil(span) as u16)
                    } else {
                        (0, 0)
                    }
                } else {
                    (0, 0)
                };
                let slot = &mut self.fill[j - j0];
                self.items[*slot as usize] = Reach { footprint: f, first, end };
                *slot += 1;
            }
        }
    }

    /// The reaches of the band's row `r`.
    fn row(&self, r: usize) -> &[Reach] {
        &self.items[self.start[r] as usize..self.start[r + 1] as usize]
    }
}

/// Add the marker forces on row j (the band's row `r` of `lists`) into
/// `force` (zero where no marker reaches), from the heights of that row at
/// n and n−1; `xs` holds the world x of each column. All four slices have
/// one length, at least W: rows padded to whole chunks (the wavefront's)
/// are all chunks; otherwise the columns of a last partial chunk are
/// computed one by one. Returns the columns any marker touched (empty when
/// none), so that the caller re-zeroes only those.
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
        if reach.first < reach.end {
            (first, end) = (first.min(reach.first as usize), end.max(reach.end as usize));
        }
        let m = lists.footprints[reach.footprint as usize];
        let dy = y - m.py;
        let force_at = |k: usize| {
            let dz = plane + z[k] - m.pz;
            law::marker(xs[k] - m.px, dy, dz, m.inv_flattening, m.radius, m.km, m.zm, z[k] - zp[k], m.dzm)
        };
        for c in reach.first as usize..reach.end as usize {
            let x0 = c * SPAN;
            if x0 + SPAN <= n {
                let (zc, zpc, xc) = (chunk(z, x0), chunk(zp, x0), chunk(xs, x0));
                let fo = chunk_mut(force, x0);
                // a plain lane loop: the compiler vectorises it whole (sqrt and selects included)
                for k in 0..SPAN {
                    let dz = plane + zc[k] - m.pz;
                    let f = law::marker(
                        xc[k] - m.px,
                        dy,
                        dz,
                        m.inv_flattening,
                        m.radius,
                        m.km,
                        m.zm,
                        zc[k] - zpc[k],
                        m.dzm,
                    );
                    fo[k] += f;
                }
            } else {
                // past the end of a row that is not padded to whole chunks:
                // column by column (a row end, not the common case)
                (x0..n).for_each(|k| force[k] += force_at(k));
            }
        }
    }
    if first < end {
        (first * SPAN).min(n)..(end * SPAN).min(n)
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
