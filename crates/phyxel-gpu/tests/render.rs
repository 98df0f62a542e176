//! Golden images: each rendering mode draws a fixed field to a small image,
//! compared with a reference in `tests/golden/` within a tolerance (as
//! wgpu's own examples test themselves). `PHYXEL_UPDATE_GOLDEN=1` rewrites
//! the references; a changed reference is a reviewed commit.

use std::path::PathBuf;

use phyxel::output::ColorMap;
use phyxel_gpu::render::{Look, Palette, RenderMode, Renderer};
use phyxel_gpu::{AdapterChoice, Gpu};

use phyxel_gpu::selftest::render::{field, GRID, PICTURE};

fn check(name: &str, img: &image::RgbaImage) {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/golden").join(format!("{name}.png"));
    if let Err(e) = phyxel_gpu::golden::check(&path, img, phyxel_gpu::golden::Tolerance::RENDER) {
        panic!("{e}");
    }
}

fn renderer() -> Option<Renderer> {
    gpu().map(|g| Renderer::new(g, GRID, PICTURE))
}

fn gpu() -> Option<std::sync::Arc<Gpu>> {
    match Gpu::new(AdapterChoice::Any) {
        Ok(g) => Some(g),
        Err(e) if std::env::var("PHYXEL_REQUIRE_GPU").is_ok_and(|v| v == "1") => panic!("PHYXEL_REQUIRE_GPU=1 but {e}"),
        Err(e) => {
            eprintln!("NOTICE: rendering tests skipped: {e}");
            None
        }
    }
}

#[test]
fn colour_maps_match_their_references() {
    let Some(mut r) = renderer() else { return };
    let u = field();
    let mut look = Look { mode: RenderMode::Colormap, range: 1.0, ..Look::default() };
    for (name, p) in [
        ("colormap-viridis", Palette::Named(ColorMap::Viridis)),
        ("colormap-diverging", Palette::Named(ColorMap::Diverging)),
        ("colormap-pinscreen-axis", Palette::Axis([255, 255, 255], [0, 0, 0])),
    ] {
        look.palette = p;
        check(name, &r.render_field(&u, &look));
    }
    // the 3×3 kernel: a box blur softens the ring
    look.palette = Palette::Named(ColorMap::Grey);
    look.kernel = Some([1.0 / 9.0; 9]);
    check("colormap-grey-blurred", &r.render_field(&u, &look));
}

#[test]
fn bump_maps_match_their_references() {
    let Some(mut r) = renderer() else { return };
    let u = field();
    let look = Look { mode: RenderMode::Bump, range: 1.0, ..Look::default() };
    check("bump", &r.render_field(&u, &look));
    // the light moved to the other side flips the shading
    let look = Look { light: [0.6, -0.5, 0.7], ..look };
    check("bump-light-moved", &r.render_field(&u, &look));
    // over an image instead of a base colour
    r.set_water_images(&phyxel_gpu::render::default_background(128), &phyxel_gpu::render::default_sky(64));
    let look = Look { base_image: true, ..look };
    check("bump-over-image", &r.render_field(&u, &look));
}

#[test]
fn water_matches_its_reference() {
    let Some(mut r) = renderer() else { return };
    let look = Look { mode: RenderMode::Water, range: 1.0, base: [0.78, 0.88, 0.92], relief: 6.0, ..Look::default() };
    check("water", &r.render_field(&field(), &look));
}

#[test]
fn displacement_matches_its_reference() {
    let Some(mut r) = renderer() else { return };
    let look = Look {
        mode: RenderMode::Displacement,
        range: 1.0,
        palette: Palette::Named(ColorMap::Viridis),
        ..Look::default()
    };
    check("displacement", &r.render_field(&field(), &look));
    let look = Look { camera: [60.0, 20.0, 2.0], height: 0.25, ..look };
    check("displacement-orbited", &r.render_field(&field(), &look));
}

#[test]
fn the_overlay_draws_markers_outline_and_axes() {
    let Some(mut r) = renderer() else { return };
    r.set_overlay(&[[22.0, 26.0, 5.0], [50.0, 10.0, 3.0]]);
    let look = Look {
        mode: RenderMode::Colormap,
        range: 1.0,
        overlay: true,
        palette: Palette::Named(ColorMap::Grey),
        ..Look::default()
    };
    let img = r.render_field(&field(), &look);
    check("overlay", &img);
    // the sphere over the dent is reddish, the grid's outline white
    let p = img.get_pixel(44, 43);
    assert!(p[0] > p[2] + 60, "{p:?}");
    assert!(img.get_pixel(64, 0)[0] > 230 && img.get_pixel(64, 0)[2] > 230);
}

