// Column sums of a [rows, cols] matrix (bias gradients), one thread per column looping the
// rows in order: deterministic, no atomics.

struct Params { rows: u32, cols: u32, stride: u32, accumulate: u32 }

@group(0) @binding(0) var<uniform> p: Params;
@group(0) @binding(1) var<storage, read> x: array<f32>;
@group(0) @binding(2) var<storage, read_write> out: array<f32>;

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let c = flat_index(gid, nwg);
    if c >= p.cols {
        return;
    }
    var s = 0.0;
    for (var r = 0u; r < p.rows; r++) {
        s += x[r * p.stride + c];
    }
    if p.accumulate != 0u {
        s += out[c];
    }
    out[c] = s;
}
