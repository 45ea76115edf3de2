//! Writes procedural buildings: a box of storeys whose walls are grids of unit cells, a share of
//! the cells set back as windows (an in-plane frame, then a recess), roof and floor gridded
//! alike; closed and manifold. For asking whether the network handles features a few faces
//! wide (docs/method.md, the building meshes) on meshes nobody validates on.
//!
//! Building i (from FIRST, default 0) is drawn from seeds of its own, so `-- DIR 4` and
//! `-- DIR 8 1000` never share a building (the prepared GPU run trains on the second).
//!
//! ```sh
//! cargo run --release -p fcl-studies -- procedural_facade OUT_DIR [COUNT] [FIRST]
//! ```

use fcl_gpu::rng::Rng;
use fcl_gpu::{io, Mesh, Topology};
use glam::Vec3;
use std::collections::HashMap;

/// A mesh under construction whose grid vertices are shared by position.
#[derive(Default)]
struct Builder {
    positions: Vec<Vec3>,
    faces: Vec<[u32; 3]>,
    shared: HashMap<[i64; 3], u32>,
}

impl Builder {
    /// The vertex at `p`, shared with every other call at the same place.
    fn grid_vertex(&mut self, p: Vec3) -> u32 {
        let key = (p * 1024.0).round().as_i64vec3().to_array();
        let n = self.positions.len() as u32;
        *self.shared.entry(key).or_insert_with(|| {
            self.positions.push(p);
            n
        })
    }

    /// A vertex of its own (inside a window).
    fn own_vertex(&mut self, p: Vec3) -> u32 {
        self.positions.push(p);
        self.positions.len() as u32 - 1
    }

    /// Quad a, b, c, d counter-clockwise seen from outside; `flip` picks the other diagonal.
    fn quad(&mut self, [a, b, c, d]: [u32; 4], flip: bool) {
        if flip {
            self.faces.push([a, b, d]);
            self.faces.push([b, c, d]);
        } else {
            self.faces.push([a, b, c]);
            self.faces.push([a, c, d]);
        }
    }

    /// A grid of `nu` × `nv` unit cells from `origin` along `u` and `v` (outside is u × v);
    /// `window` says which cells are windows.
    fn panel(
        &mut self,
        origin: Vec3,
        (u, nu): (Vec3, usize),
        (v, nv): (Vec3, usize),
        rng: &mut Rng,
        window: &mut dyn FnMut(usize, usize, &mut Rng) -> bool,
    ) {
        let inward = -u.cross(v).normalize();
        for j in 0..nv {
            for i in 0..nu {
                let at = |a: f32, b: f32| origin + u * (i as f32 + a) + v * (j as f32 + b);
                let rim =
                    [at(0., 0.), at(1., 0.), at(1., 1.), at(0., 1.)].map(|p| self.grid_vertex(p));
                let flip = rng.below(2) == 1;
                if !window(i, j, rng) {
                    self.quad(rim, flip);
                    continue;
                }
                // Frame margin and recess depth, a little different per window.
                let m = 0.15 + 0.1 * rng.uniform() as f32;
                let depth = 0.1 + 0.15 * rng.uniform() as f32;
                let inner = [at(m, m), at(1. - m, m), at(1. - m, 1. - m), at(m, 1. - m)];
                let front = inner.map(|p| self.own_vertex(p));
                let back = inner.map(|p| self.own_vertex(p + inward * depth));
                for k in 0..4 {
                    let l = (k + 1) % 4;
                    self.quad([rim[k], rim[l], front[l], front[k]], flip);
                    self.quad([front[k], front[l], back[l], back[k]], flip);
                }
                self.quad(back, flip);
            }
        }
    }
}

/// A building of `w` × `d` cells, `h` storeys, windows on a share `p` of the wall cells.
fn building(w: usize, d: usize, h: usize, p: f64, seed: u64) -> Mesh {
    let mut b = Builder::default();
    let mut rng = Rng::new(seed);
    let (x, y, z) = (Vec3::X, Vec3::Y, Vec3::Z);
    let (wf, df, hf) = (w as f32, d as f32, h as f32);
    let mut win = |_: usize, j: usize, r: &mut Rng| j > 0 && r.uniform() < p;
    let mut none = |_: usize, _: usize, _: &mut Rng| false;
    // Walls: outside is u × v.
    b.panel(Vec3::ZERO, (x, w), (z, h), &mut rng, &mut win); // y = 0, outside −y
    b.panel(Vec3::new(wf, 0., 0.), (y, d), (z, h), &mut rng, &mut win); // x = w
    b.panel(Vec3::new(wf, df, 0.), (-x, w), (z, h), &mut rng, &mut win); // y = d
    b.panel(Vec3::new(0., df, 0.), (-y, d), (z, h), &mut rng, &mut win); // x = 0
    b.panel(Vec3::new(0., 0., hf), (x, w), (y, d), &mut rng, &mut none); // roof, outside +z
    b.panel(Vec3::new(0., df, 0.), (x, w), (-y, d), &mut rng, &mut none); // floor, outside −z
    Mesh::new(b.positions, b.faces).expect("indices in range")
}

/// Runs the study; `args[0]` is its name, the rest its arguments.
pub fn run(args: Vec<String>) -> fcl_gpu::Result<()> {
    let Some(out) = args.get(1) else {
        eprintln!(
            "usage: procedural_facade OUT_DIR [COUNT] [FIRST]   (COUNT buildings, default 4, from number FIRST, default 0)"
        );
        std::process::exit(2);
    };
    let count: u64 = args
        .get(2)
        .map_or(Ok(4), |s| s.parse())
        .map_err(|_| fcl_gpu::Error::Invalid("COUNT: a whole number".into()))?;
    let first: u64 = args
        .get(3)
        .map_or(Ok(0), |s| s.parse())
        .map_err(|_| fcl_gpu::Error::Invalid("FIRST: a whole number".into()))?;
    let dir = std::path::Path::new(out);
    std::fs::create_dir_all(dir).map_err(|e| fcl_gpu::Error::Invalid(format!("{out}: {e}")))?;
    for i in first..first + count {
        let mut r = Rng::new(0x6661_6361_6465_0000 ^ i);
        let (w, d, h) = (6 + r.below(10), 4 + r.below(8), 4 + r.below(12));
        let m = building(w, d, h, 0.4 + 0.5 * r.uniform(), r.next_u64());
        let topo = Topology::new(&m);
        let path = dir.join(format!("facade-{i}.obj"));
        io::write_mesh(&m, &path)?;
        println!(
            "{}: {} faces, {}×{}×{} cells, {} boundary edges, {} non-manifold edges",
            path.display(),
            m.num_faces(),
            w,
            d,
            h,
            topo.boundary_edges,
            topo.non_manifold_edges
        );
    }
    Ok(())
}
