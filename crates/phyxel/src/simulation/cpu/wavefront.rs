//! The grouped kernel (uniform axis, diagonal or Moore links, no slope
//! threshold, an edge with virtual neighbours) advanced `T` steps per pass
//! over memory, row by row in a wavefront.
//!
//! One step reads ~12 and writes ~8 bytes per phyxel, so plain steps are
//! bound by memory bandwidth. Here a thread takes a band of rows and walks
//! down it once: at each row of the walk it computes row `t` of step n+1,
//! row `t − 1` of step n+2, …, row `t − T + 1` of step n+T. A step only
//! needs the three rows around it from the step before, so every level
//! keeps a ring of four rows that stays in the core's cache, and only the
//! state at n is read from memory and only the state at n+T written. Bands
//! are computed independently; each one recomputes `T − k` rows of its
//! neighbours at level k (a few percent of a band of hundreds of rows).
//!
//! Every phyxel is computed by the same expressions from the same inputs as
//! in a single step (the laws of [`law`] in a plain loop over the row's
//! columns, vectorised by the compiler), so `T` steps here give the bits of
//! `T` single steps, whatever `T` and the number of bands.

use super::rows::{potentials, virtual_columns, GroundRow, MappedGround, Params, UniformGround};
use super::splat;
use super::LANES;
use crate::coefficients::Coefficients;
use crate::geometry::Calibration;
use crate::markers::ActiveMarker;
use crate::model::Edge;
use crate::simulation::law;

/// Whether a model runs on this kernel: the grouped link form, and an edge
/// whose outside neighbours are known (fixed, absorbing, periodic), on a
/// grid at least one vector wide.
pub(super) fn eligible(_: &Params, coef: &Coefficients) -> bool {
    super::form::GroupedLinks::of(coef).is_some_and(|g| g.everywhere)
}

/// Whether `T > 1` steps may share a pass: not across a periodic edge (its
/// rows wrap to another band) nor with quantised storage (rounded between
/// steps, by the caller).
pub(super) fn blocks(coef: &Coefficients) -> bool {
    coef.edge != Edge::Periodic && coef.quantiser.is_none()
}

/// The read-only inputs of one pass.
pub(super) struct Pass<'a> {
    pub w: usize,
    pub h: usize,
    /// State at step n.
    pub z: &'a [f32],
    pub zp: &'a [f32],
    pub l: &'a [f32],
    pub calibration: &'a Calibration,
    pub p: &'a Params,
    /// The markers of steps n, n+1, …, n+T−1.
    pub sets: &'a [&'a [ActiveMarker]],
    /// [`splat::row_forces`] compiled for the instruction set of the pass
    /// (kept out of the row kernel, whose code it would otherwise perturb).
    pub splat: splat::RowForces,
}

/// A band's output: rows `a .. a + rows` at n+T (heights, rest lengths when
/// plastic) and, when `T > 1`, the heights at n+T−1.
pub(super) struct Out<'o> {
    pub a: usize,
    pub z: &'o mut [f32],
    pub zp: Option<&'o mut [f32]>,
    pub l: &'o mut [f32],
}

/// Rows of one array, each starting on a 64-byte boundary, so that a chunk
/// load touches one cache line and not two. Column x of a row is at index
/// `x + pad` (`pad` columns before it, for virtual ones, a whole vector so
/// that column 0 stays aligned).
#[derive(Default)]
struct Rows {
    buf: Vec<f32>,
    base: usize,
    stride: usize,
}

impl Rows {
    fn resize(&mut self, rows: usize, w: usize, pad: usize) {
        self.stride = (w + 2 * pad).next_multiple_of(LANES);
        self.buf.resize(rows * self.stride + LANES, 0.0);
        self.base = self.buf.as_ptr().align_offset(64).min(LANES);
    }

    #[inline(always)]
    fn row(&self, s: usize) -> &[f32] {
        &self.buf[self.base + s * self.stride..][..self.stride]
    }

    #[inline(always)]
    fn row_mut(&mut self, s: usize) -> &mut [f32] {
        &mut self.buf[self.base + s * self.stride..][..self.stride]
    }
}

/// Columns before column 0 in a row of potentials (its virtual column at `PAD − 1`).
const PAD: usize = LANES;

