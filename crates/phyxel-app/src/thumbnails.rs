//! Thumbnails for the preset library: each preset's gallery picture
//! (docs/gallery/, rendered by `scripts/gallery` in the preset's own look at
//! the moment its preview names), shrunk on a background thread. A preset
//! without one (a user's TOML file) is run small on the CPU and coloured by
//! its colour map.

use std::sync::mpsc::{self, Receiver};

use phyxel::coefficients::Coefficients;
use phyxel::markers::MarkerSource;
use phyxel::model::{presets, Origin};
use phyxel::output::robust_amplitude;
use phyxel::{Backend, CpuSimulation, Marker};

pub const SIZE: usize = 64;

/// The gallery's pictures, in the binary so the app finds them anywhere.
const GALLERY: &[(&str, &[u8])] = &[
    ("axis-vs-diagonal", include_bytes!("../../../docs/gallery/axis-vs-diagonal.png")),
    ("boats-afloat", include_bytes!("../../../docs/gallery/boats-afloat.png")),
    ("digging-resisted", include_bytes!("../../../docs/gallery/digging-resisted.png")),
    ("fossil-hard", include_bytes!("../../../docs/gallery/fossil-hard.png")),
    ("fossil-soft", include_bytes!("../../../docs/gallery/fossil-soft.png")),
    ("lake-boats", include_bytes!("../../../docs/gallery/lake-boats.png")),
    ("loose-soil-tracks", include_bytes!("../../../docs/gallery/loose-soil-tracks.png")),
    ("oil-painting", include_bytes!("../../../docs/gallery/oil-painting.png")),
    ("pinscreen", include_bytes!("../../../docs/gallery/pinscreen.png")),
    ("quantisation", include_bytes!("../../../docs/gallery/quantisation.png")),
    ("ripples", include_bytes!("../../../docs/gallery/ripples.png")),
    ("sand-rub", include_bytes!("../../../docs/gallery/sand-rub.png")),
    ("scraped-relief", include_bytes!("../../../docs/gallery/scraped-relief.png")),
    ("scrape-seen-and-heard", include_bytes!("../../../docs/gallery/scrape-seen-and-heard.png")),
    ("sandy-terrain", include_bytes!("../../../docs/gallery/sandy-terrain.png")),
    ("smoke-coating", include_bytes!("../../../docs/gallery/smoke-coating.png")),
    ("struck-membrane", include_bytes!("../../../docs/gallery/struck-membrane.png")),
    ("terrain-generation", include_bytes!("../../../docs/gallery/terrain-generation.png")),
    ("vehicles-sinking", include_bytes!("../../../docs/gallery/vehicles-sinking.png")),
    ("wide-waves", include_bytes!("../../../docs/gallery/wide-waves.png")),
];

/// `(preset, RGBA pixels SIZE×SIZE)` as they are ready.
pub fn start() -> Receiver<(String, Vec<u8>)> {
    let (tx, rx) = mpsc::channel();
    let _ = std::thread::Builder::new().name("phyxel-thumbnails".into()).spawn(move || {
        for (name, _) in presets::BUILT_IN {
            if let Some(px) = from_gallery(name).or_else(|| simulated(name)) {
                if tx.send((name.to_string(), px)).is_err() {
                    return;
                }
            }
        }
    });
    rx
}

/// The gallery picture's centre square, shrunk to SIZE (a side-by-side
/// comparison keeps its middle, where the two halves meet).
fn from_gallery(name: &str) -> Option<Vec<u8>> {
    let (_, bytes) = GALLERY.iter().find(|(n, _)| *n == name)?;
    let img = image::load_from_memory(bytes).ok()?.to_rgba8();
    let side = img.width().min(img.height());
    let (x, y) = ((img.width() - side) / 2, (img.height() - side) / 2);
    let square = image::imageops::crop_imm(&img, x, y, side, side).to_image();
    let small = image::imageops::resize(&square, SIZE as u32, SIZE as u32, image::imageops::FilterType::Triangle);
    Some(small.into_raw())
}

fn simulated(name: &str) -> Option<Vec<u8>> {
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

#[cfg(test)]
mod tests {
    #[test]
    fn every_built_in_preset_has_its_gallery_picture() {
        for (name, _) in phyxel::model::presets::BUILT_IN {
            if *name == "bench" {
                continue;
            }
            let px = super::from_gallery(name).unwrap_or_else(|| {
                panic!("no gallery picture for {name}: run scripts/gallery {name} and list it in GALLERY")
            });
            assert_eq!(px.len(), super::SIZE * super::SIZE * 4);
        }
    }
}
