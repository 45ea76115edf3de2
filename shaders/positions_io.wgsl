// Copies strided positions (any float offset and stride) into a packed xyz buffer: the mean
// filter's working copy. The host's vertex buffer has its own kernels (host_vertices.wgsl).

struct Params { vertices: u32, offset: u32, stride: u32, p0: u32 }

@group(0) @binding(0) var<uniform> p: Params;
@group(0) @binding(1) var<storage, read_write> host: array<f32>;
@group(0) @binding(2) var<storage, read_write> packed: array<f32>;

@compute @workgroup_size(64)
fn load(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let v = flat_index(gid, nwg);
    if v >= p.vertices {
        return;
    }
    let h = p.offset + v * p.stride;
    packed[3u * v] = host[h];
    packed[3u * v + 1u] = host[h + 1u];
    packed[3u * v + 2u] = host[h + 2u];
}
