//! The physical properties the paper claims, checked on small grids.
//! Each bound says where it comes from.

use crate::common;

use common::*;
use phyxel::{Backend, CpuSimulation, Marker};

/// Paper Fig. 6: with no marker, float32 keeps the rest state exactly, bit
/// for bit, for 10,000 steps — for every built-in preset, with a non-zero
/// rest length so that nothing cancels by luck.
#[test]
fn rest_state_stays_exactly_at_rest() {
    for (name, _) in phyxel::model::presets::BUILT_IN {
        let mut m = phyxel::model::presets::built_in(name).unwrap().resized(40, 40);
        m.paths.clear();
        m.maps.relief = None; // a relief is a starting shape, not the rest
        m.ground.rest_length = 0.37;
        let mut sim = cpu(&m);
        let frames: Vec<&[Marker]> = vec![&[]; 10_000];
        sim.step_many(&frames).unwrap();
        assert!(sim.heights().iter().all(|&z| z.to_bits() == 0.37f32.to_bits()), "{name}: rest state drifted");
        assert!(sim.previous_heights().iter().all(|&z| z.to_bits() == 0.37f32.to_bits()), "{name}");
        assert!(sim.rest_lengths().iter().all(|&z| z.to_bits() == 0.37f32.to_bits()), "{name}");
    }
}

/// Paper Fig. 12: the same pulse spreads faster through diagonal links than
/// through axis links (a diagonal link spans √2 phyxels per hop).
#[test]
fn diagonal_topology_spreads_faster_than_axis() {
    let reach = |topology: &str| {
        let m = water(81, 81, topology, "fixed", 0.0);
        let mut sim = cpu(&m);
        pulse(&mut sim, 40.5, 40.5, 4, 26);
        let u = deformation(&sim);
        let a = amplitude(&u);
        // the farthest phyxel (Euclidean) the front has reached
        (0..81 * 81)
            .filter(|&p| u[p].abs() > 1e-3 * a)
            .map(|p| (((p % 81) as f32 - 40.0).powi(2) + ((p / 81) as f32 - 40.0).powi(2)).sqrt())
            .fold(0.0f32, f32::max)
    };
    let (axis, diagonal) = (reach("axis"), reach("diagonal"));
    eprintln!("front after 30 steps: axis {axis:.1}, diagonal {diagonal:.1} phyxels");
    // √2 per hop against 1: well over 1.2 times as far
    assert!(diagonal > 1.2 * axis, "diagonal front {diagonal} vs axis front {axis}");
}

fn imprint_after_leaving(law: &str) -> (f32, f32) {
    let m = model(&format!(
        r#"
        [grid]
        size = [32, 32]
        [time]
        step = 1.0
        [ground]
        law = "{law}"
        stiffness = 0.05
        viscosity = 0.3
        threshold = 0.05
        [neighbours]
        topology = "none"
        [markers]
        radius = 5.0
        stiffness = 0.2
        viscosity = 0.3
        "#
    ));
    let mut sim = cpu(&m);
    let c = 16 * 32 + 16;
    pulse(&mut sim, 16.5, 16.5, 300, 0);
    let depth = sim.heights()[c];
    pulse(&mut sim, 0.0, 0.0, 0, 2000);
    (depth, sim.heights()[c])
}

/// Paper §8.3: a plastic ground keeps the track: 2,000 steps after the marker
/// left, at least 90% of the depth stays (only the elastic play S = 0.05 of a
/// ≈ 4 deep imprint can spring back, ≈ 1%); an elastic ground recovers (its
/// damped oscillator, K0 = 0.05 and Z0 = 0.3, decays by orders of magnitude
/// in 2,000 steps, far below the 5% bound).
#[test]
fn plastic_ground_keeps_tracks_elastic_recovers() {
    let (d, after) = imprint_after_leaving("plastic");
    eprintln!("plastic: depth {d:.3}, 2000 steps later {after:.3}");
    assert!(d < -1.0, "the marker should press the ground down, got {d}");
    assert!(after / d >= 0.9, "plastic kept {after} of {d}");
    let (d, after) = imprint_after_leaving("visco-elastic");
    assert!(d < -0.1, "{d}");
    assert!((after / d).abs() < 0.05, "elastic kept {after} of {d}");
}

