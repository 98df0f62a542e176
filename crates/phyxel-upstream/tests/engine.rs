//! The mass-interaction engine's physics and the built-in scenes.

use phyxel_upstream::scene::Scene;
use phyxel_upstream::{scenes, Engine};

fn scene(text: &str) -> Engine {
    Engine::new(&Scene::from_toml(text, "test.toml").unwrap()).unwrap()
}

#[test]
fn internal_forces_conserve_momentum() {
    // a free body of springs, dampers, a non-linear spring and thresholded contacts, kicked
    let mut e = scene(
        r#"
        dims = 3
        [time]
        step = 0.001
        [[body]]
        name = "b"
        shape = "grid"
        center = [0.0, 0.0, 0.0]
        size = [0.4, 0.3]
        count = [4, 3]
        mass = 0.3
        stiffness = 800.0
        viscosity = 2.0
        [[mass]]
        name = "m"
        position = [0.5, 0.0, 0.1]
        mass = 2.0
        group = "b"
        [[link]]
        a = "m"
        b = "b.3"
        kind = "nonlinear"
        stiffness = 100.0
        cubic = 5000.0
        viscosity = 1.0
        [[pairwise]]
        a = "b"
        b = "b"
        threshold = 0.25
        stiffness = 50.0
        viscosity = 0.5
        "#,
    );
    e.kick(0, [1.0, -0.5, 2.0]);
    e.kick(12, [-0.3, 0.2, 0.0]);
    e.step();
    let p0 = e.momentum();
    for _ in 0..5000 {
        e.step();
    }
    let p1 = e.momentum();
    for c in 0..3 {
        assert!((p1[c] - p0[c]).abs() < 1e-9 * (1.0 + p0[c].abs()), "momentum {p0:?} → {p1:?}");
    }
    assert!(e.interaction_count() > 0);
}

#[test]
fn a_spring_mass_oscillates_at_the_period_theory_gives() {
    // m = 0.5 kg on k = 200 N/m to a fixed point: T = 2π√(m/k) = 0.3142 s
    let mut e = scene(
        r#"
        dims = 2
        [time]
        step = 0.0005
        [[mass]]
        name = "anchor"
        position = [0.0, 0.0]
        fixed = true
        [[mass]]
        name = "bob"
        position = [0.3, 0.0]
        mass = 0.5
        [[link]]
        a = "anchor"
        b = "bob"
        kind = "spring"
        stiffness = 200.0
        length = 0.2
        "#,
    );
    let mut crossings = Vec::new();
    let mut last = e.positions()[1][0] - 0.2;
    for _ in 0..20_000 {
        e.step();
        let x = e.positions()[1][0] - 0.2;
        if last > 0.0 && x <= 0.0 {
            // linear interpolation of the downward crossing time
            let n = e.steps_done() as f64;
            crossings.push((n - 1.0 + last / (last - x)) * 0.0005);
        }
        last = x;
    }
    let periods: Vec<f64> = crossings.windows(2).map(|w| w[1] - w[0]).collect();
    let t = periods.iter().sum::<f64>() / periods.len() as f64;
    let theory = std::f64::consts::TAU * (0.5f64 / 200.0).sqrt();
    assert!(((t - theory) / theory).abs() < 0.01, "period {t} vs {theory}");
}

fn two_masses(kind: &str, extra: &str) -> Engine {
    scene(&format!(
        r#"
        dims = 2
        [time]
        step = 0.001
        [[mass]]
        name = "a"
        position = [0.0, 0.0]
        [[mass]]
        name = "b"
        position = [0.1, 0.0]
        [[link]]
        a = "a"
        b = "b"
        kind = "{kind}"
        stiffness = 100.0
        viscosity = 1.0
        length = 0.1
        {extra}
        "#
    ))
}

