//! Marker forces, splatted per row over only the phyxels each marker can
//! reach (its footprint), never markers × phyxels: each row visits only the
//! markers whose footprint covers it, each over its own span of columns.

use crate::geometry::Placement;
use crate::markers::ActiveMarker;
use crate::simulation::law;

/// For each band of `rows` rows, the indices (in marker order) of the
/// markers whose footprint reaches it.
pub fn bin_by_band(markers: &[ActiveMarker], placement: &Placement, rows: usize, bands: &mut Vec<Vec<u32>>) {
    let n = placement.height.div_ceil(rows);
    bands.resize_with(n, Vec::new);
    bands.iter_mut().for_each(Vec::clear);
    for (k, m) in markers.iter().enumerate() {
        let r = placement.rows_within(m.p[1], m.radius);
        if r.is_empty() {
            continue;
        }
        for band in &mut bands[r.start / rows..=(r.end - 1) / rows] {
            band.push(k as u32);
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

/// Add the marker forces on row j into `force` (length W, zero where no
/// marker reaches), from the heights of that row at n and n−1. Returns
/// whether any marker touched the row (so the caller re-zeroes only then).
#[inline(always)]
pub fn row_forces(
    force: &mut [f32],
    z: &[f32],
    zp: &[f32],
    j: usize,
    placement: &Placement,
    markers: &[ActiveMarker],
    list: &[u32],
) -> bool {
    let y = placement.y(j);
    let mut touched = false;
    for &k in list {
        let m = &markers[k as usize];
        let dy = y - m.p[1];
        if !(dy.abs() < m.radius) {
            continue;
        }
        let cols = placement.columns_within(m.p[0], m.radius);
        if cols.is_empty() {
            continue;
        }
        touched = true;
        // whole vectors of LANES columns (the law gives exactly 0 beyond R, so
        // the padding adds nothing), moved back inside the row at its end
        let w = force.len();
        let len = cols.len().div_ceil(LANES) * LANES;
        let (start, len) = if len <= w { (cols.start.min(w - len), len) } else { (0, w) };
        let (dzm, inv_f) = (m.dz(), 1.0 / m.flattening);
        let chunks = len / LANES;
        for c in 0..chunks {
            let base = start + c * LANES;
            let (f, z, zp) = (&mut force[base..base + LANES], &z[base..base + LANES], &zp[base..base + LANES]);
            for l in 0..LANES {
                let dx = placement.x(base + l) - m.p[0];
                let dz = placement.plane + z[l] - m.p[2];
                f[l] += law::marker(dx, dy, dz, inv_f, m.radius, m.km, m.zm, z[l] - zp[l], dzm);
            }
        }
        for i in start + chunks * LANES..start + len {
            let dx = placement.x(i) - m.p[0];
            let dz = placement.plane + z[i] - m.p[2];
            force[i] += law::marker(dx, dy, dz, inv_f, m.radius, m.km, m.zm, z[i] - zp[i], dzm);
        }
    }
    touched
}

/// Columns per chunk of the marker loop: one AVX-512 vector.
const LANES: usize = 16;
