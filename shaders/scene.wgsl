// The scene pass: lit meshes (Blinn-Phong) with a filtered shadow map from one key
// light and hemisphere ambient; unlit markers; the floor with a subtle grid. Each kind
// of instance has its own fragment entry point (fs_lit, fs_unlit, fs_floor), serving
// the opaque and the translucent pipelines (alpha from the instance colour): a CPU
// rasteriser (lavapipe, llvmpipe) runs every branch of a shader for every pixel, so one
// shader with a branch per kind would pay for all of them. Lighting is computed in
// linear light and encoded to sRGB here: the target is a plain 8-bit format, shared
// with the HUD, which blends in sRGB space.

struct Globals {
    view_proj: mat4x4<f32>,
    light_view_proj: mat4x4<f32>,
    eye: vec4<f32>,
    // Direction toward the key light (xyz), its intensity (w).
    light_dir: vec4<f32>,
    sky: vec4<f32>,
    ground: vec4<f32>,
    // 1 / shadow map size, depth bias, shadows on (1) or off (0), key light on (1) or off (0).
    shadow: vec4<f32>,
};

@group(0) @binding(0) var<uniform> g: Globals;
@group(0) @binding(1) var shadow_map: texture_depth_2d;
@group(0) @binding(2) var shadow_sampler: sampler_comparison;

struct VertexIn {
    @location(0) position: vec3<f32>,
    @location(1) normal: vec3<f32>,
};

struct InstanceIn {
    @location(2) m0: vec4<f32>,
    @location(3) m1: vec4<f32>,
    @location(4) m2: vec4<f32>,
    @location(5) m3: vec4<f32>,
    @location(6) n0: vec3<f32>,
    @location(7) n1: vec3<f32>,
    @location(8) n2: vec3<f32>,
    @location(9) color: vec4<f32>,
    // x: 0 lit, 1 unlit, 2 floor grid; y: specular strength.
    @location(10) params: vec4<f32>,
};

struct VertexOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) world: vec3<f32>,
    @location(1) normal: vec3<f32>,
    @location(2) color: vec4<f32>,
    @location(3) @interpolate(flat) params: vec4<f32>,
};

@vertex
fn vs_main(v: VertexIn, i: InstanceIn) -> VertexOut {
    let model = mat4x4<f32>(i.m0, i.m1, i.m2, i.m3);
    let normal_matrix = mat3x3<f32>(i.n0, i.n1, i.n2);
    let world = model * vec4<f32>(v.position, 1.0);
    var out: VertexOut;
    out.clip = g.view_proj * world;
    out.world = world.xyz;
    out.normal = normalize(normal_matrix * v.normal);
    out.color = i.color;
    out.params = i.params;
    return out;
}

@vertex
fn vs_shadow(v: VertexIn, i: InstanceIn) -> @builtin(position) vec4<f32> {
    let model = mat4x4<f32>(i.m0, i.m1, i.m2, i.m3);
    return g.light_view_proj * model * vec4<f32>(v.position, 1.0);
}

// Percentage-closer filtering by the comparison sampler: one bilinear tap (2x2 texels),
// and with `soft` (the floor, where the arm's and the operator's shadows are long) four
// more half a texel apart (a 3x3-texel filter) against the stair-steps of their edges.
fn shadow_factor(world: vec3<f32>, n: vec3<f32>, soft: bool) -> f32 {
    if (g.shadow.z < 0.5) {
        return 1.0;
    }
    let p = g.light_view_proj * vec4<f32>(world + n * 0.006, 1.0);
    let ndc = p.xyz / p.w;
    let uv = vec2<f32>(ndc.x * 0.5 + 0.5, 0.5 - ndc.y * 0.5);
    if (uv.x < 0.0 || uv.x > 1.0 || uv.y < 0.0 || uv.y > 1.0 || ndc.z > 1.0) {
        return 1.0;
    }
    let depth = ndc.z - g.shadow.y;
    let centre = textureSampleCompareLevel(shadow_map, shadow_sampler, uv, depth);
    // (A CPU rasteriser pays for the extra taps wherever `soft` holds, edge or not.)
    if (!soft || centre <= 0.0 || centre >= 1.0) {
        return centre;
    }
    let o = 0.5 * g.shadow.x;
    var lit = 0.0;
    lit += textureSampleCompareLevel(shadow_map, shadow_sampler, uv + vec2<f32>(-o, -o), depth);
    lit += textureSampleCompareLevel(shadow_map, shadow_sampler, uv + vec2<f32>(o, -o), depth);
    lit += textureSampleCompareLevel(shadow_map, shadow_sampler, uv + vec2<f32>(-o, o), depth);
    lit += textureSampleCompareLevel(shadow_map, shadow_sampler, uv + vec2<f32>(o, o), depth);
    return 0.25 * lit;
}

