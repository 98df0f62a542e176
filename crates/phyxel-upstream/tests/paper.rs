//! One check per paper preset (§8, Figs. 6 and 10–16): each asserts, with
//! numbers, the behaviour its figure shows. The bounds come from the model's
//! own coefficients, derived in the comments, not tuned until they pass.
//!
//! The checks run the presets' own models at their own 1 cm pitch (small
//! grids where the behaviour allows), with the markers the figure needs.
//!
//! A preset's description is a promise: each check names the presets it
//! holds to theirs in a `// promise:` line, and the last test here fails
//! when a built-in preset has no such check (here or in the session's
//! coupling tests).

use phyxel::markers::MarkerSource;
use phyxel::model::{presets, Model, Origin};
use phyxel::{Backend, Coefficients, CpuSimulation, Marker};

fn preset(name: &str) -> Model {
    presets::built_in(name).unwrap_or_else(|e| panic!("{e}"))
}

fn coef(m: &Model) -> Coefficients {
    Coefficients::new(m, &Origin::BuiltIn(m.name.clone())).unwrap_or_else(|e| panic!("{e}"))
}

fn deformation(sim: &impl Backend) -> Vec<f32> {
    let mut u = Vec::new();
    sim.read_deformation(&mut u);
    u
}

/// Step `n` times with the same markers.
fn hold(sim: &mut impl Backend, markers: &[Marker], n: usize) {
    let frames: Vec<&[Marker]> = vec![markers; n];
    for chunk in frames.chunks(64) {
        sim.step_many(chunk).unwrap();
    }
}

/// The phyxel (i, j) nearest a world point.
fn cell(c: &Coefficients, x: f32, y: f32) -> (usize, usize) {
    let p = &c.calibration;
    (((x - p.origin[0]) / p.pitch[0]) as usize, ((y - p.origin[1]) / p.pitch[1]) as usize)
}

fn mean(v: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = v.fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    s / n.max(1) as f64
}

fn std_dev(u: &[f32]) -> f64 {
    let m = mean(u.iter().map(|&x| x as f64));
    mean(u.iter().map(|&x| (x as f64 - m).powi(2))).sqrt()
}

// promise: smoke-coating
// §8.1, Fig. 10 — smoke coated: propagation spreads the imprint of the masses
// beyond where any of them ever touched.
#[test]
fn smoke_coating_spreads_beyond_the_masses() {
    let m = preset("smoke-coating");
    let scene = phyxel_upstream::scenes::resolve(m.upstream.as_deref().unwrap()).unwrap();
    let mut src = phyxel_upstream::run::Stepped::new(phyxel_upstream::Engine::new(&scene).unwrap());
    let c = coef(&m);
    let mut sim = CpuSimulation::new(c.clone());
    let (w, h) = (c.width(), c.height());
    // every phyxel some mass ever reached (within R of its centre)
    let mut touched = vec![false; w * h];
    let mut f = Vec::new();
    for n in 0..2500u64 {
        src.markers_at(n as f64 * c.tech, &mut f);
        for mk in &f {
            let r = mk.radius.unwrap_or(c.markers.radius);
            let (ci, cj) = cell(&c, mk.x, mk.y);
            let reach = (r / c.calibration.pitch[0]).ceil() as i64 + 1;
            for dj in -reach..=reach {
                for di in -reach..=reach {
                    let (i, j) = (ci as i64 + di, cj as i64 + dj);
                    if i < 0 || j < 0 || i >= w as i64 || j >= h as i64 {
                        continue;
                    }
                    let (dx, dy) = (c.calibration.x(i as usize) - mk.x, c.calibration.y(j as usize) - mk.y);
                    if dx * dx + dy * dy <= r * r {
                        touched[j as usize * w + i as usize] = true;
                    }
                }
            }
        }
        sim.set_markers(&f);
        sim.step().unwrap();
    }
    let u = deformation(&sim);
    // the ring of phyxels within 2 of the touched set, never touched themselves
    let near = |i: usize, j: usize| {
        (j.saturating_sub(2)..(j + 3).min(h)).any(|b| (i.saturating_sub(2)..(i + 3).min(w)).any(|a| touched[b * w + a]))
    };
    let inside = mean((0..w * h).filter(|&p| touched[p]).map(|p| u[p].abs() as f64));
    let ring = mean((0..w * h).filter(|&p| !touched[p] && near(p % w, p / w)).map(|p| u[p].abs() as f64));
    // A static imprint seen through the links decays as exp(−d/ℓ) beyond its
    // edge, ℓ = √(Kn·(1 + 2w)/K0) = √(0.06·2/0.002) ≈ 7.7 phyxels: 2 phyxels
    // out it keeps ~0.75 of its edge value, and the edge is about half the
    // mean inside, so the ring should hold ~35% of the inside's mean. Moving
    // masses leave less time to spread: we ask for 10%. Without links it is 0.
    eprintln!("smoke: inside {inside:.3e}, ring {ring:.3e} ({:.1}%)", 100.0 * ring / inside);
    assert!(inside > 1e-4, "the masses press the surface ({inside})");
    assert!(ring > 0.10 * inside, "the coating spreads around the masses: ring {ring:.2e} vs inside {inside:.2e}");
}

