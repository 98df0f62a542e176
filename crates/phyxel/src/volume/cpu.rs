//! The fast volume kernel: the markers splatted over their footprints
//! only (a marker's cost follows the volume it touches), then the block
//! stepped row by row on rayon's threads. Where the grouped form applies
//! a row's interior is summed class by class over whole row slices (loops
//! the compiler vectorises); its two end phyxels, and every phyxel of a
//! model summed link by link, go through [`super::step::phyxel`], the
//! reference kernel's own code. Bit-identical to [`super::VolumeReference`]
//! for any thread count.

use std::ops::Range;

use std::sync::Arc;

use rayon::prelude::*;

use super::coefficients::{AXIS, CORNERS, DIAGONAL, VERTICAL, VERTICAL_EDGES};
use super::state::{self, footprint, neighbour, Neighbour3, VolumeReaction, VolumeState};
use super::{step, VolumeBackend, VolumeCoefficients, VolumeError};
use crate::markers::Marker;
use crate::simulation::{law, Isa};

pub struct VolumeCpu {
    coef: VolumeCoefficients,
    state: VolumeState,
    /// The markers' force on each phyxel, per component (0 outside the
    /// boxes of `touched`, which are cleared after each step).
    fm: [Vec<f32>; 3],
    touched: Vec<(Range<usize>, Range<usize>, Range<usize>)>,
    /// Each phyxel's link potential `Kn·u + Zn·Δu`, per component.
    y: [Vec<f32>; 3],
    next: [Vec<f32>; 3],
    l_next: [Vec<f32>; 3],
    reactions: (bool, Vec<VolumeReaction>),
    order: Vec<u32>,
    /// Its own threads, each flushing subnormals (docs/model.md#precision-and-determinism).
    pool: Arc<rayon::ThreadPool>,
    /// The instruction set the rows are stepped with (the same bits on each).
    isa: Isa,
}

/// A pointer to one of the output arrays, shared by the row tasks: each
/// writes only its own row.
#[derive(Clone, Copy)]
struct Rows(*mut f32);
// SAFETY: the tasks write disjoint rows of the array it points into
unsafe impl Send for Rows {}
unsafe impl Sync for Rows {}

impl Rows {
    /// Row r (w values) of the array.
    /// SAFETY: r within the array, and no other task holds the same row.
    #[allow(clippy::mut_from_ref)]
    unsafe fn row(&self, r: usize, w: usize) -> &mut [f32] {
        std::slice::from_raw_parts_mut(self.0.add(r * w), w)
    }
}

impl VolumeCpu {
    /// A volume at rest on all cores.
    pub fn new(coef: VolumeCoefficients) -> VolumeCpu {
        VolumeCpu::with_threads(coef, None)
    }

