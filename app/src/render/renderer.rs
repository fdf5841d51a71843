//! The one render path (the window, the offscreen writer and the image tests all call
//! [`Renderer::encode`]): a shadow-map pass from the key light; one scene pass with the
//! opaque meshes, the sky behind them and the translucent ones back to front, the inset
//! view in its corner of the same pass; then the caller's target gets the scene smoothed
//! ([`Antialias`]: 4x MSAA resolved, or one sample a pixel and FXAA) and the egui HUD on
//! top. Targets are plain 8-bit formats (Rgba8Unorm, Bgra8Unorm): the scene shader
//! encodes sRGB itself and egui blends in sRGB space.

use glam::{Mat4, Vec3, Vec4};
use wgpu::util::DeviceExt;

use super::camera::Camera;
use super::geometry::{Instance, MeshSet, Vertex};
use super::gpu::Gpu;
use super::look::{DrawList, Item};
use super::post::{Fxaa, Panel, Panels};
use super::views::{kind, Batch, Frustum, ViewDraw, FLOOR, KINDS};

/// The samples a pixel of [`Antialias::Msaa`] (wgpu guarantees 1 and 4; Mesa's
/// software rasterisers have no other).
pub const MSAA_SAMPLES: u32 = 4;
pub const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;
/// 1024 texels over the light's 2 m box: 2 mm a texel, softened by the sampler's 2x2
/// comparison filter (2048 cost a sixth more frame time on llvmpipe for little to see).
pub const SHADOW_MAP_SIZE: u32 = 1024;

/// The key light comes from above, front left of the robot.
pub const KEY_LIGHT_DIR: Vec3 = Vec3::new(0.55, -0.45, 1.0);

#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct Globals {
    view_proj: [[f32; 4]; 4],
    light_view_proj: [[f32; 4]; 4],
    eye: [f32; 4],
    light_dir: [f32; 4],
    sky: [f32; 4],
    ground: [f32; 4],
    shadow: [f32; 4],
}

/// The lights of a frame (the image tests switch them off to see the comparison fail).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Lighting {
    pub key_light: bool,
    pub shadows: bool,
}

impl Default for Lighting {
    fn default() -> Self {
        Lighting { key_light: true, shadows: true }
    }
}

/// How the scene's edges are smoothed (`--antialias`). On Mesa's CPU rasterisers 4x MSAA
/// costs as much as the rest of the frame (docs/decisions.md, Rendering); FXAA a fraction.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Antialias {
    /// FXAA on a CPU adapter (lavapipe, llvmpipe), else 4x MSAA.
    Auto,
    /// 4x multisampling, resolved.
    Msaa,
    /// One sample a pixel, then a full-screen FXAA pass (Lottes' edge blur, luma-guided).
    Fxaa,
}

impl Antialias {
    /// `Msaa` or `Fxaa` for the adapter of `gpu`.
    pub fn on(self, gpu: &Gpu) -> Antialias {
        match self {
            Antialias::Auto if gpu.adapter.get_info().device_type == wgpu::DeviceType::Cpu => Antialias::Fxaa,
            Antialias::Auto => Antialias::Msaa,
            a => a,
        }
    }

    fn samples(self) -> u32 {
        if self == Antialias::Msaa {
            MSAA_SAMPLES
        } else {
            1
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Antialias::Auto => "auto",
            Antialias::Msaa => "4x msaa",
            Antialias::Fxaa => "fxaa",
        }
    }
}

/// Everything one frame draws.
pub struct Frame<'a> {
    pub camera: Camera,
    /// A second view drawn as an inset in the lower right corner ([`inset_rect`]).
    pub inset: Option<Camera>,
    pub draw: &'a DrawList,
    pub lighting: Lighting,
}

/// The inset's pixels in an image of `size`: (x, y, width, height), a third of the width
/// at the image's aspect, in the lower right corner with a margin of 12 px at 720 rows.
pub fn inset_rect(size: (u32, u32)) -> (u32, u32, u32, u32) {
    let margin = (12.0 * size.1 as f32 / 720.0).round() as u32;
    let w = (size.0 as f32 * 0.34).round() as u32;
    let h = (w as f32 * size.1 as f32 / size.0.max(1) as f32).round() as u32;
    (size.0.saturating_sub(w + margin), size.1.saturating_sub(h + margin), w.max(1), h.max(1))
}