// promise: lake-boats
// §8.2, Fig. 11 — the lake: the coast reflects the waves back to where they
// started, where open water (absorbing edges) would not.
#[test]
fn lake_waves_reach_the_coast_and_come_back() {
    let with_coast = preset("lake-boats");
    let mut open = with_coast.clone();
    open.maps.mask = None;
    // a poke 0.56 m from the rocky shore on the right (x ≈ 2.38 m)
    let (px, py) = (1.82, 0.9);
    let d = 2.38 - px;
    let c = coef(&with_coast);
    let kn = c.links.kn as f64;
    // c = √(Kn·(1 + 2w)) phyxels per step (axis links weigh 1, diagonal 0.5)
    let speed = (kn * (1.0 + 2.0 * 0.5)).sqrt();
    let back = (2.0 * d as f64 / c.calibration.pitch[0] as f64 / speed).round() as usize;
    let probe = |m: &Model| {
        let c = coef(m);
        let mut sim = CpuSimulation::new(c.clone());
        let (i, j) = cell(&c, px, py);
        let p = j * c.width() + i;
        hold(&mut sim, &[Marker::new_3d(0, px, py, 0.03)], 30);
        let mut trace = Vec::new();
        for _ in 30..2 * back {
            sim.set_markers(&[]);
            sim.step().unwrap();
            trace.push(deformation(&sim)[p]);
        }
        trace
    };
    let (a, b) = (probe(&with_coast), probe(&open));
    // the echo window: the return time ±30% (the front is dispersive)
    let win = |t: &[f32]| {
        let (lo, hi) = ((0.7 * back as f64) as usize - 30, (1.3 * back as f64) as usize - 30);
        let (k, v) =
            t[lo..hi].iter().enumerate().fold((0, 0.0f32), |m, (k, &v)| if v.abs() > m.1 { (k, v.abs()) } else { m });
        (k + lo + 30, v)
    };
    let ((ta, echo), (_, none)) = (win(&a), win(&b));
    eprintln!("lake: return expected at step {back}, echo {echo:.3e} at {ta}, open water {none:.3e}");
    // A solid coast reflects with coefficient −1 (a fixed end), the absorbing
    // band with at most half the amplitude (a quarter of the energy, the core
    // test of the band): the echo must be at least twice the open water's.
    assert!(echo > 2.0 * none, "the coast sends the waves back: echo {echo:.2e}, open water {none:.2e}");
    assert!(echo > 1e-5, "an echo there is ({echo:.2e})");
}

// promise: axis-vs-diagonal
// Fig. 12 — the diagonal topology's front outruns the axis topology's.
#[test]
fn diagonal_front_outruns_the_axis_front() {
    let m = preset("axis-vs-diagonal");
    let variants = m.variants().unwrap();
    assert_eq!(variants.iter().map(|(l, _)| l.as_str()).collect::<Vec<_>>(), ["axis", "diagonal"]);
    let mut fronts = Vec::new();
    let steps = 150;
    for (label, vm) in &variants {
        let c = coef(vm);
        let mut sim = CpuSimulation::new(c.clone());
        let mut src = phyxel::pipeline::marker_source(vm, None).unwrap();
        let mut f = Vec::new();
        for n in 0..steps {
            src.markers_at(n as f64 * c.tech, &mut f);
            sim.set_markers(&f);
            sim.step().unwrap();
        }
        // the farthest phyxel along +x from the poke that moved by 1e-3 of the peak
        let u = deformation(&sim);
        let (ci, cj) = cell(&c, 0.96, 0.96);
        let w = c.width();
        let peak = u.iter().fold(0.0f32, |a, &x| a.max(x.abs()));
        let front = (ci..w).filter(|&i| u[cj * w + i].abs() > 1e-3 * peak).max().unwrap() - ci;
        eprintln!("{label}: front {front} phyxels after {steps} steps");
        fronts.push(front as f64);
    }
    // Along an axis the fastest waves of the axis lattice run at √Kn, those
    // of the diagonal lattice at √(2·w·Kn) (its dispersion ω² = 8·w·Kn·sin²(κ/2)
    // there): the ratio is √(2w) = √2 with w = 1.
    let ratio = fronts[1] / fronts[0];
    assert!((1.2..1.6).contains(&ratio), "diagonal / axis front = {ratio:.3}, expected √2 ≈ 1.41");
}

