//! The two-way coupling (docs/upstream.md#two-way-coupling): upstream
//! masses that feel the coat, each coupled scene with a number that says
//! it does what it claims, and 60 s of model time with bounded energy.

use std::sync::{Arc, Mutex};

use phyxel::markers::MarkerSource;
use phyxel::simulation::Reaction;
use phyxel::Marker;
use phyxel_session::{BackendChoice, Placement, Session};
use phyxel_upstream::run::Stepped;
use phyxel_upstream::Engine;

/// A scene the test can look into while the session steps it.
#[derive(Clone)]
struct Shared(Arc<Mutex<Stepped>>);

impl MarkerSource for Shared {
    fn markers_at(&mut self, t: f64, out: &mut Vec<Marker>) {
        self.0.lock().unwrap().markers_at(t, out)
    }
    fn feels(&self) -> bool {
        self.0.lock().unwrap().feels()
    }
    fn feel(&mut self, felt: &[Reaction]) {
        self.0.lock().unwrap().feel(felt)
    }
}

/// A session of `preset` on a `grid` (the world kept), its scene `scene`
/// (coupled or with its coupling taken out) stepped inside it.
fn coupled(
    preset: &str,
    scene: &str,
    grid: usize,
    coupling: bool,
    edit: impl Fn(&mut phyxel::Model),
) -> (Session, Shared) {
    let l = phyxel_session::load(preset, Some([grid, grid]), false).unwrap();
    let mut model = l.model;
    edit(&mut model);
    let coef = phyxel::Coefficients::new(&model, &l.origin).unwrap();
    let mut s = Session::new(model, l.origin, coef, Placement::new(BackendChoice::Cpu)).unwrap();
    let mut sc = phyxel_upstream::scenes::resolve(scene).unwrap();
    if !coupling {
        sc.coupling = None;
    }
    let shared = Shared(Arc::new(Mutex::new(Stepped::new(Engine::new(&sc).unwrap()))));
    s.add_marker_source(Box::new(shared.clone())).unwrap();
    (s, shared)
}

fn corr(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len() as f64;
    let (ma, mb) = (a.iter().sum::<f64>() / n, b.iter().sum::<f64>() / n);
    let cov: f64 = a.iter().zip(b).map(|(x, y)| (x - ma) * (y - mb)).sum();
    let va: f64 = a.iter().map(|x| (x - ma).powi(2)).sum();
    let vb: f64 = b.iter().map(|y| (y - mb).powi(2)).sum();
    cov / (va * vb).sqrt()
}

/// The deformation under world point (x, y) (the nearest phyxel).
fn u_at(s: &Session, u: &[f32], x: f64, y: f64) -> f64 {
    let c = s.coefficients();
    let pl = &c.calibration;
    let i = (((x as f32 - pl.origin[0]) / pl.pitch[0]) as usize).min(c.width() - 1);
    let j = (((y as f32 - pl.origin[1]) / pl.pitch[1]) as usize).min(c.height() - 1);
    u[j * c.width() + i] as f64
}

/// Step `seconds` of model time in batches of 10 ms, calling `each` after
/// every batch; asserts the upstream's kinetic energy stays bounded (no
/// more than twice its largest of the first 10 s once the scene is under
/// way, and finite) and the coat's deformation finite.
fn run_bounded(s: &mut Session, sh: &Shared, seconds: f64, mut each: impl FnMut(&Session, &Engine, &[f32])) -> f64 {
    let mut u = Vec::new();
    let (mut early, mut late) = (0.0f64, 0.0f64);
    while s.time() < seconds - 1e-9 {
        s.step(10).unwrap();
        s.deformation(&mut u);
        let e = sh.0.lock().unwrap();
        let ke = e.engine.kinetic_energy();
        assert!(ke.is_finite() && u.iter().all(|v| v.is_finite()), "at t = {}: energy {ke}", s.time());
        if s.time() < 10.0 {
            early = early.max(ke);
        } else {
            late = late.max(ke);
        }
        each(s, &e.engine, &u);
    }
    eprintln!("kinetic energy: largest {early:.3} J in the first 10 s, {late:.3} J after");
    assert!(
        late <= 2.0 * early + 1e-9,
        "the coupled system gained energy: {late} J after 10 s against {early} J before"
    );
    late
}

