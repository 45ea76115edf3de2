// Pictures of a mesh (`fcl-gpu render`, `render::render`): one colour per face or per vertex,
// lit by a headlight-like direction from both sides (so flipped faces still show).

struct Uniforms { mvp: mat4x4<f32>, light: vec4<f32> }

struct V {
    @builtin(position) clip: vec4<f32>,
    @location(0) n: vec3<f32>,
    @location(1) c: vec3<f32>,
}

@group(0) @binding(0) var<uniform> u: Uniforms;

@vertex
fn vs(@location(0) p: vec3<f32>, @location(1) n: vec3<f32>, @location(2) c: vec3<f32>) -> V {
    return V(u.mvp * vec4<f32>(p, 1.0), n, c);
}

@fragment
fn fs(v: V) -> @location(0) vec4<f32> {
    let n = normalize(v.n);
    let l = abs(dot(n, u.light.xyz));
    return vec4<f32>(v.c * (0.25 + 0.75 * l), 1.0);
}