// promise: oil-painting
// Fig. 13 — the stochastic topology scatters a ring into an anisotropic,
// rough texture where the regular topology keeps it round and smooth.
#[test]
fn oil_painting_is_anisotropic_where_the_regular_topology_is_round() {
    let stochastic = preset("oil-painting").resized(129, 129);
    let mut regular = stochastic.clone();
    regular.neighbours.topology = regular.neighbours.base.unwrap();
    let asymmetry = |m: &Model| {
        let c = coef(m);
        let mut sim = CpuSimulation::new(c.clone());
        // the poke on the centre phyxel of an odd grid: the regular model is
        // then symmetric under the square's 8 rotations and mirrors
        let (ci, cj) = (c.width() / 2, c.height() / 2);
        let (x, y) = (c.calibration.x(ci), c.calibration.y(cj));
        hold(&mut sim, &[Marker::new_2d(0, x, y)], 20);
        hold(&mut sim, &[], 80);
        let u = deformation(&sim);
        let w = c.width() as i64;
        let at = |di: i64, dj: i64| u[((cj as i64 + dj) * w + ci as i64 + di) as usize] as f64;
        let r = ci as i64 - 1;
        type Symmetry = fn(i64, i64) -> (i64, i64);
        let maps: [Symmetry; 7] = [
            |a, b| (-a, b),
            |a, b| (a, -b),
            |a, b| (-a, -b),
            |a, b| (b, a),
            |a, b| (-b, a),
            |a, b| (b, -a),
            |a, b| (-b, -a),
        ];
        let (mut diff, mut norm) = (0.0, 0.0);
        for dj in -r..=r {
            for di in -r..=r {
                let v = at(di, dj);
                norm += v * v;
                for g in &maps {
                    let (a, b) = g(di, dj);
                    diff += (v - at(a, b)).powi(2);
                }
            }
        }
        diff / (7.0 * norm)
    };
    let (a, b) = (asymmetry(&stochastic), asymmetry(&regular));
    eprintln!("oil painting: asymmetry {a:.3e} stochastic, {b:.3e} regular");
    // The regular lattice and its poke are symmetric under the square's
    // rotations and mirrors: the field is too, but for float rounding in the
    // sums' order (~1e-7 relative). Links kept with p = 0.5 make each link's
    // stiffness vary by 100% (a Bernoulli's std/mean) and the local wave speed
    // by ~50%: after ~50 phyxels of travel the phases at mirrored points are
    // unrelated, and a field uncorrelated with its mirror image scores 2.
    // We ask a tenth of that.
    assert!(b < 1e-6, "the regular topology keeps the ring symmetric ({b:.2e})");
    assert!(a > 0.2, "the stochastic topology gives an anisotropic texture ({a:.3})");
}

