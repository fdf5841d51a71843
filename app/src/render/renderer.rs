//! The one render path (the window, the offscreen writer and the image tests all call
//! [`Renderer::encode`]): a shadow-map pass from the key light, then one 4x MSAA pass
//! with the opaque meshes, the sky behind them, the translucent ones back to front and the
//! egui HUD,
//! resolved into the caller's target. Targets are plain 8-bit formats (Rgba8Unorm,
//! Bgra8Unorm): the scene shader encodes sRGB itself and egui blends in sRGB space.

use glam::{Mat4, Vec3, Vec4};
use wgpu::util::DeviceExt;

use super::camera::Camera;
use super::geometry::{Instance, MeshSet, Vertex};
use super::gpu::Gpu;
use super::look::{DrawList, Item};

pub const MSAA_SAMPLES: u32 = 4;
pub const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;
/// 1024 texels over the light's 2 m box: 2 mm a texel, softened by the sampler's 2x2
/// comparison filter (2048 cost a sixth more frame time on llvmpipe for little to see).
pub const SHADOW_MAP_SIZE: u32 = 1024;

/// `params.x` of the floor's instances (geometry::Shading::Floor).
const FLOOR_MODE: f32 = 2.0;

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

/// The HUD's egui output for one frame.
pub struct HudPaint {
    pub primitives: Vec<egui::ClippedPrimitive>,
    pub textures: egui::TexturesDelta,
    pub pixels_per_point: f32,
}

struct Attachments {
    size: (u32, u32),
    msaa: wgpu::TextureView,
    depth: wgpu::TextureView,
}