/// The marker interaction has a distance threshold: after one step from
/// rest, no phyxel farther than R from the marker (in the flattened metric)
/// has moved, and every one well inside has.
#[test]
fn no_force_outside_the_marker_radius() {
    let m = model(
        r#"
        [grid]
        size = [40, 30]
        [time]
        step = 1.0
        [ground]
        stiffness = 0.01
        [neighbours]
        topology = "moore"
        stiffness = 0.2
        [markers]
        radius = 6.3
        stiffness = 0.5
        flattening = 0.6
        height_offset = 1.5
        "#,
    );
    let mut sim = cpu(&m);
    let (px, py, pz) = (17.3f32, 12.8f32, 1.5f32);
    sim.set_markers(&[Marker::new_2d(1, px, py)]);
    sim.step().unwrap();
    let z = sim.heights();
    for j in 0..30 {
        for i in 0..40 {
            let (dx, dy) = ((i as f64 + 0.5) - px as f64, (j as f64 + 0.5) - py as f64);
            let d = (dx * dx + dy * dy + (pz as f64 / 0.6).powi(2)).sqrt();
            let moved = z[j * 40 + i] != 0.0;
            if d > 6.3 + 1e-4 {
                assert!(!moved, "phyxel ({i}, {j}) at distance {d} moved");
            } else if d < 6.3 - 1e-3 {
                assert!(moved, "phyxel ({i}, {j}) at distance {d} did not move");
            }
        }
    }
}

/// Paper §7.1: as Km grows the imprint becomes the marker's sphere. With
/// Km = 2.5 against K0 = 0.005, equilibrium leaves the tip K0·|u|/Km ≤ 0.2%
/// of R inside the sphere; 2% of R is the claim.
#[test]
fn stiff_marker_imprints_its_sphere() {
    let m = model(
        r#"
        [grid]
        size = [48, 48]
        [time]
        step = 1.0
        [ground]
        stiffness = 0.005
        viscosity = 0.2
        [neighbours]
        topology = "none"
        [markers]
        radius = 10.0
        stiffness = 2.5
        viscosity = 0.5
        "#,
    );
    let mut sim = cpu(&m);
    let (px, py) = (24.0f32, 24.0f32);
    pulse(&mut sim, px, py, 3000, 0);
    let u = deformation(&sim);
    let r = 10.0f32;
    let mut worst = 0.0f32;
    for j in 0..48 {
        for i in 0..48 {
            let rho2 = (i as f32 + 0.5 - px).powi(2) + (j as f32 + 0.5 - py).powi(2);
            let sphere = if rho2 < r * r { -(r * r - rho2).sqrt() } else { 0.0 };
            worst = worst.max((u[j * 48 + i] - sphere).abs());
        }
    }
    eprintln!("largest distance of the imprint from the sphere: {worst:.4} (R = {r})");
    assert!(worst <= 0.02 * r, "imprint differs from the sphere by {worst} (R = {r})");
}

/// With viscosity the energy of a pulse decays; without, the explicit
/// scheme (inside its stability margin) keeps it bounded.
#[test]
fn damped_energy_decays_undamped_stays_bounded() {
    for (damping, check) in [(0.02, true), (0.0, false)] {
        let m = water(48, 48, "moore", "fixed", damping);
        let mut sim = cpu(&m);
        pulse(&mut sim, 24.0, 24.0, 10, 0);
        let e0 = energy(&sim, |_, _| true);
        let mut peak = e0;
        for _ in 0..50 {
            pulse(&mut sim, 0.0, 0.0, 0, 100);
            peak = peak.max(energy(&sim, |_, _| true));
        }
        let e1 = energy(&sim, |_, _| true);
        eprintln!("damping {damping}: energy {e0:.4e} → {e1:.4e}, peak {peak:.4e}");
        if check {
            assert!(e1 < 1e-3 * e0, "damped energy went from {e0} to {e1}");
        } else {
            // no growth: the discrete energy oscillates within a few percent
            assert!(peak < 1.5 * e0 && e1 > 0.5 * e0, "undamped energy {e0} → {e1}, peak {peak}");
        }
    }
}