// promise: oil-painting
// Its description: the marker sinks in, so the canvas starts calm — no
// plunge's waves scattered over the whole field in the first seconds.
#[test]
fn oil_painting_starts_calm() {
    let m = preset("oil-painting").resized(128, 128);
    let c = coef(&m);
    let mut sim = CpuSimulation::new(c.clone());
    let mut src = phyxel::pipeline::marker_source(&m, None).unwrap();
    let (w, h) = (c.width(), c.height());
    // the slope away from the marker's circle (radius 30 phyxels here), as the bump mode shades it
    let far_slope = |u: &[f32]| {
        let mut s = Vec::new();
        for j in 1..h - 1 {
            for i in 1..w - 1 {
                let r = ((i as f32 - 64.0).powi(2) + (j as f32 - 64.0).powi(2)).sqrt();
                if !(15.0..=45.0).contains(&r) {
                    let (gx, gy) = (u[j * w + i + 1] - u[j * w + i - 1], u[(j + 1) * w + i] - u[(j - 1) * w + i]);
                    s.push(0.25 * (gx * gx + gy * gy) as f64);
                }
            }
        }
        mean(s.into_iter()).sqrt()
    };
    let (mut early, mut late) = (0.0f64, 0.0f64);
    let mut f = Vec::new();
    for n in 1..=6000 {
        src.markers_at((n - 1) as f64 * c.tech, &mut f);
        sim.set_markers(&f);
        sim.step().unwrap();
        if n % 250 == 0 {
            let s = far_slope(&deformation(&sim));
            if n <= 2000 {
                early = early.max(s);
            } else if n > 4000 {
                late = late.max(s);
            }
        }
    }
    eprintln!("oil painting: far slope {early:.2e} in the first 2 s, {late:.2e} at 4–6 s");
    assert!(late > 0.0, "the marker paints");
    assert!(early < 2.0 * late, "the first seconds are rougher ({early:.2e}) than the settled canvas ({late:.2e})");
}

// promise: loose-soil-tracks
// §8.3, Fig. 14 — loose soil keeps the vehicles' tracks.
#[test]
fn loose_soil_keeps_the_vehicles_tracks() {
    let m = preset("loose-soil-tracks").resized(128, 128);
    let scene = phyxel_upstream::scenes::resolve(m.upstream.as_deref().unwrap()).unwrap();
    let mut src = phyxel_upstream::run::Stepped::new(phyxel_upstream::Engine::new(&scene).unwrap());
    let c = coef(&m);
    let mut sim = CpuSimulation::new(c.clone());
    let mut f = Vec::new();
    for n in 0..4000u64 {
        src.markers_at(n as f64 * c.tech, &mut f);
        sim.set_markers(&f);
        sim.step().unwrap();
    }
    // the tracks as the vehicles leave them, then 3 s on their own
    let before = deformation(&sim);
    hold(&mut sim, &[], 3000);
    let after = deformation(&sim);
    let deepest = before.iter().fold(0.0f32, |a, &x| a.min(x));
    let track: Vec<usize> = (0..before.len()).filter(|&p| before[p] < 0.5 * deepest).collect();
    let kept = mean(track.iter().map(|&p| (after[p] / before[p]) as f64));
    eprintln!("tracks: {} phyxels, deepest {deepest:.4}, kept {:.1}%", track.len(), 100.0 * kept);
    // With no links a phyxel feels only its ground: once the wheel is gone
    // it rises by at most the plastic threshold S = 2 mm. The tracks are
    // deeper than half the deepest (≥ 1.5 cm here), so each keeps at least
    // 1 − 2/15 ≈ 87% of its depth, and on average more.
    assert!(track.len() > 100, "the vehicles left tracks ({} phyxels)", track.len());
    assert!(deepest < -0.02, "the wheels sink in ({deepest})");
    assert!(kept > 0.87, "the tracks keep their depth: {:.1}%", 100.0 * kept);
}

/// A tooth dragged along a furrow through the sand preset's model, then
/// lifted out: the largest height step between axis neighbours after it
/// settles, and the furrow's depth.
fn dig(m: &Model) -> (f32, f32) {
    let c = coef(m);
    let mut sim = CpuSimulation::new(c.clone());
    let steps = 1200;
    for n in 0..steps {
        let x = 0.3 + 0.6 * n as f32 / steps as f32;
        sim.set_markers(&[Marker::new_3d(0, x, 0.64, 0.06).with_radius(0.08)]);
        sim.step().unwrap();
    }
    hold(&mut sim, &[], 3000);
    let z = sim.heights();
    let w = c.width();
    let mut steep = 0.0f32;
    for j in 1..c.height() - 1 {
        for i in 1..w - 1 {
            let p = j * w + i;
            steep = steep.max((z[p + 1] - z[p]).abs()).max((z[p + w] - z[p]).abs());
        }
    }
    let (ci, cj) = cell(&c, 0.6, 0.64);
    (steep, -deformation(&sim)[cj * w + ci])
}

