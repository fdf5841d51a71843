//! The offscreen front-end: renders a frame into a texture and reads it back as RGBA8
//! pixels, sRGB-encoded.

use super::gpu::Gpu;
use super::renderer::{Frame, HudPaint, Renderer};

/// The colour format offscreen images are rendered in (the shaders encode sRGB); the
/// window's screenshots use the surface's format (Bgra8Unorm is read back swizzled).
pub const FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8Unorm;

pub struct Offscreen {
    pub size: (u32, u32),
    texture: wgpu::Texture,
    view: wgpu::TextureView,
    readback: wgpu::Buffer,
    padded_row: u32,
    bgra: bool,
}

impl Offscreen {
    /// A target of `size` in `format` (Rgba8Unorm or Bgra8Unorm, the renderer's).
    pub fn new(gpu: &Gpu, size: (u32, u32), format: wgpu::TextureFormat) -> Self {
        let texture = gpu.device.create_texture(&wgpu::TextureDescriptor {
            label: Some("offscreen"),
            size: wgpu::Extent3d { width: size.0, height: size.1, depth_or_array_layers: 1 },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format,
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC,
            view_formats: &[],
        });
        let view = texture.create_view(&Default::default());
        let padded_row = (size.0 * 4).div_ceil(wgpu::COPY_BYTES_PER_ROW_ALIGNMENT) * wgpu::COPY_BYTES_PER_ROW_ALIGNMENT;
        let readback = gpu.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("readback"),
            size: (padded_row * size.1) as u64,
            usage: wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::MAP_READ,
            mapped_at_creation: false,
        });
        let bgra = matches!(format, wgpu::TextureFormat::Bgra8Unorm | wgpu::TextureFormat::Bgra8UnormSrgb);
        Offscreen { size, texture, view, readback, padded_row, bgra }
    }

    /// Renders `frame` (and `hud`) and returns its pixels, rows top to bottom.
    pub fn render(&mut self, gpu: &Gpu, renderer: &mut Renderer, frame: &Frame, hud: Option<&HudPaint>) -> Result<Vec<u8>, String> {
        let mut encoder = gpu.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("frame") });
        renderer.encode(gpu, &mut encoder, &self.view, self.size, frame, hud);
        encoder.copy_texture_to_buffer(
            self.texture.as_image_copy(),
            wgpu::TexelCopyBufferInfo {
                buffer: &self.readback,
                layout: wgpu::TexelCopyBufferLayout { offset: 0, bytes_per_row: Some(self.padded_row), rows_per_image: Some(self.size.1) },
            },
            wgpu::Extent3d { width: self.size.0, height: self.size.1, depth_or_array_layers: 1 },
        );
        gpu.queue.submit([encoder.finish()]);
        let slice = self.readback.slice(..);
        let (tx, rx) = std::sync::mpsc::channel();
        slice.map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        gpu.device.poll(wgpu::PollType::wait_indefinitely()).map_err(|e| format!("{}: {e}", gpu.info))?;
        rx.recv().map_err(|e| e.to_string())?.map_err(|e| format!("{}: reading the frame back: {e}", gpu.info))?;
        let row = (self.size.0 * 4) as usize;
        let mut out = Vec::with_capacity(row * self.size.1 as usize);
        {
            let data = slice.get_mapped_range().map_err(|e| format!("{}: reading the frame back: {e}", gpu.info))?;
            for y in 0..self.size.1 as usize {
                let start = y * self.padded_row as usize;
                out.extend_from_slice(&data[start..start + row]);
            }
        }
        self.readback.unmap();
        if self.bgra {
            out.chunks_exact_mut(4).for_each(|p| p.swap(0, 2));
        }
        Ok(out)
    }
}