#[test]
fn a_threshold_interaction_acts_only_within_its_threshold() {
    // closer than s = 0.2 and compressed: pushed apart
    let mut e = two_masses("conditional", "threshold = 0.2");
    e.place(1, [0.05, 0.0, 0.0]);
    e.step();
    assert!(e.positions()[1][0] > 0.05, "active within s");
    // beyond s, even stretched far from its rest length: nothing
    let mut e = two_masses("conditional", "threshold = 0.2");
    e.place(1, [0.25, 0.0, 0.0]);
    for _ in 0..100 {
        e.step();
    }
    assert_eq!(e.positions()[1][0], 0.25, "inactive beyond s");
    assert_eq!(e.positions()[0][0], 0.0);
    // and the pairwise rule between groups, found by the spatial hash
    let text = |d: f64| {
        format!(
            "dims = 2\n[time]\nstep = 0.001\n[[mass]]\nname = \"a\"\nposition = [0.0, 0.0]\n[[mass]]\nname = \"b\"\nposition = [{d}, 0.0]\n\
             [[pairwise]]\na = \"a\"\nb = \"b\"\nthreshold = 0.2\nstiffness = 100.0\n"
        )
    };
    let mut near = scene(&text(0.15));
    near.step();
    assert_eq!(near.active_pairs, 1);
    assert!(near.positions()[1][0] > 0.15);
    let mut far = scene(&text(0.21));
    far.step();
    assert_eq!(far.active_pairs, 0);
    assert_eq!(far.positions()[1][0], 0.21);
}

#[test]
fn a_breakable_link_breaks_past_its_limit_and_stays_broken() {
    let mut e = two_masses("breakable", "break_at = 0.15");
    e.kick(1, [2.0, 0.0, 0.0]);
    let mut broke_at = None;
    for n in 0..400 {
        e.step();
        if e.broken_links() == 1 && broke_at.is_none() {
            broke_at = Some(n);
            assert!(e.positions()[1][0] - e.positions()[0][0] > 0.15);
        }
    }
    assert!(broke_at.is_some(), "it broke");
    // back together: still broken, no force, the masses drift apart freely
    e.place(1, [0.1, 0.0, 0.0]);
    e.place(0, [0.0, 0.0, 0.0]);
    e.step();
    assert_eq!(e.broken_links(), 1);
    assert_eq!(e.positions()[1][0], 0.1);
}

#[test]
fn runs_are_deterministic() {
    let run = || {
        let mut e = Engine::new(&scenes::resolve("smoke").unwrap()).unwrap();
        for _ in 0..1500 {
            e.step();
        }
        e.positions().to_vec()
    };
    assert_eq!(run(), run());
}

#[test]
fn every_built_in_scene_runs_stable_and_gives_markers() {
    for name in scenes::names() {
        let s = scenes::resolve(name).unwrap();
        assert!(!s.description.is_empty(), "{name}");
        let pairing = s.pairing.clone().expect("a pairing");
        assert!(phyxel::model::presets::built_in(&pairing).is_ok(), "{name}: pairing {pairing}");
        let mut e = Engine::new(&s).unwrap();
        let mut markers = Vec::new();
        let mut most = 0;
        for _ in 0..3000 {
            e.step();
            e.markers(&mut markers);
            most = most.max(markers.len());
        }
        assert!(most > 0, "{name}: markers");
        assert!(e.positions().iter().all(|p| p.iter().all(|v| v.is_finite())), "{name}");
        let st = e.stability();
        assert!(st.is_stable(), "{name}: {st:?}");
        // markers stay on the paired grid (world 2.56 × 2.56)
        for m in &markers {
            assert!((-0.2..2.8).contains(&m.x) && (-0.2..2.8).contains(&m.y), "{name}: {m:?}");
        }
    }
}

#[test]
fn smoke_is_the_papers_size_and_stays_bounded() {
    let mut e = Engine::new(&scenes::resolve("smoke").unwrap()).unwrap();
    let mut counts = Vec::new();
    for n in 0..20_000 {
        e.step();
        if n > 4000 && n % 500 == 0 {
            counts.push((e.mass_count(), e.interaction_count()));
        }
    }
    let masses = counts.iter().map(|c| c.0).sum::<usize>() / counts.len();
    let inter = counts.iter().map(|c| c.1).sum::<usize>() / counts.len();
    assert!((250..=360).contains(&masses), "about 300 masses: {masses}");
    assert!((2000..=4500).contains(&inter), "about 3000 interactions: {inter}");
    for p in e.positions() {
        assert!(p.iter().all(|v| v.is_finite() && v.abs() < 10.0), "{p:?}");
    }
    assert!(e.stability().is_stable());
}

