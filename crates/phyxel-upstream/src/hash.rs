//! A spatial hash: masses binned into cells of the largest interaction
//! threshold, so each mass only meets the masses of its own and the
//! neighbouring cells. Cost near linear in the number of masses.

#[derive(Debug, Default)]
pub struct SpatialHash {
    /// `(cell key, member index)`, sorted: each cell's masses are one run.
    sorted: Vec<(u64, u32)>,
    /// `(cell key, start, end)` of each run in `sorted`.
    runs: Vec<(u64, u32, u32)>,
    /// Open-addressing table of run indices by cell key.
    table: Vec<u32>,
    /// Scratch for the caller: the close pairs of the last query.
    pub pairs: Vec<(u32, u32)>,
}

const BIAS: i64 = 1 << 20;

fn key(p: &[f64; 3], inv_h: f64) -> u64 {
    // floor without a libm call: truncate, then step down for negatives
    let fl = |v: f64| {
        let t = v as i64;
        t - ((t as f64) > v) as i64
    };
    let c = |v: f64| ((fl(v * inv_h)).clamp(-BIAS + 2, BIAS - 2) + BIAS) as u64;
    c(p[0]) << 42 | c(p[1]) << 21 | c(p[2])
}

fn offset(k: u64, d: [i64; 3]) -> u64 {
    let (x, y, z) = ((k >> 42) as i64, (k >> 21 & 0x1F_FFFF) as i64, (k & 0x1F_FFFF) as i64);
    ((x + d[0]) as u64) << 42 | ((y + d[1]) as u64) << 21 | (z + d[2]) as u64
}

fn slot(k: u64, mask: usize) -> usize {
    (k.wrapping_mul(0x9E37_79B9_7F4A_7C15) >> 40) as usize & mask
}

/// The forward half of the neighbouring cells: each pair of cells is visited once.
const HALF_2D: [[i64; 3]; 4] = [[1, 0, 0], [-1, 1, 0], [0, 1, 0], [1, 1, 0]];
const HALF_3D: [[i64; 3]; 13] = [
    [1, 0, 0],
    [-1, 1, 0],
    [0, 1, 0],
    [1, 1, 0],
    [-1, -1, 1],
    [0, -1, 1],
    [1, -1, 1],
    [-1, 0, 1],
    [0, 0, 1],
    [1, 0, 1],
    [-1, 1, 1],
    [0, 1, 1],
    [1, 1, 1],
];

impl SpatialHash {
    /// Every pair of `members` (indices into `pos`) closer than `h`, each
    /// once, into `self.pairs`, in an order fixed by the positions alone.
    pub fn close_pairs(&mut self, pos: &[[f64; 3]], members: &[u32], h: f64, dims: usize) {
        self.pairs.clear();
        self.sorted.clear();
        let inv_h = 1.0 / h;
        self.sorted.extend(members.iter().map(|&i| (key(&pos[i as usize], inv_h), i)));
        self.sorted.sort_unstable();
        self.runs.clear();
        for (k, &(c, _)) in self.sorted.iter().enumerate() {
            match self.runs.last_mut() {
                Some(r) if r.0 == c => r.2 = k as u32 + 1,
                _ => self.runs.push((c, k as u32, k as u32 + 1)),
            }
        }
        let cap = (2 * self.runs.len()).next_power_of_two().max(16);
        let mask = cap - 1;
        self.table.clear();
        self.table.resize(cap, u32::MAX);
        for (r, run) in self.runs.iter().enumerate() {
            let mut s = slot(run.0, mask);
            while self.table[s] != u32::MAX {
                s = (s + 1) & mask;
            }
            self.table[s] = r as u32;
        }
        let h2 = h * h;
        let close = |a: u32, b: u32| {
            let (p, q) = (&pos[a as usize], &pos[b as usize]);
            let d = [p[0] - q[0], p[1] - q[1], p[2] - q[2]];
            d[0] * d[0] + d[1] * d[1] + d[2] * d[2] < h2
        };
        let half: &[[i64; 3]] = if dims == 3 { &HALF_3D } else { &HALF_2D };
        for &(c, s0, e0) in &self.runs {
            let cell = &self.sorted[s0 as usize..e0 as usize];
            for (k, &(_, a)) in cell.iter().enumerate() {
                for &(_, b) in &cell[k + 1..] {
                    if close(a, b) {
                        self.pairs.push((a.min(b), a.max(b)));
                    }
                }
            }
            for d in half {
                let n = offset(c, *d);
                let mut s = slot(n, mask);
                let found = loop {
                    match self.table[s] {
                        u32::MAX => break None,
                        r if self.runs[r as usize].0 == n => break Some(r as usize),
                        _ => s = (s + 1) & mask,
                    }
                };
                let Some(r) = found else { continue };
                let (_, s1, e1) = self.runs[r];
                for &(_, a) in cell {
                    for &(_, b) in &self.sorted[s1 as usize..e1 as usize] {
                        if close(a, b) {
                            self.pairs.push((a.min(b), a.max(b)));
                        }
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_every_close_pair_once() {
        let mut s = 7u64;
        let mut r = || {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        let pos: Vec<[f64; 3]> = (0..400).map(|_| [r() * 3.0, r() * 3.0, r() * 0.5]).collect();
        let members: Vec<u32> = (0..400).collect();
        let h = 0.2;
        let mut hs = SpatialHash::default();
        hs.close_pairs(&pos, &members, h, 3);
        let pairs = hs.pairs.clone();
        let close = |i: usize, j: usize| {
            let d: f64 = (0..3).map(|c| (pos[i][c] - pos[j][c]).powi(2)).sum();
            d < h * h
        };
        let mut found: Vec<(u32, u32)> =
            pairs.iter().copied().filter(|&(i, j)| close(i as usize, j as usize)).collect();
        found.sort();
        let n = found.len();
        found.dedup();
        assert_eq!(n, found.len(), "no pair twice");
        let brute: Vec<(u32, u32)> = (0..400u32)
            .flat_map(|i| (i + 1..400).map(move |j| (i, j)))
            .filter(|&(i, j)| close(i as usize, j as usize))
            .collect();
        assert_eq!(found, brute);
    }
}
