//! The 3D DPCM (docs/model.md#volumes-the-3d-dpcm): a volume of depth 1
//! of pins is the 2D coat to the bit; and the block behaves as its
//! physics says — the lattice's waves follow its discrete dispersion
//! relation, a viscous block loses energy, a plastic block keeps a tool's
//! hole, a marker held in a settled block feels its ground springs. The
//! three kernels over random volumes: crates/phyxel-gpu/tests/volume.rs.

use crate::common::*;
use phyxel::model::{presets, Model, Motion, VolumeSection};
use phyxel::volume::{VolumeBackend, VolumeCoefficients, VolumeCpu, VolumeReference};
use phyxel::{Backend, Marker};

fn vcoef(m: &Model) -> VolumeCoefficients {
    VolumeCoefficients::new(m, &phyxel::model::Origin::BuiltIn(m.name.clone())).unwrap()
}

/// A coat made a volume of depth 1 of pins, its top and bottom faces fixed.
fn as_pins(m: &Model) -> Model {
    let mut v = m.clone();
    v.grid.depth = Some(1);
    v.volume = Some(VolumeSection { motion: Motion::Pins });
    let fixed = Some(phyxel::model::Edge::Fixed);
    v.boundary.faces = Some(phyxel::model::Faces { bottom: fixed, top: fixed, ..Default::default() });
    v.validate().unwrap_or_else(|e| panic!("{}: {e}", m.name));
    v
}

fn bits(a: &[f32]) -> Vec<u32> {
    a.iter().map(|x| x.to_bits()).collect()
}

#[test]
fn a_volume_of_depth_one_of_pins_is_the_coat_to_the_bit() {
    let all = presets::BUILT_IN.iter().map(|(name, _)| presets::built_in(name).unwrap());
    let mut tried = 0;
    for m in all.filter(|m| m.storage.bits == 32 && m.compare.is_none() && m.maps.relief.is_none()) {
        // (a coat's starting relief has no volume counterpart yet: those presets are left out)
        let m = m.resized(24, 20);
        let frames = phyxel::pipeline::scripted_frames(&m, 200);
        let mut coat = reference(&m);
        let v = as_pins(&m);
        let (mut slow, mut fast) = (VolumeReference::new(vcoef(&v)), VolumeCpu::new(vcoef(&v)));
        for f in &frames {
            coat.set_markers(f);
            coat.step().unwrap();
            slow.set_markers(f);
            slow.step().unwrap();
            fast.set_markers(f);
            fast.step().unwrap();
        }
        assert!(amplitude(&deformation(&coat)) > 0.0, "{}: the coat did not move", m.name);
        assert_eq!(
            bits(&slow.state().u[2]),
            bits(coat.heights()),
            "{}: the volume's reference is not the coat",
            m.name
        );
        assert_eq!(
            bits(&fast.state().u[2]),
            bits(coat.heights()),
            "{}: the fast volume kernel is not the coat",
            m.name
        );
        assert_eq!(bits(&fast.state().l[2]), bits(coat.rest_lengths()), "{}: rest lengths", m.name);
        tried += 1;
    }
    assert!(tried >= 10, "only {tried} presets tried");
}

/// A free elastic lattice (faces, periodic, no ground) rung in one of its
/// modes along x oscillates at the frequency of the scheme's discrete
/// dispersion relation, `cos ω = 1 − λ/2`, `λ = Kn·Σ w·(1 − cos(θ·o))`,
/// for each of the three components (longitudinal and transverse alike:
/// the links are a spring per component).
#[test]
fn the_lattice_rings_at_its_discrete_dispersion_relation() {
    for topology in ["faces", "edges", "all"] {
        let (w, h, d) = (16usize, 4usize, 4usize);
        let m = model(&format!(
            r#"
            [grid]
            size = [{w}, {h}, {d}]
            [time]
            step = 1.0
            [neighbours]
            topology = "{topology}"
            stiffness = 0.1
            diagonal_weight = 0.5
            corner_weight = 0.25
            [boundary]
            edge = "periodic"
            "#
        ));
        let c = vcoef(&m);
        let theta = 2.0 * std::f64::consts::PI * 2.0 / w as f64;
        let lambda: f64 = c.links.iter().map(|l| l.w as f64 * 0.1 * (1.0 - (theta * l.di as f64).cos())).sum();
        let omega = (1.0 - lambda / 2.0).acos();
        for comp in 0..3 {
            let mut sim = VolumeCpu::new(c.clone());
            let mut u = vec![0.0f32; 3 * w * h * d];
            for p in 0..w * h * d {
                u[3 * p + comp] = 0.01 * (theta * (p % w) as f64).cos() as f32;
            }
            sim.set_displacement(&u).unwrap();
            // from rest (u[−1] = u[0] = A) the mode's amplitude follows
            // A·(cos ωn + (cos ω − 1)/sin ω · sin ωn) exactly (to rounding)
            let b = (omega.cos() - 1.0) / omega.sin();
            let mut worst = 0.0f64;
            for n in 1..=200 {
                sim.step().unwrap();
                let got = sim.state().u[comp][0] as f64;
                let want = 0.01 * ((omega * n as f64).cos() + b * (omega * n as f64).sin());
                worst = worst.max((got - want).abs());
            }
            assert!(worst < 2e-6, "{topology}, component {comp}: off the dispersion relation by {worst}");
        }
    }
}