    /// A volume at rest on `threads` threads (`None`: all cores).
    pub fn with_threads(coef: VolumeCoefficients, threads: Option<usize>) -> VolumeCpu {
        let threads = threads.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get())).max(1);
        let pool = Arc::new(
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .thread_name(|k| format!("phyxel-volume-{k}"))
                .start_handler(|_| {
                    crate::simulation::flush_subnormals();
                })
                .build()
                .expect("cannot start the simulation threads"),
        );
        let state = VolumeState::at_rest(&coef);
        let like = |s: &VolumeState| std::array::from_fn(|a| vec![0.0f32; s.u[a].len()]);
        VolumeCpu {
            fm: like(&state),
            y: like(&state),
            next: like(&state),
            l_next: like(&state),
            touched: Vec::new(),
            reactions: (false, Vec::new()),
            order: Vec::new(),
            pool,
            isa: Isa::detect(),
            coef,
            state,
        }
    }

    /// Step with `isa` (no wider than this CPU has): each gives the same bits.
    pub fn set_isa(&mut self, isa: Isa) {
        self.isa = isa.min_with(Isa::detect());
    }

    /// 1. the markers, in summation order, over their footprints.
    fn splat(&mut self) {
        let (c, s) = (&self.coef, &self.state);
        let (w, h) = (c.width(), c.height());
        for (cols, rows, layers) in self.touched.drain(..) {
            for k in layers {
                for j in rows.clone() {
                    let p = (k * h + j) * w;
                    for f in self.fm.iter_mut().filter(|f| !f.is_empty()) {
                        f[p + cols.start..p + cols.end].fill(0.0);
                    }
                }
            }
        }
        s.markers.summation_order(&c.layer.calibration, &mut self.order);
        let comps = VolumeState::components(c);
        let markers = s.markers.as_slice();
        for &o in &self.order {
            let m = &markers[o as usize];
            let inv_f = 1.0 / m.flattening;
            let (cols, rows, layers) = footprint(c, s.reach, m);
            for k in layers.clone() {
                for j in rows.clone() {
                    for i in cols.clone() {
                        let p = (k * h + j) * w + i;
                        let (f, within, _) = state::marker_force(c, s, m, inv_f, p, i, j, k);
                        if within {
                            for a in comps.clone() {
                                self.fm[a][p] += f[a];
                            }
                        }
                    }
                }
            }
            self.touched.push((cols, rows, layers));
        }
    }

    fn step_rows(&mut self) -> Result<(), VolumeError> {
        let (c, s) = (&self.coef, &self.state);
        let (w, h, d) = (c.width(), c.height(), c.depth);
        let comps = VolumeState::components(c);
        let (kn, zn) = (c.layer.links.kn, c.layer.links.zn);
        if c.grouped.is_some() {
            for a in comps.clone() {
                self.y[a].par_chunks_mut(w).zip(s.u[a].par_chunks(w).zip(s.up[a].par_chunks(w))).for_each(
                    |(y, (u, up))| {
                        for i in 0..y.len() {
                            y[i] = law::potential(kn, zn, u[i], u[i] - up[i]);
                        }
                    },
                );
            }
        }
        let out: [Rows; 3] = std::array::from_fn(|a| Rows(self.next[a].as_mut_ptr()));
        let lout: [Rows; 3] = std::array::from_fn(|a| Rows(self.l_next[a].as_mut_ptr()));
        let (fm, y, isa) = (&self.fm, &self.y, self.isa);
        let reach = (0..h * d)
            .into_par_iter()
            .map_init(Vec::new, |scratch, r| {
                let (k, j) = (r / h, r % h);
                // SAFETY: row r is this task's alone
                let mut rows: [&mut [f32]; 3] =
                    std::array::from_fn(|a| if comps.contains(&a) { unsafe { out[a].row(r, w) } } else { &mut [][..] });
                let mut lrows: [&mut [f32]; 3] =
                    std::array::from_fn(
                        |a| if comps.contains(&a) { unsafe { lout[a].row(r, w) } } else { &mut [][..] },
                    );
                row_on(isa, c, s, fm, y, k, j, &mut rows, &mut lrows, scratch)
            })
            .try_reduce(|| [0.0f32; 3], |a, b| Ok(std::array::from_fn(|x| a[x].max(b[x]))))?;
        let s = &mut self.state;
        for a in comps {
            std::mem::swap(&mut s.up[a], &mut s.u[a]);
            std::mem::swap(&mut s.u[a], &mut self.next[a]);
            std::mem::swap(&mut s.l[a], &mut self.l_next[a]);
        }
        s.step += 1;
        s.reach = reach;
        Ok(())
    }
}

/// Add one class of the grouped form, `w·(S(i) − n·y_i)`, to the row's
/// link force (or set it, for the first class), over the row's interior.
#[inline(always)]
fn class(links: &mut [f32], first: bool, wgt: f32, n: f32, yc: &[f32], sum: impl Fn(usize) -> f32) {
    let w = links.len();
    if first {
        for i in 1..w - 1 {
            links[i] = wgt * (sum(i) - n * yc[i]);
        }
    } else {
        for i in 1..w - 1 {
            links[i] += wgt * (sum(i) - n * yc[i]);
        }
    }
}

/// The largest `|v − l0|` of a row.
fn reach_of(v: &[f32], l0: f32) -> f32 {
    v.iter().fold(0.0f32, |a, &x| a.max((x - l0).abs()))
}