pub struct Renderer {
    format: wgpu::TextureFormat,
    sky: wgpu::RenderPipeline,
    opaque: wgpu::RenderPipeline,
    translucent: wgpu::RenderPipeline,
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
    /// Pipelines for colour targets of `format` (not an *Srgb format), buffers for `meshes`.
    pub fn new(gpu: &Gpu, format: wgpu::TextureFormat, meshes: &MeshSet) -> Self {
        let device = &gpu.device;
        let shader = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("scene.wgsl"),
            source: wgpu::ShaderSource::Wgsl(include_str!("../../../shaders/scene.wgsl").into()),
        });
        let bgl = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("globals"),
            entries: &[
                wgpu::BindGroupLayoutEntry {
                    binding: 0,
                    visibility: wgpu::ShaderStages::VERTEX_FRAGMENT,
                    ty: wgpu::BindingType::Buffer { ty: wgpu::BufferBindingType::Uniform, has_dynamic_offset: false, min_binding_size: None },
                    count: None,
                },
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
            entries: &[wgpu::BindGroupLayoutEntry {
                binding: 0,
                visibility: wgpu::ShaderStages::VERTEX,
                ty: wgpu::BindingType::Buffer { ty: wgpu::BufferBindingType::Uniform, has_dynamic_offset: false, min_binding_size: None },
                count: None,
            }],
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
        let msaa = wgpu::MultisampleState { count: MSAA_SAMPLES, mask: !0, alpha_to_coverage_enabled: false };
        let colour = |blend: Option<wgpu::BlendState>| [Some(wgpu::ColorTargetState { format, blend, write_mask: wgpu::ColorWrites::ALL })];
        let mesh_pipeline = |label, blend, write, cull| {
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
                    entry_point: Some("fs_main"),
                    compilation_options: Default::default(),
                    targets: &colour(blend),
                }),
                multiview_mask: None,
                cache: None,
            })
        };
        let opaque = mesh_pipeline("opaque", None, true, Some(wgpu::Face::Back));
        let translucent = mesh_pipeline("translucent", Some(wgpu::BlendState::ALPHA_BLENDING), false, None);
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
            egui_wgpu::RendererOptions {
                msaa_samples: MSAA_SAMPLES,
                depth_stencil_format: Some(DEPTH_FORMAT),
                dithering: false,
                predictable_texture_filtering: false,
            },
        );
        Renderer {
            format,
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

    fn attachments(&mut self, device: &wgpu::Device, size: (u32, u32)) -> &Attachments {
        if self.attachments.as_ref().is_none_or(|a| a.size != size) {
            let make = |label, format| {
                device
                    .create_texture(&wgpu::TextureDescriptor {
                        label: Some(label),
                        size: wgpu::Extent3d { width: size.0, height: size.1, depth_or_array_layers: 1 },
                        mip_level_count: 1,
                        sample_count: MSAA_SAMPLES,
                        dimension: wgpu::TextureDimension::D2,
                        format,
                        usage: wgpu::TextureUsages::RENDER_ATTACHMENT,
                        view_formats: &[],
                    })
                    .create_view(&Default::default())
            };
            self.attachments = Some(Attachments { size, msaa: make("msaa colour", self.format), depth: make("depth", DEPTH_FORMAT) });
        }
        self.attachments.as_ref().expect("just made")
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
        // Opaque items batched by mesh, translucent ones back to front.
        let mut opaque: Vec<&Item> = frame.draw.opaque.iter().collect();
        opaque.sort_by_key(|i| (is_floor(i), i.mesh));
        let mut translucent: Vec<&Item> = frame.draw.translucent.iter().collect();
        let dist = |i: &Item| (Vec3::from_slice(&i.instance.model[3][..3]) - eye).length_squared();
        translucent.sort_by(|a, b| dist(b).total_cmp(&dist(a)));
        let all: Vec<Instance> = opaque.iter().chain(&translucent).map(|i| i.instance).collect();
        if all.len() > self.instance_capacity {
            self.instance_capacity = all.len().next_power_of_two();
            self.instances = Self::instance_buffer(device, self.instance_capacity);
        }
        queue.write_buffer(&self.instances, 0, bytemuck::cast_slice(&all));
        let batches = batches(&opaque);
        // The floor only receives shadows: it would fill the whole shadow map for nothing.
        let casters: Vec<_> = batches.iter().copied().filter(|b| !is_floor(opaque[b.1 as usize])).collect();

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
                self.draw_batches(&mut pass, &self.shadow_bind_group, &casters);
            }
        }
        self.attachments(device, size);
        let att = self.attachments.as_ref().expect("made above");
        // With an inset the main view is kept in the MSAA target for a second pass that
        // draws the inset into its corner (its own depth) and resolves.
        let mut scene_pass = |label, load: wgpu::LoadOp<wgpu::Color>, last: bool| {
            encoder
                .begin_render_pass(&wgpu::RenderPassDescriptor {
                    label: Some(label),
                    color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                        view: &att.msaa,
                        depth_slice: None,
                        resolve_target: last.then_some(output),
                        ops: wgpu::Operations { load, store: if last { wgpu::StoreOp::Discard } else { wgpu::StoreOp::Store } },
                    })],
                    depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                        view: &att.depth,
                        depth_ops: Some(wgpu::Operations { load: wgpu::LoadOp::Clear(1.0), store: wgpu::StoreOp::Discard }),
                        stencil_ops: None,
                    }),
                    ..Default::default()
                })
                .forget_lifetime()
        };
        let mut pass = scene_pass("scene", wgpu::LoadOp::Clear(wgpu::Color::BLACK), inset.is_none());
        self.draw_view(&mut pass, &self.bind_group, &batches, &translucent, opaque.len());
        if let Some((_, r)) = inset {
            drop(pass);
            pass = scene_pass("inset", wgpu::LoadOp::Load, true);
            pass.set_viewport(r.0 as f32, r.1 as f32, r.2 as f32, r.3 as f32, 0.0, 1.0);
            pass.set_scissor_rect(r.0, r.1, r.2, r.3);
            self.draw_view(&mut pass, &self.inset_bind_group, &batches, &translucent, opaque.len());
            pass.set_viewport(0.0, 0.0, size.0 as f32, size.1 as f32, 0.0, 1.0);
            pass.set_scissor_rect(0, 0, size.0, size.1);
        }
        if let Some(h) = hud {
            self.egui.render(&mut pass, &h.primitives, &screen);
        }
        drop(pass);
        if let Some(h) = hud {
            for id in &h.textures.free {
                self.egui.free_texture(id);
            }
        }
    }

    /// One view: the opaque meshes, the sky behind them, the translucent ones (instances
    /// after the `n_opaque` opaque ones) back to front.
    fn draw_view(
        &self,
        pass: &mut wgpu::RenderPass<'_>,
        globals: &wgpu::BindGroup,
        batches: &[(super::geometry::MeshId, u32, u32)],
        translucent: &[&Item],
        n_opaque: usize,
    ) {
        pass.set_pipeline(&self.opaque);
        self.draw_batches(pass, globals, batches);
        pass.set_pipeline(&self.sky);
        pass.draw(0..3, 0..1);
        if !translucent.is_empty() {
            pass.set_pipeline(&self.translucent);
            let base = n_opaque as u32;
            for (k, item) in translucent.iter().enumerate() {
                let r = self.ranges[item.mesh.0 as usize];
                pass.draw_indexed(r.first_index..r.first_index + r.index_count, r.base_vertex, base + k as u32..base + k as u32 + 1);
            }
        }
    }

    fn draw_batches(&self, pass: &mut wgpu::RenderPass<'_>, globals: &wgpu::BindGroup, batches: &[(super::geometry::MeshId, u32, u32)]) {
        pass.set_bind_group(0, globals, &[]);
        pass.set_vertex_buffer(0, self.vertices.slice(..));
        pass.set_vertex_buffer(1, self.instances.slice(..));
        pass.set_index_buffer(self.indices.slice(..), wgpu::IndexFormat::Uint32);
        for &(mesh, start, end) in batches {
            let r = self.ranges[mesh.0 as usize];
            pass.draw_indexed(r.first_index..r.first_index + r.index_count, r.base_vertex, start..end);
        }
    }
}

fn is_floor(i: &Item) -> bool {
    i.instance.params[0] == FLOOR_MODE
}

/// Runs of equal meshes (the floor apart) in `sorted`: (mesh, first instance, end).
fn batches(sorted: &[&Item]) -> Vec<(super::geometry::MeshId, u32, u32)> {
    let mut out: Vec<(super::geometry::MeshId, u32, u32)> = Vec::new();
    for (k, item) in sorted.iter().enumerate() {
        match out.last_mut() {
            Some(last) if last.0 == item.mesh && is_floor(sorted[last.1 as usize]) == is_floor(item) => last.2 = k as u32 + 1,
            _ => out.push((item.mesh, k as u32, k as u32 + 1)),
        }
    }
    out
}
