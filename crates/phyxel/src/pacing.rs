//! When steps are due: the one pacing policy of every live loop (the
//! session's simulation, an upstream scene on its own thread).
//! docs/sources.md#pacing describes it for users.
//!
//! A loop asks [`Pacer::due`] how many steps it owes now and takes them;
//! when it owes none it sleeps for [`Pacer::wait`]. Late by more than
//! [`MAX_DEBT_S`] of wall time (a slow machine, a breakpoint, a long
//! frame), the pacer forgives the debt — counts it in
//! [`Pacer::forgiven`] — and counts again from now, rather than paying it
//! in a burst that would freeze the display and the sources.

use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};

/// How fast a live loop steps.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Pacing {
    /// Model time runs at `speed` × the wall clock (1: real time, the model's
    /// own `time.step` per step).
    RealTime { speed: f64 },
    /// A fixed number of steps per wall-clock second, whatever the time step.
    FixedRate { steps_per_s: f64 },
    /// As many steps as the machine does.
    AsFastAsPossible,
}

impl Default for Pacing {
    fn default() -> Self {
        Pacing::RealTime { speed: 1.0 }
    }
}

impl Pacing {
    /// Steps per wall-clock second at a time step of `dt` seconds; `None`: unbounded.
    pub fn steps_per_s(self, dt: f64) -> Option<f64> {
        match self {
            Pacing::RealTime { speed } => Some(speed / dt),
            Pacing::FixedRate { steps_per_s } => Some(steps_per_s),
            Pacing::AsFastAsPossible => None,
        }
    }
}

/// The most a loop may fall behind before the debt is forgiven (seconds of wall time).
pub const MAX_DEBT_S: f64 = 0.25;

/// A pacing policy's clock.
#[derive(Debug, Clone)]
pub struct Pacer {
    pacing: Pacing,
    /// Steps per second (`None`: as fast as possible).
    rate: Option<f64>,
    /// The wall clock and the step count it counts from.
    epoch: Instant,
    base: u64,
    forgiven: u64,
    max_late: f64,
}

impl Pacer {
    /// A pacer at `pacing` for a time step of `dt` seconds, counting from step `done` now.
    pub fn new(pacing: Pacing, dt: f64, done: u64) -> Pacer {
        Pacer {
            pacing,
            rate: pacing.steps_per_s(dt).filter(|r| *r > 0.0 && r.is_finite()),
            epoch: Instant::now(),
            base: done,
            forgiven: 0,
            max_late: 0.0,
        }
    }

    pub fn pacing(&self) -> Pacing {
        self.pacing
    }

    /// A new policy or time step, counting from step `done` now.
    pub fn set(&mut self, pacing: Pacing, dt: f64, done: u64) {
        let (forgiven, max_late) = (self.forgiven, self.max_late);
        *self = Pacer { forgiven, max_late, ..Pacer::new(pacing, dt, done) };
    }

    /// Count from step `done` now (after a pause, a reset, a new model).
    pub fn restart(&mut self, done: u64) {
        self.epoch = Instant::now();
        self.base = done;
    }

    /// Steps owed now by a loop that has taken `done` steps, at most `max`.
    pub fn due(&mut self, done: u64, max: u64) -> u64 {
        let Some(rate) = self.rate else { return max };
        let now = self.epoch.elapsed().as_secs_f64();
        let target = self.base + (now * rate) as u64;
        let owed = target.saturating_sub(done);
        if owed as f64 > MAX_DEBT_S * rate && owed > max {
            // too far behind: follow from here, do not catch up
            self.forgiven += owed;
            self.restart(done);
            return 1.min(max);
        }
        if owed > 0 {
            // step `done` was due at (done − base)/rate
            let late = now - done.saturating_sub(self.base) as f64 / rate;
            self.max_late = self.max_late.max(late.max(0.0));
        }
        owed.min(max)
    }

    /// How long until the next step is due after `done` (zero when one is due).
    pub fn wait(&self, done: u64) -> Duration {
        let Some(rate) = self.rate else { return Duration::ZERO };
        let at = (done + 1).saturating_sub(self.base) as f64 / rate;
        Duration::from_secs_f64((at - self.epoch.elapsed().as_secs_f64()).max(0.0))
    }

    /// How long a real-time loop that has taken `done` steps and found none
    /// due sleeps: until the next is due, at least 200 µs, at most
    /// `longest` (so that it reads its commands and stop flag that often).
    pub fn pause(&self, done: u64, longest: Duration) -> Duration {
        let least = Duration::from_micros(200);
        self.wait(done).clamp(least, longest.max(least))
    }

    /// Steps forgiven so far: how far the loop fell behind its pace.
    pub fn forgiven(&self) -> u64 {
        self.forgiven
    }

    /// The most a step started after its time, under [`MAX_DEBT_S`] (seconds).
    pub fn max_late(&self) -> f64 {
        self.max_late
    }
}

/// Sleep until `wait` has passed: a sleep for the most of it, a spin for the
/// last millisecond (a sleep overshoots by about that much).
pub fn sleep_until_due(wait: Duration) {
    let t = Instant::now();
    if wait > Duration::from_micros(1500) {
        std::thread::sleep(wait - Duration::from_millis(1));
    }
    while t.elapsed() < wait {
        std::hint::spin_loop();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn as_fast_as_possible_is_always_due() {
        let mut p = Pacer::new(Pacing::AsFastAsPossible, 1e-3, 0);
        assert_eq!(p.due(0, 64), 64);
        assert_eq!(p.wait(1_000_000), Duration::ZERO);
    }

    #[test]
    fn real_time_owes_the_steps_of_the_time_passed() {
        let mut p = Pacer::new(Pacing::RealTime { speed: 1.0 }, 1e-3, 0);
        assert_eq!(p.due(0, 64), 0, "nothing is due at once");
        std::thread::sleep(Duration::from_millis(30));
        let d = p.due(0, 1000);
        assert!((25..=200).contains(&d), "about 30 steps after 30 ms, got {d}");
        assert!(p.wait(d + 5) > Duration::ZERO, "ahead of the clock: wait");
    }

    #[test]
    fn a_large_debt_is_forgiven_not_paid_in_a_burst() {
        let mut p = Pacer::new(Pacing::FixedRate { steps_per_s: 10_000.0 }, 1.0, 0);
        std::thread::sleep(Duration::from_millis(400)); // 4,000 steps owed, > 0.25 s
        assert_eq!(p.due(0, 64), 1, "one step, then from the new epoch");
        assert!(p.forgiven() >= 2_500, "the debt is counted: {}", p.forgiven());
        assert!(p.due(1, 64) < 64, "no burst after");
    }
}
