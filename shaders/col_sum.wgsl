// Column sums of a [rows, cols] matrix (bias gradients), a per-group body run one workgroup
// per column (per_group_workgroup.wgsl or per_group_subgroup.wgsl): each of the WG threads
// sums every WG-th row, then `reduce3` combines them in a fixed order, so results are
// deterministic (no atomics), and a column of 65 536 rows costs 1 024 loads per thread
// instead of a serial loop.

struct Params { rows: u32, cols: u32, stride: u32, accumulate: u32 }

@group(0) @binding(0) var<uniform> p: Params;
@group(0) @binding(1) var<storage, read> x: array<f32>;
@group(0) @binding(2) var<storage, read_write> out: array<f32>;

fn per_group(c: u32, lane: Lane) {
    var s = 0.0;
    if c < p.cols {
        for (var r = lane.index; r < p.rows; r += lane.count) {
            s += x[r * p.stride + c];
        }
    }
    // Every thread reaches the reduction (it has barriers), in range or not.
    let t = reduce3(vec3<f32>(s, 0.0, 0.0), RED_SUM, lane).x;
    if lane.index == 0u && c < p.cols {
        var v = t;
        if p.accumulate != 0u {
            v += out[c];
        }
        out[c] = v;
    }
}
