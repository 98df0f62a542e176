//! The volume seen as a material (docs/model.md#the-material-and-its-surface):
//! the density of its displaced phyxels on a fixed grid, the surface where
//! that density is one half, and the surface as a mesh file.
//!
//! Each phyxel is splatted at its displaced position `p0 + u` into the 8
//! cells around it with trilinear weights, in fixed point (1 = 65536), so
//! the sum is the same in any order: on the CPU here and with atomics in
//! the GPU's `density.wgsl`. At rest every cell of the block holds exactly
//! one phyxel's weight 1; the surface at density ½ then lies on the
//! block's faces. A tool that pushes phyxels aside leaves cells with none:
//! the tunnel is where the density falls below ½.

use std::io::Write;
use std::path::Path;

use super::{VolumeCoefficients, VolumeState};

/// Density 1 in the fixed-point cells.
pub const ONE: f32 = 65536.0;
/// Cells of margin around the block on each side, for the material pushed out of it.
pub const PAD: usize = 4;

/// The density of the displaced phyxels on a grid of the lattice's pitch.
#[derive(Debug, Clone, PartialEq)]
pub struct DensityGrid {
    /// Cells along x, y, z: the block's phyxels plus [`PAD`] on each side.
    pub dims: [usize; 3],
    /// World position of cell (0, 0, 0)'s centre.
    pub origin: [f32; 3],
    /// Cell size: the lattice's pitch.
    pub pitch: [f32; 3],
    /// Fixed-point densities ([`ONE`] is 1), index `(c·GH + b)·GW + a`.
    pub cells: Vec<u32>,
}

impl DensityGrid {
    /// The empty grid of a volume (no phyxel splatted yet).
    pub fn of(c: &VolumeCoefficients) -> DensityGrid {
        let cal = &c.layer.calibration;
        let dims = [c.width() + 2 * PAD, c.height() + 2 * PAD, c.depth + 2 * PAD];
        let p = PAD as f32;
        let origin = [
            cal.origin[0] + (0.5 - p) * cal.pitch[0],
            cal.origin[1] + (0.5 - p) * cal.pitch[1],
            c.layer_z(0) - p * c.dz,
        ];
        DensityGrid {
            dims,
            origin,
            pitch: [cal.pitch[0], cal.pitch[1], c.dz],
            cells: vec![0; dims[0] * dims[1] * dims[2]],
        }
    }

    pub fn at(&self, a: usize, b: usize, c: usize) -> f32 {
        self.cells[(c * self.dims[1] + b) * self.dims[0] + a] as f32 / ONE
    }
}

/// A phyxel's position in the density grid's cells (cell centres at whole
/// numbers), from its lattice index and displacement `d = u − L0`: the same
/// arithmetic as `density.wgsl`.
#[inline(always)]
pub fn cell_position(ijk: [usize; 3], d: [f32; 3], pitch: [f32; 3]) -> [f32; 3] {
    let p = PAD as f32;
    [ijk[0] as f32 + p + d[0] / pitch[0], ijk[1] as f32 + p + d[1] / pitch[1], ijk[2] as f32 + p + d[2] / pitch[2]]
}

/// The 8 trilinear weights of a position, fixed point, each rounded on its own.
#[inline(always)]
pub fn weights(f: [f32; 3]) -> [u32; 8] {
    let mut w = [0u32; 8];
    for (k, wk) in w.iter_mut().enumerate() {
        let (a, b, c) = (k & 1, (k >> 1) & 1, (k >> 2) & 1);
        let wx = if a == 1 { f[0] } else { 1.0 - f[0] };
        let wy = if b == 1 { f[1] } else { 1.0 - f[1] };
        let wz = if c == 1 { f[2] } else { 1.0 - f[2] };
        *wk = ((wx * wy) * wz * ONE).round() as u32;
    }
    w
}

/// The density of a volume's state: every phyxel splatted at `p0 + u`.
pub fn density(c: &VolumeCoefficients, s: &VolumeState) -> DensityGrid {
    let mut g = DensityGrid::of(c);
    let (w, h, n) = (c.width(), c.height(), c.len());
    let l0 = c.layer.ground.rest_length;
    let free = !s.u[0].is_empty();
    for p in 0..n {
        let (i, j, k) = (p % w, (p / w) % h, p / (w * h));
        let d = if free { [s.u[0][p], s.u[1][p], s.u[2][p] - l0] } else { [0.0, 0.0, s.u[2][p] - l0] };
        let q = cell_position([i, j, k], d, g.pitch);
        splat_one(&mut g, q);
    }
    g
}

fn splat_one(g: &mut DensityGrid, q: [f32; 3]) {
    if !q.iter().all(|v| v.is_finite()) {
        return;
    }
    let b = [q[0].floor(), q[1].floor(), q[2].floor()];
    let f = [q[0] - b[0], q[1] - b[1], q[2] - b[2]];
    let ws = weights(f);
    for (k, wk) in ws.iter().enumerate() {
        let cell =
            [b[0] as i64 + (k & 1) as i64, b[1] as i64 + ((k >> 1) & 1) as i64, b[2] as i64 + ((k >> 2) & 1) as i64];
        if cell.iter().zip(g.dims).all(|(&x, d)| x >= 0 && (x as usize) < d) {
            let idx = (cell[2] as usize * g.dims[1] + cell[1] as usize) * g.dims[0] + cell[0] as usize;
            g.cells[idx] = g.cells[idx].wrapping_add(*wk);
        }
    }
}

