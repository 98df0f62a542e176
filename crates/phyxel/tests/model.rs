//! The model description: presets load, bad ones are refused with the key,
//! the file and the line; stability is reported and enforced.

use crate::common;

use phyxel::coefficients::Coefficients;
use phyxel::model::{presets, Model, ModelError, Origin};
use phyxel::{Backend, CpuSimulation};

#[test]
fn every_built_in_preset_loads_and_is_stable() {
    for (name, _) in presets::BUILT_IN {
        let m = presets::built_in(name).unwrap();
        assert!(!m.description.is_empty(), "{name} has no description");
        let c = Coefficients::new(&m, &Origin::BuiltIn(name.to_string())).unwrap();
        let s = c.stability();
        assert!(s.is_stable(), "{name}: {}", s.refusal());
    }
}

fn err(text: &str) -> ModelError {
    Model::from_toml(text, &Origin::File("scene.toml".into())).unwrap_err()
}

#[test]
fn unknown_key_names_the_key_file_and_line() {
    let e = err("[grid]\nsize = [8, 8]\n\n[ground]\nstiffness = 1.0\nstifness = 2.0\n");
    let msg = e.to_string();
    assert!(msg.contains("scene.toml:6"), "{msg}");
    assert!(msg.contains("stifness"), "{msg}");
}

#[test]
fn out_of_range_value_names_the_key_file_and_line() {
    let e = err("[grid]\nsize = [8, 8]\n[markers]\nradius = 2.0\nflattening = -1.0\n");
    assert_eq!(e.key(), Some("markers.flattening"));
    assert_eq!(e.line(), Some(5));
    assert!(e.to_string().starts_with("scene.toml:5: `markers.flattening`"), "{e}");
    let e =
        err("[grid]\nsize = [8, 8]\n\n[[path]]\nkind = \"line\"\npoints = [[0.0, 0.0], [1.0, 1.0]]\nspeed = -3.0\n");
    assert_eq!(e.key(), Some("path[0].speed"));
    assert_eq!(e.line(), Some(7), "{e}");
}

#[test]
fn compared_variants_are_checked_at_load_naming_the_line() {
    // a value the key cannot take
    let e =
        err("[grid]\nsize = [8, 8]\n\n[compare]\nkey = \"neighbours.topology\"\nvalues = [\"axis\", \"hexagonal\"]\n");
    assert_eq!(e.key(), Some("compare.values"), "{e}");
    assert_eq!(e.line(), Some(6), "{e}");
    assert!(e.to_string().contains("hexagonal"), "{e}");
    // a value out of range
    let e = err("[grid]\nsize = [8, 8]\n[compare]\nkey = \"markers.radius\"\nvalues = [1.0, -2.0]\n");
    assert!(e.to_string().contains("markers.radius"), "{e}");
    // the grid is shared by the variants
    let e = err("[grid]\nsize = [8, 8]\n[compare]\nkey = \"grid.size\"\nvalues = [[8, 8], [9, 9]]\n");
    assert_eq!(e.key(), Some("compare.key"), "{e}");
    // good ones give one model per value, captioned
    let m = Model::from_toml(
        "[grid]\nsize = [8, 8]\n[compare]\nkey = \"storage.bits\"\nvalues = [8, 32]\n",
        &Origin::BuiltIn("t".into()),
    )
    .unwrap();
    let v = m.variants().unwrap();
    assert_eq!(v.len(), 2);
    assert_eq!((v[0].0.as_str(), v[0].1.storage.bits, v[1].1.storage.bits), ("storage.bits = 8", 8, 32));
}

#[test]
fn storage_bits_and_range_are_checked() {
    let e = err("[grid]\nsize = [8, 8]\n[storage]\nbits = 24\n");
    assert_eq!((e.key(), e.line()), (Some("storage.bits"), Some(4)), "{e}");
    let e = err("[grid]\nsize = [8, 8]\n[storage]\nbits = 8\nrange = [0.1, -0.1]\n");
    assert_eq!(e.key(), Some("storage.range"), "{e}");
    let e = err("upstream = \"boats\"\n[grid]\nsize = [8, 8]\n[[path]]\nkind = \"circle\"\n");
    assert_eq!((e.key(), e.line()), (Some("upstream"), Some(1)), "{e}");
}

#[test]
fn wrong_type_names_the_line() {
    let e = err("[grid]\nsize = [8, 8]\n[time]\nstep = \"fast\"\n");
    assert_eq!(e.line(), Some(4), "{e}");
}