/// [`row`] on the chosen instruction set. No fused multiply-add is written
/// and Rust never contracts `a * b + c`, so each gives the same bits; the
/// closures inside `row` are inlined into the `#[target_feature]` copies.
#[allow(clippy::too_many_arguments)]
fn row_on(
    isa: Isa,
    c: &VolumeCoefficients,
    s: &VolumeState,
    fm: &[Vec<f32>; 3],
    y: &[Vec<f32>; 3],
    k: usize,
    j: usize,
    out: &mut [&mut [f32]; 3],
    lout: &mut [&mut [f32]; 3],
    scratch: &mut Vec<f32>,
) -> Result<[f32; 3], VolumeError> {
    match isa {
        // SAFETY: `Isa::detect` only returns these when the CPU has the features
        #[cfg(target_arch = "x86_64")]
        Isa::Avx512 => unsafe { row_avx512(c, s, fm, y, k, j, out, lout, scratch) },
        #[cfg(target_arch = "x86_64")]
        Isa::Avx2 => unsafe { row_avx2(c, s, fm, y, k, j, out, lout, scratch) },
        _ => row(c, s, fm, y, k, j, out, lout, scratch),
    }
}

macro_rules! row_with_features {
    ($name:ident, $features:literal) => {
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = $features)]
        #[allow(clippy::too_many_arguments)]
        unsafe fn $name(
            c: &VolumeCoefficients,
            s: &VolumeState,
            fm: &[Vec<f32>; 3],
            y: &[Vec<f32>; 3],
            k: usize,
            j: usize,
            out: &mut [&mut [f32]; 3],
            lout: &mut [&mut [f32]; 3],
            scratch: &mut Vec<f32>,
        ) -> Result<[f32; 3], VolumeError> {
            row(c, s, fm, y, k, j, out, lout, scratch)
        }
    };
}
row_with_features!(row_avx512, "avx512f,avx512vl,avx512bw,avx512dq,avx2,fma");
row_with_features!(row_avx2, "avx2,fma");