/// A triangle mesh in world units.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SurfaceMesh {
    pub positions: Vec<[f32; 3]>,
    /// One per vertex, outwards, of unit length.
    pub normals: Vec<[f32; 3]>,
    pub triangles: Vec<[u32; 3]>,
}

/// The surface where the density is `iso` (½: the block's faces at rest),
/// by naive surface nets on the density grid (the `fast-surface-nets`
/// crate). The grid's margin holds no material, so the surface is closed.
pub fn surface(g: &DensityGrid, iso: f32) -> SurfaceMesh {
    use fast_surface_nets::ndshape::{RuntimeShape, Shape};
    let dims = [g.dims[0] as u32, g.dims[1] as u32, g.dims[2] as u32];
    let shape = RuntimeShape::<u32, 3>::new(dims);
    // a signed distance: negative inside the material
    let mut sdf = vec![0.0f32; shape.usize()];
    for (k, v) in sdf.iter_mut().enumerate() {
        let [a, b, c] = shape.delinearize(k as u32);
        *v = iso - g.at(a as usize, b as usize, c as usize);
    }
    let mut buf = fast_surface_nets::SurfaceNetsBuffer::default();
    fast_surface_nets::surface_nets(&sdf, &shape, [0; 3], [dims[0] - 1, dims[1] - 1, dims[2] - 1], &mut buf);
    let world = |p: [f32; 3]| {
        [g.origin[0] + p[0] * g.pitch[0], g.origin[1] + p[1] * g.pitch[1], g.origin[2] + p[2] * g.pitch[2]]
    };
    let normals = buf
        .normals
        .iter()
        .map(|n| {
            // the sdf's gradient points out of the material; scaled by the cell's shape
            let v = [n[0] / g.pitch[0], n[1] / g.pitch[1], n[2] / g.pitch[2]];
            let l = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt().max(1e-30);
            [v[0] / l, v[1] / l, v[2] / l]
        })
        .collect();
    SurfaceMesh {
        positions: buf.positions.iter().map(|&p| world(p)).collect(),
        normals,
        triangles: buf.indices.chunks_exact(3).map(|t| [t[0], t[1], t[2]]).collect(),
    }
}

/// Write a mesh as `.ply` (binary, little-endian, through `ply-rs-bw`) or
/// `.obj` (text), by the path's extension.
pub fn write_mesh(mesh: &SurfaceMesh, path: &Path) -> Result<(), String> {
    let ext = path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
    let err = |e: std::io::Error| format!("cannot write {}: {e}", path.display());
    let file = std::fs::File::create(path).map_err(err)?;
    let mut out = std::io::BufWriter::new(file);
    match ext.as_deref() {
        Some("ply") => write_ply(mesh, &mut out).map_err(err)?,
        Some("obj") => write_obj(mesh, &mut out).map_err(err)?,
        _ => return Err(format!("{}: a mesh is written as .ply or .obj", path.display())),
    }
    out.flush().map_err(err)
}

fn write_ply(mesh: &SurfaceMesh, out: &mut impl Write) -> std::io::Result<()> {
    use ply_rs_bw::ply::{
        Addable, DefaultElement, ElementDef, Encoding, Ply, Property, PropertyDef, PropertyType, ScalarType,
    };
    let mut ply = Ply::<DefaultElement>::new();
    ply.header.encoding = Encoding::BinaryLittleEndian;
    ply.header.comments.push("phyxel: a volume's surface (docs/model.md#the-material-and-its-surface)".into());
    let mut vertex = ElementDef::new("vertex".into());
    for name in ["x", "y", "z", "nx", "ny", "nz"] {
        vertex.properties.add(PropertyDef::new(name.into(), PropertyType::Scalar(ScalarType::Float)));
    }
    ply.header.elements.add(vertex);
    let mut face = ElementDef::new("face".into());
    face.properties
        .add(PropertyDef::new("vertex_indices".into(), PropertyType::List(ScalarType::UChar, ScalarType::UInt)));
    ply.header.elements.add(face);
    let vertices = mesh
        .positions
        .iter()
        .zip(&mesh.normals)
        .map(|(p, n)| {
            let mut e = DefaultElement::new();
            for (name, v) in ["x", "y", "z", "nx", "ny", "nz"].iter().zip([p[0], p[1], p[2], n[0], n[1], n[2]]) {
                e.insert(name.to_string(), Property::Float(v));
            }
            e
        })
        .collect();
    ply.payload.insert("vertex".into(), vertices);
    let faces = mesh
        .triangles
        .iter()
        .map(|t| {
            let mut e = DefaultElement::new();
            e.insert("vertex_indices".into(), Property::ListUInt(t.to_vec()));
            e
        })
        .collect();
    ply.payload.insert("face".into(), faces);
    ply_rs_bw::writer::Writer::new().write_ply(out, &mut ply).map(|_| ())
}

fn write_obj(mesh: &SurfaceMesh, out: &mut impl Write) -> std::io::Result<()> {
    writeln!(out, "# phyxel: a volume's surface (docs/model.md#the-material-and-its-surface)")?;
    for p in &mesh.positions {
        writeln!(out, "v {} {} {}", p[0], p[1], p[2])?;
    }
    for n in &mesh.normals {
        writeln!(out, "vn {} {} {}", n[0], n[1], n[2])?;
    }
    for t in &mesh.triangles {
        let [a, b, c] = t.map(|v| v + 1);
        writeln!(out, "f {a}//{a} {b}//{b} {c}//{c}")?;
    }
    Ok(())
}