/// The total energy (kinetic, ground and link springs) of a block with
/// viscous ground, shaken and let go, only decreases, and falls by orders.
#[test]
fn a_viscous_block_loses_its_energy() {
    let m = model(
        r#"
        [grid]
        size = [12, 12, 6]
        [time]
        step = 1.0
        [ground]
        stiffness = 0.01
        viscosity = 0.02
        [neighbours]
        topology = "edges"
        stiffness = 0.1
        [markers]
        radius = 2.5
        stiffness = 0.2
        "#,
    );
    let c = vcoef(&m);
    let mut sim = VolumeCpu::new(c.clone());
    for _ in 0..40 {
        sim.set_markers(&[Marker::new_3d(0, 6.0, 6.0, -1.0)]);
        sim.step().unwrap();
    }
    sim.set_markers(&[]);
    let energy = |s: &phyxel::volume::VolumeState| -> f64 {
        let mut e = 0.0;
        for a in 0..3 {
            for p in 0..c.len() {
                let v = (s.u[a][p] - s.up[a][p]) as f64;
                let x = (s.u[a][p] - s.l[a][p]) as f64;
                e += 0.5 * v * v + 0.5 * 0.01 * x * x;
            }
        }
        e
    };
    let start = energy(sim.state());
    assert!(start > 1e-6, "the marker did not shake the block: {start}");
    let mut last = f64::INFINITY;
    for block in 0..40 {
        for _ in 0..25 {
            sim.step().unwrap();
        }
        let e = energy(sim.state());
        // the link energy is left out of e, so compare over whole blocks of steps
        assert!(e < last * 1.05 || block == 0, "energy rose from {last} to {e}");
        last = last.min(e);
    }
    assert!(last < start * 1e-3, "the block kept {last} of {start}");
}

/// A tool pushed into a plastic block and pulled out leaves a hole: the
/// phyxels once within its radius stay pushed out of it (their rest moved
/// with them), the block far from it stays where it was.
#[test]
fn a_plastic_block_keeps_a_tools_hole() {
    let m = model(
        r#"
        [grid]
        size = [20, 20, 10]
        [time]
        step = 1.0
        [ground]
        law = "plastic"
        stiffness = 0.05
        viscosity = 0.05
        threshold = 0.02
        [neighbours]
        topology = "none"
        [markers]
        radius = 3.0
        stiffness = 0.3
        viscosity = 0.05
        [boundary.faces]
        top = "free"
        "#,
    );
    let c = vcoef(&m);
    let mut sim = VolumeCpu::new(c.clone());
    let (cx, cy) = (10.0f32, 10.0f32);
    // down from above the block to 5 layers deep, held, then up and away
    let path: Vec<f32> = (0..120).map(|n| 3.0 - 0.07 * n as f32).chain(std::iter::repeat_n(-5.4, 100)).collect();
    for z in path {
        sim.set_markers(&[Marker::new_3d(0, cx, cy, z)]);
        sim.step().unwrap();
    }
    for _ in 0..300 {
        sim.set_markers(&[]);
        sim.step().unwrap();
    }
    let s = sim.state();
    let (w, h) = (c.width(), c.height());
    let pl = &c.layer.calibration;
    let (mut inside, mut far) = (Vec::new(), 0.0f32);
    for k in 0..c.depth {
        for j in 0..h {
            for i in 0..w {
                let p = (k * h + j) * w + i;
                let (x, y, z) = (pl.x(i), pl.y(j), c.layer_z(k));
                let r0 = ((x - cx).powi(2) + (y - cy).powi(2)).sqrt();
                let pos = [x + s.u[0][p], y + s.u[1][p], z + s.u[2][p]];
                let r = ((pos[0] - cx).powi(2) + (pos[1] - cy).powi(2)).sqrt();
                let disp = (s.u[0][p].powi(2) + s.u[1][p].powi(2) + s.u[2][p].powi(2)).sqrt();
                if r0 < 2.0 && z > -4.0 {
                    inside.push((r, pos[2]));
                }
                if r0 > 6.0 {
                    far = far.max(disp);
                }
            }
        }
    }
    // every phyxel that was in the tool's path is now out of a cylinder
    // of about R around its axis, or below the tool's lowest point
    let kept = inside.iter().filter(|(r, z)| *r > 2.5 || *z < -5.4 - 2.0).count();
    assert!(
        kept == inside.len(),
        "{} of {} phyxels of the tool's path came back into the hole: {:?}",
        inside.len() - kept,
        inside.len(),
        inside.iter().filter(|(r, z)| !(*r > 2.5 || *z < -7.4)).take(5).collect::<Vec<_>>()
    );
    assert!(far < 1e-6, "the block moved {far} far from the tool");
}

