//! The reading pass (paper §4.2): the markers of a step, resolved against
//! the model's marker defaults ([`crate::coefficients::MarkerCoefficients`])
//! into the set the kernels take, sorted by id with each marker's previous
//! position, and audited now and then against what the stability margin
//! assumes (docs/model.md#stability).

use crate::coefficients::Coefficients;
use crate::markers::{ActiveMarker, Marker};

/// The markers of the current step, sorted by id (the order in which every
/// kernel sums their forces, so results do not depend on the source's order).
#[derive(Debug, Clone, Default)]
pub struct MarkerSet {
    markers: Vec<ActiveMarker>,
    /// The previous step's markers, kept to reuse its allocation.
    spare: Vec<ActiveMarker>,
    audit: Audit,
}

/// What the stability margin assumes of the markers, checked now and then
/// and said once: one marker per phyxel, and no marker stiffer than the
/// model's (docs/model.md#stability).
#[derive(Debug, Clone, Default)]
struct Audit {
    updates: u64,
}

/// Each warning is said once a process, whichever set saw it first (a
/// backend cycles through several sets in a batch).
static WARNED_OVERLAP: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);
static WARNED_STIFFNESS: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Updates between two audits (the first update with markers is audited).
const AUDIT_EVERY: u64 = 256;

impl Audit {
    fn check(&mut self, markers: &[ActiveMarker], coef: &Coefficients) {
        use std::sync::atomic::Ordering::Relaxed;
        if markers.is_empty() {
            return;
        }
        self.updates += 1;
        if self.updates % AUDIT_EVERY != 1 || (WARNED_OVERLAP.load(Relaxed) && WARNED_STIFFNESS.load(Relaxed)) {
            return;
        }
        if !WARNED_STIFFNESS.load(Relaxed) {
            let stiffest = markers.iter().fold((0.0f32, 0.0f32), |a, m| (a.0.max(m.km / m.flattening), a.1.max(m.zm)));
            let s = coef.stability_with_markers(stiffest);
            if !s.is_stable() && !WARNED_STIFFNESS.swap(true, Relaxed) {
                tracing::warn!(
                    "a marker's own stiffness or viscosity makes the model unstable (margin {:.3}): its Km/f is {:.3} and Zm {:.3} per step; lower them at the source",
                    s.margin,
                    stiffest.0,
                    stiffest.1
                );
            }
        }
        if !WARNED_OVERLAP.load(Relaxed) {
            // overlaps matter where their summed stiffness leaves the stable region
            let unstable = |k: (f32, f32)| !coef.stability_with_markers(k).is_stable();
            if let Some((a, b, summed)) = unstable_overlap(markers, unstable) {
                if !WARNED_OVERLAP.swap(true, Relaxed) {
                    tracing::warn!(
                        "markers {a} and {b} (and maybe others) are closer than their radii: where they overlap their stiffnesses add (Km/f {:.3} per step), past what the stability margin allows for one marker per phyxel",
                        summed.0
                    );
                }
            }
        }
    }
}