#[test]
fn unstable_model_is_refused_naming_the_parameter() {
    let m = common::model("[grid]\nsize = [16, 16]\n[time]\nstep = 1.0\n[neighbours]\nstiffness = 0.6\n");
    let s = common::coef(&m).stability();
    assert!(!s.is_stable());
    assert_eq!(s.culprit(), "neighbours.stiffness");
    assert!(s.refusal().contains("neighbours.stiffness"), "{}", s.refusal());
    // the spec's bound for Moore: λK = K0 + max(8·Ke, 4·Ke + 8·Kd) = 12·0.6
    assert!((s.lambda_k - 7.2).abs() < 1e-5, "{}", s.lambda_k);
}

/// A run that blows up stops at the step and phyxel where a height stopped
/// being finite, and keeps the last finite state.
#[test]
fn non_finite_height_stops_with_step_and_phyxel() {
    let m = common::model("[grid]\nsize = [24, 24]\n[time]\nstep = 1.0\n[ground]\nstiffness = 5.0\n[neighbours]\ntopology = \"none\"\n[markers]\nradius = 2.0\nstiffness = 0.5\n");
    let mut sim = CpuSimulation::new(common::coef(&m));
    common::pulse(&mut sim, 12.0, 12.0, 1, 0);
    let mut err = None;
    for _ in 0..2000 {
        if let Err(e) = sim.step() {
            err = Some(e);
            break;
        }
    }
    let e = err.expect("an unstable oscillator must blow up");
    assert_eq!(sim.steps_done(), e.step - 1);
    assert!(sim.heights().iter().all(|z| z.is_finite()));
    assert!(e.i < 24 && e.j < 24);
    assert!(e.to_string().contains(&format!("phyxel ({}, {})", e.i, e.j)), "{e}");
}

#[test]
fn reset_returns_to_the_rest_state() {
    let m = presets::built_in("terrain-generation").unwrap().resized(32, 32);
    let mut sim = common::cpu(&m);
    common::pulse(&mut sim, 0.16, 0.16, 50, 10);
    assert!(common::amplitude(&common::deformation(&sim)) > 0.0);
    sim.reset();
    assert_eq!(sim.steps_done(), 0);
    assert!(sim.heights().iter().chain(sim.rest_lengths()).all(|&z| z == 0.0));
}

/// The exact stiffest mode of any 3×3 stencil (docs/model.md#stability):
/// a Moore stencil whose diagonal weight is not a power of two gets
/// `max(8·Ke, 4·Ke + 8·Kd)`, not the Gershgorin bound; a custom stencil
/// with direction-dependent weights gets the maximum over every mode, which
/// a brute-force scan of the modes confirms.
#[test]
fn the_3x3_bound_is_exact_for_any_3x3_stencil() {
    for wd in [0.7f32, 0.3, 1.0, 0.1] {
        let m = common::model(&format!(
            "[grid]\nsize = [16, 16]\n[time]\nstep = 1.0\n[neighbours]\nstiffness = 0.1\ndiagonal_weight = {wd}\n"
        ));
        let s = common::coef(&m).stability();
        let want = 0.1f64 * (8.0f64).max(4.0 + 8.0 * wd as f64);
        assert!((s.lambda_k - want).abs() < 1e-6, "diagonal weight {wd}: λK {} against {want}", s.lambda_k);
    }
    // N/S twice E/W, NE/SW other than NW/SE
    let m = common::model(
        "[grid]\nsize = [16, 16]\n[time]\nstep = 1.0\n[neighbours]\ntopology = \"custom\"\nstiffness = 0.1\n\
         stencil = [[1, 0, 0.5], [0, 1, 1.0], [1, 1, 0.3], [-1, 1, 0.8]]\n",
    );
    let s = common::coef(&m).stability();
    let lambda = |u: f64, v: f64| {
        2.0 * (0.5 * (1.0 - u.cos()) + (1.0 - v.cos()) + 0.3 * (1.0 - (u + v).cos()) + 0.8 * (1.0 - (u - v).cos()))
    };
    let n = 2000;
    let mut best = 0.0f64;
    for a in 0..=n {
        for b in 0..=n {
            let (u, v) =
                (std::f64::consts::PI * a as f64 / n as f64, std::f64::consts::PI * (2.0 * b as f64 / n as f64 - 1.0));
            best = best.max(lambda(u, v));
        }
    }
    let got = s.lambda_k / 0.1;
    assert!(got >= best - 1e-9 && got <= best + 1e-4, "exact bound {got}, scan {best}");
    // the old Gershgorin bound 2·Σw = 2·2·(0.5 + 1 + 0.3 + 0.8) = 10.4 would be far above
    assert!(got < 10.0, "{got}");
}