fn grid_line(coord: vec2<f32>, spacing: f32, width: f32) -> f32 {
    let c = coord / spacing;
    let d = abs(fract(c - 0.5) - 0.5) * spacing;
    let w = width;
    return 1.0 - min(smoothstep(0.0, w, d.x), smoothstep(0.0, w, d.y));
}

// Linear to sRGB within a quarter of an 8-bit level of the exact curve, with square
// roots instead of pow (three times cheaper on Mesa's llvmpipe, where pow was a fifth of
// the frame).
fn srgb(c: vec3<f32>) -> vec3<f32> {
    let x = clamp(c, vec3<f32>(0.0), vec3<f32>(1.0));
    let s1 = sqrt(x);
    let s2 = sqrt(s1);
    let s3 = sqrt(s2);
    let curve = 0.662002687 * s1 + 0.684122060 * s2 - 0.323583601 * s3 - 0.0225411470 * x;
    return select(curve, x * 12.92, x <= vec3<f32>(0.0031308));
}

// Blinn-Phong with hemisphere ambient and the key light's shadow, in linear light.
fn shade(in: VertexOut, albedo: vec3<f32>, soft: bool) -> vec3<f32> {
    let n = normalize(in.normal);
    let l = normalize(g.light_dir.xyz);
    let v = normalize(g.eye.xyz - in.world);
    let h = normalize(l + v);
    let hemi = mix(g.ground.rgb, g.sky.rgb, n.z * 0.5 + 0.5);
    let ndl = dot(n, l);
    // Surfaces turned away from the light are in their own shadow.
    var lit = 0.0;
    if (ndl > 0.0) {
        lit = g.shadow.w * shadow_factor(in.world, n, soft);
    }
    let diffuse = max(ndl, 0.0) * g.light_dir.w * lit;
    // Blinn-Phong exponent 48 by squaring (x^16 x^32): pow is slow on software renderers.
    let x1 = max(dot(n, h), 0.0);
    let x2 = x1 * x1;
    let x4 = x2 * x2;
    let x8 = x4 * x4;
    let x16 = x8 * x8;
    let spec = x16 * x16 * x16 * in.params.y * g.light_dir.w * lit;
    return albedo * (hemi + vec3<f32>(diffuse)) + vec3<f32>(spec);
}

// The floor's albedo: a 10 cm grid, stronger every metre, fading with distance.
fn floor_albedo(in: VertexOut) -> vec3<f32> {
    let fade = clamp(1.0 - length(in.world.xy) / 3.0, 0.0, 1.0);
    let fine = grid_line(in.world.xy, 0.1, 0.004) * 0.10;
    let coarse = grid_line(in.world.xy, 1.0, 0.008) * 0.22;
    return in.color.rgb * (1.0 - max(fine, coarse) * fade);
}

@fragment
fn fs_lit(in: VertexOut) -> @location(0) vec4<f32> {
    return vec4<f32>(srgb(shade(in, in.color.rgb, false)), in.color.a);
}

@fragment
fn fs_unlit(in: VertexOut) -> @location(0) vec4<f32> {
    return vec4<f32>(srgb(in.color.rgb), in.color.a);
}

@fragment
fn fs_floor(in: VertexOut) -> @location(0) vec4<f32> {
    return vec4<f32>(srgb(shade(in, floor_albedo(in), true)), in.color.a);
}

// The sky behind everything: a full-screen triangle, horizon to zenith.
struct SkyOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) y: f32,
};

@vertex
fn vs_sky(@builtin(vertex_index) i: u32) -> SkyOut {
    let x = f32(i32(i & 1u) * 4 - 1);
    let y = f32(i32(i >> 1u) * 4 - 1);
    var out: SkyOut;
    out.clip = vec4<f32>(x, y, 1.0, 1.0);
    out.y = y * 0.5 + 0.5;
    return out;
}

@fragment
fn fs_sky(in: SkyOut) -> @location(0) vec4<f32> {
    let horizon = vec3<f32>(0.62, 0.66, 0.70);
    let zenith = vec3<f32>(0.20, 0.30, 0.45);
    return vec4<f32>(srgb(mix(horizon, zenith, clamp(in.y, 0.0, 1.0))), 1.0);
}