/// Two markers whose spheres (ellipsoids) may share a phyxel — centres
/// closer horizontally than the sum of their radii and vertically than the
/// sum of their half-heights R·f — and whose summed `(Km/f, Zm)` is
/// `unstable`: the first such pair found (ids, and the sums), or none.
///
/// Linear in the markers: nothing is searched when even the two stiffest
/// markers together would be stable; otherwise markers are binned in cells
/// as wide as the widest pair can reach, and only neighbouring cells are
/// compared, the search stopping at the first pair found (or after a
/// bounded number of comparisons: the audit only warns).
fn unstable_overlap(markers: &[ActiveMarker], unstable: impl Fn((f32, f32)) -> bool) -> Option<(u32, u32, (f32, f32))> {
    let stiffest = markers.iter().fold((0.0f32, 0.0f32), |a, m| (a.0.max(m.km / m.flattening), a.1.max(m.zm)));
    if !unstable((2.0 * stiffest.0, 2.0 * stiffest.1)) {
        return None;
    }
    let widest = markers.iter().fold(0.0f32, |r, m| r.max(m.radius));
    let cell = (2.0 * widest).max(1e-9);
    let key = |m: &ActiveMarker| ((m.p[0] / cell).floor() as i64, (m.p[1] / cell).floor() as i64);
    let mut cells: std::collections::HashMap<(i64, i64), Vec<usize>> = std::collections::HashMap::new();
    for (k, m) in markers.iter().enumerate() {
        cells.entry(key(m)).or_default().push(k);
    }
    let mut budget = 64 * markers.len() + 1_000_000;
    for (k, a) in markers.iter().enumerate() {
        let (cx, cy) = key(a);
        for dx in -1..=1 {
            for dy in -1..=1 {
                let Some(near) = cells.get(&(cx + dx, cy + dy)) else { continue };
                for &j in near.iter().filter(|&&j| j > k) {
                    if budget == 0 {
                        return None;
                    }
                    budget -= 1;
                    let b = &markers[j];
                    let r = a.radius + b.radius;
                    let (ex, ey, ez) = (b.p[0] - a.p[0], b.p[1] - a.p[1], b.p[2] - a.p[2]);
                    if ex * ex + ey * ey < r * r && ez.abs() < a.radius * a.flattening + b.radius * b.flattening {
                        let summed = (a.km / a.flattening + b.km / b.flattening, a.zm + b.zm);
                        if unstable(summed) {
                            return Some((a.id, b.id, summed));
                        }
                    }
                }
            }
        }
    }
    None
}

impl MarkerSet {
    pub fn new() -> MarkerSet {
        MarkerSet::default()
    }

    pub fn as_slice(&self) -> &[ActiveMarker] {
        &self.markers
    }

    pub fn len(&self) -> usize {
        self.markers.len()
    }

    pub fn is_empty(&self) -> bool {
        self.markers.is_empty()
    }

    /// Take the markers of a new step. A marker seen at the previous step
    /// keeps its position there as n−1; a new one starts at rest (n−1 = n);
    /// one no longer given vanishes. Of repeated ids the first is kept.
    pub fn update(&mut self, input: &[Marker], coef: &Coefficients) {
        let mut next = std::mem::take(&mut self.spare);
        resolve_after(&self.markers, input, coef, &mut next);
        self.spare = std::mem::replace(&mut self.markers, next);
        self.audit.check(&self.markers, coef);
    }

    /// Become the set that follows `prev` when the source gives `input`
    /// (what [`MarkerSet::update`] makes of `prev`), reusing this set's buffer.
    pub fn follow(&mut self, prev: &MarkerSet, input: &[Marker], coef: &Coefficients) {
        resolve_after(&prev.markers, input, coef, &mut self.markers);
        self.audit.updates = prev.audit.updates;
        self.audit.check(&self.markers, coef);
    }

    /// The order every kernel sums the markers' forces on a phyxel in: by
    /// the first grid row a marker reaches, then by id (the order the fast
    /// kernel's row walk keeps); indices into [`MarkerSet::as_slice`].
    pub fn summation_order(&self, calibration: &crate::geometry::Calibration, out: &mut Vec<u32>) {
        // a counting sort by first row (stable: id order within a row), in
        // O(markers + rows): the GPU backend orders every step's markers
        let h = calibration.height;
        let first = |m: &ActiveMarker| calibration.rows_within(m.p[1], m.radius).start.min(h);
        let mut count = vec![0u32; h + 2];
        for m in &self.markers {
            count[first(m) + 1] += 1;
        }
        for r in 0..=h {
            count[r + 1] += count[r];
        }
        out.clear();
        out.resize(self.markers.len(), 0);
        for (k, m) in self.markers.iter().enumerate() {
            let r = first(m);
            out[count[r] as usize] = k as u32;
            count[r] += 1;
        }
    }

