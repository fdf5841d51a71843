// FXAA after Timothy Lottes (NVIDIA, 2009), the compact variant with its near blend
// only: where the luma of a pixel's diagonal neighbours spans more than a threshold,
// average two bilinear taps along the edge that the luma gradient crosses (up to
// SPAN_MAX / 6 pixels either side). The variant's wider four-tap blend cost 6 % more CPU a frame on
// lavapipe for no difference seen at 1280x720. The scene texture holds sRGB-encoded
// colour (the scene shader encodes it), which is what luma wants. A CPU rasteriser
// runs both sides of the threshold's branch: seven fetches a pixel.

@group(0) @binding(0) var scene: texture_2d<f32>;
@group(0) @binding(1) var bilinear: sampler;

const SPAN_MAX: f32 = 8.0;
const REDUCE_MUL: f32 = 0.125;
const REDUCE_MIN: f32 = 0.0078125;
// Below this luma contrast (absolute, or relative to the brightest neighbour) a pixel is
// left alone.
const EDGE_MIN: f32 = 0.0312;
const EDGE_REL: f32 = 0.125;

@vertex
fn vs_fxaa(@builtin(vertex_index) i: u32) -> @builtin(position) vec4<f32> {
    let x = f32(i32(i & 1u) * 4 - 1);
    let y = f32(i32(i >> 1u) * 4 - 1);
    return vec4<f32>(x, y, 0.0, 1.0);
}

fn luma(c: vec3<f32>) -> f32 {
    return dot(c, vec3<f32>(0.299, 0.587, 0.114));
}

fn at(p: vec2<i32>, d: vec2<i32>, last: vec2<i32>) -> vec3<f32> {
    return textureLoad(scene, clamp(p + d, vec2<i32>(0), last), 0).rgb;
}

@fragment
fn fs_fxaa(@builtin(position) pos: vec4<f32>) -> @location(0) vec4<f32> {
    let dims = textureDimensions(scene);
    let last = vec2<i32>(dims) - vec2<i32>(1);
    let inv = 1.0 / vec2<f32>(dims);
    let p = vec2<i32>(pos.xy);
    let m = at(p, vec2<i32>(0, 0), last);
    let l_m = luma(m);
    let l_nw = luma(at(p, vec2<i32>(-1, -1), last));
    let l_ne = luma(at(p, vec2<i32>(1, -1), last));
    let l_sw = luma(at(p, vec2<i32>(-1, 1), last));
    let l_se = luma(at(p, vec2<i32>(1, 1), last));
    let l_min = min(l_m, min(min(l_nw, l_ne), min(l_sw, l_se)));
    let l_max = max(l_m, max(max(l_nw, l_ne), max(l_sw, l_se)));
    if (l_max - l_min < max(EDGE_MIN, l_max * EDGE_REL)) {
        return vec4<f32>(m, 1.0);
    }
    // The gradient's normal, in pixels (y down, as the texture's rows).
    var dir = vec2<f32>(-((l_nw + l_ne) - (l_sw + l_se)), (l_nw + l_sw) - (l_ne + l_se));
    let reduce = max((l_nw + l_ne + l_sw + l_se) * 0.25 * REDUCE_MUL, REDUCE_MIN);
    let scale = 1.0 / (min(abs(dir.x), abs(dir.y)) + reduce);
    dir = clamp(dir * scale, vec2<f32>(-SPAN_MAX), vec2<f32>(SPAN_MAX)) * inv;
    let uv = pos.xy * inv;
    let near = 0.5 * (textureSampleLevel(scene, bilinear, uv + dir * (1.0 / 3.0 - 0.5), 0.0).rgb
        + textureSampleLevel(scene, bilinear, uv + dir * (2.0 / 3.0 - 0.5), 0.0).rgb);
    return vec4<f32>(near, 1.0);
}