// promise: sandy-terrain
// §8.3 — dug sand: the walls slump to the slope threshold, the furrow stays.
#[test]
fn sand_walls_slump_to_the_slope_threshold() {
    let sand = preset("sandy-terrain").resized(128, 128);
    let s = sand.neighbours.slope_threshold;
    let mut rigid = sand.clone();
    rigid.neighbours.topology = phyxel::model::TopologyKind::None;
    let ((steep, depth), (wall, rigid_depth)) = (dig(&sand), dig(&rigid));
    eprintln!("sand: steepest step {steep:.4} (s = {s}), depth {depth:.4}; without links {wall:.4}, {rigid_depth:.4}");
    // Beyond the threshold s the links pull a step back towards s; the
    // plastic ground holds at most K0·S = 0.05 × 1 mm against them, which a
    // link of Kn = 0.1 balances at 0.5 mm beyond s: steps stay below
    // s + 0.5 mm = 4.5 mm. We allow 1.5·s for the diagonal links' share.
    assert!(steep < 1.5 * s, "the walls slump to the angle of repose: steepest {steep:.4} vs s = {s}");
    // The tooth (R 8 cm, centre 6 cm up) cuts a spherical furrow 2 cm deep
    // whose rim is 5.3 cm from its axis: the last phyxel inside the rim sits
    // ≥ 7.5 mm below the first outside. Without links that wall stands.
    assert!(wall > 1.5 * s, "without links the walls would stand ({wall:.4})");
    // and the furrow stays: sand flows in from the walls, but plastically
    assert!(depth > 0.25 * rigid_depth, "the furrow stays dug: {depth:.4} of {rigid_depth:.4}");
}

// promise: terrain-generation
// §8.4 — terrain generation: the waves a marker raises leave permanent
// marks far from where it touched.
#[test]
fn terrain_waves_leave_permanent_marks() {
    let plastic = preset("terrain-generation").resized(128, 128);
    let mut elastic = plastic.clone();
    elastic.ground.law = phyxel::model::GroundLaw::ViscoElastic;
    let marks = |m: &Model| {
        let c = coef(m);
        let mut sim = CpuSimulation::new(c.clone());
        let (x, y) = (0.64, 0.64);
        hold(&mut sim, &[Marker::new_2d(0, x, y)], 100);
        hold(&mut sim, &[], 4000);
        let u1 = deformation(&sim);
        hold(&mut sim, &[], 2000);
        let u2 = deformation(&sim);
        // phyxels beyond R + 5 phyxels from the poke: touched only by the waves
        let w = c.width();
        let far = (c.markers.radius / c.calibration.pitch[0]) as f64 + 5.0;
        let (ci, cj) = cell(&c, x, y);
        let ring: Vec<usize> = (0..u1.len())
            .filter(|&p| (((p % w) as f64 - ci as f64).powi(2) + ((p / w) as f64 - cj as f64).powi(2)).sqrt() > far)
            .collect();
        let level = mean(ring.iter().map(|&p| u2[p].abs() as f64));
        let drift = mean(ring.iter().map(|&p| (u2[p] - u1[p]).abs() as f64));
        (level, drift)
    };
    let ((level, drift), (elastic_level, _)) = (marks(&plastic), marks(&elastic));
    eprintln!("terrain: marks {level:.3e} (drift {drift:.3e} over 2 s), elastic {elastic_level:.3e}");
    // An elastic ground pulls every phyxel back with K0 = 0.005 per step and
    // Z0 damps it: after 6000 steps the waves have gone. Where the plastic
    // ground yielded (the wave beyond S = 1 cm) the rest length moved and
    // stays: the marks are still there, and no longer moving.
    assert!(level > 10.0 * elastic_level, "marks stay on plastic ground: {level:.2e} vs {elastic_level:.2e}");
    assert!(level > 1e-3, "the marks are visible ({level:.2e} m)");
    assert!(drift < 0.05 * level, "the marks are permanent: they moved {drift:.2e} in 2 s");
}

