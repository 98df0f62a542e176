//! Greyscale maps resampled onto the grid.
//!
//! Convention (also for every image phyxel writes): the image's top row is
//! the grid's last row (j = H − 1), so a picture looks upright with y up.

use std::path::Path;

/// Read a greyscale (or colour, converted to luma) image and resample it
/// bilinearly to `width × height` phyxels, values in [0, 1], row-major by j.
pub fn load_grey(path: &Path, width: usize, height: usize) -> Result<Vec<f32>, String> {
    let img = image::open(path).map_err(|e| format!("cannot read image {}: {e}", path.display()))?;
    let g = img.to_luma32f();
    Ok(resample(g.as_raw(), g.width() as usize, g.height() as usize, width, height))
}

/// The same from an encoded image in memory (the built-in presets' maps).
pub fn load_grey_bytes(bytes: &[u8], name: &str, width: usize, height: usize) -> Result<Vec<f32>, String> {
    let img = image::load_from_memory(bytes).map_err(|e| format!("cannot decode image {name}: {e}"))?;
    let g = img.to_luma32f();
    Ok(resample(g.as_raw(), g.width() as usize, g.height() as usize, width, height))
}

/// Bilinear resampling of a row-major image (top row first) onto a grid (j = 0 at the bottom).
pub fn resample(src: &[f32], sw: usize, sh: usize, width: usize, height: usize) -> Vec<f32> {
    let mut out = vec![0.0; width * height];
    for j in 0..height {
        // grid row j (from the bottom) samples image row from the top
        let v = ((height - 1 - j) as f32 + 0.5) / height as f32 * sh as f32 - 0.5;
        let y0 = v.floor().clamp(0.0, (sh - 1) as f32) as usize;
        let y1 = (y0 + 1).min(sh - 1);
        let fy = (v - y0 as f32).clamp(0.0, 1.0);
        for i in 0..width {
            let u = (i as f32 + 0.5) / width as f32 * sw as f32 - 0.5;
            let x0 = u.floor().clamp(0.0, (sw - 1) as f32) as usize;
            let x1 = (x0 + 1).min(sw - 1);
            let fx = (u - x0 as f32).clamp(0.0, 1.0);
            let a = src[y0 * sw + x0] * (1.0 - fx) + src[y0 * sw + x1] * fx;
            let b = src[y1 * sw + x0] * (1.0 - fx) + src[y1 * sw + x1] * fx;
            out[j * width + i] = a * (1.0 - fy) + b * fy;
        }
    }
    out
}

/// Read a NumPy `.npy` array (versions 1–3, C order; booleans, integers
/// or floats of any width, either byte order) as its shape and its values
/// as float32, in the file's order.
pub fn load_npy(path: &Path) -> Result<(Vec<usize>, Vec<f32>), String> {
    let bytes = std::fs::read(path).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    parse_npy(&bytes).map_err(|e| format!("{}: {e}", path.display()))
}

/// [`load_npy`] of the file's bytes.
pub fn parse_npy(bytes: &[u8]) -> Result<(Vec<usize>, Vec<f32>), String> {
    if bytes.len() < 10 || &bytes[..6] != b"\x93NUMPY" {
        return Err("not a NumPy .npy file (no \\x93NUMPY magic)".into());
    }
    let (len, at) = match bytes[6] {
        1 => (u16::from_le_bytes([bytes[8], bytes[9]]) as usize, 10),
        2 | 3 if bytes.len() >= 12 => (u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize, 12),
        v => return Err(format!("npy version {v} is not one this reader knows (1, 2, 3)")),
    };
    let header = bytes.get(at..at + len).ok_or("the header is cut short")?;
    let header = std::str::from_utf8(header).map_err(|_| "the header is not text")?;
    let field = |key: &str| -> Result<&str, String> {
        let k = header.find(&format!("'{key}'")).ok_or(format!("the header has no '{key}': {header}"))?;
        Ok(header[k + key.len() + 2..].trim_start().trim_start_matches(':').trim_start())
    };
    if field("fortran_order")?.starts_with("True") {
        return Err("the array is in Fortran order: save it in C order (np.ascontiguousarray)".into());
    }
    let descr = field("descr")?;
    let descr = descr.trim_start_matches('\'');
    let descr = &descr[..descr.find('\'').ok_or("the header's descr is not a string")?];
    let shape = field("shape")?;
    let shape = &shape[shape.find('(').ok_or("no shape tuple")? + 1..shape.find(')').ok_or("no shape tuple")?];
    let shape: Vec<usize> = shape
        .split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(|s| s.parse::<usize>().map_err(|_| format!("the shape has `{s}`, not a size")))
        .collect::<Result<_, _>>()?;
    let count = shape.iter().try_fold(1usize, |a, &d| a.checked_mul(d)).ok_or("the shape overflows")?;
    let (order, kind, width) = {
        let b = descr.as_bytes();
        if b.len() < 3 {
            return Err(format!("dtype `{descr}` is not one this reader knows"));
        }
        let w: usize = descr[2..].parse().map_err(|_| format!("dtype `{descr}` is not one this reader knows"))?;
        (b[0], b[1], w)
    };
    let data = &bytes[at + len..];
    let need = count.checked_mul(width).ok_or("the shape overflows")?;
    if data.len() < need {
        return Err(format!("shape {shape:?} of {descr} needs {need} bytes of data, the file has {}", data.len()));
    }
    let big = order == b'>';
    let word = |c: &[u8]| -> u64 {
        let mut v = 0u64;
        for k in 0..c.len() {
            let byte = if big { c[k] } else { c[c.len() - 1 - k] };
            v = (v << 8) | byte as u64;
        }
        v
    };
    let value = |c: &[u8]| -> Result<f32, String> {
        let w = word(c);
        let bits = 8 * width as u32;
        Ok(match (kind, width) {
            (b'b', 1) => (w != 0) as u8 as f32,
            (b'u', 1 | 2 | 4 | 8) => w as f32,
            (b'i', 1 | 2 | 4 | 8) => (((w << (64 - bits)) as i64) >> (64 - bits)) as f32,
            (b'f', 4) => f32::from_bits(w as u32),
            (b'f', 8) => f64::from_bits(w) as f32,
            (b'f', 2) => half_to_f32(w as u16),
            _ => return Err(format!("dtype `{descr}` is not one this reader knows (bool, int, uint, float)")),
        })
    };
    let values = data[..need].chunks(width).map(value).collect::<Result<Vec<f32>, String>>()?;
    Ok((shape, values))
}

