//! The model description: presets load, bad ones are refused with the key,
//! the file and the line; stability is reported and enforced.

mod common;

use phyxel::model::{presets, Coefficients, Model, ModelError, Source};
use phyxel::{Backend, CpuSimulation};

#[test]
fn every_built_in_preset_loads_and_is_stable() {
    for (name, _) in presets::BUILT_IN {
        let m = presets::built_in(name).unwrap();
        assert!(!m.description.is_empty(), "{name} has no description");
        let c = Coefficients::new(&m, &Source::BuiltIn(name.to_string())).unwrap();
        let s = c.stability();
        assert!(s.is_stable(), "{name}: {}", s.refusal());
    }
}

fn err(text: &str) -> ModelError {
    Model::from_toml(text, &Source::File("scene.toml".into())).unwrap_err()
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
        &Source::BuiltIn("t".into()),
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