/// Step row (j, k) of the block into `out` (u at n+1) and `lout` (L);
/// returns the row's largest `|u − L0|` per component. `scratch` holds
/// 3·W values, the task's own.
// (column loops index several arrays by the same i)
#[allow(clippy::too_many_arguments, clippy::needless_range_loop)]
#[inline(always)]
fn row(
    c: &VolumeCoefficients,
    s: &VolumeState,
    fm: &[Vec<f32>; 3],
    y: &[Vec<f32>; 3],
    k: usize,
    j: usize,
    out: &mut [&mut [f32]; 3],
    lout: &mut [&mut [f32]; 3],
    scratch: &mut Vec<f32>,
) -> Result<[f32; 3], VolumeError> {
    let (w, h) = (c.width(), c.height());
    let comps = VolumeState::components(c);
    let base = (k * h + j) * w;
    let fm_at = |p: usize| -> [f32; 3] { std::array::from_fn(|a| if comps.contains(&a) { fm[a][p] } else { 0.0 }) };
    let error = |i: usize, _component: usize, v: f32| VolumeError { step: s.step + 1, i, j, k, value: v };
    let mut put = |i: usize, v: [f32; 3], l: [f32; 3]| -> Result<(), VolumeError> {
        for a in comps.clone() {
            if !v[a].is_finite() {
                return Err(error(i, a, v[a]));
            }
            out[a][i] = v[a];
            lout[a][i] = l[a];
        }
        Ok(())
    };
    let reach = |out: &[&mut [f32]; 3]| -> [f32; 3] {
        std::array::from_fn(|a| if comps.contains(&a) { reach_of(out[a], VolumeState::l0(c, a)) } else { 0.0 })
    };
    // a row whose interior is grouped: every phyxel but the ends is
    // grouped (Grouped3::at depends on i only through the ends)
    let grouped = c.grouped.filter(|g| w >= 3 && g.at(1, j, k));
    let Some(g) = grouped else {
        for i in 0..w {
            let (v, l) = step::phyxel(c, s, fm_at(base + i), base + i, i, j, k);
            put(i, v, l)?;
        }
        return Ok(reach(out));
    };
    // the two end phyxels: grouped too unless they lie on a free face
    // (summed below from the row slices), else the reference's own code
    let ends = [0, w - 1];
    let grouped_end = ends.map(|i| g.at(i, j, k));
    for (&i, &grouped) in ends.iter().zip(&grouped_end) {
        if !grouped {
            let (v, l) = step::phyxel(c, s, fm_at(base + i), base + i, i, j, k);
            put(i, v, l)?;
        }
    }
    let (kn, zn) = (c.layer.links.kn, c.layer.links.zn);
    scratch.resize(4 * w, 0.0);
    let (forces, rest_row) = scratch.split_at_mut(3 * w);
    for a in comps.clone() {
        rest_row.fill(law::potential(kn, zn, VolumeState::l0(c, a), 0.0));
        let rest_row = &*rest_row;
        // the nine rows (dj, dk) around this one, as whole slices
        // (each exactly w long, so the class loops carry no bounds checks and vectorise)
        let row_of = |dj: i32, dk: i32| -> &[f32] {
            let r = match neighbour(c, 1, j, k, 0, dj, dk) {
                Neighbour3::Phyxel(n) => &y[a][n - 1..],
                // Absent cannot be met by a grouped row; both stand at rest
                Neighbour3::Rest | Neighbour3::Absent => rest_row,
            };
            &r[..w]
        };
        let links = &mut forces[a * w..][..w];
        let (yc, m) = (row_of(0, 0), g.mask);
        let mut first = true;
        let (rc, rn, rs) = (row_of(0, 0), row_of(1, 0), row_of(-1, 0));
        if m & AXIS != 0 {
            class(links, first, g.w[0], 4.0, yc, |i| (rc[i - 1] + rc[i + 1]) + (rn[i] + rs[i]));
            first = false;
        }
        if m & DIAGONAL != 0 {
            class(links, first, g.w[1], 4.0, yc, |i| (rn[i - 1] + rn[i + 1]) + (rs[i - 1] + rs[i + 1]));
            first = false;
        }
        if m & VERTICAL != 0 {
            // (zipped slices: with an index closure this one class kept its bounds checks)
            let (rb, rt) = (&row_of(0, -1)[1..w - 1], &row_of(0, 1)[1..w - 1]);
            let terms = links[1..w - 1].iter_mut().zip(rb.iter().zip(rt)).zip(&yc[1..w - 1]);
            let wv = g.w[2];
            if first {
                terms.for_each(|((l, (b, t)), y)| *l = wv * ((b + t) - 2.0 * y));
            } else {
                terms.for_each(|((l, (b, t)), y)| *l += wv * ((b + t) - 2.0 * y));
            }
            first = false;
        }
        if m & (VERTICAL_EDGES | CORNERS) != 0 {
            let (bc, bn, bs) = (row_of(0, -1), row_of(1, -1), row_of(-1, -1));
            let (tc, tn, ts) = (row_of(0, 1), row_of(1, 1), row_of(-1, 1));
            if m & VERTICAL_EDGES != 0 {
                class(links, first, g.w[3], 8.0, yc, |i| {
                    ((bc[i - 1] + bc[i + 1]) + (bn[i] + bs[i])) + ((tc[i - 1] + tc[i + 1]) + (tn[i] + ts[i]))
                });
                first = false;
            }
            if m & CORNERS != 0 {
                class(links, first, g.w[4], 8.0, yc, |i| {
                    ((bn[i - 1] + bn[i + 1]) + (bs[i - 1] + bs[i + 1]))
                        + ((tn[i - 1] + tn[i + 1]) + (ts[i - 1] + ts[i + 1]))
                });
            }
        }
    }
    // the grouped ends: Grouped3::force over the row slices, the few
    // neighbours beyond the row's ends looked up by the faces' rule
    for (&i, _) in ends.iter().zip(&grouped_end).filter(|e| *e.1) {
        for a in comps.clone() {
            let rest = law::potential(kn, zn, VolumeState::l0(c, a), 0.0);
            let yc = &y[a][base..base + w];
            let rows: [[Option<&[f32]>; 3]; 3] = std::array::from_fn(|dk| {
                std::array::from_fn(|dj| match neighbour(c, 1, j, k, 0, dj as i32 - 1, dk as i32 - 1) {
                    Neighbour3::Phyxel(n) => Some(&y[a][n - 1..n - 1 + w]),
                    Neighbour3::Rest | Neighbour3::Absent => None,
                })
            });
            forces[a * w + i] = g.force(yc[i], |di, dj, dk| {
                let x = i as i64 + di as i64;
                if (0..w as i64).contains(&x) {
                    rows[(dk + 1) as usize][(dj + 1) as usize].map_or(rest, |r| r[x as usize])
                } else {
                    match neighbour(c, i, j, k, di, dj, dk) {
                        Neighbour3::Phyxel(n) => y[a][n],
                        Neighbour3::Rest | Neighbour3::Absent => rest,
                    }
                }
            });
        }
        let p = base + i;
        let gr = step::ground_at(c, p, j * w + i);
        let l = step::rest(c, s, p, gr.threshold);
        let mut v = [0.0f32; 3];
        for a in comps.clone() {
            v[a] = law::integrate::<true>(s.u[a][p], s.up[a][p], l[a], gr, forces[a * w + i], fm[a][p]);
        }
        put(i, v, l)?;
    }
    // the ground and the integration: whole-row loops where the ground is
    // uniform and elastic (no plastic rest to move), phyxel by phyxel else
    let fields = &c.layer.fields;
    let uniform = !fields.ground_mapped() && c.z0.is_none() && c.mobile.is_none();
    let g0 = &c.layer.ground;
    if uniform {
        let gr = step::ground_at(c, base, j * w);
        // the rest displacements first (the plastic rule, phyxel by phyxel), then the integration in whole-row loops
        if g0.law == crate::model::GroundLaw::Plastic {
            for i in 1..w - 1 {
                let l = step::rest(c, s, base + i, gr.threshold);
                for a in comps.clone() {
                    lout[a][i] = l[a];
                }
            }
        } else {
            for a in comps.clone() {
                lout[a][1..w - 1].fill(VolumeState::l0(c, a));
            }
        }
        for a in comps.clone() {
            let (u, up, f, m) =
                (&s.u[a][base..][..w], &s.up[a][base..][..w], &forces[a * w..][..w], &fm[a][base..][..w]);
            let (o, lo) = (&mut out[a][..w], &lout[a][..w]);
            let mut bad = false;
            for i in 1..w - 1 {
                let v = law::integrate::<true>(u[i], up[i], lo[i], gr, f[i], m[i]);
                bad |= law::non_finite(v);
                o[i] = v;
            }
            if bad {
                let i = (1..w - 1).find(|&i| !o[i].is_finite()).unwrap_or(1);
                return Err(error(i, a, o[i]));
            }
        }
    } else {
        for i in 1..w - 1 {
            let p = base + i;
            let gr = step::ground_at(c, p, j * w + i);
            let l = step::rest(c, s, p, gr.threshold);
            let mut v = [0.0f32; 3];
            for a in comps.clone() {
                v[a] = law::integrate::<true>(s.u[a][p], s.up[a][p], l[a], gr, forces[a * w + i], fm[a][p]);
            }
            put(i, v, l)?;
        }
    }
    Ok(reach(out))
}

