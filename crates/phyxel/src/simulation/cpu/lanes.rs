//! One chunk of [`LANES`] neighbouring columns as a value, so that a kernel
//! reads like the laws it evaluates and the compiler turns each operation
//! into one vector instruction (AVX-512), two (AVX2) or four (SSE2): the
//! lane loops are fixed-length and the chunks live in registers.

use std::ops::{Add, Mul, Neg, Sub};

use crate::simulation::law::Real;

/// Columns per chunk: one AVX-512 vector.
pub(super) const LANES: usize = 16;

/// A chunk of lanes.
#[derive(Clone, Copy, Debug)]
#[allow(clippy::needless_range_loop)] // fixed-length lane loops are the point
pub(super) struct V(pub [f32; LANES]);

#[allow(clippy::needless_range_loop)] // fixed-length lane loops are the point
impl V {
    /// Columns `x0 .. x0 + LANES` of a row.
    #[inline(always)]
    pub fn load(s: &[f32], x0: usize) -> V {
        V(*lanes(s, x0))
    }

    #[inline(always)]
    pub fn store(self, s: &mut [f32], x0: usize) {
        *lanes_mut(s, x0) = self.0;
    }

    /// [`V::load`] without the bounds check, for the innermost loops.
    ///
    /// # Safety
    /// `x0 + LANES <= s.len()`.
    #[inline(always)]
    pub unsafe fn load_unchecked(s: &[f32], x0: usize) -> V {
        debug_assert!(x0 + LANES <= s.len());
        // SAFETY: the caller keeps the chunk inside the slice; [f32; N] has f32's alignment
        V(unsafe { s.as_ptr().add(x0).cast::<[f32; LANES]>().read() })
    }

    /// [`V::store`] without the bounds check.
    ///
    /// # Safety
    /// `x0 + LANES <= s.len()`.
    #[inline(always)]
    pub unsafe fn store_unchecked(self, s: &mut [f32], x0: usize) {
        debug_assert!(x0 + LANES <= s.len());
        // SAFETY: as for `load_unchecked`
        unsafe { s.as_mut_ptr().add(x0).cast::<[f32; LANES]>().write(self.0) }
    }

    #[inline(always)]
    fn zip(self, o: V, f: impl Fn(f32, f32) -> f32) -> V {
        let mut r = [0.0; LANES];
        for k in 0..LANES {
            r[k] = f(self.0[k], o.0[k]);
        }
        V(r)
    }

    /// Whether any lane differs from 0 (a NaN does).
    #[inline(always)]
    pub fn any_nonzero(self) -> bool {
        let mut any = false;
        for k in 0..LANES {
            any |= self.0[k] != 0.0;
        }
        any
    }
}

impl Add for V {
    type Output = V;
    #[inline(always)]
    fn add(self, o: V) -> V {
        self.zip(o, |a, b| a + b)
    }
}

impl Sub for V {
    type Output = V;
    #[inline(always)]
    fn sub(self, o: V) -> V {
        self.zip(o, |a, b| a - b)
    }
}

impl Mul for V {
    type Output = V;
    #[inline(always)]
    fn mul(self, o: V) -> V {
        self.zip(o, |a, b| a * b)
    }
}

impl Neg for V {
    type Output = V;
    #[inline(always)]
    fn neg(self) -> V {
        self.zip(self, |a, _| -a)
    }
}

#[allow(clippy::needless_range_loop)]
impl Real for V {
    #[inline(always)]
    fn splat(x: f32) -> V {
        V([x; LANES])
    }
    #[inline(always)]
    fn lt_select(a: V, b: V, x: V, y: V) -> V {
        let mut r = [0.0; LANES];
        for k in 0..LANES {
            r[k] = if a.0[k] < b.0[k] { x.0[k] } else { y.0[k] };
        }
        V(r)
    }
    #[inline(always)]
    fn sqrt(self) -> V {
        self.zip(self, |a, _| a.sqrt())
    }
}

/// Column chunks of a row of at least [`LANES`] columns: whole vectors,
/// the last one moved back to end the row (its overlap recomputed to the
/// same bits), so no column falls to a slow scalar remainder.
#[inline(always)]
pub(super) fn chunks(w: usize) -> impl Iterator<Item = usize> {
    (0..w / LANES).map(|c| c * LANES).chain((w % LANES != 0).then_some(w - LANES))
}

#[inline(always)]
pub(super) fn lanes(s: &[f32], x0: usize) -> &[f32; LANES] {
    s[x0..x0 + LANES].try_into().unwrap()
}

#[inline(always)]
pub(super) fn lanes_mut(s: &mut [f32], x0: usize) -> &mut [f32; LANES] {
    (&mut s[x0..x0 + LANES]).try_into().unwrap()
}
