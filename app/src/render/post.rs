//! The passes after the scene, onto the caller's target: FXAA over the one-sample scene
//! ([`Fxaa`], shaders/fxaa.wgsl) and the HUD's panels ([`Panels`], shaders/panel.wgsl),
//! under egui's text and plots.

use super::renderer::uniform_entry;

/// A translucent rounded rectangle under the HUD's text, in pixels.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct Panel {
    /// Left, top, right, bottom.
    pub rect: [f32; 4],
    /// sRGB-encoded colour and alpha, unpremultiplied.
    pub colour: [f32; 4],
    /// Corner radius (x; the rest padding).
    pub radius: [f32; 4],
}

/// The HUD's panels: their pipeline, the target's size and the panels of a frame.
pub struct Panels {
    pipeline: wgpu::RenderPipeline,
    screen: wgpu::Buffer,
    bind_group: wgpu::BindGroup,
    instances: wgpu::Buffer,
    capacity: usize,
}

/// The FXAA pass: its pipeline, and what its bind groups are made of.
pub struct Fxaa {
    pipeline: wgpu::RenderPipeline,
    layout: wgpu::BindGroupLayout,
    sampler: wgpu::Sampler,
}

/// A pipeline of `shader`'s `vs_<name>` and `fs_<name>` onto one colour target of
/// `format`, one sample a pixel, no depth: the passes after the scene.
fn flat_pipeline(
    device: &wgpu::Device,
    name: &str,
    shader: &wgpu::ShaderModule,
    layout: &wgpu::PipelineLayout,
    buffers: &[Option<wgpu::VertexBufferLayout<'_>>],
    format: wgpu::TextureFormat,
    blend: Option<wgpu::BlendState>,
) -> wgpu::RenderPipeline {
    let (vs, fs) = (format!("vs_{name}"), format!("fs_{name}"));
    device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
        label: Some(name),
        layout: Some(layout),
        vertex: wgpu::VertexState { module: shader, entry_point: Some(&vs), compilation_options: Default::default(), buffers },
        primitive: Default::default(),
        depth_stencil: None,
        multisample: Default::default(),
        fragment: Some(wgpu::FragmentState {
            module: shader,
            entry_point: Some(&fs),
            compilation_options: Default::default(),
            targets: &[Some(wgpu::ColorTargetState { format, blend, write_mask: wgpu::ColorWrites::ALL })],
        }),
        multiview_mask: None,
        cache: None,
    })
}

impl Panels {
    pub fn new(device: &wgpu::Device, format: wgpu::TextureFormat) -> Self {
        let shader = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("panel.wgsl"),
            source: wgpu::ShaderSource::Wgsl(include_str!("../../../shaders/panel.wgsl").into()),
        });
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("panel screen"),
            entries: &[uniform_entry(0, wgpu::ShaderStages::VERTEX)],
        });
        let screen = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("panel screen"),
            size: 16,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("panel screen"),
            layout: &layout,
            entries: &[wgpu::BindGroupEntry { binding: 0, resource: screen.as_entire_binding() }],
        });
        const ATTRS: [wgpu::VertexAttribute; 3] = wgpu::vertex_attr_array![0 => Float32x4, 1 => Float32x4, 2 => Float32x4];
        let instance =
            wgpu::VertexBufferLayout { array_stride: std::mem::size_of::<Panel>() as u64, step_mode: wgpu::VertexStepMode::Instance, attributes: &ATTRS };
        let pipeline_layout =
            device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor { label: Some("panel"), bind_group_layouts: &[Some(&layout)], immediate_size: 0 });
        // Colour blended by alpha; the target's alpha stays 1.
        let pipeline = flat_pipeline(device, "panel", &shader, &pipeline_layout, &[Some(instance)], format, Some(wgpu::BlendState::ALPHA_BLENDING));
        let capacity = 8;
        Panels { pipeline, screen, bind_group, instances: Self::buffer(device, capacity), capacity }
    }

    fn buffer(device: &wgpu::Device, n: usize) -> wgpu::Buffer {
        device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("panels"),
            size: (n * std::mem::size_of::<Panel>()) as u64,
            usage: wgpu::BufferUsages::VERTEX | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        })
    }

    pub fn upload(&mut self, device: &wgpu::Device, queue: &wgpu::Queue, size: (u32, u32), panels: &[Panel]) {
        if panels.len() > self.capacity {
            self.capacity = panels.len().next_power_of_two();
            self.instances = Self::buffer(device, self.capacity);
        }
        queue.write_buffer(&self.screen, 0, bytemuck::cast_slice(&[size.0 as f32, size.1 as f32, 0.0, 0.0]));
        queue.write_buffer(&self.instances, 0, bytemuck::cast_slice(panels));
    }

    pub fn draw(&self, pass: &mut wgpu::RenderPass<'_>, n: usize) {
        if n > 0 {
            pass.set_pipeline(&self.pipeline);
            pass.set_bind_group(0, &self.bind_group, &[]);
            pass.set_vertex_buffer(0, self.instances.slice(..));
            pass.draw(0..6, 0..n as u32);
        }
    }
}

impl Fxaa {
    pub fn new(device: &wgpu::Device, format: wgpu::TextureFormat) -> Self {
        let shader = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("fxaa.wgsl"),
            source: wgpu::ShaderSource::Wgsl(include_str!("../../../shaders/fxaa.wgsl").into()),
        });
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("fxaa"),
            entries: &[
                wgpu::BindGroupLayoutEntry {
                    binding: 0,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Texture {
                        sample_type: wgpu::TextureSampleType::Float { filterable: true },
                        view_dimension: wgpu::TextureViewDimension::D2,
                        multisampled: false,
                    },
                    count: None,
                },
                wgpu::BindGroupLayoutEntry {
                    binding: 1,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Sampler(wgpu::SamplerBindingType::Filtering),
                    count: None,
                },
            ],
        });
        let pipeline_layout =
            device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor { label: Some("fxaa"), bind_group_layouts: &[Some(&layout)], immediate_size: 0 });
        let pipeline = flat_pipeline(device, "fxaa", &shader, &pipeline_layout, &[], format, None);
        let sampler = device.create_sampler(&wgpu::SamplerDescriptor {
            label: Some("fxaa"),
            mag_filter: wgpu::FilterMode::Linear,
            min_filter: wgpu::FilterMode::Linear,
            ..Default::default()
        });
        Fxaa { pipeline, layout, sampler }
    }

    /// The bind group reading `scene` (the one-sample scene colour).
    pub fn bind_group(&self, device: &wgpu::Device, scene: &wgpu::TextureView) -> wgpu::BindGroup {
        device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("fxaa"),
            layout: &self.layout,
            entries: &[
                wgpu::BindGroupEntry { binding: 0, resource: wgpu::BindingResource::TextureView(scene) },
                wgpu::BindGroupEntry { binding: 1, resource: wgpu::BindingResource::Sampler(&self.sampler) },
            ],
        })
    }

    /// Draws the smoothed scene of `group` (a [`Fxaa::bind_group`]) over the whole target.
    pub fn draw(&self, pass: &mut wgpu::RenderPass<'_>, group: &wgpu::BindGroup) {
        pass.set_pipeline(&self.pipeline);
        pass.set_bind_group(0, group, &[]);
        pass.draw(0..3, 0..1);
    }
}
