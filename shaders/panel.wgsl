// The HUD's translucent panels: one instanced quad each, a rounded rectangle by its
// signed distance with a one-pixel soft edge, blended over the scene. (egui draws the
// same shape as a textured mesh, several times dearer per pixel on CPU rasterisers.)

struct Screen {
    // The target's size in pixels (xy).
    size: vec4<f32>,
};

@group(0) @binding(0) var<uniform> screen: Screen;

struct PanelIn {
    // Left, top, right, bottom in pixels.
    @location(0) rect: vec4<f32>,
    // sRGB-encoded colour and its alpha, unpremultiplied.
    @location(1) colour: vec4<f32>,
    // Corner radius in pixels (x).
    @location(2) radius: vec4<f32>,
};

struct PanelOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) pixel: vec2<f32>,
    @location(1) @interpolate(flat) rect: vec4<f32>,
    @location(2) @interpolate(flat) colour: vec4<f32>,
    @location(3) @interpolate(flat) radius: f32,
};

@vertex
fn vs_panel(@builtin(vertex_index) i: u32, p: PanelIn) -> PanelOut {
    // Two triangles: corners 0 1 2, 2 1 3 of (left|right) x (top|bottom).
    let corner = array<vec2<f32>, 6>(vec2(0.0, 0.0), vec2(1.0, 0.0), vec2(0.0, 1.0), vec2(0.0, 1.0), vec2(1.0, 0.0), vec2(1.0, 1.0))[i];
    let pixel = mix(p.rect.xy, p.rect.zw, corner);
    var out: PanelOut;
    out.clip = vec4<f32>(2.0 * pixel.x / screen.size.x - 1.0, 1.0 - 2.0 * pixel.y / screen.size.y, 0.0, 1.0);
    out.pixel = pixel;
    out.rect = p.rect;
    out.colour = p.colour;
    out.radius = p.radius.x;
    return out;
}

@fragment
fn fs_panel(in: PanelOut) -> @location(0) vec4<f32> {
    let centre = 0.5 * (in.rect.xy + in.rect.zw);
    let half = 0.5 * (in.rect.zw - in.rect.xy) - vec2<f32>(in.radius);
    let q = abs(in.pixel - centre) - half;
    let distance = length(max(q, vec2<f32>(0.0))) + min(max(q.x, q.y), 0.0) - in.radius;
    let coverage = clamp(0.5 - distance, 0.0, 1.0);
    return vec4<f32>(in.colour.rgb, in.colour.a * coverage);
}