#[test]
fn the_gesture_drives_its_mass_and_reports_its_force() {
    let mut e = Engine::new(&scenes::resolve("digger").unwrap()).unwrap();
    e.set_gesture(Some([1.0, 1.0, 0.2]));
    for _ in 0..3000 {
        e.step();
    }
    let p = e.positions()[1];
    assert!((p[0] - 1.0).abs() < 0.02 && (p[1] - 1.0).abs() < 0.02, "the tool followed: {p:?}");
    // at rest the link holds the tool's weight: 1.5 kg × 9.81 upwards on the held mass
    let f = e.gesture_force().unwrap();
    assert!((f[2] - 1.5 * 9.81).abs() < 0.5, "{f:?}");
}

#[test]
fn errors_name_the_key_or_line() {
    let e = Scene::from_toml("dims = 2\n[time]\nstep = 0.001\nstpe = 3\n", "a.toml").unwrap_err().to_string();
    assert!(e.contains("a.toml:4") && e.contains("stpe"), "{e}");
    let e = Scene::from_toml("dims = 4\n[time]\nstep = 0.001\n", "b.toml").unwrap_err().to_string();
    assert!(e.contains("`dims`"), "{e}");
    let s = Scene::from_toml(
        "dims = 2\n[time]\nstep = 0.001\n[[link]]\na = \"x\"\nb = \"y\"\nkind = \"spring\"\n",
        "c.toml",
    )
    .unwrap();
    let e = Engine::new(&s).err().unwrap().to_string();
    assert!(e.contains("link[0].a") && e.contains("`x`"), "{e}");
}

#[test]
fn a_device_drives_the_gesture_over_osc() {
    use phyxel::markers::MarkerSource;
    use phyxel_io::source::{LiveSource, Shared, SourceSpec, Transport};
    use phyxel_upstream::run::{GestureInput, Stepped};
    let source = LiveSource::start(&SourceSpec::new(Transport::Osc, "127.0.0.1:0"), &Shared::default()).unwrap();
    let tx = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    let msg = rosc::OscPacket::Message(rosc::OscMessage {
        addr: "/phyxel/gesture".into(),
        args: vec![rosc::OscType::Float(0.9), rosc::OscType::Float(1.6), rosc::OscType::Float(0.1)],
    });
    tx.send_to(&rosc::encoder::encode(&msg).unwrap(), source.local).unwrap();
    let t = std::time::Instant::now();
    while source.peek().is_none() && t.elapsed() < std::time::Duration::from_secs(5) {
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    let mut s = Stepped::new(Engine::new(&scenes::resolve("digger").unwrap()).unwrap());
    s.gesture = Some(GestureInput::Device(source));
    let mut m = Vec::new();
    s.markers_at(3.0, &mut m);
    assert_eq!(s.engine.steps_done(), 3000, "stepped to simulation time");
    let p = s.engine.positions()[1];
    assert!((p[0] - 0.9).abs() < 0.02 && (p[1] - 1.6).abs() < 0.02, "{p:?}");
    assert_eq!(m.len(), 3, "the three teeth are the markers");
}

/// The feedback port takes forces only from whom `--allow` names
/// (docs/sources.md#on-a-show-network): a frame from 127.0.0.2 is dropped
/// unread and counted, one from 127.0.0.1 is felt.
#[test]
fn the_feedback_port_drops_a_sender_outside_its_allow_list() {
    use phyxel_io::source::AllowList;
    use phyxel_io::wire::out::{encode_forces, Felt};
    use phyxel_upstream::run::Feedback;
    let mut e = Engine::new(&scenes::resolve("boats").unwrap()).unwrap();
    let allow = AllowList::parse(&["127.0.0.1".to_string()]).unwrap();
    let mut f = Feedback::bind("127.0.0.1:0", allow).unwrap();
    let mut b = Vec::new();
    encode_forces(1, &[Felt { id: 0, force: 1.0, ..Felt::default() }], &mut b);
    std::net::UdpSocket::bind("127.0.0.2:0").unwrap().send_to(&b, f.local).unwrap();
    std::net::UdpSocket::bind("127.0.0.1:0").unwrap().send_to(&b, f.local).unwrap();
    std::thread::sleep(std::time::Duration::from_millis(100));
    f.apply(&mut e);
    assert_eq!((f.counters.not_allowed, f.counters.received, f.counters.invalid), (1, 1, 0));
}
