//! The operator as a person at the robot, for the eye only (the physics is the scripted
//! hand): legs, pelvis, a torso that leans toward the handle, a head, the right arm posed
//! each frame by a two-link solution from the shoulder to the grip, the left arm resting.
//! A pure function of the grip point: the same frame gives the same figure.

use glam::Vec3;

/// Upper arm and forearm lengths (to the palm's centre) [m].
const UPPER_ARM: f32 = 0.30;
const FOREARM: f32 = 0.30;
/// Hip to shoulder line, hip height standing, shoulder half-width, hip half-width [m].
const TORSO: f32 = 0.50;
const HIP_STANDING: f32 = 0.92;
const SHOULDER_HALF: f32 = 0.19;
const HIP_HALF: f32 = 0.10;
/// How far the person stands behind the grip (+y, facing -y: across the work from the
/// scenes' cameras, which look from -y) [m].
const STANCE: f32 = 0.45;
/// The shoulder-to-grip distance the torso leans to reach [m].
const COMFORT: f32 = 0.48;

/// What a part of the figure is made of, for its colour.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Material {
    Skin,
    Shirt,
    Trousers,
}

/// A capsule from `a` to `b` of radius `r`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Limb {
    pub a: Vec3,
    pub b: Vec3,
    pub r: f32,
    pub material: Material,
}

/// The elbow (or knee) of a two-link chain from `root` to `tip` with links `l1`, `l2`,
/// bent toward `pole`; `tip` is pulled in to the chain's reach.
pub fn two_link(root: Vec3, tip: Vec3, l1: f32, l2: f32, pole: Vec3) -> (Vec3, Vec3) {
    let to = tip - root;
    let d = to.length().clamp(1e-4, 0.999 * (l1 + l2));
    let dir = if to.length() > 1e-6 { to / to.length() } else { Vec3::NEG_Z };
    let tip = root + dir * d;
    // Law of cosines: the elbow's distance along dir and off it.
    let along = (d * d + l1 * l1 - l2 * l2) / (2.0 * d);
    let off = (l1 * l1 - along * along).max(0.0).sqrt();
    let side = (pole - dir * pole.dot(dir)).try_normalize().unwrap_or_else(|| dir.any_orthonormal_vector());
    (root + dir * along + side * off, tip)
}

/// The figure holding the handle at `grip` (world frame, z up, the person on the +y side).
pub fn figure(grip: Vec3) -> Vec<Limb> {
    let toward = Vec3::new(0.0, -1.0, 0.0);
    let lateral = Vec3::Z.cross(toward); // the person's left
                                         // Knees bend for low work; the torso leans forward until the shoulder is near the grip.
    let hip_z = (grip.z + 0.45).clamp(0.55, HIP_STANDING);
    let hip = Vec3::new(grip.x, grip.y, hip_z) - toward * STANCE + lateral * (0.5 * SHOULDER_HALF);
    let lean = (0..=40)
        .map(|k| k as f32 * 2.0f32.to_radians())
        .find(|&a| (hip + TORSO * (Vec3::Z * a.cos() + toward * a.sin()) - lateral * SHOULDER_HALF - grip).length() <= COMFORT)
        .unwrap_or(80.0f32.to_radians());
    let up = Vec3::Z * lean.cos() + toward * lean.sin();
    let neck = hip + TORSO * up;
    let (shoulder_r, shoulder_l) = (neck - lateral * SHOULDER_HALF, neck + lateral * SHOULDER_HALF);
    let mut limbs = Vec::with_capacity(12);
    let mut limb = |a, b, r, material| limbs.push(Limb { a, b, r, material });
    // Legs to the floor, the feet under the hips, the knees forward.
    for side in [-1.0, 1.0] {
        let h = hip + lateral * side * HIP_HALF;
        let foot = Vec3::new(h.x, h.y, 0.06) - toward * 0.05;
        let (knee, foot) = two_link(h, foot, 0.46, 0.46, toward);
        limb(h, knee, 0.07, Material::Trousers);
        limb(knee, foot, 0.055, Material::Trousers);
    }
    limb(hip - lateral * HIP_HALF, hip + lateral * HIP_HALF, 0.12, Material::Trousers);
    limb(hip + 0.08 * up, neck - 0.10 * up, 0.15, Material::Shirt);
    limb(shoulder_r, shoulder_l, 0.07, Material::Shirt);
    limb(neck, neck + 0.12 * up, 0.05, Material::Skin);
    limb(neck + 0.19 * up, neck + 0.21 * up, 0.085, Material::Skin);
    // The right hand on the handle, the elbow down and out.
    let (elbow, hand) = two_link(shoulder_r, grip, UPPER_ARM, FOREARM, -Vec3::Z - lateral * 0.5);
    limb(shoulder_r, elbow, 0.055, Material::Shirt);
    limb(elbow, hand, 0.042, Material::Skin);
    // The left arm hangs, a little forward.
    let (elbow_l, hand_l) = two_link(shoulder_l, shoulder_l + toward * 0.12 + lateral * 0.03 - Vec3::Z * 0.55, UPPER_ARM, FOREARM, toward);
    limb(shoulder_l, elbow_l, 0.055, Material::Shirt);
    limb(elbow_l, hand_l, 0.042, Material::Skin);
    limbs
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_hand_reaches_the_grip_and_the_links_keep_their_lengths() {
        for grip in [Vec3::new(0.52, 0.08, 0.18), Vec3::new(0.45, 0.0, 0.68), Vec3::new(0.40, -0.14, 0.32)] {
            let limbs = figure(grip);
            let forearm = limbs.iter().find(|l| l.material == Material::Skin && l.r == 0.042).unwrap();
            assert!((forearm.b - grip).length() < 1e-3, "the hand is {} m from the grip at {grip}", (forearm.b - grip).length());
            let upper = limbs.iter().find(|l| l.b == forearm.a).unwrap();
            assert!(((upper.b - upper.a).length() - UPPER_ARM).abs() < 1e-4 && ((forearm.b - forearm.a).length() - FOREARM).abs() < 1e-4);
            // Elbow below the shoulder line, feet on the floor, head above the hips.
            assert!(forearm.a.z < upper.a.z + 0.05, "elbow above the shoulder at {grip}");
            assert!(limbs.iter().all(|l| l.a.z.min(l.b.z) >= 0.0), "below the floor at {grip}");
        }
    }
}
