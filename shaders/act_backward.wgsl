// dv = dy · act'(v): the backward of a fused activation (0 none, 1 LReLU, 2 sigmoid, whose
// derivative uses the forward output y).

struct Params { n: u32, act: u32, slope: f32, p0: u32 }

@group(0) @binding(0) var<uniform> p: Params;
@group(0) @binding(1) var<storage, read> dy: array<f32>;
@group(0) @binding(2) var<storage, read> v: array<f32>;
@group(0) @binding(3) var<storage, read> y: array<f32>;
@group(0) @binding(4) var<storage, read_write> dv: array<f32>;

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = flat_index(gid, nwg);
    if i >= p.n {
        return;
    }
    var d = dy[i];
    if p.act == ACT_LRELU {
        d = select(d, d * p.slope, v[i] < 0.0);
    } else if p.act == ACT_SIGMOID {
        d = d * y[i] * (1.0 - y[i]);
    }
    dv[i] = d;
}