#[test]
fn the_colour_map_follows_the_range_and_north_is_up() {
    let Some(mut r) = renderer() else { return };
    // a ramp rising northwards: the top row of the picture is the highest deformation
    let (w, h) = (GRID[0], GRID[1]);
    let u: Vec<f32> = (0..w * h).map(|p| (p / w) as f32 / (h - 1) as f32 * 2.0 - 1.0).collect();
    let look =
        Look { mode: RenderMode::Colormap, palette: Palette::Named(ColorMap::Grey), range: 1.0, ..Look::default() };
    let img = r.render_field(&u, &look);
    let top = img.get_pixel(64, 1)[0];
    let bottom = img.get_pixel(64, 94)[0];
    assert!(top > 240 && bottom < 15, "top {top}, bottom {bottom}");
}

#[test]
fn a_solid_mask_is_drawn_as_rock_and_leaves_the_surface_alone() {
    let Some(mut r) = renderer() else { return };
    let u = field();
    let look = Look { mode: RenderMode::Water, range: 1.0, ..Look::default() };
    let plain = r.render_field(&u, &look);
    // the right quarter of the grid solid (a coast)
    let mobile: Vec<f32> = (0..GRID[0] * GRID[1]).map(|p| if p % GRID[0] >= 48 { 0.0 } else { 1.0 }).collect();
    r.set_solid(Some(&mobile));
    let coast = r.render_field(&u, &look);
    check("water-coast", &coast);
    // pixels well inside the water are untouched, those on the rock are stone-coloured
    for y in 0..96 {
        for x in 0..80 {
            assert_eq!(plain.get_pixel(x, y), coast.get_pixel(x, y), "water at ({x}, {y}) changed");
        }
        for x in 104..128 {
            let p = coast.get_pixel(x, y);
            assert!(p[0] > p[2] && p[1] > p[2] && p[0] > 120, "rock at ({x}, {y}) is {p:?}");
        }
    }
    r.set_solid(None);
    assert_eq!(r.render_field(&u, &look), plain, "without the mask the picture is as before");
}

/// The shader draws phyxel (i, j) where `PictureMap` says it does (the app
/// maps the pointer with it): one raised phyxel, on a picture wider than
/// the grid's aspect and on one taller.
#[test]
fn a_phyxel_is_drawn_where_the_picture_map_says() {
    let Some(gpu) = gpu() else { return };
    for size in [[200u32, 90], [90, 200]] {
        let grid = [40usize, 30];
        let mut r = Renderer::new(gpu.clone(), grid, size);
        let (pi, pj) = (21usize, 7usize); // east of the centre, near the south edge: on both pictures
        let mut u = vec![0.0f32; grid[0] * grid[1]];
        u[pj * grid[0] + pi] = 1.0;
        let look = Look { palette: Palette::Named(ColorMap::Grey), range: 1.0, ..Look::default() };
        let img = r.render_field(&u, &look);
        // the brightest pixel is the raised phyxel's centre
        let (mut best, mut at) = (0u32, (0u32, 0u32));
        for (x, y, p) in img.enumerate_pixels() {
            if p[0] as u32 > best {
                (best, at) = (p[0] as u32, (x, y));
            }
        }
        let map = phyxel_gpu::render::PictureMap::new([size[0] as f32, size[1] as f32], grid);
        let want = map.picture_at([pi as f32, pj as f32]);
        let d = ((at.0 as f32 + 0.5 - want[0]).powi(2) + (at.1 as f32 + 0.5 - want[1]).powi(2)).sqrt();
        // within a pixel and a bit: a half-phyxel error (the 0.5 offset) is 2.5–3.3 pixels here
        assert!(d <= 0.25 * map.scale() + 0.71, "{size:?}: drawn at {at:?}, the map says {want:?} ({d:.1} px off)");
    }
}

/// What `phyxel selftest --gpu` checks of the renderer (each mode against
/// the pictures built into the binary) holds here too.
#[test]
fn the_selftest_s_pictures_match() {
    let Some(g) = gpu() else { return };
    phyxel_gpu::selftest::render::renders_match(&g).unwrap_or_else(|e| panic!("{e}"));
}