/// A symmetric input gives a symmetric field (mirror in x, in y, and the
/// diagonal), to rounding.
#[test]
fn symmetric_input_gives_symmetric_field() {
    let m = water(40, 40, "moore", "fixed", 0.01);
    let mut sim = cpu(&m);
    pulse(&mut sim, 20.0, 20.0, 20, 40);
    let u = deformation(&sim);
    let a = amplitude(&u);
    assert!(a > 0.0);
    for j in 0..40 {
        for i in 0..40 {
            let v = u[j * 40 + i];
            for w in [u[j * 40 + (39 - i)], u[(39 - j) * 40 + i], u[i * 40 + j]] {
                assert!((v - w).abs() <= 1e-5 * a, "asymmetry at ({i}, {j}): {v} vs {w}");
            }
        }
    }
}

/// Determinism: 1 and 2 threads, blocked or single steps, and a small
/// grid stepped on the calling thread or on the pool's give the same bits.
#[test]
fn thread_count_and_blocking_do_not_change_bits() {
    for name in ["ripples", "sandy-terrain", "oil-painting", "wide-waves", "loose-soil-tracks"] {
        let m = phyxel::model::presets::built_in(name).unwrap().resized(96, 80);
        let run = |threads: usize, block: usize| {
            let mut sim = CpuSimulation::with_threads(coef(&m), Some(threads));
            sim.set_block_steps(block);
            // the first run on the calling thread, the others on the pool's
            sim.set_inline(threads == 1 && block == 1);
            // the presets' paths, or random walks for those driven by a scene
            let frames = phyxel::pipeline::scripted_frames(&m, 300);
            let refs: Vec<&[Marker]> = frames.iter().map(Vec::as_slice).collect();
            sim.step_many(&refs).unwrap();
            (sim.heights().to_vec(), sim.rest_lengths().to_vec())
        };
        let one = run(1, 1);
        assert!(amplitude(&one.0) > 0.0, "{name}: nothing happened");
        for (t, b) in [(2, 1), (1, 8), (2, 8), (2, 5)] {
            let other = run(t, b);
            assert!(
                one.0.iter().zip(&other.0).all(|(a, b)| a.to_bits() == b.to_bits()),
                "{name}: {t} threads, blocks of {b}"
            );
            assert!(
                one.1.iter().zip(&other.1).all(|(a, b)| a.to_bits() == b.to_bits()),
                "{name}: rest lengths, {t} threads"
            );
        }
    }
}

/// Determinism with crowds: many overlapping markers crossing the edges of
/// every band partition (bands of 10 rows for single steps, halves for
/// blocks) sum to the same bits whatever the threads and blocks.
#[test]
fn overlapping_markers_across_bands_do_not_change_bits() {
    let mut m = phyxel::model::presets::built_in("loose-soil-tracks").unwrap().resized(96, 80);
    let e = m.grid.extent();
    let r = 7.0 * m.grid.pitch()[0];
    m.paths =
        (0..60).map(|k| phyxel::markers::script::PathSpec::random_walk(k, [[0.0, 0.0], e], 0.3 * e[0], r)).collect();
    let frames = phyxel::pipeline::scripted_frames(&m, 120);
    let refs: Vec<&[Marker]> = frames.iter().map(Vec::as_slice).collect();
    let run = |threads: usize, block: usize| {
        let mut sim = CpuSimulation::with_threads(coef(&m), Some(threads));
        sim.set_block_steps(block);
        sim.set_inline(threads == 1 && block == 1);
        sim.step_many(&refs).unwrap();
        sim.heights().to_vec()
    };
    let one = run(1, 1);
    assert!(amplitude(&one) > 0.0, "nothing happened");
    for (t, b) in [(2, 1), (3, 1), (2, 16), (3, 7)] {
        let other = run(t, b);
        assert!(one.iter().zip(&other).all(|(a, b)| a.to_bits() == b.to_bits()), "{t} threads, blocks of {b}");
    }
    // single steps and blocks in turn on one simulation (their bands differ)
    let mut sim = CpuSimulation::with_threads(coef(&m), Some(2));
    for (k, chunk) in refs.chunks(20).enumerate() {
        if k % 2 == 0 {
            for f in chunk {
                sim.set_markers(f);
                sim.step().unwrap();
            }
        } else {
            sim.step_many(chunk).unwrap();
        }
    }
    assert!(one.iter().zip(sim.heights()).all(|(a, b)| a.to_bits() == b.to_bits()), "steps and blocks in turn");
}