/// One level of the wavefront: a ring of four rows of the state at one
/// step (row j in slot j mod 4), with its link potentials `y` (a virtual
/// column each side). Level 0 and the rest state use only their
/// potentials: the heights and rest lengths at n are read from the state
/// itself. The horizontal pair sums `y[x−1] + y[x+1]` are not
/// kept: summed where they are used, from rows already in cache, they cost
/// less than a quarter more rows per level would in a cache that holds
/// all the levels only just.
#[derive(Default)]
struct Level {
    z: Rows,
    l: Rows,
    y: Rows,
}

/// Ring slots per level, plus two for the wrapped rows −1 and H of a periodic edge.
const SLOTS: usize = 4;

impl Level {
    /// Rings for a row width; `state`: heights and rest lengths too (not
    /// for level 0 and the rest state, which keep only potentials).
    fn resize(&mut self, w: usize, plastic: bool, state: bool) {
        self.z.resize(if state { SLOTS } else { 0 }, w, 0);
        self.l.resize(if state && plastic { SLOTS } else { 0 }, w, 0);
        self.y.resize(SLOTS + 2, w, PAD);
    }
}

/// A worker thread's buffers, kept between passes so that a pass allocates nothing.
#[derive(Default)]
pub(super) struct Buffers {
    levels: Vec<Level>,
    lists: Vec<splat::RowLists>,
    force: Rows,
    /// World x of each column (padding included).
    xs: Rows,
    /// The potentials of the rest state (beyond a fixed edge).
    rest: Level,
    /// Where the last level's potentials go (no level reads them).
    spare: Rows,
}

/// Slot of row j (−1 ≤ j ≤ H) of a level's potentials.
#[inline(always)]
fn slot(j: isize, h: usize) -> usize {
    if j < 0 {
        SLOTS
    } else if j as usize >= h {
        SLOTS + 1
    } else {
        j as usize % SLOTS
    }
}

/// The wavefront's instances for one instruction set, each its own
/// function compiled with that set's `#[target_feature]` (as
/// [`super::rows::BandRows`]).
pub(super) trait Walks {
    fn walk<'a, const M: u8, const P: u8, G: GroundRow<'a>>(
        pass: &Pass<'a>,
        out: Out,
        steps: &[splat::StepMarkers],
        buf: &mut Buffers,
    ) -> bool;
}

/// The instances compiled for the baseline instruction set.
pub(super) struct BaselineWalks;

impl Walks for BaselineWalks {
    fn walk<'a, const M: u8, const P: u8, G: GroundRow<'a>>(
        pass: &Pass<'a>,
        out: Out,
        steps: &[splat::StepMarkers],
        buf: &mut Buffers,
    ) -> bool {
        walk::<M, P, G>(pass, out, steps, buf)
    }
}

/// Advance one band by `T = sets.len()` steps. Returns whether a value became non-finite.
#[inline(always)]
pub(super) fn band<K: Walks>(pass: &Pass, out: Out, steps: &[splat::StepMarkers], buf: &mut Buffers) -> bool {
    let p = pass.p;
    let mode = match (p.plastic, p.recovery > 0.0) {
        (false, _) => 0,
        (true, false) => 1,
        (true, true) => 2,
    };
    macro_rules! go {
        ($m:literal) => {
            match (mode, p.ground_fields.is_some()) {
                (0, false) => K::walk::<$m, 0, UniformGround>(pass, out, steps, buf),
                (0, true) => K::walk::<$m, 0, MappedGround>(pass, out, steps, buf),
                (1, false) => K::walk::<$m, 1, UniformGround>(pass, out, steps, buf),
                (1, true) => K::walk::<$m, 1, MappedGround>(pass, out, steps, buf),
                (_, false) => K::walk::<$m, 2, UniformGround>(pass, out, steps, buf),
                (_, true) => K::walk::<$m, 2, MappedGround>(pass, out, steps, buf),
            }
        };
    }
    match p.mask {
        0x0F => go!(0x0F),
        0xF0 => go!(0xF0),
        _ => go!(0xFF),
    }
}

