//! A volume seen as a material (docs/model.md#the-material-and-its-surface):
//! the density of its displaced phyxels, the surface at density ½, and the
//! mesh files written from it, read back.

use std::collections::HashMap;
use std::path::Path;

use phyxel::model::{Model, Origin};
use phyxel::volume::surface::{density, surface, write_mesh, SurfaceMesh};
use phyxel::volume::{VolumeBackend, VolumeCoefficients, VolumeCpu};

fn clay(steps: usize, tool: bool) -> (VolumeCoefficients, VolumeCpu) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/volumes/clay-block.toml");
    let mut m = Model::from_toml(&std::fs::read_to_string(&path).unwrap(), &Origin::File(path.clone())).unwrap();
    if !tool {
        m.paths.clear();
    }
    let c = VolumeCoefficients::new(&m, &Origin::File(path)).unwrap();
    let mut sim = VolumeCpu::new(c.clone());
    // the model's own paths, nothing added (no paths: the block at rest)
    for f in &phyxel::pipeline::path_frames(&m, steps) {
        sim.set_markers(f);
        sim.step().unwrap();
    }
    (c, sim)
}

/// How many triangles use each undirected edge, and whether each edge is
/// crossed as often one way as the other (the triangles turn one way).
fn edges(m: &SurfaceMesh) -> (HashMap<(u32, u32), usize>, bool) {
    let mut undirected = HashMap::new();
    let mut directed = HashMap::new();
    for t in &m.triangles {
        for (a, b) in [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])] {
            *undirected.entry((a.min(b), a.max(b))).or_insert(0) += 1;
            *directed.entry((a, b)).or_insert(0) += 1;
        }
    }
    let balanced = directed.iter().all(|(&(a, b), &n)| directed.get(&(b, a)) == Some(&n));
    (undirected, balanced)
}

/// The volume the mesh encloses (the divergence theorem; positive when it faces out).
fn enclosed(m: &SurfaceMesh) -> f64 {
    m.triangles
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|i| m.positions[i as usize].map(|v| v as f64));
            (a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0])
                + a[2] * (b[0] * c[1] - b[1] * c[0]))
                / 6.0
        })
        .sum()
}

#[test]
fn a_block_at_rest_is_a_closed_surface_on_its_faces() {
    let (c, sim) = clay(1, false);
    let g = density(&c, sim.state());
    // every phyxel's whole weight (each of its 8 weights rounded on its own), each cell of the block holding one
    let mass = g.cells.iter().map(|&v| v as f64).sum::<f64>() / 65536.0;
    assert!((mass - c.len() as f64).abs() < 1e-3, "{mass} of {} phyxels", c.len());
    let m = surface(&g, 0.5);
    let (undirected, oriented) = edges(&m);
    assert!(undirected.values().all(|&n| n == 2), "a closed, manifold surface: every edge between two triangles");
    assert!(oriented, "its triangles turn one way");
    let lo = (0..3).map(|a| m.positions.iter().map(|p| p[a]).fold(f32::INFINITY, f32::min)).collect::<Vec<_>>();
    let hi = (0..3).map(|a| m.positions.iter().map(|p| p[a]).fold(f32::NEG_INFINITY, f32::max)).collect::<Vec<_>>();
    // the faces lie half a pitch beyond the outermost phyxels: [0, 0.48] × [0, 0.32], the top half a layer above the plane
    let expect = [[0.0, 0.48], [0.0, 0.32], [-0.155, 0.005]];
    for a in 0..3 {
        assert!((lo[a] - expect[a][0]).abs() < 1e-4 && (hi[a] - expect[a][1]).abs() < 1e-4, "axis {a}: {lo:?} {hi:?}");
    }
    let v = enclosed(&m);
    eprintln!(
        "{} vertices, {} triangles, enclosing {v:.5} m³ of the block's 0.024576",
        m.positions.len(),
        m.triangles.len()
    );
    assert!((v - 0.024576).abs() < 0.01 * 0.024576, "it encloses the block: {v}");
}

#[test]
fn a_tool_through_the_clay_leaves_a_tunnel_that_stays() {
    let (c, sim) = clay(2400, true);
    let g = density(&c, sim.state());
    // along the tool's path (y = 16 cm, 5 cm down), behind it (it is at x ≈ 0.50 m by now)
    let cell = |x: f32, y: f32, z: f32| {
        let a = ((x - g.origin[0]) / g.pitch[0]).round() as usize;
        let b = ((y - g.origin[1]) / g.pitch[1]).round() as usize;
        let k = ((z - g.origin[2]) / g.pitch[2]).round() as usize;
        g.at(a, b, k)
    };
    let along: Vec<f32> = (5..=40).map(|k| cell(0.01 * k as f32, 0.16, -0.05)).collect();
    let away = cell(0.24, 0.02, -0.10);
    eprintln!(
        "density along the tunnel: at most {:.3}; beside it {away:.3}",
        along.iter().fold(0.0f32, |a, &v| a.max(v))
    );
    assert!(along.iter().all(|&v| v < 0.5), "the tunnel closed up: {along:?}");
    assert!((away - 1.0).abs() < 0.05, "the clay away from the tool is whole: {away}");
    let m = surface(&g, 0.5);
    let (undirected, oriented) = edges(&m);
    let bad = undirected.values().filter(|&&n| n != 2).count();
    eprintln!(
        "{} triangles; {bad} of {} edges where a wall is a cell thin (shared by four)",
        m.triangles.len(),
        undirected.len()
    );
    assert!(oriented && undirected.values().all(|&n| n % 2 == 0), "the carved surface is closed");
    assert!(bad * 500 < undirected.len(), "more than a handful of thin walls: {bad}");
    // the tunnel is a hole in the block, so the surface encloses less than the block
    assert!(enclosed(&m) < 0.024, "no tunnel in the surface: {}", enclosed(&m));
}

#[test]
fn a_mesh_is_written_as_ply_and_obj_and_read_back() {
    let (c, sim) = clay(1, false);
    let m = surface(&density(&c, sim.state()), 0.5);
    let dir = std::env::temp_dir().join(format!("phyxel-mesh-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let ply = dir.join("block.ply");
    write_mesh(&m, &ply).unwrap();
    let parser = ply_rs_bw::parser::Parser::<ply_rs_bw::ply::DefaultElement>::new();
    let mut f = std::io::BufReader::new(std::fs::File::open(&ply).unwrap());
    let read = parser.read_ply(&mut f).unwrap();
    assert_eq!(read.payload["vertex"].len(), m.positions.len());
    assert_eq!(read.payload["face"].len(), m.triangles.len());
    let obj = dir.join("block.obj");
    write_mesh(&m, &obj).unwrap();
    let text = std::fs::read_to_string(&obj).unwrap();
    assert_eq!(text.lines().filter(|l| l.starts_with("v ")).count(), m.positions.len());
    assert_eq!(text.lines().filter(|l| l.starts_with("f ")).count(), m.triangles.len());
    let e = write_mesh(&m, &dir.join("block.stl")).unwrap_err();
    assert!(e.contains(".ply or .obj"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}
