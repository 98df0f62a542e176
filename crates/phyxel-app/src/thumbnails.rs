//! Thumbnails for the preset library: each preset run small on the CPU on a
//! background thread (its own markers or scene), coloured by its colour map.

use std::sync::mpsc::{self, Receiver};

use phyxel::markers::MarkerSource;
use phyxel::model::{presets, Coefficients, Origin};
use phyxel::output::robust_amplitude;
use phyxel::{Backend, CpuSimulation, Marker};

pub const SIZE: usize = 64;

/// `(preset, RGBA pixels SIZE×SIZE)` as they are ready.
pub fn start() -> Receiver<(String, Vec<u8>)> {
    let (tx, rx) = mpsc::channel();
    let _ = std::thread::Builder::new().name("phyxel-thumbnails".into()).spawn(move || {
        for (name, _) in presets::BUILT_IN {
            if let Some(px) = thumbnail(name) {
                if tx.send((name.to_string(), px)).is_err() {
                    return;
                }
            }
        }
    });
    rx
}

fn thumbnail(name: &str) -> Option<Vec<u8>> {
    let model = presets::built_in(name).ok()?;
    let model = model.variants().ok()?.remove(0).1.resized(SIZE, SIZE);
    let coef = Coefficients::new(&model, &Origin::BuiltIn(name.into())).ok()?;
    let mut sim = CpuSimulation::with_threads(coef.clone(), Some(1));
    let mut src: Box<dyn MarkerSource> = match &model.upstream {
        Some(s) => {
            let scene = phyxel_upstream::scenes::resolve(s).ok()?;
            Box::new(phyxel_upstream::run::Stepped::new(phyxel_upstream::Engine::new(&scene).ok()?))
        }
        None => phyxel::pipeline::marker_source(&model, None).ok()?,
    };
    let steps = (model.preview.seconds.unwrap_or(3.0).min(6.0) / coef.tech) as u64;
    let mut f: Vec<Marker> = Vec::new();
    for n in 0..steps {
        src.markers_at(n as f64 * coef.tech, &mut f);
        sim.set_markers(&f);
        sim.step().ok()?;
    }
    let mut u = Vec::new();
    sim.read_deformation(&mut u);
    let range = model.preview.range.unwrap_or_else(|| 1.5 * robust_amplitude(&u)).max(1e-9);
    let map = model.preview.colormap.unwrap_or_default();
    let mut px = Vec::with_capacity(SIZE * SIZE * 4);
    for row in (0..SIZE).rev() {
        for i in 0..SIZE {
            let t = ((u[row * SIZE + i] + range) / (2.0 * range)).clamp(0.0, 1.0);
            let [r, g, b] = map.rgb(t);
            px.extend_from_slice(&[r, g, b, 255]);
        }
    }
    Some(px)
}