/// The print a foot leaves in a sediment: lowered over 1 s from touching
/// the surface to its centre `zc` above it (as the creature settles), held
/// for 1 s, then lifted for 1.5 s.
fn fossil(m: &Model, zc: f32) -> f32 {
    let m = m.resized(48, 48);
    let c = coef(&m);
    let mut sim = CpuSimulation::new(c.clone());
    let (x, y) = (0.245, 0.245);
    let r = c.markers.radius;
    for n in 0..1000 {
        let z = r + (zc - r) * n as f32 / 1000.0;
        sim.set_markers(&[Marker::new_3d(0, x, y, z)]);
        sim.step().unwrap();
    }
    hold(&mut sim, &[Marker::new_3d(0, x, y, zc)], 1000);
    hold(&mut sim, &[], 1500);
    let (i, j) = cell(&c, x, y);
    -deformation(&sim)[j * c.width() + i]
}

// promise: fossil-soft, fossil-hard
// §8.4, Figs. 15–16 — the same creature prints shallower in hard sediment.
#[test]
fn hard_fossil_is_shallower_than_soft() {
    let (soft, hard) = (preset("fossil-soft"), preset("fossil-hard"));
    assert_eq!(soft.upstream.as_deref(), Some("creature"));
    // the creature's body rests on a floor 5 cm up, its markers of R = 8 cm:
    // it sinks D = 3 cm into the sediment, whatever the sediment
    let (zc, r) = (0.05f32, soft.markers.radius);
    let depth = r - zc;
    // Under a still marker the plastic ground yields until the marker's push
    // Km·overlap equals the most the ground returns, K0·S: the phyxel stops
    // K0·S/Km above the body's depth. Lifted, it springs back by S.
    let expect = |m: &Model| {
        let c = coef(m);
        depth - c.ground.k0 * c.ground.threshold / c.markers.km - c.ground.threshold
    };
    let (ds, dh) = (fossil(&soft, zc), fossil(&hard, zc));
    let (es, eh) = (expect(&soft), expect(&hard));
    eprintln!("fossils: soft {ds:.4} (expected {es:.4}), hard {dh:.4} (expected {eh:.4}), ratio {:.3}", dh / ds);
    assert!((ds - es).abs() < 0.1 * es, "soft print {ds:.4} vs D − K0·S/Km − S = {es:.4}");
    assert!((dh - eh).abs() < 0.1 * eh, "hard print {dh:.4} vs D − K0·S/Km − S = {eh:.4}");
    // the stated factor: the hard print about a third as deep (0.36)
    let factor = eh / es;
    assert!((dh / ds - factor).abs() < 0.15 * factor, "hard/soft = {:.3}, expected {factor:.3}", dh / ds);
}

// promise: quantisation
// §4.2.5, Fig. 6 — 8-bit storage leaves a noisy balance state; float32 none.
#[test]
fn eight_bit_storage_is_noisy_at_rest_and_float32_is_not() {
    let m = preset("quantisation").resized(96, 96);
    let variants = m.variants().unwrap();
    let c8 = coef(&variants[0].1);
    let q = c8.quantiser.expect("the first variant stores 8 bits");
    let mut noise = Vec::new();
    for (label, vm) in &variants {
        let c = coef(vm);
        let mut sim = CpuSimulation::new(c.clone());
        let mut src = phyxel::pipeline::marker_source(vm, None).unwrap();
        let mut f = Vec::new();
        // the marker stirs for 2 s (its path stops), then 10 s at rest
        for n in 0..12000u64 {
            src.markers_at(n as f64 * c.tech, &mut f);
            sim.set_markers(&f);
            sim.step().unwrap();
        }
        let sd = std_dev(&deformation(&sim));
        eprintln!("{label}: std of u at rest {sd:.3e} = {:.3} levels", sd / q.step as f64);
        noise.push(sd / q.step as f64);
    }
    // float32: the ground's viscosity Z0 = 0.002 per step damps amplitudes by
    // e every 1000 steps, so 10 s after a stir of ~1 mm they are ~e⁻¹⁰ of it,
    // ~45 nm, under a thousandth of a level (78 µm); we allow a hundredth.
    assert!(noise[1] < 1e-2, "float32 returns to rest: {:.2e} levels", noise[1]);
    // 8 bits: a phyxel stops once the force on it falls below half a level
    // per step; with K0 = 0.002 that leaves it anywhere within 1/(2·K0) = 250
    // levels of rest, as the waves left it. The waves were several levels
    // high: the balance state keeps at least a level of noise.
    assert!(noise[0] > 1.0, "8-bit storage leaves noise at rest: {:.3} levels", noise[0]);
}