// promise: boats-afloat
/// `boats-afloat`: the hulls float, held up by the lake alone, for 60 s of
/// model time; each heaves with the water under it (their heights
/// correlate), and the energy stays bounded.
#[test]
fn boats_float_and_heave_with_the_water_under_them() {
    let (mut s, sh) = coupled("boats-afloat", "boats-afloat", 128, true, |_| {});
    let (mut hull, mut water) = (Vec::new(), Vec::new());
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    run_bounded(&mut s, &sh, 60.0, |s, e, u| {
        let p = e.positions()[0];
        if s.time() > 2.0 {
            hull.push(p[2]);
            water.push(u_at(s, u, p[0], p[1]));
            (lo, hi) = (lo.min(p[2]), hi.max(p[2]));
        }
    });
    let r = corr(&hull, &water);
    eprintln!("hull 0 between z = {lo:.4} and {hi:.4} m; its heave against the water under it: r = {r:.2}");
    // afloat: neither sunk through the lake (the marker's centre below its surface) nor flown off it
    assert!(lo > 0.0 && hi < 0.05, "the hull left the water: z in [{lo}, {hi}]");
    assert!(hi - lo > 1e-4, "the hull never heaved ({lo} to {hi})");
    assert!(r > 0.5, "the hull's heave does not follow the water under it: r = {r}");
}

/// `vehicles-sinking`: the wheels sink until the soil holds them, deeper in
/// the loose soil of the preset than in one ten times as stiff with a ten
/// times larger elastic play; 60 s with bounded energy.
#[test]
fn wheels_sink_deeper_in_loose_soil_than_on_hard_ground() {
    let depth = |hard: bool| {
        let (mut s, sh) = coupled("vehicles-sinking", "vehicles-sinking", 256, true, |m| {
            if hard {
                m.ground.stiffness *= 10.0;
                m.ground.threshold *= 10.0;
            }
        });
        let mut zs = Vec::new();
        let seconds = if hard { 20.0 } else { 60.0 };
        run_bounded(&mut s, &sh, seconds, |s, e, _| {
            if s.time() > 2.0 {
                zs.push(e.positions()[0][2]);
            }
        });
        let mut u = Vec::new();
        s.deformation(&mut u);
        let track = u.iter().fold(0.0f32, |a, &v| a.min(v));
        (zs.iter().sum::<f64>() / zs.len() as f64, track)
    };
    let (loose, loose_track) = depth(false);
    let (hard, hard_track) = depth(true);
    eprintln!("wheel centre: {loose:.4} m in loose soil, {hard:.4} m on hard; deepest track {loose_track:.4} against {hard_track:.4} m");
    assert!(loose < hard - 0.002, "the wheel should sink deeper in loose soil: {loose} against {hard}");
    assert!(
        loose_track < hard_track - 0.005,
        "the loose soil's track should be deeper: {loose_track} against {hard_track}"
    );
}