/// A solid phyxel (mask 0) never moves, and reflects waves.
#[test]
fn solid_mask_phyxels_never_move() {
    let dir = std::env::temp_dir().join(format!("phyxel-mask-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    // a 32×32 mask: a solid square "island" in the middle (rows 10–21 from the top)
    let img = image::GrayImage::from_fn(32, 32, |x, y| {
        image::Luma([if (10..22).contains(&x) && (10..22).contains(&y) { 0 } else { 255 }])
    });
    img.save(dir.join("island.png")).unwrap();
    let text = r#"
        [grid]
        size = [32, 32]
        [time]
        step = 1.0
        [ground]
        stiffness = 0.001
        viscosity = 0.001
        rest_length = 0.5
        [neighbours]
        stiffness = 0.25
        [markers]
        radius = 3.0
        stiffness = 0.5
        [maps]
        mask = "island.png"
        [[path]]
        kind = "circle"
        center = [16.0, 16.0]
        amplitude = [11.0, 11.0]
        speed = 0.2
        "#;
    let file = dir.join("island.toml");
    std::fs::write(&file, text).unwrap();
    let m = phyxel::Model::from_file(&file).unwrap();
    let c = phyxel::Coefficients::new(&m, &phyxel::model::Origin::File(file)).unwrap();
    let mobile = c.fields.mobile.clone().expect("the mask is loaded");
    assert_eq!(mobile.iter().filter(|&&v| v == 0.0).count(), 144);
    let mut sim = CpuSimulation::new(c);
    let mut moved_elsewhere = false;
    for frame in phyxel::pipeline::path_frames(&m, 400) {
        sim.set_markers(&frame);
        sim.step().unwrap();
        let z = sim.heights();
        for (p, &mob) in mobile.iter().enumerate() {
            if mob == 0.0 {
                assert_eq!(z[p], 0.5, "solid phyxel {p} moved");
            } else if z[p] != 0.5 {
                moved_elsewhere = true;
            }
        }
    }
    assert!(moved_elsewhere);
    std::fs::remove_dir_all(&dir).ok();
}

/// An absorbing band lets waves leave: the energy left inside after the
/// front has gone out and (for a fixed edge) come back is under a quarter
/// of what a fixed edge keeps.
#[test]
fn absorbing_band_reflects_far_less_than_a_fixed_edge() {
    let remaining = |edge: &str| {
        let m = water(96, 96, "moore", edge, 0.0);
        let mut sim = cpu(&m);
        pulse(&mut sim, 48.0, 48.0, 8, 0);
        let inside = |i: usize, j: usize| i >= 16 && j >= 16 && i < 80 && j < 80;
        let e0 = energy(&sim, inside);
        // the front moves at about 0.6 phyxel per step: 48 to the edge and back
        pulse(&mut sim, 0.0, 0.0, 0, 240);
        energy(&sim, inside) / e0
    };
    let (fixed, absorbing) = (remaining("fixed"), remaining("absorbing"));
    eprintln!("energy left inside: fixed edge {fixed:.3}, absorbing band {absorbing:.4}");
    assert!(fixed > 0.2, "a fixed edge should send the wave back ({fixed})");
    assert!(absorbing < 0.25 * fixed, "absorbing kept {absorbing}, fixed {fixed}");
}

/// Periodic edges wrap: a pulse next to the left edge reaches the right
/// edge, symmetrically about its source through the wrap.
#[test]
fn periodic_edges_wrap() {
    let m = water(48, 32, "axis", "periodic", 0.0);
    let mut sim = cpu(&m);
    pulse(&mut sim, 2.5, 16.5, 6, 10);
    let u = deformation(&sim);
    let a = amplitude(&u);
    // column 2 is the source; 5 columns to its left (through the wrap) is column 45
    let (left, right) = (u[16 * 48 + 45], u[16 * 48 + 7]);
    assert!(left.abs() > 1e-3 * a, "nothing came through the wrap");
    assert!((left - right).abs() <= 1e-5 * a, "wrap not symmetric: {left} vs {right}");
    // with a fixed edge the same column stays almost still
    let mut fixed = cpu(&water(48, 32, "axis", "fixed", 0.0));
    pulse(&mut fixed, 2.5, 16.5, 6, 10);
    assert!(deformation(&fixed)[16 * 48 + 45].abs() < 1e-6);
}

/// What a marker feels (docs/model.md#what-a-marker-feels): held still in a
/// damped visco-elastic bed with links, once the bed has settled, every
/// phyxel's forces balance and the links' sum to zero (action equals
/// reaction, the edges far away), so the phyxels push the marker up with
/// what their ground springs hold: `Σ k·(L0 − z)` in newtons, `k` the
/// ground stiffness. Both CPU kernels give it, to the bit of each other,
/// and `contacts`/`depth` are those of the phyxels within R.
#[test]
fn a_marker_held_still_feels_what_the_ground_springs_hold() {
    let m = model(
        r#"
        [grid]
        size = [48, 48]
        extent = [0.048, 0.048]
        [time]
        step = 0.001
        mass = 0.002
        [ground]
        stiffness = 50.0
        viscosity = 0.5
        [neighbours]
        topology = "moore"
        stiffness = 100.0
        viscosity = 0.2
        [markers]
        radius = 0.004
        stiffness = 400.0
        viscosity = 0.1
        "#,
    );
    let c = coef(&m);
    let (mut fast, mut slow) = (cpu(&m), reference(&m));
    fast.set_reactions(true);
    slow.set_reactions(true);
    let [x, y] = [0.024, 0.024];
    // the sphere's centre a little above the plane: its lower cap presses the bed
    let marker = [Marker::new_3d(7, x, y, c.calibration.plane + c.ground.rest_length + 0.0025)];
    let frames: Vec<&[Marker]> = vec![&marker; 3000];
    fast.step_many(&frames).unwrap();
    for f in &frames {
        slow.set_markers(f);
        slow.step().unwrap();
    }
    let (a, b) = (fast.reactions(), slow.reactions());
    assert_eq!(a, b, "the fast and reference kernels feel the same");
    let r = a[0];
    assert_eq!(r.id, 7);
    let held: f64 = fast.heights().iter().map(|&z| 50.0 * (c.ground.rest_length - z) as f64).sum();
    eprintln!(
        "reaction {:.6} N, ground springs hold {held:.6} N, {} contacts, depth {:.2e}",
        r.force, r.contacts, r.depth
    );
    assert!(held > 0.0 && r.force > 0.0, "the bed pushes the marker up: {r:?}, held {held}");
    assert!(((r.force as f64) - held).abs() <= 2e-3 * held, "reaction {} against {held}", r.force);
    assert!(r.contacts > 4 && r.depth > 0.0 && r.depth < 0.004, "{r:?}");
    // a marker that reaches no phyxel feels nothing
    let far = [Marker::new_3d(8, x, y, c.calibration.plane + 1.0)];
    fast.set_markers(&far);
    fast.step().unwrap();
    assert_eq!(fast.reactions()[0], phyxel::simulation::Reaction { id: 8, force: 0.0, depth: 0.0, contacts: 0 });
}