    /// Remove every marker (the next update starts them at rest).
    pub fn clear(&mut self) {
        self.markers.clear();
    }
}

/// The active markers of `input`, sorted by id, each keeping its position
/// in `prev` (sorted by id) as n−1, into `next`. Thousands of markers are
/// resolved in groups on the rayon threads.
fn resolve_after(prev: &[ActiveMarker], input: &[Marker], coef: &Coefficients, next: &mut Vec<ActiveMarker>) {
    use rayon::prelude::*;
    let parallel = input.len() >= PARALLEL_MARKERS;
    next.clear();
    if parallel {
        // into the buffer's own room (a parallel extend would collect into lists first)
        next.resize(input.len(), coef.markers.resolve(&input[0]));
        next.par_iter_mut().zip(input.par_iter()).for_each(|(a, m)| *a = coef.markers.resolve(m));
    } else {
        next.extend(input.iter().map(|m| coef.markers.resolve(m)));
    }
    // sources usually send markers in id order already: then this is one pass
    if !next.windows(2).all(|p| p[0].id < p[1].id) {
        next.sort_by_key(|m| m.id);
        next.dedup_by_key(|m| m.id);
    }
    // both lists are sorted by id: carry n−1 over in one merge per group,
    // each group starting where its first id falls in `prev`
    let carry = |group: &mut [ActiveMarker]| {
        let Some(first) = group.first() else { return };
        let mut k = prev.partition_point(|p| p.id < first.id);
        for m in group.iter_mut() {
            while k < prev.len() && prev[k].id < m.id {
                k += 1;
            }
            if k < prev.len() && prev[k].id == m.id {
                m.prev = prev[k].p;
            }
        }
    };
    if parallel {
        next.par_chunks_mut(1024).for_each(carry);
    } else {
        carry(next);
    }
}

/// Markers from which [`resolve_after`] works in parallel.
const PARALLEL_MARKERS: usize = 4096;

#[cfg(test)]
mod tests {
    use super::*;

    fn at(id: u32, x: f32, y: f32, z: f32, r: f32) -> ActiveMarker {
        ActiveMarker { id, p: [x, y, z], prev: [x, y, z], radius: r, km: 0.1, zm: 0.0, flattening: 1.0 }
    }

    #[test]
    fn an_unstable_overlap_is_found_in_three_dimensions() {
        let ms = [
            at(0, 0.0, 0.0, 0.0, 1.0),
            at(1, 1.5, 0.0, 0.0, 1.0),
            at(2, 10.0, 0.0, 0.0, 1.0),
            at(3, 0.5, 0.0, 5.0, 1.0),
        ];
        // 0–1 overlap; 2 is far; 3 is above them
        let past = |limit: f32| move |k: (f32, f32)| k.0 > limit;
        assert_eq!(unstable_overlap(&ms, past(0.15)), Some((0, 1, (0.2, 0.0))));
        assert_eq!(unstable_overlap(&ms[2..], past(0.15)), None);
        assert_eq!(unstable_overlap(&ms, past(0.25)), None, "two together are still stable: no search");
    }

    /// The search stays linear for a crowd packed closer than its radii
    /// where no pair is unstable but the stiffest marker, far away, makes
    /// the quick test fail: every neighbour is compared, within the bound.
    #[test]
    fn the_search_is_bounded_for_a_dense_crowd() {
        let mut ms: Vec<ActiveMarker> =
            (0..200_000).map(|k| at(k, (k % 1000) as f32 * 0.001, (k / 1000) as f32 * 0.001, 0.0, 0.05)).collect();
        ms.push(ActiveMarker { km: 0.2, ..at(200_000, 100.0, 100.0, 0.0, 0.05) });
        assert_eq!(unstable_overlap(&ms, |k| k.0 > 0.3), None, "the crowd's pairs sum to 0.2");
        assert_eq!(unstable_overlap(&ms, |k| k.0 >= 0.2).map(|p| p.2), Some((0.2, 0.0)));
    }
}