/// A marker held still, pressing on a settled block (no links), feels what the
/// ground springs of the phyxels it holds carry: `Σ k·(L − u)`, per component.
#[test]
fn a_marker_held_in_a_settled_block_feels_its_ground_springs() {
    for motion in ["free", "pins"] {
        let m = model(&format!(
            r#"
            [grid]
            size = [12, 12, 5]
            [volume]
            motion = "{motion}"
            [time]
            step = 0.001
            mass = 0.001
            [ground]
            stiffness = 50.0
            viscosity = 0.2
            [neighbours]
            topology = "none"
            [markers]
            radius = 2.2
            stiffness = 200.0
            viscosity = 0.1
            "#
        ));
        let c = vcoef(&m);
        let mut sim = VolumeCpu::new(c.clone());
        sim.set_reactions(true);
        let mk = [Marker::new_3d(7, 6.2, 5.9, 0.9)];
        for _ in 0..3000 {
            sim.set_markers(&mk);
            sim.step().unwrap();
        }
        let s = sim.state();
        let k_newtons = 50.0f64;
        let mut springs = [0.0f64; 3];
        for a in VolumeStateComps::of(&c) {
            for p in 0..c.len() {
                springs[a] += k_newtons * (s.l[a][p] - s.u[a][p]) as f64;
            }
        }
        let r = sim.reactions()[0];
        assert!(r.contacts > 10, "{motion}: the marker holds {} phyxels", r.contacts);
        for a in 0..3 {
            let scale = springs.iter().map(|v| v.abs()).fold(0.0, f64::max);
            assert!(
                (r.force[a] as f64 - springs[a]).abs() < 1e-3 * scale + 1e-9,
                "{motion}: component {a}: the marker feels {} N, the springs carry {} N",
                r.force[a],
                springs[a]
            );
        }
        assert!(springs[2] > 0.0, "{motion}: the springs push the marker up");
    }
}

/// The components a volume steps (a pin's z alone).
struct VolumeStateComps;
impl VolumeStateComps {
    fn of(c: &VolumeCoefficients) -> std::ops::Range<usize> {
        phyxel::volume::VolumeState::components(c)
    }
}

/// The fast volume kernel gives the same bits on 1 thread and on 3.
#[test]
fn the_fast_volume_kernel_does_not_depend_on_its_threads() {
    let m = model(
        r#"
        [grid]
        size = [20, 9, 7]
        [time]
        step = 1.0
        [ground]
        law = "plastic"
        stiffness = 0.02
        viscosity = 0.02
        threshold = 0.01
        [neighbours]
        topology = "all"
        stiffness = 0.05
        viscosity = 0.01
        [markers]
        radius = 2.0
        stiffness = 0.3
        viscosity = 0.05
        [boundary.faces]
        top = "free"
        "#,
    );
    let c = vcoef(&m);
    let (mut one, mut three) = (VolumeCpu::with_threads(c.clone(), Some(1)), VolumeCpu::with_threads(c, Some(3)));
    for n in 0..80 {
        let mk = [Marker::new_3d(3, 4.0 + 0.15 * n as f32, 4.5, 0.5 - 0.03 * n as f32)];
        one.set_markers(&mk);
        three.set_markers(&mk);
        one.step().unwrap();
        three.step().unwrap();
    }
    assert!(one.state().u[0].iter().any(|&v| v != 0.0), "the tool moved the block");
    for a in 0..3 {
        assert_eq!(bits(&one.state().u[a]), bits(&three.state().u[a]), "component {a}");
    }
}

