// Column sums of a [rows, cols] matrix (bias gradients): one workgroup per column, each of its
// 64 threads summing every 64th row, then a fixed-shape tree in workgroup memory. The order
// is fixed, so results are deterministic (no atomics), and a column of 65 536 rows costs
// 1 024 loads per thread instead of a serial loop.

struct Params { rows: u32, cols: u32, stride: u32, accumulate: u32 }

@group(0) @binding(0) var<uniform> p: Params;
@group(0) @binding(1) var<storage, read> x: array<f32>;
@group(0) @binding(2) var<storage, read_write> out: array<f32>;

var<workgroup> part: array<f32, 64>;

@compute @workgroup_size(64)
fn main(@builtin(workgroup_id) wg: vec3<u32>, @builtin(local_invocation_index) l: u32) {
    // Columns fold into y past the per-dimension workgroup limit (as in flat_index).
    let c = wg.x + wg.y * 65535u;
    var s = 0.0;
    if c < p.cols {
        for (var r = l; r < p.rows; r += 64u) {
            s += x[r * p.stride + c];
        }
    }
    part[l] = s;
    workgroupBarrier();
    for (var h = 32u; h > 0u; h >>= 1u) {
        if l < h {
            part[l] += part[l + h];
        }
        workgroupBarrier();
    }
    if l == 0u && c < p.cols {
        var v = part[0];
        if p.accumulate != 0u {
            v += out[c];
        }
        out[c] = v;
    }
}
