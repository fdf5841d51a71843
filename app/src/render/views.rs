//! What a view draws: its opaque items batched by mesh, its translucent ones back to
//! front from its eye, laid out in the frame's one instance buffer. The inset, which sees
//! a corner of the scene, draws only the items whose bounding sphere meets its frustum.

use glam::{Mat4, Vec3, Vec4};

use super::geometry::{Instance, MeshId, MeshRange};
use super::look::Item;

/// Kinds of instance (`params.x`, geometry::Shading: lit, unlit, floor), one fragment
/// entry point each; the floor's comes last (drawn last, it shades only what nothing
/// covers).
pub const KINDS: usize = 3;
pub const FLOOR: usize = 2;

pub fn kind(i: &Item) -> usize {
    (i.instance.params[0].round() as usize).min(FLOOR)
}

/// Instances `first..end` of the buffer, all of `mesh`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Batch {
    pub mesh: MeshId,
    pub first: u32,
    pub end: u32,
    /// The instances' kind ([`kind`]).
    pub kind: usize,
}

/// One view's draws: batches of opaque instances, then translucent ones in drawing order.
pub struct ViewDraw {
    pub batches: Vec<Batch>,
    pub translucent: Vec<Batch>,
}

impl ViewDraw {
    /// Appends to `instances` the items that `keep` accepts of `opaque` (sorted by kind
    /// and mesh) and of `translucent` (sorted here back to front from
    /// `eye`), and returns their draws.
    pub fn append(instances: &mut Vec<Instance>, opaque: &[&Item], translucent: &[&Item], eye: Vec3, keep: impl Fn(&Item) -> bool) -> ViewDraw {
        let mut batches: Vec<Batch> = Vec::new();
        for item in opaque.iter().filter(|i| keep(i)) {
            let k = instances.len() as u32;
            instances.push(item.instance);
            let kind = kind(item);
            match batches.last_mut() {
                Some(b) if b.mesh == item.mesh && b.kind == kind => b.end = k + 1,
                _ => batches.push(Batch { mesh: item.mesh, first: k, end: k + 1, kind }),
            }
        }
        let mut back: Vec<&Item> = translucent.iter().copied().filter(|i| keep(i)).collect();
        let dist = |i: &Item| (Vec3::from_slice(&i.instance.model[3][..3]) - eye).length_squared();
        back.sort_by(|a, b| dist(b).total_cmp(&dist(a)));
        let translucent = back
            .into_iter()
            .map(|i| {
                instances.push(i.instance);
                let k = instances.len() as u32;
                Batch { mesh: i.mesh, first: k - 1, end: k, kind: kind(i) }
            })
            .collect();
        ViewDraw { batches, translucent }
    }
}

/// A view's frustum: six planes of wgpu's clip space (depth 0..1), inside where >= 0.
pub struct Frustum([Vec4; 6]);

impl Frustum {
    pub fn of(view_proj: Mat4) -> Self {
        let r = |i| view_proj.row(i);
        Frustum([r(3) + r(0), r(3) - r(0), r(3) + r(1), r(3) - r(1), r(2), r(3) - r(2)])
    }

    /// Whether `item`'s mesh's bounding sphere (in `ranges`), placed by its model
    /// matrix, meets the frustum.
    pub fn sees(&self, item: &Item, ranges: &[MeshRange]) -> bool {
        let b = ranges[item.mesh.0 as usize].bound;
        let m = Mat4::from_cols_array_2d(&item.instance.model);
        let centre = m.transform_point3(b.truncate());
        let scale = m.x_axis.truncate().length().max(m.y_axis.truncate().length()).max(m.z_axis.truncate().length());
        let radius = b.w * scale;
        self.0.iter().all(|p| p.truncate().dot(centre) + p.w >= -radius * p.truncate().length())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::camera::Camera;
    use crate::render::geometry::{MeshSet, Shading};

    #[test]
    fn the_frustum_keeps_what_it_sees_and_drops_what_is_behind() {
        let (set, p) = MeshSet::with_primitives();
        let camera = Camera { target: Vec3::ZERO, yaw: 0.0, pitch: 0.3, distance: 2.0, fov_deg: 40.0, ndc_shift_x: 0.0 };
        let f = Frustum::of(camera.view_proj(16.0 / 9.0));
        let ball = |at: Vec3, r: f32| Item {
            mesh: p.sphere,
            instance: Instance::new(Mat4::from_translation(at) * Mat4::from_scale(Vec3::splat(r)), Vec4::ONE, Shading::Unlit),
        };
        let eye = camera.eye();
        assert!(f.sees(&ball(Vec3::ZERO, 0.1), &set.ranges), "the target");
        assert!(!f.sees(&ball(eye + (eye - camera.target).normalize(), 0.1), &set.ranges), "behind the eye");
        assert!(!f.sees(&ball(Vec3::new(0.0, 5.0, 0.0), 0.1), &set.ranges), "far to the side");
        // Its centre outside, its edge inside: kept.
        assert!(f.sees(&ball(Vec3::new(0.0, 5.0, 0.0), 5.0), &set.ranges), "a large ball reaching in");
    }
}