/// The HUD's egui output for one frame, and its panels (drawn first, by this renderer).
pub struct HudPaint {
    pub primitives: Vec<egui::ClippedPrimitive>,
    pub textures: egui::TexturesDelta,
    pub pixels_per_point: f32,
    pub panels: Vec<Panel>,
}

struct Attachments {
    size: (u32, u32),
    scene: SceneColour,
    depth: wgpu::TextureView,
}

/// Where the scene pass draws its colour.
enum SceneColour {
    /// Multisampled, resolved into the caller's target.
    Msaa(wgpu::TextureView),
    /// One sample a pixel, and the FXAA pass's bind group reading it.
    Fxaa(wgpu::TextureView, wgpu::BindGroup),
}

pub struct Renderer {
    format: wgpu::TextureFormat,
    antialias: Antialias,
    fxaa: Option<Fxaa>,
    panels: Panels,
    sky: wgpu::RenderPipeline,
    /// One per kind of instance (views::kind), opaque and translucent.
    opaque: [wgpu::RenderPipeline; KINDS],
    translucent: [wgpu::RenderPipeline; KINDS],
    shadow: wgpu::RenderPipeline,
    globals: wgpu::Buffer,
    bind_group: wgpu::BindGroup,
    /// The inset view's globals (its camera), with the same shadow map.
    inset_globals: wgpu::Buffer,
    inset_bind_group: wgpu::BindGroup,
    shadow_bind_group: wgpu::BindGroup,
    shadow_view: wgpu::TextureView,
    vertices: wgpu::Buffer,
    indices: wgpu::Buffer,
    ranges: Vec<super::geometry::MeshRange>,
    instances: wgpu::Buffer,
    instance_capacity: usize,
    egui: egui_wgpu::Renderer,
    attachments: Option<Attachments>,
}

/// A uniform buffer at `binding`, seen by `visibility`.
pub(super) fn uniform_entry(binding: u32, visibility: wgpu::ShaderStages) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding,
        visibility,
        ty: wgpu::BindingType::Buffer { ty: wgpu::BufferBindingType::Uniform, has_dynamic_offset: false, min_binding_size: None },
        count: None,
    }
}

fn instance_layout() -> wgpu::VertexBufferLayout<'static> {
    const ATTRS: [wgpu::VertexAttribute; 9] = wgpu::vertex_attr_array![
        2 => Float32x4, 3 => Float32x4, 4 => Float32x4, 5 => Float32x4,
        6 => Float32x3, 7 => Float32x3, 8 => Float32x3, 9 => Float32x4, 10 => Float32x4
    ];
    wgpu::VertexBufferLayout { array_stride: std::mem::size_of::<Instance>() as u64, step_mode: wgpu::VertexStepMode::Instance, attributes: &ATTRS }
}

fn vertex_layout() -> wgpu::VertexBufferLayout<'static> {
    const ATTRS: [wgpu::VertexAttribute; 2] = wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x3];
    wgpu::VertexBufferLayout { array_stride: std::mem::size_of::<Vertex>() as u64, step_mode: wgpu::VertexStepMode::Vertex, attributes: &ATTRS }
}

