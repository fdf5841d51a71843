//! The gear-assembly's part of the Panda loop: the gear's contact world coupled through
//! the gripper, when to let go, and what the task measures.

use nalgebra::Isometry3;

use super::gear_fit::{GearFit, GripReaction};
use super::plant::Panda;
use super::scene::PandaScene;
use super::world::FINGER_OPEN;

/// The gear-assembly's part of the loop: the contact world, when to let go, and what
/// the task measures (run.json): `insertion_success` (1 when the gear ends seated, see
/// [`GearFit::seated`]), `final_depth_error_m` (its lower face above the collar),
/// `final_radial_error_m`, `cycle_time_s` (from the start until the gear first sat seated;
/// the run's length when it never did), `peak_contact_force_n` (the largest force the
/// tared wrist sensor felt from the gear) and `released_depth_error_m` (how far above full
/// depth the gear was when the gripper opened: about the face width when it jammed on the
/// shaft's top; NaN before the release).
pub struct Assembly {
    pub fit: GearFit,
    release_at: Option<usize>,
    waypoints: usize,
    pass: usize,
    grip_opening: f64,
    pub reaction: GripReaction,
    seated_at: Option<f64>,
    peak_contact: f64,
    held_depth: Option<f64>,
}

impl Assembly {
    pub fn of(scene: &PandaScene, panda: &mut Panda, dt: f64) -> Result<Option<Self>, String> {
        let (Some(gear), Some(shaft)) = (&scene.gear, &scene.shaft) else {
            return Ok(None);
        };
        let tcp = panda.world.tool_pose();
        let grip_opening = (gear.outer_diameter / 2.0).min(FINGER_OPEN);
        panda.world.set_gripper(grip_opening);
        Ok(Some(Assembly {
            fit: GearFit::new(gear, shaft, &tcp, dt)?,
            release_at: scene.release_waypoint(),
            waypoints: scene.human.waypoints.len().max(1),
            pass: 0,
            grip_opening,
            reaction: GripReaction::default(),
            seated_at: None,
            peak_contact: 0.0,
            held_depth: None,
        }))
    }

    /// One step at TCP pose `tcp` during intent segment `segment`; returns the contact
    /// force the wrist sensor adds to the human's [N].
    pub fn step(&mut self, tcp: &Isometry3<f64>, segment: usize, t: f64, panda: &mut Panda) -> [f64; 3] {
        let (pass, idx) = (segment / self.waypoints, segment % self.waypoints);
        if pass > self.pass {
            self.pass = pass;
            self.fit.regrip(tcp);
            self.seated_at = None;
            panda.world.set_gripper(self.grip_opening);
        }
        if self.fit.gripped() && self.release_at == Some(idx) {
            self.held_depth = Some(self.fit.depth_error());
            self.fit.release();
            panda.world.set_gripper(FINGER_OPEN);
        }
        self.reaction = self.fit.step(tcp);
        let s = self.reaction.sensed;
        self.peak_contact = self.peak_contact.max((s[0] * s[0] + s[1] * s[1] + s[2] * s[2]).sqrt());
        if self.seated_at.is_none() && self.fit.seated() {
            self.seated_at = Some(t);
        }
        s
    }

    pub fn metrics(&self, t_end: f64) -> Vec<(String, f64)> {
        let f = &self.fit;
        vec![
            ("insertion_success".into(), if f.seated() { 1.0 } else { 0.0 }),
            ("final_depth_error_m".into(), f.depth_error()),
            ("final_radial_error_m".into(), f.radial_error()),
            ("cycle_time_s".into(), self.seated_at.unwrap_or(t_end)),
            ("peak_contact_force_n".into(), self.peak_contact),
            ("released_depth_error_m".into(), self.held_depth.unwrap_or(f64::NAN)),
        ]
    }
}