#[inline(always)]
pub(super) fn walk<'a, const M: u8, const P: u8, G: GroundRow<'a>>(
    pass: &Pass<'a>,
    mut out: Out,
    steps: &[splat::StepMarkers],
    buf: &mut Buffers,
) -> bool {
    let (w, h, p) = (pass.w, pass.h, pass.p);
    let t = pass.sets.len();
    let plastic = P != 0;
    let (a, b) = (out.a, out.a + out.z.len() / w);
    // rows of level k (the state at n+k): the band, widened by T − k
    let range = |k: usize| (a.saturating_sub(t - k), (b + t - k).min(h));
    let Buffers { levels, lists, force, xs, rest, spare } = buf;
    levels.resize_with(t, Level::default);
    for (k, lv) in levels.iter_mut().enumerate() {
        lv.resize(w, plastic, k > 0);
    }
    rest.resize(w, plastic, false);
    spare.resize(1, w, PAD);
    lists.resize_with(t, Default::default);
    for (k, list) in (1..=t).zip(lists.iter_mut()) {
        list.start(range(k).0);
    }
    force.resize(1, w, 0);
    force.row_mut(0).fill(0.0);
    xs.resize(1, w, 0);
    for (i, x) in xs.row_mut(0).iter_mut().enumerate() {
        *x = pass.calibration.x(i);
    }
    let xs = xs.row(0);
    rest.y.row_mut(0).fill(p.rest_potential());
    // link weights of the axis and diagonal groups (links in `Stencil::DIRS` order)
    let weight = |k: usize| p.links.get(k).map_or(0.0, |l| l.w);
    let links = (weight(0), weight(if M & 0x0F != 0 { 4 } else { 0 }));

    // level 0 is the state at n, read where it lies; only its potentials are computed
    if p.edge == Edge::Periodic {
        level0(pass, &mut levels[0], -1);
        level0(pass, &mut levels[0], h as isize);
    }
    let (lo1, hi1) = range(1);
    let (p0, p1) = (lo1.saturating_sub(1), (hi1 + 1).min(h));
    let end = (1..=t).map(|k| range(k).1 + k).max().unwrap_or(0);
    let mut bad = false;
    for it in p0..end {
        if it < p1 {
            level0(pass, &mut levels[0], it as isize);
        }
        for k in 1..=t {
            let Some(j) = it.checked_sub(k) else { break };
            let (lo, hi) = range(k);
            if j < lo || j >= hi {
                continue;
            }
            let (done, later) = levels.split_at_mut(k);
            let prev = &done[k - 1];
            let s = j % SLOTS;
            // heights of row j at n+k−1 and n+k−2, rest length at n+k−1 (level 0: the state itself)
            let state = |a: &'a [f32]| &a[j * w..(j + 1) * w];
            let (zr, zpr) = match k {
                1 => (state(pass.z), state(pass.zp)),
                2 => (&prev.z.row(s)[..w], state(pass.z)),
                _ => (&prev.z.row(s)[..w], &done[k - 2].z.row(s)[..w]),
            };
            let lr: &[f32] = match (plastic, k) {
                (false, _) => &[],
                (true, 1) => state(pass.l),
                (true, _) => &prev.l.row(s)[..w],
            };
            // potentials of row jj at n+k−1 (the padded row: column x at PAD + x)
            let pot = |jj: isize| -> &[f32] {
                let (lv, sj) = if (0..h as isize).contains(&jj) || (k == 1 && p.edge == Edge::Periodic) {
                    (prev, slot(jj, h))
                } else {
                    (&*rest, 0)
                };
                lv.y.row(sj)
            };
            let ji = j as isize;
            let around = [pot(ji - 1), pot(ji), pot(ji + 1)];
            let force = &mut force.row_mut(0)[..w];
            // SAFETY: `pass.splat` was chosen for an instruction set this CPU has
            let touched = unsafe {
                (pass.splat)(force, &xs[..w], zr, zpr, j, pass.calibration, &steps[k - 1], &mut lists[k - 1], j - lo)
            };
            let g = G::new(p, w, j * w);
            let inputs = (zr, zpr, lr);
            if k == t {
                // the last level: into the band's output, its potentials unused
                let o = (j - a) * w;
                let (oz, ol) = (&mut out.z[o..o + w], if plastic { &mut out.l[o..o + w] } else { &mut [][..] });
                let oy = &mut spare.row_mut(0)[PAD..PAD + w];
                bad |= step_row::<M, P, G>(p, &g, links, inputs, force, around, oz, ol, oy);
                if let Some(ozp) = out.zp.as_deref_mut() {
                    ozp[o..o + w].copy_from_slice(zr);
                }
            } else {
                let cur = &mut later[0];
                let oz = &mut cur.z.row_mut(s)[..w];
                let ol = if plastic { &mut cur.l.row_mut(s)[..w] } else { &mut [][..] };
                let oy = &mut cur.y.row_mut(s)[PAD..PAD + w];
                bad |= step_row::<M, P, G>(p, &g, links, inputs, force, around, oz, ol, oy);
                virtual_columns(p, &mut cur.y.row_mut(s)[PAD - 1..PAD + w + 1]);
            }
            force[touched].fill(0.0);
        }
    }
    bad
}

