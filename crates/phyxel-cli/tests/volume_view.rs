//! A volume drawn and exported from the command line (docs/gpu.md#drawing-a-volume,
//! docs/model.md#the-material-and-its-surface).

use std::path::PathBuf;

use crate::common::{phyxel, text};

fn tmp(name: &str) -> PathBuf {
    crate::common::scratch("volume", name)
}

fn clay() -> String {
    concat!(env!("CARGO_MANIFEST_DIR"), "/../../data/volumes/clay-block.toml").to_string()
}

#[test]
fn run_writes_a_volumes_surface_as_a_mesh() {
    let d = tmp("mesh");
    let ply = d.join("clay.ply");
    let out = d.join("frames");
    let o = phyxel(&[
        "run",
        "--preset",
        &clay(),
        "--steps",
        "300",
        "--every",
        "100",
        "--out",
        out.to_str().unwrap(),
        "--mesh",
        ply.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(text(&o).contains("vertices") && ply.exists(), "{}", text(&o));
    let head = std::fs::read(&ply).unwrap();
    assert!(head.starts_with(b"ply\nformat binary_little_endian 1.0"), "{:?}", String::from_utf8_lossy(&head[..40]));
    // one mesh a frame into a folder
    let dir = format!("{}/", d.join("meshes").display());
    let o = phyxel(&[
        "run",
        "--preset",
        &clay(),
        "--steps",
        "200",
        "--every",
        "100",
        "--out",
        out.to_str().unwrap(),
        "--mesh",
        &dir,
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let n = std::fs::read_dir(d.join("meshes")).unwrap().count();
    assert_eq!(n, 3, "meshes at steps 0, 100 and 200");
    // a coat has no mesh; a mesh has a kind
    let o = phyxel(&["run", "--preset", "ripples", "--steps", "2", "--mesh", "x.ply"]);
    assert!(!o.status.success() && text(&o).contains("2D coat"), "{}", text(&o));
    let o = phyxel(&["run", "--preset", &clay(), "--steps", "2", "--mesh", "x.stl"]);
    assert!(!o.status.success() && text(&o).contains(".ply or FILE.obj"), "{}", text(&o));
}

#[test]
fn render_draws_each_view_of_a_volume() {
    let d = tmp("render");
    for (view, extra) in [("surface", None), ("raymarch", Some("--range=0.02")), ("slice", Some("--slice=y:0.5"))] {
        let png = d.join(format!("{view}.png"));
        let preset = clay();
        let mut args = vec!["render", "--preset", &preset, "--view", view, "--frames", "2", "--fps", "10"];
        args.extend(["--size", "96x64", "--out", png.to_str().unwrap()]);
        args.extend(extra);
        let o = phyxel(&args);
        let t = text(&o);
        if !o.status.success() && t.contains("GPU adapter") {
            assert!(std::env::var("PHYXEL_REQUIRE_GPU").map_or(true, |v| v != "1"), "{t}");
            eprintln!("NOTICE: render skipped: {t}");
            return;
        }
        assert!(o.status.success(), "{t}");
        let img = image::open(&png).unwrap().to_rgb8();
        assert_eq!(img.dimensions(), (96, 64));
        // the block is in the picture: its middle is not the backdrop
        let c = img.get_pixel(48, 32);
        assert!(c.0.iter().map(|&v| v as u32).sum::<u32>() > 90, "{view}: the middle is {c:?}");
    }
    let o = phyxel(&["render", "--preset", "ripples", "--view", "slice", "--frames", "1", "--out", "x.png"]);
    assert!(!o.status.success() && text(&o).contains("2D coat"), "{}", text(&o));
    let o = phyxel(&["render", "--preset", &clay(), "--slice", "w:0.5", "--frames", "1", "--out", "x.png"]);
    assert!(!o.status.success() && text(&o).contains("not an axis"), "{}", text(&o));
}