impl VolumeBackend for VolumeCpu {
    fn as_any(&self) -> &dyn std::any::Any {
        self
    }

    fn coefficients(&self) -> &VolumeCoefficients {
        &self.coef
    }
    fn set_markers(&mut self, markers: &[Marker]) {
        self.state.markers.update(markers, &self.coef.layer);
    }
    fn step(&mut self) -> Result<(), VolumeError> {
        let mode = crate::simulation::flush_subnormals();
        self.splat();
        let pool = self.pool.clone();
        let r = pool.install(|| self.step_rows());
        crate::simulation::restore_subnormals(mode);
        r?;
        if self.reactions.0 {
            state::reactions(&self.coef, &self.state, &mut self.reactions.1);
        }
        Ok(())
    }
    fn steps_done(&self) -> u64 {
        self.state.step
    }
    fn state(&self) -> &VolumeState {
        &self.state
    }
    fn reset(&mut self) {
        let fresh = VolumeState::at_rest(&self.coef);
        self.state = fresh;
        self.touched.clear();
        for f in self.fm.iter_mut() {
            f.fill(0.0);
        }
        self.reactions.1.clear();
    }
    fn set_displacement(&mut self, values: &[f32]) -> Result<(), crate::simulation::FieldMismatch> {
        self.state.set_displacement(&self.coef, values)
    }
    fn describe(&self) -> String {
        format!("volume cpu ({}, {} threads)", self.isa.name(), self.pool.current_num_threads())
    }
    fn set_reactions(&mut self, on: bool) {
        self.reactions = (on, Vec::new());
    }
    fn reactions(&self) -> &[VolumeReaction] {
        &self.reactions.1
    }
}
