//! State that several Python threads may call into (docs/python.md#threads):
//! a lock taken without holding the GIL while waiting for it, and long work
//! done in chunks of about a tenth of a second that hand the lock and the
//! GIL back between them — so another thread's `s.steps` or `repr(s)`
//! waits at most a chunk, Ctrl-C and progress come about ten times a
//! second whatever the grid, and no thread ever waits for the lock while
//! holding the GIL that the lock's holder needs to finish.

use std::sync::atomic::{AtomicUsize, Ordering::SeqCst};
use std::sync::{Mutex, MutexGuard, TryLockError};
use std::time::{Duration, Instant};

use pyo3::prelude::*;

pub(crate) struct Guarded<T> {
    inner: Mutex<T>,
    /// Threads waiting for the lock: long work lets them in between chunks.
    waiting: AtomicUsize,
}

/// The wall time a chunk of long work aims at.
pub(crate) const CHUNK_TIME: Duration = Duration::from_millis(100);

impl<T: Send> Guarded<T> {
    pub(crate) fn new(t: T) -> Guarded<T> {
        Guarded { inner: Mutex::new(t), waiting: AtomicUsize::new(0) }
    }

    fn try_lock(&self) -> Option<MutexGuard<'_, T>> {
        match self.inner.try_lock() {
            Ok(g) => Some(g),
            Err(TryLockError::Poisoned(e)) => Some(e.into_inner()),
            Err(TryLockError::WouldBlock) => None,
        }
    }

    /// The lock, waited for without the GIL.
    pub(crate) fn lock(&self, py: Python<'_>) -> MutexGuard<'_, T> {
        if let Some(g) = self.try_lock() {
            return g;
        }
        self.waiting.fetch_add(1, SeqCst);
        let g = loop {
            if let Some(g) = self.try_lock() {
                break g;
            }
            py.detach(|| std::thread::sleep(Duration::from_micros(100)));
        };
        self.waiting.fetch_sub(1, SeqCst);
        g
    }

    /// Run `n` units of work (`work(state, k)` does k of them, with the GIL
    /// released inside it if it likes) in chunks of about [`CHUNK_TIME`],
    /// the lock and the GIL given back between chunks: `between(done, n)`
    /// then runs with the GIL and without the lock (a progress callback that
    /// reads the state, Ctrl-C). The chunk starts at one unit and grows
    /// (at most ×4 a chunk) to fill the time.
    pub(crate) fn in_chunks(
        &self,
        py: Python<'_>,
        n: u64,
        mut work: impl FnMut(&mut T, u64) -> PyResult<()>,
        mut between: impl FnMut(u64, u64) -> PyResult<()>,
    ) -> PyResult<()> {
        let (mut done, mut chunk) = (0u64, 1u64);
        while done < n {
            let k = chunk.min(n - done);
            let t = Instant::now();
            {
                let mut g = self.lock(py);
                work(&mut g, k)?;
            }
            done += k;
            let took = t.elapsed().as_secs_f64().max(1e-6);
            let fit = (k as f64 * CHUNK_TIME.as_secs_f64() / took).floor() as u64;
            chunk = fit.clamp(1, chunk.saturating_mul(4));
            self.let_waiting_in(py);
            between(done, n)?;
            py.check_signals()?;
        }
        Ok(())
    }

    /// Give threads waiting for the lock their turn (they poll every 100 µs).
    fn let_waiting_in(&self, py: Python<'_>) {
        if self.waiting.load(SeqCst) == 0 {
            return;
        }
        py.detach(|| {
            let t = Instant::now();
            while self.waiting.load(SeqCst) > 0 && t.elapsed() < Duration::from_millis(20) {
                std::thread::sleep(Duration::from_micros(50));
            }
        });
    }
}