// promise: vehicles-sinking
/// `vehicles-sinking` as its description promises, at the preset's own
/// grid (256², 1 cm phyxels: a phyxel's stiffness is its own, so the soil
/// under a wheel is as stiff as the phyxels it presses): over its 12 s the
/// vehicles are pulled metres along their roads, the wheels sink until the
/// soil holds them, and leave tracks along the whole way — under the
/// points each wheel passed, the soil stays pressed millimetres deep.
#[test]
fn vehicles_sinking_leaves_deep_tracks_along_the_wheels_paths() {
    let (mut s, sh) = coupled("vehicles-sinking", "vehicles-sinking", 256, true, |_| {});
    let wheels: Vec<usize> = sh.0.lock().unwrap().engine.felt().map(|(i, _)| i).collect();
    assert_eq!(wheels.len(), 8, "two vehicles of four wheels");
    // where each wheel was, every 0.1 s
    let mut paths: Vec<Vec<[f64; 3]>> = vec![Vec::new(); wheels.len()];
    let mut t_next = 0.0;
    run_bounded(&mut s, &sh, 12.0, |s, e, _| {
        if s.time() >= t_next {
            for (k, &i) in wheels.iter().enumerate() {
                paths[k].push(e.positions()[i]);
            }
            t_next += 0.1;
        }
    });
    let mut u = Vec::new();
    s.deformation(&mut u);
    let c = s.coefficients().clone();
    let (w, h) = (c.width(), c.height());
    // the deepest the soil is within 2 cm of a point (a wheel's footprint's middle)
    let pressed = |x: f64, y: f64| {
        let (ci, cj) = (
            ((x - c.calibration.origin[0] as f64) / 0.01) as i64,
            ((y - c.calibration.origin[1] as f64) / 0.01) as i64,
        );
        let mut d = 0.0f32;
        for j in (cj - 2).max(0)..(cj + 3).min(h as i64) {
            for i in (ci - 2).max(0)..(ci + 3).min(w as i64) {
                d = d.min(u[j as usize * w + i as usize]);
            }
        }
        d
    };
    for (k, p) in paths.iter().enumerate() {
        let travelled: f64 = p.windows(2).map(|q| (q[1][0] - q[0][0]).hypot(q[1][1] - q[0][1])).sum();
        // the way behind the wheel: from 1 s in to half a second before the end, on the grid
        let behind: Vec<f32> = p[10..p.len() - 5]
            .iter()
            .filter(|q| q[0] > 0.05 && q[1] > 0.05 && q[0] < 2.51 && q[1] < 2.51)
            .map(|q| pressed(q[0], q[1]))
            .collect();
        let tracked = behind.iter().filter(|&&d| d < -0.003).count();
        let mean_depth = behind.iter().map(|&d| d as f64).sum::<f64>() / behind.len().max(1) as f64;
        eprintln!(
            "wheel {k}: travelled {travelled:.2} m; {tracked} of {} points behind it pressed deeper than 3 mm, {:.1} mm on average",
            behind.len(),
            -1e3 * mean_depth
        );
        // pulled at 0.4 m/s for 12 s: metres, not a few centimetres of settling
        assert!(travelled > 2.5, "wheel {k} was pulled only {travelled:.2} m");
        assert!(behind.len() > 40, "wheel {k} left the grid");
        assert!(
            tracked as f64 >= 0.9 * behind.len() as f64,
            "wheel {k}: a track along {tracked} of {} points",
            behind.len()
        );
        assert!(mean_depth < -0.004, "wheel {k}: its track is {:.1} mm deep", -1e3 * mean_depth);
    }
}

// promise: digging-resisted
/// `digger-felt`: the sand pushes the teeth back. Against the same scene
/// uncoupled (the teeth go where the gesture takes them), they dip less
/// deep and the gesture's link pulls harder — what a haptic device renders.
#[test]
fn the_digging_tool_meets_resistance() {
    let dig = |coupling: bool| {
        let (mut s, sh) = coupled("digging-resisted", "digger-felt", 128, coupling, |_| {});
        let (mut deepest, mut pull) = (f64::INFINITY, 0.0f64);
        let mut track = |_: &Session, e: &Engine, _: &[f32]| {
            deepest = deepest.min(e.positions()[1][2]);
            pull = pull.max(e.gesture_force().map_or(0.0, |f| f[2].abs()));
        };
        if coupling {
            run_bounded(&mut s, &sh, 60.0, track);
        } else {
            while s.time() < 12.0 {
                s.step(10).unwrap();
                track(&s, &sh.0.lock().unwrap().engine, &[]);
            }
        }
        (deepest, pull)
    };
    let (free_depth, free_pull) = dig(false);
    let (felt_depth, felt_pull) = dig(true);
    eprintln!("deepest tooth: {free_depth:.4} m uncoupled, {felt_depth:.4} m coupled; the gesture's largest vertical pull {free_pull:.1} N against {felt_pull:.1} N");
    assert!(felt_depth > free_depth + 0.005, "the sand should hold the teeth up: {felt_depth} against {free_depth}");
    assert!(felt_pull > 1.5 * free_pull, "the gesture should pull harder: {felt_pull} N against {free_pull} N");
}
