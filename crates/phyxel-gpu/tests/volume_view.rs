//! Drawing a volume (docs/gpu.md#drawing-a-volume): the GPU's density pass
//! gives the CPU's numbers, from the CPU kernel's state and from the GPU
//! kernel's buffer in place, and each view matches its reference picture.

use std::path::Path;
use std::sync::Arc;

use phyxel::model::{Model, Origin};
use phyxel::output::{VolumeChannel, VolumeView};
use phyxel::volume::surface::density;
use phyxel::volume::{VolumeBackend, VolumeCoefficients, VolumeCpu};
use phyxel_gpu::golden::{check, Tolerance};
use phyxel_gpu::render::volume::{VolumeLook, VolumeRenderer};
use phyxel_gpu::{AdapterChoice, Gpu, GpuVolume};

fn gpu() -> Option<Arc<Gpu>> {
    match Gpu::new(AdapterChoice::Any) {
        Ok(g) => Some(g),
        Err(e) if std::env::var("PHYXEL_REQUIRE_GPU").is_ok_and(|v| v == "1") => panic!("PHYXEL_REQUIRE_GPU=1 but {e}"),
        Err(e) => {
            eprintln!("NOTICE: GPU tests skipped: {e}");
            None
        }
    }
}

/// The clay block of data/volumes, its tool a third of the way through after `steps`.
fn clay(steps: usize) -> (VolumeCoefficients, VolumeCpu) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/volumes/clay-block.toml");
    let text = std::fs::read_to_string(&path).unwrap();
    let m = Model::from_toml(&text, &Origin::File(path.clone())).unwrap();
    let c = VolumeCoefficients::new(&m, &Origin::File(path)).unwrap();
    let mut sim = VolumeCpu::new(c.clone());
    let frames = phyxel::pipeline::scripted_frames(&m, steps);
    for f in &frames {
        sim.set_markers(f);
        sim.step().unwrap();
    }
    (c, sim)
}

#[test]
fn the_density_pass_gives_the_cpus_numbers() {
    let Some(g) = gpu() else { return };
    let (c, sim) = clay(400);
    let cpu = density(&c, sim.state());
    let mut r = VolumeRenderer::new(g.clone(), &c, [32, 32]);
    r.render_state(sim.state(), &VolumeLook::default());
    let from_upload = r.read_density();
    let off = cpu.cells.iter().zip(&from_upload).filter(|(a, b)| a != b).count();
    let worst = cpu.cells.iter().zip(&from_upload).map(|(a, b)| a.abs_diff(*b)).max().unwrap_or(0);
    eprintln!("density from the CPU state: {off} of {} cells differ, by {worst} at most (of 65536)", cpu.cells.len());
    assert!(worst <= 8, "the GPU's density is not the CPU's: {worst}");
    // the GPU kernel's own buffer, in place
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/volumes/clay-block.toml");
    let m = Model::from_toml(&std::fs::read_to_string(&path).unwrap(), &Origin::File(path)).unwrap();
    let mut gv = GpuVolume::new(g.clone(), c.clone()).unwrap();
    for f in &phyxel::pipeline::scripted_frames(&m, 400) {
        gv.set_markers(f);
        gv.step().unwrap();
    }
    let (buf, offset) = gv.displacement_buffer();
    r.render_buffer(buf, offset, &VolumeLook::default());
    let in_place = r.read_density();
    let mass = |v: &[u32]| v.iter().map(|&x| x as f64).sum::<f64>() / 65536.0;
    eprintln!("mass: CPU {:.3}, GPU in place {:.3} (phyxels {})", mass(&cpu.cells), mass(&in_place), c.len());
    assert!((mass(&in_place) - mass(&cpu.cells)).abs() < 1e-3 * c.len() as f64);
    assert!((mass(&cpu.cells) - c.len() as f64).abs() < 0.01 * c.len() as f64, "every phyxel's weight is in the grid");
}

#[test]
fn each_view_of_a_volume_matches_its_reference() {
    let Some(g) = gpu() else { return };
    let (c, sim) = clay(600);
    let mut r = VolumeRenderer::new(g, &c, [200, 140]);
    r.set_markers(&[[0.2, 0.16, -0.05, 0.04]]);
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden");
    let views = [
        (
            "volume-surface",
            VolumeLook { view: VolumeView::Surface, channel: VolumeChannel::Density, ..Default::default() },
        ),
        ("volume-surface-coloured", VolumeLook { view: VolumeView::Surface, ..Default::default() }),
        ("volume-raymarch", VolumeLook { view: VolumeView::Raymarch, range: 0.02, ..Default::default() }),
        ("volume-slice", VolumeLook { view: VolumeView::Slice, range: 0.02, slice: (1, 0.5), ..Default::default() }),
        (
            "volume-slice-z",
            VolumeLook {
                view: VolumeView::Slice,
                channel: VolumeChannel::Z,
                range: 0.02,
                slice: (2, 0.7),
                camera: [10.0, 70.0, 2.0],
                ..Default::default()
            },
        ),
    ];
    for (name, look) in views {
        let img = r.render_state(sim.state(), &look);
        check(&dir.join(format!("{name}.png")), &img, Tolerance::RENDER).unwrap_or_else(|e| panic!("{e}"));
    }
}
