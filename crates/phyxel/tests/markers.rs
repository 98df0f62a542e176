//! The marker set the engine keeps: ids, positions at n and n−1, markers
//! appearing and vanishing, for a few markers and for the thousands that
//! are resolved in parallel.

use crate::common;

use phyxel::{Marker, MarkerSet};

/// Markers `ids` at positions that depend on the id and the step, given in
/// reverse id order when `reversed` (the set sorts them).
fn frame(ids: impl Iterator<Item = u32>, step: u32, reversed: bool) -> Vec<Marker> {
    let mut f: Vec<Marker> = ids
        .map(|id| Marker::new_3d(id, (id % 97) as f32 * 0.07 + step as f32 * 0.01, (id % 89) as f32 * 0.05, 0.3))
        .collect();
    if reversed {
        f.reverse();
    }
    f
}

fn carries_previous_positions(n: u32, reversed: bool) {
    let c = common::coef(&common::water(16, 16, "moore", "fixed", 0.01));
    let mut set = MarkerSet::new();
    // step 1: every even id; step 2: every third id (some stay, some vanish, some appear)
    set.update(&frame((0..n).step_by(2), 1, reversed), &c);
    let first: Vec<_> = set.as_slice().to_vec();
    set.update(&frame((0..n).step_by(3), 2, reversed), &c);
    let now = set.as_slice();
    assert_eq!(now.len(), (0..n).step_by(3).count());
    assert!(now.windows(2).all(|p| p[0].id < p[1].id), "sorted by id");
    for m in now {
        let before = first.iter().find(|b| b.id == m.id);
        match before {
            Some(b) => assert_eq!(m.prev, b.p, "marker {} keeps its position at n−1", m.id),
            None => assert_eq!(m.prev, m.p, "marker {} is new: at rest", m.id),
        }
    }
}

#[test]
fn a_few_markers_keep_their_previous_positions() {
    carries_previous_positions(60, false);
    carries_previous_positions(60, true);
}

#[test]
fn thousands_of_markers_keep_their_previous_positions() {
    // past the size from which the set is resolved in parallel groups
    carries_previous_positions(30_000, false);
    carries_previous_positions(30_000, true);
}