/// The potentials of row j (−1 ≤ j ≤ H) of level 0, the state at n (rows
/// −1 and H: the wrapped rows of a periodic edge).
#[inline(always)]
fn level0(pass: &Pass, lv: &mut Level, j: isize) {
    let (w, h) = (pass.w, pass.h);
    let r = j.rem_euclid(h as isize) as usize * w..;
    let (z, zp) = (&pass.z[r.clone()][..w], &pass.zp[r][..w]);
    potentials(pass.p, z, zp, &mut lv.y.row_mut(slot(j, h))[PAD - 1..PAD + w + 1]);
}

/// One row of one step: the links from the potentials of the rows around
/// it (the grouped form of [`law::group4`]), the plastic memory, the
/// ground, the markers' force and the step; and the row's new potentials,
/// for the next level. A plain loop over the columns, which the compiler
/// vectorises whole at the instruction set it is compiled for.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn step_row<'a, const M: u8, const P: u8, G: GroundRow<'a>>(
    p: &Params,
    g: &G,
    (wa, wd): (f32, f32),
    (z, zp, l): (&[f32], &[f32], &[f32]),
    force: &[f32],
    [ys, yc, yn]: [&[f32]; 3],
    oz: &mut [f32],
    ol: &mut [f32],
    oy: &mut [f32],
) -> bool {
    let (l0, recovery, kn, zn) = (p.l0, p.recovery, p.kn, p.zn);
    let w = z.len();
    let plastic = P != 0;
    // every slice cut to its columns once, so the loop needs no bounds checks
    let (zp, force, oz, oy) = (&zp[..w], &force[..w], &mut oz[..w], &mut oy[..w]);
    let (l, ol) = if plastic { (&l[..w], &mut ol[..w]) } else { (&[][..], &mut [][..]) };
    // potentials from column −1 to W (the virtual columns at both ends)
    let cols = PAD - 1..PAD + w + 1;
    let (ys, yc, yn) = (&ys[cols.clone()], &yc[cols.clone()], &yn[cols]);
    let mut bad = false;
    for i in 0..w {
        let (zi, zpi) = (z[i], zp[i]);
        let yi4 = 4.0 * yc[i + 1];
        // axis: (E + W) + (N + S); diagonal: (NE + NW) + (SE + SW)
        let axis = law::group4((yc[i] + yc[i + 2]) + (yn[i + 1] + ys[i + 1]), yi4, wa);
        let diagonal = law::group4((yn[i] + yn[i + 2]) + (ys[i] + ys[i + 2]), yi4, wd);
        let nb = match M {
            0x0F => axis,
            0xF0 => diagonal,
            _ => axis + diagonal,
        };
        let ga = g.at(i);
        let lk = match P {
            0 => l0,
            1 => law::plastic::<false>(zi, l[i], l0, ga.threshold, recovery),
            _ => law::plastic::<true>(zi, l[i], l0, ga.threshold, recovery),
        };
        let v = if G::MASKED {
            law::integrate::<true>(zi, zpi, lk, ga, nb, force[i])
        } else {
            law::integrate::<false>(zi, zpi, lk, ga, nb, force[i])
        };
        oz[i] = v;
        if plastic {
            ol[i] = lk;
        }
        bad |= law::non_finite(v);
        oy[i] = law::potential(kn, zn, v, v - zi);
    }
    bad
}
