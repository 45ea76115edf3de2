// What every GEMM variant shares (prepended to gemm.wgsl and gemm_tiled.wgsl): the parameter
// block, the bindings and the epilogue. y = act(x · Wᵀ + bias + u[patch(row)]) is the dense
// product of every Linear and GraphConv; x is [rows, k] at x_stride/x_off, W is [out, k] at
// w_stride/w_off (row-major, as stored), all in floats and multiples of 4, so both are read
// as vec4.

struct Params {
    rows: u32, k: u32, out: u32, act: u32,
    x_stride: u32, x_off: u32, w_stride: u32, w_off: u32,
    y_stride: u32, y_off: u32, use_u: u32, u_stride: u32,
    slope: f32, has_bias: u32,
    // Split-K (gemm_tiled only): workgroup z reduces columns [z·k_chunk, (z+1)·k_chunk) and
    // stores its partial sums at z·split_stride in y (a scratch that split_sum.wgsl adds up);
    // 0 = no split. Splits are only used without bias, addend and activation.
    k_chunk: u32, split_stride: u32,
}

@group(0) @binding(0) var<uniform> p: Params;
// Activations, weights and biases are stored as `act` (f32, or f16 in the half-precision
// kernel set); every product and sum is f32.
@group(0) @binding(1) var<storage, read> x: array<vec4<act>>;
@group(0) @binding(2) var<storage, read> w: array<vec4<act>>;
@group(0) @binding(3) var<storage, read> bias: array<act>;
@group(0) @binding(4) var<storage, read> u: array<act>;
@group(0) @binding(5) var<storage, read> row_patch: array<u32>;
@group(0) @binding(6) var<storage, read_write> y: array<act>;

fn ld_x(i: u32) -> vec4<f32> {
    return vec4<f32>(x[i]);
}

fn ld_w(i: u32) -> vec4<f32> {
    return vec4<f32>(w[i]);
}

// Adds bias and the per-patch addend, applies the activation and stores y[r, o] (r < rows,
// o < out: the caller checks) at `base` floats into y.
fn gemm_store(base: u32, r: u32, o: u32, acc: f32) {
    var v = acc;
    if p.has_bias != 0u {
        v += f32(bias[o]);
    }
    if p.use_u != 0u {
        v += f32(u[row_patch[r] * p.u_stride + o]);
    }
    if p.act == ACT_LRELU {
        v = lrelu(v, p.slope);
    } else if p.act == ACT_SIGMOID {
        v = sigmoid(v);
    }
    y[base + r * p.y_stride + p.y_off + o] = act(v);
}
