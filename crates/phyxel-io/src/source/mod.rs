//! Marker sources: network receivers and file players, their calibration,
//! their counters, and the merge of several into the one marker set a step
//! takes.

pub mod access;
pub mod calibration;
pub mod counters;
pub mod live;
pub mod playback;
pub mod sequence;
pub mod socket;
pub mod tuning;

use phyxel::Marker;
use serde::{Deserialize, Serialize};

pub use access::AllowList;
pub use calibration::{IdParams, Mapping, MarkerTable};
pub use counters::{Counters, SourceStats};
pub use live::{
    Calibrator, LiveSource, Published, Shared, SourceSpec, Transport, DEFAULT_SILENCE, MAX_CONNECTIONS,
    MAX_PARAMS_PER_PACKET,
};
pub use playback::Playback;
pub use tuning::Tuning;

/// What a step sees when a source is slower than the simulation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Timing {
    /// The newest frame's positions, held until the next frame.
    #[default]
    Hold,
    /// Positions moved linearly from the frame before to the newest one
    /// over one frame interval (one frame of latency, no steps in the motion).
    Interpolate,
}

/// `a + α·(b − a)` for the markers of `b` (both sorted by id); a marker new in
/// `b` is taken as it is, one gone from `b` is gone.
pub fn interpolate(a: &[Marker], b: &[Marker], alpha: f32, out: &mut Vec<Marker>) {
    let lerp = |p: f32, q: f32| p + alpha * (q - p);
    let mut k = 0;
    for m in b {
        while k < a.len() && a[k].id < m.id {
            k += 1;
        }
        let mut m = *m;
        if let Some(p) = a.get(k).filter(|p| p.id == m.id) {
            m.x = lerp(p.x, m.x);
            m.y = lerp(p.y, m.y);
            if let (Some(pz), Some(z)) = (p.z, m.z) {
                m.z = Some(lerp(pz, z));
            }
        }
        out.push(m);
    }
}

/// Ids each source keeps apart in a merge: source k's marker id becomes
/// `k·2²⁴ + (id mod 2²⁴)`; a lone source's ids are unchanged.
pub const IDS_PER_SOURCE: u32 = 1 << 24;

/// Marker `id` of the k-th source, as a merge numbers it.
pub fn merged_id(k: usize, id: u32) -> u32 {
    (k as u32) << 24 | (id % IDS_PER_SOURCE)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interpolation_moves_shared_markers_only() {
        let a = [Marker::new_2d(1, 0.0, 0.0), Marker::new_2d(2, 5.0, 5.0)];
        let b = [Marker::new_2d(1, 2.0, 4.0), Marker::new_2d(3, 9.0, 9.0)];
        let mut out = Vec::new();
        interpolate(&a, &b, 0.25, &mut out);
        assert_eq!(out, vec![Marker::new_2d(1, 0.5, 1.0), Marker::new_2d(3, 9.0, 9.0)]);
    }
}