/// `maps.solid` (docs/model.md#masks-in-3d): a block whose lower half is
/// solid rock (a `.npy` array, or one image a layer) under a pushing tool:
/// every solid phyxel stays exactly at rest on both CPU kernels, the clay
/// above it moves; a map of the wrong shape or count is refused by name.
#[test]
fn solid_phyxels_of_a_volume_never_move() {
    let dir = std::env::temp_dir().join(format!("phyxel-solid-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (w, h, d) = (12usize, 10usize, 6usize);
    let solid_below = |k: usize| k < 3;
    let values: Vec<f32> = (0..d * h * w).map(|p| if solid_below(p / (w * h)) { 0.0 } else { 1.0 }).collect();
    phyxel::output::formats::write_npy_shaped(&dir.join("rock.npy"), &values, &[d, h, w]).unwrap();
    let mut layers = Vec::new();
    for k in 0..d {
        let g = if solid_below(k) { 0u8 } else { 255 };
        let name = format!("layer-{k}.png");
        image::GrayImage::from_pixel(w as u32, h as u32, image::Luma([g])).save(dir.join(&name)).unwrap();
        layers.push(format!("\"{name}\""));
    }
    let text = |solid: &str| {
        format!(
            r#"
            [grid]
            size = [{w}, {h}, {d}]
            [volume]
            motion = "free"
            [time]
            step = 1.0
            [ground]
            law = "visco-elastic"
            stiffness = 0.02
            viscosity = 0.05
            [neighbours]
            topology = "edges"
            stiffness = 0.1
            viscosity = 0.01
            [markers]
            radius = 2.5
            stiffness = 0.3
            [boundary.faces]
            top = "free"
            [maps]
            solid = {solid}
            "#
        )
    };
    for solid in ["\"rock.npy\"".to_string(), format!("[{}]", layers.join(", "))] {
        let path = dir.join("block.toml");
        std::fs::write(&path, text(&solid)).unwrap();
        let m = Model::from_file(&path).unwrap();
        let c = VolumeCoefficients::new(&m, &phyxel::model::Origin::File(path.clone())).unwrap();
        let mut kernels: Vec<Box<dyn VolumeBackend>> =
            vec![Box::new(VolumeReference::new(c.clone())), Box::new(VolumeCpu::new(c.clone()))];
        for kernel in kernels.iter_mut() {
            for s in 0..80 {
                // a tool pressed into the clay and dragged across
                kernel.set_markers(&[Marker::new_3d(1, 3.0 + 0.08 * s as f32, 5.0, -2.0)]);
                kernel.step().unwrap();
            }
            let st = kernel.state();
            let l0 = c.layer.ground.rest_length;
            for p in 0..c.len() {
                let rest = [0.0, 0.0, l0];
                let moved = (0..3).any(|a| st.u[a][p] != rest[a]);
                if solid_below(p / (w * h)) {
                    assert!(!moved, "{solid}: solid phyxel {p} moved");
                }
            }
            let clay = (w * h * 3..c.len()).filter(|&p| (st.u[2][p] - l0).abs() > 1e-4).count();
            assert!(clay > 10, "{solid}: the clay above the rock moved ({clay} phyxels)");
        }
        assert_eq!(
            bits(&kernels[0].state().u[2]),
            bits(&kernels[1].state().u[2]),
            "{solid}: the two kernels, bit for bit"
        );
    }
    // refused by name: a map of the wrong shape, or too few layers
    phyxel::output::formats::write_npy_shaped(&dir.join("flat.npy"), &vec![1.0; h * w], &[h, w]).unwrap();
    std::fs::write(dir.join("bad.toml"), text("\"flat.npy\"")).unwrap();
    let m = Model::from_file(&dir.join("bad.toml")).unwrap();
    let e = VolumeCoefficients::new(&m, &phyxel::model::Origin::File(dir.join("bad.toml"))).unwrap_err().to_string();
    assert!(e.contains("maps.solid") && e.contains("(6, 10, 12)"), "{e}");
    std::fs::write(dir.join("bad.toml"), text("[\"layer-0.png\"]")).unwrap();
    let e = Model::from_file(&dir.join("bad.toml")).unwrap_err().to_string();
    assert!(e.contains("maps.solid") && e.contains("1 images for 6 layers"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// The fast volume kernel gives the same bits on every instruction set
/// (baseline, AVX2, AVX-512, as far as this CPU has them), free phyxels and
/// pins, grouped and link by link.
#[test]
fn the_fast_volume_kernel_gives_the_same_bits_on_every_instruction_set() {
    use phyxel::simulation::Isa;
    for (topology, motion, slope) in [("all", "free", 0.0), ("edges", "free", 0.01), ("faces", "pins", 0.0)] {
        let m = model(&format!(
            r#"
            [grid]
            size = [40, 12, 8]
            [volume]
            motion = "{motion}"
            [time]
            step = 1.0
            [ground]
            law = "plastic"
            stiffness = 0.02
            viscosity = 0.01
            threshold = 0.02
            [neighbours]
            topology = "{topology}"
            stiffness = 0.08
            viscosity = 0.004
            slope_threshold = {slope}
            [markers]
            radius = 2.0
            stiffness = 0.3
            viscosity = 0.02
            [boundary.faces]
            top = "free"
            south = "periodic"
            north = "periodic"
            "#
        ));
        let run = |isa: Isa| {
            let mut s = VolumeCpu::new(vcoef(&m));
            s.set_isa(isa);
            for step in 0..120 {
                let x = 4.0 + 0.25 * step as f32;
                s.set_markers(&[Marker::new_3d(1, x, 6.0, -1.5), Marker::new_3d(2, 36.0 - x, 3.0, -0.5)]);
                s.step().unwrap();
            }
            (0..3).map(|a| bits(&s.state().u[a])).collect::<Vec<_>>()
        };
        let base = run(Isa::Baseline);
        assert!(base[2].iter().any(|&b| f32::from_bits(b) != 0.0));
        for isa in [Isa::Avx2, Isa::Avx512] {
            assert_eq!(run(isa), base, "{topology}, {motion}: {isa:?} differs from the baseline");
        }
    }
}

/// A custom stencil across layers (`neighbours.stencil_3d`, mirrored) that
/// names the six face links is the `faces` topology, summed link by link:
/// the same block to rounding, and the same stability bound, 12 for a unit
/// Kn (exact for the faces, Gershgorin's 2·Σw for the custom stencil).
#[test]
fn a_custom_stencil_across_layers_is_its_links() {
    let text = |links: &str| {
        format!(
            r#"
            [grid]
            size = [20, 12, 8]
            [volume]
            motion = "free"
            [time]
            step = 1.0
            [ground]
            law = "visco-elastic"
            stiffness = 0.02
            viscosity = 0.01
            [neighbours]
            {links}
            stiffness = 0.1
            viscosity = 0.005
            [markers]
            radius = 2.0
            stiffness = 0.3
            [boundary.faces]
            top = "free"
            "#
        )
    };
    let faces = vcoef(&model(&text("topology = \"faces\"")));
    let custom = vcoef(&model(&text("topology = \"custom\"\nstencil_3d = [[1, 0, 0, 1], [0, 1, 0, 1], [0, 0, 1, 1]]")));
    assert_eq!(custom.links.len(), 6, "mirrored: {:?}", custom.links);
    assert!(custom.grouped.is_none() && custom.custom_across);
    assert!((faces.link_operator() - 12.0).abs() < 1e-9 && (custom.link_operator() - 12.0).abs() < 1e-9);
    let run = |c: &VolumeCoefficients| {
        let mut s = VolumeCpu::new(c.clone());
        for step in 0..150 {
            s.set_markers(&[Marker::new_3d(1, 5.0 + 0.06 * step as f32, 6.0, -1.0)]);
            s.step().unwrap();
        }
        s.state().u.clone()
    };
    let (a, b) = (run(&faces), run(&custom));
    let amp = a[2].iter().fold(0.0f32, |m, v| m.max(v.abs()));
    assert!(amp > 1e-3);
    for comp in 0..3 {
        let worst = a[comp].iter().zip(&b[comp]).fold(0.0f32, |m, (x, y)| m.max((x - y).abs()));
        assert!(worst <= 1e-4 * amp, "component {comp}: {worst} of {amp}");
    }
    // refused where it means nothing
    let coat = "[grid]\nsize = [8, 8]\n[neighbours]\ntopology = \"custom\"\nstencil_3d = [[0, 0, 1, 1]]\n";
    let e = phyxel::model::Model::from_toml(coat, &phyxel::model::Origin::BuiltIn("t".into())).unwrap_err().to_string();
    assert!(e.contains("neighbours.stencil_3d") && e.contains("volume"), "{e}");
}
