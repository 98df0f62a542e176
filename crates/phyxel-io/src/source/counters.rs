//! What a source counts, shared between its receiving thread and whoever
//! reads the stats (the CLI's stats line, later the app's panel).

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicU64, Ordering::Relaxed};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use serde::Serialize;

use crate::frame::Invalid;

#[derive(Debug)]
pub struct Counters {
    started: Instant,
    /// Valid frames received.
    pub received: AtomicU64,
    /// Frames the simulation took (the newest at a step's start; older ones are superseded).
    pub taken: AtomicU64,
    invalid: [AtomicU64; Invalid::ALL.len()],
    /// Frames missing from the sequence (gaps in frame numbers).
    pub lost: AtomicU64,
    /// Frames older than the last one accepted, dropped.
    pub out_of_order: AtomicU64,
    /// Frames a recorder could not keep up with.
    pub dropped_by_recorder: AtomicU64,
    /// Markers in the newest frame.
    pub markers: AtomicU64,
    /// Nanoseconds after `started` of the newest valid frame (0: none yet).
    last_frame_ns: AtomicU64,
    pub params_applied: AtomicU64,
    pub params_refused: AtomicU64,
    /// Datagrams, OSC packets and connections from a sender the allow list
    /// leaves out, dropped before parsing.
    pub not_allowed: AtomicU64,
    /// TCP connections refused because the most a source serves at once were connected.
    pub connections_refused: AtomicU64,
    /// Markers left out of a step because their own parameters would make
    /// the model unstable (the session's rule, counted per step they came in).
    pub unstable_markers: AtomicU64,
    warnings: Mutex<WarnState>,
    /// The newest warning (a refusal, a receive error), logged or not: what
    /// a front end shows in the source's row.
    last_warning: Mutex<Option<String>>,
}

#[derive(Debug, Default)]
struct WarnState {
    last: Option<Instant>,
    suppressed: u64,
}

impl Default for Counters {
    fn default() -> Self {
        Counters {
            started: Instant::now(),
            received: AtomicU64::new(0),
            taken: AtomicU64::new(0),
            invalid: Default::default(),
            lost: AtomicU64::new(0),
            out_of_order: AtomicU64::new(0),
            dropped_by_recorder: AtomicU64::new(0),
            markers: AtomicU64::new(0),
            last_frame_ns: AtomicU64::new(0),
            params_applied: AtomicU64::new(0),
            params_refused: AtomicU64::new(0),
            not_allowed: AtomicU64::new(0),
            connections_refused: AtomicU64::new(0),
            unstable_markers: AtomicU64::new(0),
            warnings: Mutex::default(),
            last_warning: Mutex::default(),
        }
    }
}

/// At most one warning per source per this interval; the rest are counted
/// and summed into the next one, so a flood never floods the log.
pub const WARN_INTERVAL: Duration = Duration::from_secs(1);

impl Counters {
    pub fn invalid(&self, why: Invalid, n: u64) {
        self.invalid[why.index()].fetch_add(n, Relaxed);
    }

    pub fn invalid_count(&self, why: Invalid) -> u64 {
        self.invalid[why.index()].load(Relaxed)
    }

    pub fn invalid_total(&self) -> u64 {
        // resync counts bytes, not frames
        Invalid::ALL.iter().filter(|c| **c != Invalid::Resync).map(|c| self.invalid_count(*c)).sum()
    }

    pub fn frame_arrived(&self, markers: usize) {
        self.received.fetch_add(1, Relaxed);
        self.markers.store(markers as u64, Relaxed);
        self.last_frame_ns.store(self.started.elapsed().as_nanos().max(1) as u64, Relaxed);
    }

    /// Seconds since the newest valid frame, if any came.
    pub fn last_frame_age(&self) -> Option<f64> {
        match self.last_frame_ns.load(Relaxed) {
            0 => None,
            ns => Some((self.started.elapsed().as_nanos() as u64).saturating_sub(ns) as f64 * 1e-9),
        }
    }

    /// Log a warning unless one was logged less than [`WARN_INTERVAL`] ago.
    pub fn warn(&self, source: &str, what: std::fmt::Arguments) {
        *self.last_warning.lock().unwrap_or_else(|e| e.into_inner()) = Some(what.to_string());
        let mut w = self.warnings.lock().unwrap_or_else(|e| e.into_inner());
        let now = Instant::now();
        if w.last.is_some_and(|t| now - t < WARN_INTERVAL) {
            w.suppressed += 1;
            return;
        }
        if w.suppressed > 0 {
            tracing::warn!("{source}: {what} (and {} more like it in the last second)", w.suppressed);
        } else {
            tracing::warn!("{source}: {what}");
        }
        w.last = Some(now);
        w.suppressed = 0;
    }

    pub fn snapshot(&self, name: &str, address: &str) -> SourceStats {
        SourceStats {
            name: name.to_string(),
            address: address.to_string(),
            received: self.received.load(Relaxed),
            taken: self.taken.load(Relaxed),
            invalid: self.invalid_total(),
            invalid_by_reason: Invalid::ALL
                .iter()
                .map(|c| (c.name().to_string(), self.invalid_count(*c)))
                .filter(|(_, n)| *n > 0)
                .collect(),
            lost: self.lost.load(Relaxed),
            out_of_order: self.out_of_order.load(Relaxed),
            dropped_by_recorder: self.dropped_by_recorder.load(Relaxed),
            markers: self.markers.load(Relaxed),
            last_frame_age_s: self.last_frame_age(),
            params_applied: self.params_applied.load(Relaxed),
            params_refused: self.params_refused.load(Relaxed),
            not_allowed: self.not_allowed.load(Relaxed),
            connections_refused: self.connections_refused.load(Relaxed),
            unstable_markers: self.unstable_markers.load(Relaxed),
            last_warning: self.last_warning.lock().unwrap_or_else(|e| e.into_inner()).clone(),
        }
    }
}

/// A source's counters at one moment (serialised into `--stats-json`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SourceStats {
    pub name: String,
    pub address: String,
    pub received: u64,
    pub taken: u64,
    /// Invalid frames, datagrams and messages (all reasons but resync, which counts bytes).
    pub invalid: u64,
    pub invalid_by_reason: BTreeMap<String, u64>,
    pub lost: u64,
    pub out_of_order: u64,
    pub dropped_by_recorder: u64,
    pub markers: u64,
    pub last_frame_age_s: Option<f64>,
    pub params_applied: u64,
    pub params_refused: u64,
    /// Input dropped because its sender is not in the source's allow list.
    pub not_allowed: u64,
    /// TCP connections refused for want of a free slot.
    pub connections_refused: u64,
    /// Markers left out of steps: their own parameters made the model unstable.
    pub unstable_markers: u64,
    /// The newest warning: a refused parameter or frame, a receive error.
    pub last_warning: Option<String>,
}
