//! The orbit camera (z up): the scene file's eye, target and field of view, turned by
//! drags and zoomed by the wheel in the window.

use glam::{Mat4, Vec3};
use qlmpvic_sim::panda::scene::Camera as SceneCamera;

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    pub target: Vec3,
    /// Azimuth about z and elevation above the x-y plane [rad], distance to the target [m].
    pub yaw: f32,
    pub pitch: f32,
    pub distance: f32,
    pub fov_deg: f32,
    /// Horizontal shift of the image centre in normalized device units (the window moves
    /// the scene left of its side panel); 0 centres it.
    pub ndc_shift_x: f32,
}

impl Camera {
    pub fn from_scene(c: &SceneCamera) -> Self {
        let eye = Vec3::from_array(c.eye.map(|x| x as f32));
        let target = Vec3::from_array(c.target.map(|x| x as f32));
        let d = eye - target;
        let distance = d.length().max(0.05);
        Camera { target, yaw: d.y.atan2(d.x), pitch: (d.z / distance).asin(), distance, fov_deg: c.fov_deg as f32, ndc_shift_x: 0.0 }
    }

    pub fn eye(&self) -> Vec3 {
        let (sy, cy) = self.yaw.sin_cos();
        let (sp, cp) = self.pitch.sin_cos();
        self.target + self.distance * Vec3::new(cp * cy, cp * sy, sp)
    }

    /// Turns the view by `dx`, `dy` radians; the elevation stays within +-85 degrees.
    pub fn orbit(&mut self, dx: f32, dy: f32) {
        self.yaw -= dx;
        self.pitch = (self.pitch + dy).clamp(-1.48, 1.48);
    }

    /// Moves toward (factor < 1) or away from the target.
    pub fn zoom(&mut self, factor: f32) {
        self.distance = (self.distance * factor).clamp(0.2, 20.0);
    }

    pub fn view_proj(&self, aspect: f32) -> Mat4 {
        // wgpu's depth range is 0..1, as Direct3D's.
        let proj = glam::camera::rh::proj::directx::perspective(self.fov_deg.to_radians(), aspect.max(1e-3), 0.05, 30.0);
        let shift = Mat4::from_translation(Vec3::new(self.ndc_shift_x, 0.0, 0.0));
        shift * proj * glam::camera::rh::view::look_at_mat4(self.eye(), self.target, Vec3::Z)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_scene_eye_round_trips_and_orbit_keeps_the_distance() {
        let c = Camera::from_scene(&SceneCamera { name: None, eye: [1.5, -1.1, 0.9], target: [0.35, 0.0, 0.45], fov_deg: 40.0 });
        assert!((c.eye() - Vec3::new(1.5, -1.1, 0.9)).length() < 1e-5, "{}", c.eye());
        let mut o = c;
        o.orbit(0.7, 0.2);
        assert!(((o.eye() - o.target).length() - c.distance).abs() < 1e-5);
        assert!((o.eye() - c.eye()).length() > 0.3);
        o.orbit(0.0, 10.0);
        assert!(o.pitch <= 1.48);
        // The target projects to the centre of the image.
        let p = c.view_proj(16.0 / 9.0).project_point3(c.target);
        assert!(p.x.abs() < 1e-5 && p.y.abs() < 1e-5 && p.z > 0.0 && p.z < 1.0, "{p}");
    }
}
