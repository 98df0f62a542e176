//! The volume's checks (docs/model.md#volumes-the-3d-dpcm): each case
//! draws a volume — every ground law, every stencil (in-plane, faces,
//! edges, all, radius, stochastic, custom links across layers), the slope
//! threshold, each face free, fixed, periodic or absorbing, pins or free
//! phyxels, the columns' maps (mask, K0, Z0, Kn, threshold), solid phyxels
//! (`maps.solid`, a .npy block or one image a layer), flattening ≠ 1,
//! markers with their own parameters that wander into the block, out of
//! it and away — and runs the reference, the fast CPU kernel and the GPU
//! through the same steps. The fast kernel gives the reference's bits;
//! the GPU agrees within 1e-5 of the amplitude
//! (docs/model.md#precision-and-determinism).

use std::path::{Path, PathBuf};
use std::sync::Arc;

use phyxel::model::{Model, Origin};
use phyxel::volume::{VolumeBackend, VolumeCoefficients, VolumeCpu, VolumeReference};
use phyxel::Marker;

use super::draw::{column_maps, Draw};
use crate::{Gpu, GpuVolume};

/// How one drawn volume came out.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Agreement {
    /// An unstable draw: the check's to refuse, not the kernels' to run.
    Unstable,
    /// The kernels agreed; `bits`: the GPU (if any) gave the reference's bits too.
    Agreed { bits: bool },
}