/// Under its centre a marker's stiffness is Km/f: flattening below 1 makes
/// it stiffer, and the margin counts it.
#[test]
fn the_margin_counts_a_flattened_markers_stiffness() {
    let base = "[grid]\nsize = [16, 16]\n[time]\nstep = 1.0\n[markers]\nstiffness = 0.5\n";
    let round = common::coef(&common::model(base)).stability();
    let flat = common::coef(&common::model(&format!("{base}flattening = 0.25\n"))).stability();
    assert!((round.lambda_k - 0.5).abs() < 1e-6, "{}", round.lambda_k);
    assert!((flat.lambda_k - 2.0).abs() < 1e-6, "Km/f = 0.5/0.25: {}", flat.lambda_k);
    // a path's own flattening counts too
    let path = common::coef(&common::model(&format!(
        "{base}[[path]]\nkind = \"line\"\npoints = [[1, 1], [5, 5]]\nspeed = 1\nflattening = 0.1\n"
    )))
    .stability();
    assert!((path.lambda_k - 5.0).abs() < 1e-5, "{}", path.lambda_k);
}

/// A model that the margin calls stable does not diverge when its markers
/// are flattened: with Km/f counted, the largest stable Km under f = 0.2 runs.
#[test]
fn a_flattened_marker_at_the_margin_does_not_diverge() {
    // Km/f = 3.6 < 4: stable; the old rule (Km alone) would have accepted Km = 3.6 at f = 0.2 (Km/f = 18)
    let m = common::model(
        "[grid]\nsize = [12, 12]\n[time]\nstep = 1.0\n[neighbours]\ntopology = \"none\"\n\
         [markers]\nradius = 3.0\nstiffness = 0.72\nflattening = 0.2\nheight_offset = 0.1\n",
    );
    let c = common::coef(&m);
    assert!(c.stability().is_stable(), "{:?}", c.stability().margin);
    let mut s = phyxel::CpuSimulation::new(c);
    common::pulse(&mut s, 6.0, 6.0, 400, 0);
    assert!(s.heights().iter().all(|z| z.is_finite()));
    let unstable = common::model(
        "[grid]\nsize = [12, 12]\n[time]\nstep = 1.0\n[neighbours]\ntopology = \"none\"\n\
         [markers]\nradius = 3.0\nstiffness = 3.6\nflattening = 0.2\nheight_offset = 0.1\n",
    );
    assert!(!common::coef(&unstable).stability().is_stable(), "Km/f = 18 must be refused");
}

/// A grid that cannot fit in memory is refused before anything is
/// allocated, with one line naming the size, the need and what is free.
#[test]
fn a_grid_beyond_memory_is_refused_naming_the_need() {
    let m = common::model("[grid]\nsize = [65536, 65536]\n");
    let e = phyxel::Coefficients::new(&m, &phyxel::model::Origin::BuiltIn("big".into())).unwrap_err().to_string();
    assert!(e.contains("65536×65536") && e.contains("needs about") && e.contains("available"), "{e}");
    assert_eq!(e.lines().count(), 1, "{e}");
    assert!(m.memory_estimate() > 100 * (1 << 30));
    // the limit on a side holds whatever the path: validation refuses 70000
    let e = common::model("[grid]\nsize = [16, 16]\n").resized(70000, 3).validate().unwrap_err();
    assert!(e.contains("grid.size"), "{e}");
}

/// `ground.threshold` is checked whatever the ground's law (a live change
/// to a visco-elastic ground cannot store −1).
#[test]
fn a_negative_threshold_is_refused_on_any_ground() {
    let (m, src) = phyxel::model::presets::resolve("ripples").unwrap();
    assert_ne!(m.ground.law, phyxel::model::GroundLaw::Plastic);
    let e = phyxel::model::params::with_param(&m, &src, "ground.threshold", -1.0).unwrap_err().to_string();
    assert!(e.contains("ground.threshold"), "{e}");
}

/// A preset at any grid size is a valid model: what `--grid` and Python's
/// `Model.resized` make reads back from its own TOML.
#[test]
fn every_preset_resized_stays_a_valid_model() {
    for (name, _) in presets::BUILT_IN {
        for [w, h] in [[8, 8], [16, 40], [40, 40], [300, 64]] {
            let m = presets::built_in(name).unwrap().resized(w, h);
            let text = toml::to_string(&m).unwrap();
            let back = phyxel::Model::from_toml(&text, &Origin::BuiltIn(name.to_string()));
            assert!(back.is_ok(), "{name} at {w}x{h}: {}", back.unwrap_err());
        }
    }
}