// promise: pinscreen
// Alexeïeff's pinscreen — each pin is pushed to the tool's sphere and springs back.
#[test]
fn pins_follow_the_tools_sphere_and_spring_back() {
    let m = preset("pinscreen").resized(64, 64);
    let c = coef(&m);
    let mut sim = CpuSimulation::new(c.clone());
    let (x, y) = (c.calibration.x(32), c.calibration.y(32));
    let (r, zc) = (c.markers.radius, c.markers.height_2d);
    hold(&mut sim, &[Marker::new_2d(0, x, y)], 400);
    let u = deformation(&sim);
    let w = c.width();
    // under the tool a pin's tip is where the sphere's lower surface is,
    // short of it by what its ground spring asks of the marker's: the
    // force balance K0·|z| = Km·(R − d) leaves R − d = K0·|z| / Km
    let (k0, km) = (c.ground.k0, c.markers.km);
    let (mut pressed, mut worst) = (0, 0.0f32);
    for j in 0..c.height() {
        for i in 0..w {
            let (dx, dy) = (c.calibration.x(i) - x, c.calibration.y(j) - y);
            let h2 = r * r - dx * dx - dy * dy;
            let sphere = zc - h2.max(0.0).sqrt();
            if h2 > 0.0 && sphere < -0.005 {
                pressed += 1;
                let z = u[j * w + i];
                let allowed = 1.5 * k0 / km * sphere.abs() + 5e-4;
                worst = worst.max((z - sphere).abs() - allowed);
                assert!(
                    (z - sphere).abs() <= allowed,
                    "pin ({i}, {j}) at {z}, the sphere at {sphere} (allowed {allowed})"
                );
            }
        }
    }
    eprintln!("pinscreen: {pressed} pins on the sphere, the worst {worst:.2e} inside its allowance");
    assert!(pressed > 100, "the tool presses {pressed} pins");
    // the tool leaves: every pin is back within 0.1% of the deepest press
    hold(&mut sim, &[], 600);
    let deepest = (zc - r).abs();
    let back = deformation(&sim).iter().fold(0.0f32, |a, &v| a.max(v.abs()));
    assert!(back < 1e-3 * deepest, "the pins kept {back} of a {deepest} press");
}

/// The root mean square of a field over the phyxels `keep` selects.
fn rms(c: &Coefficients, u: &[f32], keep: impl Fn(usize, usize) -> bool) -> f64 {
    let w = c.width();
    mean((0..u.len()).filter(|&p| keep(p % w, p / w)).map(|p| (u[p] as f64).powi(2))).sqrt()
}

// promise: ripples
// Ripples on open water — both hulls ring the surface, their rings reach
// the edges and leave through the absorbing band instead of coming back.
#[test]
fn ripples_ring_from_both_hulls_and_leave_through_the_absorbing_edges() {
    let m = preset("ripples").resized(128, 128);
    let run = |m: &Model, paths: std::ops::Range<usize>| -> (Coefficients, Vec<f32>, Vec<f32>) {
        let mut m = m.clone();
        m.paths = m.paths[paths].to_vec();
        let c = coef(&m);
        let mut sim = CpuSimulation::new(c.clone());
        let mut src = phyxel::pipeline::marker_source(&m, None).unwrap();
        let mut f = Vec::new();
        for n in 0..2000 {
            src.markers_at(n as f64 * c.tech, &mut f);
            sim.set_markers(&f);
            sim.step().unwrap();
        }
        let ringing = deformation(&sim);
        hold(&mut sim, &[], 1500);
        (c, ringing, deformation(&sim))
    };
    let band = m.boundary.band;
    let (c, ringing, after) = run(&m, 0..2);
    let w = c.width();
    let in_band = |i: usize, j: usize| i.min(j).min(w - 1 - i).min(w - 1 - j) < band;
    let (edge, all) = (rms(&c, &ringing, in_band), rms(&c, &ringing, |_, _| true));
    eprintln!("ripples: rms {all:.2e} over the surface, {edge:.2e} in the band");
    assert!(edge > 0.02 * all, "the rings reach the edges ({edge:.2e} of {all:.2e})");
    // each hull rings on its own
    for (k, name) in [(0..1, "the circling hull"), (1..2, "the Lissajous hull")] {
        let (c1, u1, _) = run(&m, k);
        let ring = rms(&c1, &u1, |_, _| true);
        assert!(ring > 0.2 * all, "{name} rings the surface ({ring:.2e} of {all:.2e})");
    }
    // once the hulls are gone, the absorbing edges keep a fraction of what
    // fixed edges (which reflect every wave) keep
    let mut fixed = m.clone();
    fixed.boundary.edge = phyxel::model::Edge::Fixed;
    let (_, _, kept_fixed) = run(&fixed, 0..2);
    let (a, f) = (rms(&c, &after, |_, _| true), rms(&c, &kept_fixed, |_, _| true));
    eprintln!("ripples: 1.5 s after the hulls left: rms {a:.2e} absorbing, {f:.2e} fixed");
    assert!(a < 0.5 * f, "the waves leave through the absorbing edges ({a:.2e} against {f:.2e} with fixed edges)");
}