/// Run the volume drawn from `seed` for `steps` steps on the reference, the
/// fast CPU kernel (on two threads) and, given one, the GPU. A failure
/// carries the model's TOML.
pub fn agree(gpu: Option<&Arc<Gpu>>, seed: u64, steps: usize) -> Result<Agreement, String> {
    let dir = case_dir(seed);
    let (m, text) = draw_model(seed, &dir);
    let c = VolumeCoefficients::new(&m, &Origin::File(dir.join("model.toml"))).map_err(|e| format!("{e}\n{text}"))?;
    if c.stability().margin <= 0.05 {
        let _ = std::fs::remove_dir_all(&dir);
        return Ok(Agreement::Unstable);
    }
    let mut slow = VolumeReference::new(c.clone());
    let mut fast = VolumeCpu::with_threads(c.clone(), Some(2));
    let mut on_gpu = match gpu {
        Some(g) => Some(GpuVolume::new(g.clone(), c.clone()).map_err(|e| format!("GPU: {e}\n{text}"))?),
        None => None,
    };
    let fail = |what: String| Err(format!("{what}\n{text}"));
    for (s, f) in frames(&m, seed, steps).iter().enumerate() {
        slow.set_markers(f);
        fast.set_markers(f);
        let (a, b) = (slow.step(), fast.step());
        if a.is_ok() != b.is_ok() {
            return fail(format!("step {s}: the reference {a:?}, the fast kernel {b:?}"));
        }
        if let Some(g) = on_gpu.as_mut() {
            g.set_markers(f);
            let gs = g.step();
            if a.is_ok() != gs.is_ok() {
                return fail(format!("step {s}: the reference {a:?}, the GPU {gs:?}"));
            }
        }
        if a.is_err() {
            break;
        }
    }
    let (rs, fs) = (slow.state(), fast.state());
    for a in 0..3 {
        if bits(&rs.u[a]) != bits(&fs.u[a]) || bits(&rs.l[a]) != bits(&fs.l[a]) {
            return fail(format!("the fast kernel is not the reference's bits in component {a} of u or L"));
        }
    }
    let mut same = true;
    if let Some(g) = on_gpu.as_ref() {
        let gs = g.state();
        let l0 = c.layer.ground.rest_length;
        let amp =
            rs.u.iter()
                .enumerate()
                .flat_map(|(a, v)| {
                    let l0a = if a == 2 { l0 } else { 0.0 };
                    v.iter().map(move |x| (x - l0a).abs())
                })
                .fold(0.0f32, f32::max);
        let tol = 1e-5 * amp.max(1e-3);
        for a in 0..3 {
            for (p, (x, y)) in rs.u[a].iter().zip(&gs.u[a]).enumerate() {
                if (x - y).abs() > tol {
                    return fail(format!("GPU: phyxel {p} component {a}: {y} against {x} (amplitude {amp})"));
                }
            }
            for (x, y) in rs.l[a].iter().zip(&gs.l[a]) {
                if (x - y).abs() > tol {
                    return fail(format!("GPU plastic rest: {y} against {x}"));
                }
            }
            same &= bits(&rs.u[a]) == bits(&gs.u[a]) && bits(&rs.l[a]) == bits(&gs.l[a]);
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
    Ok(Agreement::Agreed { bits: same })
}

/// `cases` volumes drawn from seeds after `seed`, 60 steps each.
pub fn random_volumes_agree(gpu: Option<&Arc<Gpu>>, seed: u64, cases: usize) -> Result<String, String> {
    let mut d = Draw(seed);
    let (mut ran, mut same) = (0, 0);
    for _ in 0..cases {
        if let Agreement::Agreed { bits } = agree(gpu, d.word(), 60)? {
            ran += 1;
            same += bits as usize;
        }
    }
    let on = if gpu.is_some() { format!(", {same} of them bit for bit on the GPU") } else { String::new() };
    Ok(format!("{ran} stable volumes of {cases} drawn agree{on}"))
}

/// A volume drawn from the whole space, written (with its maps) into `dir`.
pub fn draw_model(seed: u64, dir: &Path) -> (Model, String) {
    let mut d = Draw(seed);
    let w = *d.pick(&[5usize, 18, 21]);
    let h = *d.pick(&[3usize, 4, 6]);
    let depth = *d.pick(&[1usize, 3, 5]);
    let pitch = *d.pick(&[1.0, 0.5]);
    let motion = *d.pick(&["free", "pins"]);
    let mut t = format!(
        "name = \"volume-{seed:016x}\"\n[grid]\nsize = [{w}, {h}, {depth}]\nextent = [{}, {}, {}]\nplane = {}\n\
         [volume]\nmotion = \"{motion}\"\n[time]\nstep = 1.0\n",
        w as f64 * pitch,
        h as f64 * pitch,
        depth as f64 * pitch * d.f(0.7, 1.4),
        d.f(-0.5, 0.5),
    );
    let law = *d.pick(&["elastic", "viscous", "visco-elastic", "plastic"]);
    t += &format!(
        "[ground]\nlaw = \"{law}\"\nstiffness = {}\nviscosity = {}\nthreshold = {}\nrecovery = {}\n",
        d.f(0.0, 0.05),
        d.f(0.0, 0.03),
        d.f(0.01, 0.1),
        if d.chance(0.5) { 0.0 } else { d.f(0.0, 0.01) },
    );
    let topology = *d.pick(&["none", "axis", "moore", "faces", "edges", "all", "radius", "stochastic", "custom"]);
    t += &format!(
        "[neighbours]\ntopology = \"{topology}\"\nstiffness = {}\nviscosity = {}\ndiagonal_weight = {}\n\
         corner_weight = {}\nprobability = 0.6\nradius = 1.5\n",
        d.f(0.02, 0.12),
        d.f(0.0, 0.01),
        d.f(0.3, 1.0),
        d.f(0.2, 0.8),
    );
    if topology == "custom" {
        // links across layers, 1 to 3 phyxels away on each axis, with their weights
        let entries: Vec<String> = (0..1 + d.word() % 4)
            .map(|_| {
                let mut o = [0i64; 3];
                while o == [0, 0, 0] {
                    o = [d.word() % 5, d.word() % 5, d.word() % 3].map(|v| v as i64 - 2);
                }
                format!("[{}, {}, {}, {}]", o[0], o[1], o[2], d.f(0.2, 1.0))
            })
            .collect();
        t += &format!("stencil_3d = [{}]\n", entries.join(", "));
    }
    if d.chance(0.3) {
        t += &format!("slope_threshold = {}\n", d.f(0.005, 0.03));
    }
    t += &format!(
        "[markers]\nradius = {}\nstiffness = {}\nviscosity = {}\nflattening = {}\n",
        d.f(0.8, 2.5) * pitch,
        d.f(0.05, 0.3),
        d.f(0.0, 0.03),
        if d.chance(0.6) { 1.0 } else { d.f(0.5, 2.0) },
    );
    let faces = ["fixed", "free", "periodic", "absorbing"];
    let (fx, fy, fz) = (*d.pick(&faces), *d.pick(&faces[..3]), *d.pick(&faces[..3]));
    let fx = if fx == "absorbing" && (w < 3 || h < 3) { "fixed" } else { fx };
    let top = if fz == "periodic" { "periodic" } else { "free" };
    t += &format!(
        "[boundary]\nband = 1\n[boundary.faces]\nwest = \"{fx}\"\neast = \"{fx}\"\nsouth = \"{fy}\"\nnorth = \"{fy}\"\n\
         bottom = \"{fz}\"\ntop = \"{top}\"\n"
    );
    let mut maps = column_maps(&mut d, dir, w, h);
    if d.chance(0.25) {
        // solid phyxels, phyxel by phyxel: a .npy block or one image a layer
        let (cx, cy, cz, r) = (d.f(0.0, w as f64), d.f(0.0, h as f64), d.f(0.0, depth as f64), d.f(1.0, 4.0));
        let solid = |i: usize, j: usize, k: usize| {
            ((i as f64 - cx).powi(2) + (j as f64 - cy).powi(2) + (k as f64 - cz).powi(2)).sqrt() < r
        };
        if d.chance(0.5) {
            let v: Vec<f32> =
                (0..w * h * depth).map(|p| if solid(p % w, (p / w) % h, p / (w * h)) { 0.0 } else { 1.0 }).collect();
            phyxel::output::formats::write_npy_shaped(&dir.join("solid.npy"), &v, &[depth, h, w]).unwrap();
            maps += "solid = \"solid.npy\"\n";
        } else {
            let mut names = Vec::new();
            for k in 0..depth {
                // an image's top row is the layer's last row
                let img = image::GrayImage::from_fn(w as u32, h as u32, |x, y| {
                    image::Luma([if solid(x as usize, h - 1 - y as usize, k) { 0 } else { 255 }])
                });
                img.save(dir.join(format!("solid-{k}.png"))).unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
                names.push(format!("\"solid-{k}.png\""));
            }
            maps += &format!("solid = [{}]\n", names.join(", "));
        }
    }
    if !maps.is_empty() {
        t += &format!("[maps]\n{maps}");
    }
    let path = dir.join("model.toml");
    std::fs::write(&path, &t).unwrap();
    let m = Model::from_file(&path).unwrap_or_else(|e| panic!("{e}\n{t}"));
    (m, t)
}

/// Markers wandering through the block, one with its own parameters.
pub fn frames(m: &Model, seed: u64, steps: usize) -> Vec<Vec<Marker>> {
    let mut d = Draw(seed ^ 0x5EED);
    let [ex, ey] = m.grid.extent.unwrap_or([m.grid.size[0] as f32, m.grid.size[1] as f32]);
    let thick = m.grid.depth.unwrap_or(1) as f32 * m.grid.layer_pitch();
    let mut at: Vec<[f32; 3]> = (0..3)
        .map(|_| [d.f(-0.2, 1.2) as f32 * ex, d.f(-0.2, 1.2) as f32 * ey, -(d.f(-0.3, 1.0) as f32) * thick])
        .collect();
    let own = (d.f(0.5, 1.5) as f32, d.f(0.05, 0.3), d.f(0.5, 1.5) as f32);
    (0..steps)
        .map(|s| {
            for p in &mut at {
                p[0] += 0.1 * ex * (d.f(-0.5, 0.5) as f32);
                p[1] += 0.1 * ey * (d.f(-0.5, 0.5) as f32);
                p[2] += 0.1 * thick * (d.f(-0.5, 0.5) as f32);
            }
            let mut ms: Vec<Marker> =
                at.iter().enumerate().map(|(k, p)| Marker::new_3d(k as u32 + 1, p[0], p[1], p[2])).collect();
            ms[2].radius = Some(own.0);
            ms[2].stiffness = Some(own.1);
            ms[2].flattening = Some(own.2);
            // one leaves now and then, and comes back
            if s % 17 == 16 {
                ms.remove(0);
            }
            ms
        })
        .collect()
}

fn bits(a: &[f32]) -> Vec<u32> {
    a.iter().map(|x| x.to_bits()).collect()
}

fn case_dir(seed: u64) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("phyxel-volume-{}-{seed}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
    dir
}
