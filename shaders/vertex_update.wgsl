// Spec §5, Eq. 7: one Jacobi step v += (1/|F(v)|) Σ n_f (n_f · (c_f − v)), normals fixed.
// With a tangential share t > 0 (filter::update_vertices on the CPU) an interior vertex
// (fixed[v] = 0) also moves t of the way to its ring mean (the incident faces' other
// corners, from the same input as the normal term) within its tangent plane, or along its
// crease line where the filtered normals show one (along_creases).

struct Params { vertices: u32, tangential: f32, p1: u32, p2: u32 }

@group(0) @binding(0) var<uniform> p: Params;
@group(0) @binding(1) var<storage, read> pos: array<f32>;
@group(0) @binding(2) var<storage, read> normal: array<f32>;
@group(0) @binding(3) var<storage, read> centroid: array<f32>;
@group(0) @binding(4) var<storage, read> vf_off: array<u32>;
@group(0) @binding(5) var<storage, read> vf: array<u32>;
@group(0) @binding(6) var<storage, read> tri: array<u32>;
@group(0) @binding(7) var<storage, read> fixed: array<u32>;
@group(0) @binding(8) var<storage, read_write> out: array<f32>;

fn pos3(i: u32) -> vec3<f32> {
    return vec3<f32>(pos[3u * i], pos[3u * i + 1u], pos[3u * i + 2u]);
}

fn normal3(i: u32) -> vec3<f32> {
    return vec3<f32>(normal[3u * i], normal[3u * i + 1u], normal[3u * i + 2u]);
}

fn centroid3(i: u32) -> vec3<f32> {
    return vec3<f32>(centroid[3u * i], centroid[3u * i + 1u], centroid[3u * i + 2u]);
}

// filter::along_creases: `d` without its components along the mean of the incident faces'
// filtered normals and along each normal's part orthogonal to those held, when that part
// reaches CREASE_SIN (at most three directions, in CSR order).
fn along_creases(d: vec3<f32>, lo: u32, hi: u32) -> vec3<f32> {
    var mean = vec3<f32>(0.0);
    for (var i = lo; i < hi; i++) {
        mean += normal3(vf[i]);
    }
    let ml = length(mean);
    if !(ml > 0.0) {
        return vec3<f32>(0.0);
    }
    let b0 = mean / ml;
    var b1 = vec3<f32>(0.0);
    var b2 = vec3<f32>(0.0);
    var held = 1u;
    for (var i = lo; i < hi && held < 3u; i++) {
        let n = normal3(vf[i]);
        var r = n - b0 * dot(b0, n);
        if held > 1u {
            r -= b1 * dot(b1, n);
        }
        let len = length(r);
        if len >= CREASE_SIN {
            if held == 1u {
                b1 = r / len;
            } else {
                b2 = r / len;
            }
            held += 1u;
        }
    }
    return d - b0 * dot(b0, d) - b1 * dot(b1, d) - b2 * dot(b2, d);
}

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let v = flat_index(gid, nwg);
    if v >= p.vertices {
        return;
    }
    let x = pos3(v);
    let lo = vf_off[v];
    let hi = vf_off[v + 1u];
    var d = vec3<f32>(0.0);
    for (var i = lo; i < hi; i++) {
        let f = vf[i];
        let n = normal3(f);
        d += n * dot(n, centroid3(f) - x);
    }
    var y = x;
    if hi > lo {
        y = x + d / f32(hi - lo);
        if p.tangential > 0.0 && fixed[v] == 0u {
            var sum = vec3<f32>(0.0);
            for (var i = lo; i < hi; i++) {
                let f = vf[i];
                sum += pos3(tri[3u * f]) + pos3(tri[3u * f + 1u]) + pos3(tri[3u * f + 2u]) - x;
            }
            let r = sum / f32(2u * (hi - lo)) - x;
            y += p.tangential * along_creases(r, lo, hi);
        }
    }
    out[3u * v] = y.x;
    out[3u * v + 1u] = y.y;
    out[3u * v + 2u] = y.z;
}