// promise: wide-waves
// Waves on a torus — the wave leaving one side comes back on the other.
#[test]
fn wide_waves_leave_one_side_and_come_back_on_the_other() {
    let m = preset("wide-waves").resized(96, 96);
    let poke = |m: &Model| -> (Coefficients, Vec<f32>) {
        let c = coef(m);
        let mut sim = CpuSimulation::new(c.clone());
        let (x, y) = (c.calibration.x(8), c.calibration.y(48));
        hold(&mut sim, &[Marker::new_2d(0, x, y)], 10);
        hold(&mut sim, &[], 20);
        (c, deformation(&sim))
    };
    let (c, torus) = poke(&m);
    let mut fixed = m.clone();
    fixed.boundary.edge = phyxel::model::Edge::Fixed;
    let (_, walled) = poke(&fixed);
    let w = c.width();
    let peak = torus.iter().fold(0.0f32, |a, &v| a.max(v.abs()));
    // 12 phyxels beyond the west edge is 20 from the poke through the wrap,
    // 76 across the grid; the fastest long waves run at √(Kn·Σ w·di²/2) =
    // √(0.08·34/2) ≈ 1.2 phyxels per step, so after 30 steps only the
    // torus has a wave there
    let across = |u: &[f32]| (40..56).map(|j| u[j * w + (w - 12)].abs()).fold(0.0f32, f32::max);
    let (t, f) = (across(&torus), across(&walled));
    eprintln!("wide waves: beyond the west edge {t:.2e} on the torus, {f:.2e} walled (peak {peak:.2e})");
    assert!(t > 1e-3 * peak, "the wave comes back on the east side ({t:.2e}, peak {peak:.2e})");
    assert!(f < 1e-3 * t, "without the wrap nothing is there yet ({f:.2e})");
}

// promise: bench
// The paper's benchmark configuration (Table 1), as its description lists it.
#[test]
fn bench_is_the_papers_table_1_configuration() {
    let m = preset("bench");
    let c = coef(&m);
    assert_eq!(m.grid.size, [1100, 1100]);
    assert_eq!(m.neighbours.topology, phyxel::model::TopologyKind::Moore);
    assert!(c.links.kn > 0.0 && c.links.zn > 0.0, "visco-elastic links");
    assert_eq!(m.ground.law, phyxel::model::GroundLaw::Plastic);
    assert!((c.markers.radius / c.calibration.pitch[0] - 10.0).abs() < 1e-3, "markers of radius 10 phyxels");
    assert!(c.stability().is_stable());
}

/// Every built-in preset's description, a coat's or a volume's, is held to by a
/// check that names it in a `// promise:` line, here, in the session's coupling
/// and sound tests, or in the volumes' tests.
#[test]
fn every_preset_has_a_check_of_its_promise() {
    let sources = [
        include_str!("paper.rs"),
        include_str!("../../phyxel-session/tests/coupling.rs"),
        include_str!("../../phyxel-session/tests/sound.rs"),
        include_str!("../../phyxel/tests/volume_presets.rs"),
    ];
    let promised: Vec<&str> = sources
        .iter()
        .flat_map(|s| s.lines())
        .filter_map(|l| l.trim().strip_prefix("// promise: "))
        .flat_map(|l| l.split(',').map(str::trim))
        .collect();
    let missing: Vec<&str> =
        presets::BUILT_IN.iter().chain(presets::VOLUMES).map(|(n, _)| *n).filter(|n| !promised.contains(n)).collect();
    assert!(missing.is_empty(), "presets whose description no check holds them to: {missing:?}");
}