/// An IEEE half-precision value.
fn half_to_f32(h: u16) -> f32 {
    let (s, e, m) = ((h >> 15) as u32, ((h >> 10) & 0x1f) as i32, (h & 0x3ff) as f32);
    let v = match e {
        0 => m * 2f32.powi(-24),
        31 => {
            if m == 0.0 {
                f32::INFINITY
            } else {
                f32::NAN
            }
        }
        e => (1.0 + m / 1024.0) * 2f32.powi(e - 15),
    };
    if s == 1 {
        -v
    } else {
        v
    }
}

#[cfg(test)]
mod npy_tests {
    use super::*;

    fn npy(descr: &str, shape: &str, data: &[u8]) -> Vec<u8> {
        let mut h = format!("{{'descr': '{descr}', 'fortran_order': False, 'shape': {shape}, }}");
        while (10 + h.len() + 1) % 64 != 0 {
            h.push(' ');
        }
        h.push('\n');
        let mut out = b"\x93NUMPY\x01\x00".to_vec();
        out.extend((h.len() as u16).to_le_bytes());
        out.extend(h.as_bytes());
        out.extend(data);
        out
    }

    #[test]
    fn npy_arrays_of_every_kind_read_as_numpy_wrote_them() {
        let (s, v) = parse_npy(&npy("|b1", "(2, 3)", &[1, 0, 1, 1, 0, 0])).unwrap();
        assert_eq!((s, v), (vec![2, 3], vec![1.0, 0.0, 1.0, 1.0, 0.0, 0.0]));
        let (_, v) = parse_npy(&npy("|u1", "(2,)", &[0, 255])).unwrap();
        assert_eq!(v, [0.0, 255.0]);
        let d: Vec<u8> = [-3i32, 7].iter().flat_map(|x| x.to_le_bytes()).collect();
        assert_eq!(parse_npy(&npy("<i4", "(2,)", &d)).unwrap().1, [-3.0, 7.0]);
        let d: Vec<u8> = [-3i16, 7].iter().flat_map(|x| x.to_be_bytes()).collect();
        assert_eq!(parse_npy(&npy(">i2", "(2,)", &d)).unwrap().1, [-3.0, 7.0]);
        let d: Vec<u8> = [0.25f64, -1.5].iter().flat_map(|x| x.to_le_bytes()).collect();
        assert_eq!(parse_npy(&npy("<f8", "(1, 1, 2)", &d)).unwrap(), (vec![1, 1, 2], vec![0.25, -1.5]));
        assert_eq!(parse_npy(&npy("<f2", "(1,)", &[0x00, 0x3c])).unwrap().1, [1.0]);
        let e = parse_npy(&npy("<f4", "(4,)", &[0; 8])).unwrap_err();
        assert!(e.contains("needs 16 bytes") && e.contains("has 8"), "{e}");
        let e = parse_npy(&npy("<c8", "(1,)", &[0; 8])).unwrap_err();
        assert!(e.contains("not one this reader knows"), "{e}");
        assert!(parse_npy(b"PK\x03\x04 a zip").unwrap_err().contains("not a NumPy"));
        let mut f = npy("<f4", "(1,)", &[0; 4]);
        let k = f.windows(5).position(|w| w == b"False").unwrap();
        f[k..k + 5].copy_from_slice(b"True ");
        assert!(parse_npy(&f).unwrap_err().contains("Fortran"));
    }
}