impl Renderer {
    /// Pipelines for colour targets of `format` (not an *Srgb format) smoothed by
    /// `antialias`, buffers for `meshes`.
    pub fn new(gpu: &Gpu, format: wgpu::TextureFormat, meshes: &MeshSet, antialias: Antialias) -> Self {
        let device = &gpu.device;
        let antialias = antialias.on(gpu);
        let shader = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("scene.wgsl"),
            source: wgpu::ShaderSource::Wgsl(include_str!("../../../shaders/scene.wgsl").into()),
        });
        let bgl = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("globals"),
            entries: &[
                uniform_entry(0, wgpu::ShaderStages::VERTEX_FRAGMENT),
                wgpu::BindGroupLayoutEntry {
                    binding: 1,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Texture {
                        sample_type: wgpu::TextureSampleType::Depth,
                        view_dimension: wgpu::TextureViewDimension::D2,
                        multisampled: false,
                    },
                    count: None,
                },
                wgpu::BindGroupLayoutEntry {
                    binding: 2,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Sampler(wgpu::SamplerBindingType::Comparison),
                    count: None,
                },
            ],
        });
        let layout =
            device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor { label: Some("scene"), bind_group_layouts: &[Some(&bgl)], immediate_size: 0 });
        // The shadow pass writes the shadow map: its bind group must not hold it.
        let shadow_bgl = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("shadow globals"),
            entries: &[uniform_entry(0, wgpu::ShaderStages::VERTEX)],
        });
        let shadow_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("shadow"),
            bind_group_layouts: &[Some(&shadow_bgl)],
            immediate_size: 0,
        });
        let uniform = |label| {
            device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size: std::mem::size_of::<Globals>() as u64,
                usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            })
        };
        let (globals, inset_globals) = (uniform("globals"), uniform("inset globals"));
        let shadow_tex = device.create_texture(&wgpu::TextureDescriptor {
            label: Some("shadow map"),
            size: wgpu::Extent3d { width: SHADOW_MAP_SIZE, height: SHADOW_MAP_SIZE, depth_or_array_layers: 1 },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: DEPTH_FORMAT,
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::TEXTURE_BINDING,
            view_formats: &[],
        });
        let shadow_view = shadow_tex.create_view(&Default::default());
        let shadow_sampler = device.create_sampler(&wgpu::SamplerDescriptor {
            label: Some("shadow"),
            mag_filter: wgpu::FilterMode::Linear,
            min_filter: wgpu::FilterMode::Linear,
            compare: Some(wgpu::CompareFunction::LessEqual),
            ..Default::default()
        });
        let scene_group = |label, globals: &wgpu::Buffer| {
            device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some(label),
                layout: &bgl,
                entries: &[
                    wgpu::BindGroupEntry { binding: 0, resource: globals.as_entire_binding() },
                    wgpu::BindGroupEntry { binding: 1, resource: wgpu::BindingResource::TextureView(&shadow_view) },
                    wgpu::BindGroupEntry { binding: 2, resource: wgpu::BindingResource::Sampler(&shadow_sampler) },
                ],
            })
        };
        let (bind_group, inset_bind_group) = (scene_group("globals", &globals), scene_group("inset globals", &inset_globals));
        let shadow_bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("shadow globals"),
            layout: &shadow_bgl,
            entries: &[wgpu::BindGroupEntry { binding: 0, resource: globals.as_entire_binding() }],
        });
        let depth = |write: bool, compare: wgpu::CompareFunction| wgpu::DepthStencilState {
            format: DEPTH_FORMAT,
            depth_write_enabled: Some(write),
            depth_compare: Some(compare),
            stencil: Default::default(),
            bias: Default::default(),
        };
        let msaa = wgpu::MultisampleState { count: antialias.samples(), mask: !0, alpha_to_coverage_enabled: false };
        let colour = |blend: Option<wgpu::BlendState>| [Some(wgpu::ColorTargetState { format, blend, write_mask: wgpu::ColorWrites::ALL })];
        let mesh_pipeline = |label, fragment, blend, write, cull| {
            device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
                label: Some(label),
                layout: Some(&layout),
                vertex: wgpu::VertexState {
                    module: &shader,
                    entry_point: Some("vs_main"),
                    compilation_options: Default::default(),
                    buffers: &[Some(vertex_layout()), Some(instance_layout())],
                },
                primitive: wgpu::PrimitiveState { cull_mode: cull, ..Default::default() },
                depth_stencil: Some(depth(write, wgpu::CompareFunction::Less)),
                multisample: msaa,
                fragment: Some(wgpu::FragmentState {
                    module: &shader,
                    entry_point: Some(fragment),
                    compilation_options: Default::default(),
                    targets: &colour(blend),
                }),
                multiview_mask: None,
                cache: None,
            })
        };
        let fragments = ["fs_lit", "fs_unlit", "fs_floor"];
        let opaque = fragments.map(|fs| mesh_pipeline("opaque", fs, None, true, Some(wgpu::Face::Back)));
        let translucent = fragments.map(|fs| mesh_pipeline("translucent", fs, Some(wgpu::BlendState::ALPHA_BLENDING), false, None));
        let sky = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("sky"),
            layout: Some(&layout),
            vertex: wgpu::VertexState { module: &shader, entry_point: Some("vs_sky"), compilation_options: Default::default(), buffers: &[] },
            primitive: Default::default(),
            // Drawn after the opaque meshes at the far plane: only uncovered pixels shade.
            depth_stencil: Some(depth(false, wgpu::CompareFunction::LessEqual)),
            multisample: msaa,
            fragment: Some(wgpu::FragmentState {
                module: &shader,
                entry_point: Some("fs_sky"),
                compilation_options: Default::default(),
                targets: &colour(None),
            }),
            multiview_mask: None,
            cache: None,
        });
        let shadow = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("shadow"),
            layout: Some(&shadow_layout),
            vertex: wgpu::VertexState {
                module: &shader,
                entry_point: Some("vs_shadow"),
                compilation_options: Default::default(),
                buffers: &[Some(vertex_layout()), Some(instance_layout())],
            },
            primitive: Default::default(),
            depth_stencil: Some(wgpu::DepthStencilState {
                bias: wgpu::DepthBiasState { constant: 2, slope_scale: 2.0, clamp: 0.0 },
                ..depth(true, wgpu::CompareFunction::LessEqual)
            }),
            multisample: Default::default(),
            fragment: None,
            multiview_mask: None,
            cache: None,
        });
        let vertices = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("vertices"),
            contents: bytemuck::cast_slice(&meshes.vertices),
            usage: wgpu::BufferUsages::VERTEX,
        });
        let indices = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("indices"),
            contents: bytemuck::cast_slice(&meshes.indices),
            usage: wgpu::BufferUsages::INDEX,
        });
        let instance_capacity = 256;
        let instances = Self::instance_buffer(device, instance_capacity);
        let egui = egui_wgpu::Renderer::new(
            device,
            format,
            // The HUD goes onto the smoothed image: egui feathers its own edges.
            egui_wgpu::RendererOptions { msaa_samples: 1, depth_stencil_format: None, dithering: false, predictable_texture_filtering: false },
        );
        let fxaa = (antialias == Antialias::Fxaa).then(|| Fxaa::new(device, format));
        Renderer {
            format,
            antialias,
            fxaa,
            panels: Panels::new(device, format),
            sky,
            opaque,
            translucent,
            shadow,
            globals,
            bind_group,
            inset_globals,
            inset_bind_group,
            shadow_bind_group,
            shadow_view,
            vertices,
            indices,
            ranges: meshes.ranges.clone(),
            instances,
            instance_capacity,
            egui,
            attachments: None,
        }
    }

    fn instance_buffer(device: &wgpu::Device, n: usize) -> wgpu::Buffer {
        device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("instances"),
            size: (n * std::mem::size_of::<Instance>()) as u64,
            usage: wgpu::BufferUsages::VERTEX | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        })
    }

    /// The smoothing this renderer draws with (`Msaa` or `Fxaa`).
    pub fn antialias(&self) -> Antialias {
        self.antialias
    }

    fn attachments(&mut self, device: &wgpu::Device, size: (u32, u32)) {
        if self.attachments.as_ref().is_none_or(|a| a.size != size) {
            let samples = self.antialias.samples();
            let make = |label, format, usage| {
                device
                    .create_texture(&wgpu::TextureDescriptor {
                        label: Some(label),
                        size: wgpu::Extent3d { width: size.0, height: size.1, depth_or_array_layers: 1 },
                        mip_level_count: 1,
                        sample_count: samples,
                        dimension: wgpu::TextureDimension::D2,
                        format,
                        usage: wgpu::TextureUsages::RENDER_ATTACHMENT | usage,
                        view_formats: &[],
                    })
                    .create_view(&Default::default())
            };
            let none = wgpu::TextureUsages::empty();
            let scene = match &self.fxaa {
                Some(f) => {
                    let view = make("scene colour", self.format, wgpu::TextureUsages::TEXTURE_BINDING);
                    let group = f.bind_group(device, &view);
                    SceneColour::Fxaa(view, group)
                }
                None => SceneColour::Msaa(make("msaa colour", self.format, none)),
            };
            self.attachments = Some(Attachments { size, scene, depth: make("depth", DEPTH_FORMAT, none) });
        }
    }

    /// The light's view-projection: an orthographic box around the arm's reach and the
    /// shadows it casts (outside it nothing is shadowed).
    fn light_view_proj() -> Mat4 {
        let centre = Vec3::new(0.2, 0.05, 0.35);
        let dir = KEY_LIGHT_DIR.normalize();
        let view = glam::camera::rh::view::look_at_mat4(centre + dir * 3.0, centre, Vec3::Z);
        glam::camera::rh::proj::directx::orthographic(-1.0, 1.0, -1.0, 1.0, 1.0, 5.0) * view
    }

    /// Records the frame into `encoder`, resolving into `output` (a `size` texture of
    /// this renderer's format).
    pub fn encode(
        &mut self,
        gpu: &Gpu,
        encoder: &mut wgpu::CommandEncoder,
        output: &wgpu::TextureView,
        size: (u32, u32),
        frame: &Frame,
        hud: Option<&HudPaint>,
    ) {
        let (device, queue) = (&gpu.device, &gpu.queue);
        let eye = frame.camera.eye();
        let l = frame.lighting;
        let globals = |camera: &Camera, aspect: f32| Globals {
            view_proj: camera.view_proj(aspect).to_cols_array_2d(),
            light_view_proj: Self::light_view_proj().to_cols_array_2d(),
            eye: camera.eye().extend(1.0).to_array(),
            light_dir: KEY_LIGHT_DIR.normalize().extend(1.05).to_array(),
            sky: Vec4::new(0.42, 0.46, 0.54, 1.0).to_array(),
            ground: Vec4::new(0.20, 0.19, 0.18, 1.0).to_array(),
            shadow: [1.0 / SHADOW_MAP_SIZE as f32, 0.0005, if l.shadows { 1.0 } else { 0.0 }, if l.key_light { 1.0 } else { 0.0 }],
        };
        queue.write_buffer(&self.globals, 0, bytemuck::bytes_of(&globals(&frame.camera, size.0 as f32 / size.1 as f32)));
        let inset = frame.inset.map(|c| (c, inset_rect(size)));
        if let Some((c, r)) = &inset {
            queue.write_buffer(&self.inset_globals, 0, bytemuck::bytes_of(&globals(c, r.2 as f32 / r.3 as f32)));
        }
        // The main view draws everything (off-screen items still cast shadows into it),
        // the inset what its frustum holds.
        let mut opaque: Vec<&Item> = frame.draw.opaque.iter().collect();
        opaque.sort_by_key(|i| (kind(i), i.mesh));
        let translucent: Vec<&Item> = frame.draw.translucent.iter().collect();
        let mut all: Vec<Instance> = Vec::with_capacity(opaque.len() + translucent.len());
        let main = ViewDraw::append(&mut all, &opaque, &translucent, eye, |_| true);
        let inset = inset.map(|(c, r)| {
            let frustum = Frustum::of(c.view_proj(r.2 as f32 / r.3 as f32));
            (r, ViewDraw::append(&mut all, &opaque, &translucent, c.eye(), |i| frustum.sees(i, &self.ranges)))
        });
        if all.len() > self.instance_capacity {
            self.instance_capacity = all.len().next_power_of_two();
            self.instances = Self::instance_buffer(device, self.instance_capacity);
        }
        queue.write_buffer(&self.instances, 0, bytemuck::cast_slice(&all));
        // The floor only receives shadows: it would fill the whole shadow map for nothing.
        let casters: Vec<Batch> = main.batches.iter().copied().filter(|b| b.kind != FLOOR).collect();

        if let Some(h) = hud {
            for (id, deltas) in &h.textures.set {
                for delta in deltas {
                    self.egui.update_texture(device, queue, *id, delta);
                }
            }
        }
        let screen = egui_wgpu::ScreenDescriptor { size_in_pixels: [size.0, size.1], pixels_per_point: hud.map_or(1.0, |h| h.pixels_per_point) };
        if let Some(h) = hud {
            let extra = self.egui.update_buffers(device, queue, encoder, &h.primitives, &screen);
            if !extra.is_empty() {
                queue.submit(extra);
            }
            self.panels.upload(device, queue, size, &h.panels);
        }

        {
            let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("shadow"),
                color_attachments: &[],
                depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                    view: &self.shadow_view,
                    depth_ops: Some(wgpu::Operations { load: wgpu::LoadOp::Clear(1.0), store: wgpu::StoreOp::Store }),
                    stencil_ops: None,
                }),
                ..Default::default()
            });
            if l.shadows && l.key_light {
                pass.set_pipeline(&self.shadow);
                self.draw_batches(&mut pass, &self.shadow_bind_group, &casters, None);
            }
        }
        self.attachments(device, size);
        let att = self.attachments.as_ref().expect("made above");
        // The scene: into the MSAA target resolved into `output`, or into the one-sample
        // colour the FXAA pass reads.
        let (view, resolve) = match &att.scene {
            SceneColour::Msaa(msaa) => (msaa, Some(output)),
            SceneColour::Fxaa(scene, _) => (scene, None),
        };
        let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("scene"),
            color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                view,
                depth_slice: None,
                resolve_target: resolve,
                ops: wgpu::Operations {
                    load: wgpu::LoadOp::Clear(wgpu::Color::BLACK),
                    store: if resolve.is_some() { wgpu::StoreOp::Discard } else { wgpu::StoreOp::Store },
                },
            })],
            depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                view: &att.depth,
                depth_ops: Some(wgpu::Operations { load: wgpu::LoadOp::Clear(1.0), store: wgpu::StoreOp::Discard }),
                stencil_ops: None,
            }),
            ..Default::default()
        });
        // With an inset the main view keeps the far half of the depth range and the inset
        // (drawn after it, in its corner) the near half: the inset covers what lies under
        // it without a second pass or a depth clear.
        let (w, h) = (size.0 as f32, size.1 as f32);
        pass.set_viewport(0.0, 0.0, w, h, if inset.is_some() { 0.5 } else { 0.0 }, 1.0);
        self.draw_view(&mut pass, &self.bind_group, &main);
        if let Some((r, view)) = &inset {
            pass.set_viewport(r.0 as f32, r.1 as f32, r.2 as f32, r.3 as f32, 0.0, 0.5);
            pass.set_scissor_rect(r.0, r.1, r.2, r.3);
            self.draw_view(&mut pass, &self.inset_bind_group, view);
        }
        drop(pass);
        // The smoothed image and the HUD on it, in `output`.
        let fxaa = match (&self.fxaa, &att.scene) {
            (Some(f), SceneColour::Fxaa(_, group)) => Some((f, group)),
            _ => None,
        };
        if fxaa.is_some() || hud.is_some() {
            let load = if fxaa.is_some() { wgpu::LoadOp::Clear(wgpu::Color::BLACK) } else { wgpu::LoadOp::Load };
            let mut pass = encoder
                .begin_render_pass(&wgpu::RenderPassDescriptor {
                    label: Some("fxaa and hud"),
                    color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                        view: output,
                        depth_slice: None,
                        resolve_target: None,
                        ops: wgpu::Operations { load, store: wgpu::StoreOp::Store },
                    })],
                    ..Default::default()
                })
                .forget_lifetime();
            if let Some((f, group)) = fxaa {
                f.draw(&mut pass, group);
            }
            if let Some(h) = hud {
                self.panels.draw(&mut pass, h.panels.len());
                self.egui.render(&mut pass, &h.primitives, &screen);
            }
        }
        if let Some(h) = hud {
            for id in &h.textures.free {
                self.egui.free_texture(id);
            }
        }
    }

    /// One view: the opaque meshes, the sky behind them, the translucent ones back to front.
    fn draw_view(&self, pass: &mut wgpu::RenderPass<'_>, globals: &wgpu::BindGroup, view: &ViewDraw) {
        self.draw_batches(pass, globals, &view.batches, Some(&self.opaque));
        pass.set_pipeline(&self.sky);
        pass.draw(0..3, 0..1);
        self.draw_batches(pass, globals, &view.translucent, Some(&self.translucent));
    }

    /// `batches` with the pipeline set (the shadow pass's), or with each kind's of `by_kind`.
    fn draw_batches(&self, pass: &mut wgpu::RenderPass<'_>, globals: &wgpu::BindGroup, batches: &[Batch], by_kind: Option<&[wgpu::RenderPipeline; KINDS]>) {
        pass.set_bind_group(0, globals, &[]);
        pass.set_vertex_buffer(0, self.vertices.slice(..));
        pass.set_vertex_buffer(1, self.instances.slice(..));
        pass.set_index_buffer(self.indices.slice(..), wgpu::IndexFormat::Uint32);
        let mut kind = None;
        for b in batches {
            if let Some(pipelines) = by_kind.filter(|_| kind != Some(b.kind)) {
                pass.set_pipeline(&pipelines[b.kind]);
                kind = Some(b.kind);
            }
            let r = self.ranges[b.mesh.0 as usize];
            pass.draw_indexed(r.first_index..r.first_index + r.index_count, r.base_vertex, b.first..b.end);
        }
    }
}
