// `--passes auto`'s flatness signal: over edge-adjacent face pairs (f, g) with g > f, how many
// have filtered normals within FLAT_PAIR_DEG (dot ≥ FLAT_PAIR_COS), and how many pairs there
// are: out = [flat, pairs]. One workgroup, u32 counts summed in a fixed tree (exact; the CPU
// counts the same pairs in net::flat_pair_counts).

struct Params { faces: u32, p0: u32, p1: u32, p2: u32 }

@group(0) @binding(0) var<uniform> p: Params;
@group(0) @binding(1) var<storage, read> normal: array<f32>;
@group(0) @binding(2) var<storage, read> nb_off: array<u32>;
@group(0) @binding(3) var<storage, read> nb: array<u32>;
@group(0) @binding(4) var<storage, read_write> out: array<u32>;

var<workgroup> flat: array<u32, 64>;
var<workgroup> pairs: array<u32, 64>;

fn normal3(i: u32) -> vec3<f32> {
    return vec3<f32>(normal[3u * i], normal[3u * i + 1u], normal[3u * i + 2u]);
}

@compute @workgroup_size(64)
fn main(@builtin(local_invocation_index) l: u32) {
    var nf = 0u;
    var np = 0u;
    for (var f = l; f < p.faces; f += 64u) {
        let n = normal3(f);
        for (var i = nb_off[f]; i < nb_off[f + 1u]; i++) {
            let g = nb[i];
            if g > f {
                np += 1u;
                if dot(n, normal3(g)) >= FLAT_PAIR_COS {
                    nf += 1u;
                }
            }
        }
    }
    flat[l] = nf;
    pairs[l] = np;
    workgroupBarrier();
    for (var h = 32u; h > 0u; h >>= 1u) {
        if l < h {
            flat[l] += flat[l + h];
            pairs[l] += pairs[l + h];
        }
        workgroupBarrier();
    }
    if l == 0u {
        out[0] = flat[0];
        out[1] = pairs[0];
    }
}
