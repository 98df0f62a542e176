//! Frame files: exact NPY layout, PNG16 and EXR round trips, index.json.

use phyxel::output::{FrameFormat, FrameWriter};

fn field(w: usize, h: usize) -> Vec<f32> {
    (0..w * h).map(|p| ((p % w) as f32 - 3.0) * 0.01 + (p / w) as f32 * 0.001).collect()
}

fn dir(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("phyxel-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

#[test]
fn npy_is_numpy_format_1_0() {
    let d = dir("npy");
    let u = field(7, 5);
    let mut w = FrameWriter::new(&d, FrameFormat::Npy, 7, 5, "t").unwrap();
    let path = w.write(&u, 3, 0.1).unwrap();
    let bytes = std::fs::read(path).unwrap();
    assert_eq!(&bytes[..8], b"\x93NUMPY\x01\x00");
    let hl = u16::from_le_bytes([bytes[8], bytes[9]]) as usize;
    assert_eq!((10 + hl) % 64, 0, "header must pad the data to 64 bytes");
    let header = std::str::from_utf8(&bytes[10..10 + hl]).unwrap();
    assert!(
        header.contains("'descr': '<f4'") && header.contains("'shape': (5, 7)") && header.ends_with('\n'),
        "{header}"
    );
    let data: Vec<f32> = bytes[10 + hl..].chunks(4).map(|c| f32::from_le_bytes(c.try_into().unwrap())).collect();
    assert_eq!(data, u);
    let index: serde_json::Value = serde_json::from_slice(&std::fs::read(d.join("index.json")).unwrap()).unwrap();
    assert_eq!(index["frames"][0]["step"], 3);
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn png16_and_exr_keep_the_values() {
    let d = dir("raw");
    let u = field(9, 6);
    let mut w = FrameWriter::new(&d, FrameFormat::Png16, 9, 6, "t").unwrap().with_range(Some(0.1));
    let p = w.write(&u, 0, 0.0).unwrap();
    let img = image::open(&p).unwrap().to_luma16();
    assert_eq!(img.dimensions(), (9, 6));
    // north-up: the file's top row is the grid's last row
    for j in 0..6 {
        for i in 0..9 {
            let v = img.get_pixel(i as u32, (5 - j) as u32).0[0] as f32 / 65535.0 * 0.2 - 0.1;
            assert!((v - u[j * 9 + i]).abs() < 1e-5, "png16 ({i}, {j})");
        }
    }
    let mut w = FrameWriter::new(&d, FrameFormat::Exr, 9, 6, "t").unwrap();
    let p = w.write(&u, 0, 0.0).unwrap();
    let img = exr::prelude::read_first_flat_layer_from_file(&p).unwrap();
    assert_eq!(img.layer_data.size.width(), 9);
    let y = img.layer_data.channel_data.list.iter().find(|c| c.name.eq("Y")).expect("channel Y");
    for j in 0..6 {
        for i in 0..9 {
            assert_eq!(y.sample_data.value_by_flat_index((5 - j) * 9 + i).to_f32(), u[j * 9 + i]);
        }
    }
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn preview_png_and_animation() {
    let d = dir("png");
    let mut w = FrameWriter::new(&d, FrameFormat::Png, 16, 8, "t").unwrap().keep_previews(true);
    for k in 0..3 {
        let u: Vec<f32> = field(16, 8).iter().map(|v| v * k as f32).collect();
        w.write(&u, k, 0.0).unwrap();
    }
    let img = image::open(d.join("frame_000001.png")).unwrap();
    assert_eq!((img.width(), img.height()), (16, 8));
    let gif = w.write_animation("animation.gif", 10).unwrap().unwrap();
    assert!(std::fs::metadata(gif).unwrap().len() > 100);
    std::fs::remove_dir_all(&d).ok();
}
