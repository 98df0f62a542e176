//! Marker forces, splatted per row over only the phyxels each marker can
//! reach (its footprint), never markers × phyxels: each row visits only the
//! markers whose footprint covers it, each over its own span of columns.

use super::lanes::{lanes, lanes_mut, LANES};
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

/// The markers of each row of a band, as one flat list (row `j0 + r` owns
/// `items[start[r]..start[r + 1]]`), in marker order.
#[derive(Default)]
pub struct RowLists {
    start: Vec<u32>,
    items: Vec<u32>,
}

impl RowLists {
    /// Sort a band's markers into its rows `j0 .. j0 + rows`.
    pub fn build(&mut self, markers: &[ActiveMarker], placement: &Placement, bin: &[u32], j0: usize, rows: usize) {
        self.start.clear();
        self.start.resize(rows + 1, 0);
        let span = |k: u32| {
            let m = &markers[k as usize];
            let r = placement.rows_within(m.p[1], m.radius);
            r.start.max(j0).min(j0 + rows)..r.end.max(j0).min(j0 + rows)
        };
        for &k in bin {
            for j in span(k) {
                self.start[j - j0 + 1] += 1;
            }
        }
        for r in 0..rows {
            self.start[r + 1] += self.start[r];
        }
        self.items.clear();
        self.items.resize(self.start[rows] as usize, 0);
        let mut fill: Vec<u32> = self.start[..rows].to_vec();
        for &k in bin {
            for j in span(k) {
                let f = &mut fill[j - j0];
                self.items[*f as usize] = k;
                *f += 1;
            }
        }
    }

    /// The markers of the band's row `r`.
    pub fn row(&self, r: usize) -> &[u32] {
        &self.items[self.start[r] as usize..self.start[r + 1] as usize]
    }
}

/// Add the marker forces on row j into `force` (zero where no marker
/// reaches), from the heights of that row at n and n−1; `xs` holds the
/// world x of each column. All four slices have one length, at least W:
/// rows padded to whole vectors let every chunk sit on its vector boundary,
/// else a chunk past the end moves back and masks the columns it repeats.
/// Returns whether any marker touched the row (so the caller re-zeroes only then).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub fn row_forces(
    force: &mut [f32],
    xs: &[f32],
    z: &[f32],
    zp: &[f32],
    j: usize,
    placement: &Placement,
    markers: &[ActiveMarker],
    list: &[u32],
) -> bool {
    let n = force.len();
    assert!(xs.len() == n && z.len() == n && zp.len() == n && n >= LANES);
    let y = placement.y(j);
    let mut touched = false;
    for &k in list {
        let m = &markers[k as usize];
        let dy = y - m.p[1];
        let r2 = m.radius * m.radius - dy * dy;
        if !(dy.abs() < m.radius) || !(r2 > 0.0) {
            continue;
        }
        // the columns this row of the footprint can reach: |dx| < √(R² − dy²)
        // (`columns_within` widens by a phyxel, so rounding never leaves one out)
        let cols = placement.columns_within(m.p[0], r2.sqrt());
        if cols.is_empty() {
            continue;
        }
        touched = true;
        let (px, pz, inv_f, dzm) = (m.p[0], m.p[2], 1.0 / m.flattening, m.dz());
        let mut x0 = cols.start / LANES * LANES;
        while x0 < cols.end {
            // a chunk past the end moves back; the columns before `x0` are done
            let (at, done) = if x0 + LANES <= n { (x0, 0) } else { (n - LANES, x0 - (n - LANES)) };
            let (zc, zpc, xc) = (lanes(z, at), lanes(zp, at), lanes(xs, at));
            let fo = lanes_mut(force, at);
            // a plain lane loop: the compiler vectorises it whole (sqrt and selects included)
            for k in 0..LANES {
                let dz = placement.plane + zc[k] - pz;
                let f = law::marker(xc[k] - px, dy, dz, inv_f, m.radius, m.km, m.zm, zc[k] - zpc[k], dzm);
                fo[k] += if k >= done { f } else { 0.0 };
            }
            x0 += LANES;
        }
    }
    touched
}

/// [`row_forces`] as compiled for one instruction set.
pub type RowForces = unsafe fn(&mut [f32], &[f32], &[f32], &[f32], usize, &Placement, &[ActiveMarker], &[u32]) -> bool;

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
            markers: &[ActiveMarker],
            list: &[u32],
        ) -> bool {
            row_forces(force, xs, z, zp, j, placement, markers, list)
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
        let w = 53;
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
        let list: Vec<u32> = (0..markers.len() as u32).collect();
        for j in 0..40 {
            let mut force = vec![0.0; w];
            row_forces(&mut force, &xs, &z, &zp, j, &pl, &markers, &list);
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
