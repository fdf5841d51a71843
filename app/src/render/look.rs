//! What the renderer draws, built once from what is loaded (the URDF's visuals, the
//! scene's tool and walls) and posed each frame from a [`LoopView`]: the arm, the tool,
//! the human's hand and forearm at the handle, the force arrow, the intent point, the
//! setpoint ghost, the translucent walls and the floor.

use std::collections::HashMap;

use glam::{Mat4, Quat, Vec3, Vec4};
use qlmpvic_sim::panda::closed_loop::LoopView;
use qlmpvic_sim::panda::scene::PandaScene;
use qlmpvic_sim::panda::visuals::{LinkVisual, Shape};

use super::geometry::{Instance, MeshId, MeshSet, Primitives, Shading, Vertex};
use super::mesh_file;
use super::operator::Material;

/// Arrow length per newton of human force [m/N].
pub const ARROW_M_PER_N: f32 = 0.01;

const SKIN: Vec4 = Vec4::new(0.78, 0.60, 0.50, 1.0);
const SHIRT: Vec4 = Vec4::new(0.22, 0.42, 0.55, 1.0);
const TROUSERS: Vec4 = Vec4::new(0.18, 0.19, 0.23, 1.0);
const FORCE: Vec4 = Vec4::new(0.95, 0.30, 0.10, 1.0);
const INTENT: Vec4 = Vec4::new(1.0, 0.80, 0.10, 1.0);
const GHOST: Vec4 = Vec4::new(0.20, 0.75, 1.0, 0.35);
const WALL: Vec4 = Vec4::new(0.35, 0.60, 0.95, 0.12);
const WALL_EDGE: Vec4 = Vec4::new(0.30, 0.55, 0.95, 0.70);
const PANEL: Vec4 = Vec4::new(0.55, 0.58, 0.62, 1.0);
const SEAM: Vec4 = Vec4::new(1.0, 0.85, 0.15, 1.0);
const BEAD: Vec4 = Vec4::new(0.92, 0.92, 0.88, 1.0);
const GEAR: Vec4 = Vec4::new(0.82, 0.62, 0.22, 1.0);
const SHAFT: Vec4 = Vec4::new(0.72, 0.74, 0.78, 1.0);
const COLLAR: Vec4 = Vec4::new(0.45, 0.47, 0.50, 1.0);
const FIXTURE: Vec4 = Vec4::new(0.22, 0.30, 0.40, 1.0);

/// One drawable: a mesh and its instance data.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Item {
    pub mesh: MeshId,
    pub instance: Instance,
}

/// A frame's drawables: opaque ones, and translucent ones (drawn after, back to front).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct DrawList {
    pub opaque: Vec<Item>,
    pub translucent: Vec<Item>,
}

/// Which markers to draw on top of the scene.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Overlays {
    pub force_arrow: bool,
    pub intent: bool,
    pub setpoint: bool,
    pub walls: bool,
    pub human: bool,
}

impl Default for Overlays {
    fn default() -> Self {
        Overlays { force_arrow: true, intent: true, setpoint: true, walls: true, human: true }
    }
}

struct Part {
    link: String,
    local: Mat4,
    mesh: MeshId,
    color: Vec4,
}

/// The scene's look as loaded.
pub struct Look {
    pub meshes: MeshSet,
    prim: Primitives,
    parts: Vec<Part>,
    statics: Vec<Item>,
    walls_translucent: Vec<Item>,
    /// The gear-assembly's gear, generated from the scene's `[gear]`.
    gear: Option<MeshId>,
    /// Scale of the intent point and the setpoint ghost: smaller in the millimetre task,
    /// where the usual 1.4 and 3.5 cm would hide the gear.
    marker_scale: f32,
}

pub fn mat4_of(p: &qlmpvic_sim::nalgebra::Isometry3<f64>) -> Mat4 {
    let t = p.translation.vector;
    let q = p.rotation;
    Mat4::from_rotation_translation(Quat::from_xyzw(q.i as f32, q.j as f32, q.k as f32, q.w as f32), Vec3::new(t.x as f32, t.y as f32, t.z as f32))
}

fn srgb_to_linear(c: f32) -> f32 {
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

/// URDF colours are given as seen (sRGB); the shaders work in linear light.
fn linear(rgba: [f32; 4]) -> Vec4 {
    Vec4::new(srgb_to_linear(rgba[0]), srgb_to_linear(rgba[1]), srgb_to_linear(rgba[2]), rgba[3])
}

fn lin(c: Vec4) -> Vec4 {
    linear(c.to_array())
}

impl Look {
    /// The look of `scene` with the robot's `visuals` (meshes read from their files).
    pub fn new(visuals: &[LinkVisual], scene: &PandaScene) -> Result<Self, String> {
        let (mut meshes, prim) = MeshSet::with_primitives();
        let mut files: HashMap<std::path::PathBuf, MeshId> = HashMap::new();
        let mut parts = Vec::new();
        for v in visuals {
            let origin = mat4_of(&v.origin);
            let color = linear(v.rgba);
            let mut add = |mesh, local: Mat4| parts.push(Part { link: v.link.clone(), local: origin * local, mesh, color });
            match &v.shape {
                Shape::Box { size } => add(prim.cube, Mat4::from_scale(Vec3::new(size[0] as f32, size[1] as f32, size[2] as f32))),
                Shape::Cylinder { radius, length } => {
                    let r = *radius as f32;
                    add(prim.cylinder, Mat4::from_scale(Vec3::new(r, r, *length as f32)))
                }
                Shape::Sphere { radius } => add(prim.sphere, Mat4::from_scale(Vec3::splat(*radius as f32))),
                Shape::Capsule { radius, length } => {
                    let (r, l) = (*radius as f32, *length as f32);
                    add(prim.cylinder, Mat4::from_scale(Vec3::new(r, r, l)));
                    for (z, turn) in [(-0.5 * l, std::f32::consts::PI), (0.5 * l, 0.0)] {
                        let cap = Mat4::from_translation(Vec3::new(0.0, 0.0, z)) * Mat4::from_rotation_x(turn);
                        add(prim.dome, cap * Mat4::from_scale(Vec3::splat(r)));
                    }
                }
                Shape::Mesh { path, scale } => {
                    let id = match files.get(path) {
                        Some(id) => *id,
                        None => {
                            let (vs, is) = mesh_file::load(path)?;
                            let id = meshes.add(&vs, &is);
                            files.insert(path.clone(), id);
                            id
                        }
                    };
                    add(id, Mat4::from_scale(Vec3::new(scale[0] as f32, scale[1] as f32, scale[2] as f32)))
                }
            }
        }
        tool_parts(&scene.tool.name, &prim, &mut parts)?;
        let floor = Item {
            mesh: prim.cube,
            instance: Instance::new(
                Mat4::from_translation(Vec3::new(0.3, 0.0, -0.01)) * Mat4::from_scale(Vec3::new(4.0, 4.0, 0.02)),
                lin(Vec4::new(0.62, 0.63, 0.64, 1.0)),
                Shading::Floor,
            ),
        };
        let walls_translucent = wall_items(scene, &prim);
        let mut statics = vec![floor];
        statics.extend(work_piece_items(scene, &prim));
        statics.extend(shaft_items(scene, &prim));
        let gear = scene.gear.as_ref().map(|g| {
            let m = g.mesh();
            let vs: Vec<Vertex> = m.positions.iter().zip(&m.normals).map(|(p, n)| Vertex { position: *p, normal: *n }).collect();
            meshes.add(&vs, &m.indices)
        });
        let marker_scale = if gear.is_some() { 0.3 } else { 1.0 };
        Ok(Look { meshes, prim, parts, statics, walls_translucent, gear, marker_scale })
    }

    /// The drawables of the loop's state `view`.
    pub fn draw_list(&self, view: &LoopView, overlays: &Overlays) -> DrawList {
        let mut list = DrawList { opaque: self.statics.clone(), translucent: Vec::new() };
        let poses: HashMap<&str, Mat4> = view.links.iter().map(|(n, p)| (n.as_str(), mat4_of(p))).collect();
        for p in &self.parts {
            if let Some(m) = poses.get(p.link.as_str()) {
                list.opaque.push(Item { mesh: p.mesh, instance: Instance::new(*m * p.local, p.color, Shading::Lit { specular: 0.35 }) });
            }
        }
        let v3 = |a: [f64; 3]| Vec3::new(a[0] as f32, a[1] as f32, a[2] as f32);
        let hand = poses.get("panda_hand").map(|m| m.w_axis.truncate()).unwrap_or(v3(view.tcp));
        // The grip: the human holds the hand body from the side they stand on (+y).
        let grip = hand + Vec3::new(0.0, 0.055, 0.0);
        if overlays.human {
            for l in super::operator::figure(grip) {
                let colour = match l.material {
                    Material::Skin => SKIN,
                    Material::Shirt => SHIRT,
                    Material::Trousers => TROUSERS,
                };
                self.capsule(&mut list.opaque, l.a, l.b, l.r, lin(colour));
            }
            let palm = Mat4::from_translation(grip) * Mat4::from_scale(Vec3::new(0.035, 0.048, 0.055));
            list.opaque.push(Item { mesh: self.prim.sphere, instance: Instance::new(palm, lin(SKIN), Shading::Lit { specular: 0.1 }) });
        }
        if overlays.force_arrow {
            let f = v3(view.f_h);
            if f.length() > 0.5 {
                self.arrow(&mut list.opaque, grip, f * ARROW_M_PER_N, 0.006, lin(FORCE));
            }
        }
        if overlays.intent {
            let m = Mat4::from_translation(v3(view.intent)) * Mat4::from_scale(Vec3::splat(0.014 * self.marker_scale));
            list.opaque.push(Item { mesh: self.prim.sphere, instance: Instance::new(m, lin(INTENT), Shading::Unlit) });
        }
        if overlays.setpoint {
            let mut p = view.reference;
            for &i in &view.axes {
                p[i] = view.setpoint[i];
            }
            let m = Mat4::from_translation(v3(p)) * Mat4::from_scale(Vec3::splat(0.035 * self.marker_scale));
            list.translucent.push(Item { mesh: self.prim.sphere, instance: Instance::new(m, lin(GHOST), Shading::Lit { specular: 0.6 }) });
        }
        if overlays.walls {
            list.translucent.extend_from_slice(&self.walls_translucent);
        }
        if let (Some(mesh), Some(pose)) = (self.gear, &view.gear) {
            list.opaque.push(Item { mesh, instance: Instance::new(mat4_of(pose), lin(GEAR), Shading::Lit { specular: 0.7 }) });
        }
        // The bead: a flattened tube through the laid points, as wide as laid.
        for w in view.bead.windows(2) {
            let (a, b) = (v3(w[0].position), v3(w[1].position));
            let d = b - a;
            if d.length() < 1e-6 || d.length() > qlmpvic_sim::panda::deposition::BEAD_JOIN as f32 {
                continue;
            }
            let r = 0.25 * (w[0].width + w[1].width) as f32;
            let rot = Quat::from_rotation_arc(Vec3::Z, d.normalize());
            let m = Mat4::from_translation((a + b) * 0.5 + Vec3::Z * 0.3 * r) * Mat4::from_quat(rot) * Mat4::from_scale(Vec3::new(r, r, d.length()));
            list.opaque.push(Item { mesh: self.prim.cylinder, instance: Instance::new(m, lin(BEAD), Shading::Lit { specular: 0.5 }) });
        }
        list
    }

    /// A cylinder between `a` and `b` with rounded ends (a sphere where they meet).
    fn capsule(&self, out: &mut Vec<Item>, a: Vec3, b: Vec3, r: f32, color: Vec4) {
        let d = b - a;
        let lit = Shading::Lit { specular: 0.1 };
        if d.length() <= 1e-5 {
            let ball = Mat4::from_translation(a) * Mat4::from_scale(Vec3::splat(r));
            out.push(Item { mesh: self.prim.sphere, instance: Instance::new(ball, color, lit) });
            return;
        }
        let axis = d.normalize();
        let rot = Quat::from_rotation_arc(Vec3::Z, axis);
        let m = Mat4::from_rotation_translation(rot, (a + b) * 0.5) * Mat4::from_scale(Vec3::new(r, r, d.length()));
        out.push(Item { mesh: self.prim.cylinder, instance: Instance::new(m, color, lit) });
        // The far end's dome turned half about x: its rim meets the cylinder's ring.
        for (p, turn) in [(a, std::f32::consts::PI), (b, 0.0)] {
            let end = Mat4::from_rotation_translation(rot * Quat::from_rotation_x(turn), p) * Mat4::from_scale(Vec3::splat(r));
            out.push(Item { mesh: self.prim.dome, instance: Instance::new(end, color, lit) });
        }
    }

    /// An unlit arrow from `from` along `v`: shaft of radius `r`, head 3r wide.
    fn arrow(&self, out: &mut Vec<Item>, from: Vec3, v: Vec3, r: f32, color: Vec4) {
        let len = v.length();
        let dir = v / len;
        let head = (6.0 * r).min(0.6 * len);
        let rot = Quat::from_rotation_arc(Vec3::Z, dir);
        let shaft_len = len - head;
        let shaft = Mat4::from_rotation_translation(rot, from + dir * shaft_len * 0.5) * Mat4::from_scale(Vec3::new(r, r, shaft_len));
        out.push(Item { mesh: self.prim.cylinder, instance: Instance::new(shaft, color, Shading::Unlit) });
        let tip = Mat4::from_rotation_translation(rot, from + dir * shaft_len) * Mat4::from_scale(Vec3::new(3.0 * r, 3.0 * r, head));
        out.push(Item { mesh: self.prim.cone, instance: Instance::new(tip, color, Shading::Unlit) });
    }
}

/// The scene's work piece: the panel and its seam, drawn as a thin highlighted line.
fn work_piece_items(scene: &PandaScene, prim: &Primitives) -> Vec<Item> {
    let mut out = Vec::new();
    let Some(panel) = &scene.panel else {
        return out;
    };
    let (c, s) = (panel.top_centre.map(|x| x as f32), panel.size.map(|x| x as f32));
    let m = Mat4::from_translation(Vec3::new(c[0], c[1], c[2] - 0.5 * s[2])) * Mat4::from_scale(Vec3::from_array(s));
    out.push(Item { mesh: prim.cube, instance: Instance::new(m, lin(PANEL), Shading::Lit { specular: 0.4 }) });
    // The panel's stand, down to the floor.
    let h = c[2] - s[2];
    if h > 0.01 {
        let m = Mat4::from_translation(Vec3::new(c[0], c[1], 0.5 * h)) * Mat4::from_scale(Vec3::new(0.5 * s[0], 0.5 * s[1], h));
        out.push(Item { mesh: prim.cube, instance: Instance::new(m, lin(Vec4::new(0.25, 0.26, 0.28, 1.0)), Shading::Lit { specular: 0.1 }) });
    }
    if let Ok(seam) = scene.seam_polyline() {
        for w in seam.points().windows(2) {
            let a = Vec3::new(w[0][0] as f32, w[0][1] as f32, w[0][2] as f32 + 0.0004);
            let b = Vec3::new(w[1][0] as f32, w[1][1] as f32, w[1][2] as f32 + 0.0004);
            let d = b - a;
            let rot = Quat::from_rotation_arc(Vec3::X, d.normalize());
            let m = Mat4::from_translation((a + b) * 0.5) * Mat4::from_quat(rot) * Mat4::from_scale(Vec3::new(d.length() + 0.0015, 0.0015, 0.0008));
            out.push(Item { mesh: prim.cube, instance: Instance::new(m, lin(SEAM), Shading::Unlit) });
        }
    }
    out
}

/// The gear-assembly's shaft on its collar on a fixture block down to the floor.
fn shaft_items(scene: &PandaScene, prim: &Primitives) -> Vec<Item> {
    let Some(shaft) = &scene.shaft else {
        return Vec::new();
    };
    let b = Vec3::from_array(shaft.base.map(|x| x as f32));
    let (r, len) = (shaft.diameter as f32 / 2.0, shaft.length as f32);
    let (rc, hc) = (shaft.collar_diameter as f32 / 2.0, shaft.collar_height as f32);
    let block = b.z - hc;
    let lit = |mesh: MeshId, m: Mat4, c: Vec4, spec: f32| Item { mesh, instance: Instance::new(m, lin(c), Shading::Lit { specular: spec }) };
    vec![
        lit(prim.cylinder, Mat4::from_translation(b + Vec3::Z * (len / 2.0)) * Mat4::from_scale(Vec3::new(r, r, len)), SHAFT, 0.8),
        lit(prim.cylinder, Mat4::from_translation(b - Vec3::Z * (hc / 2.0)) * Mat4::from_scale(Vec3::new(rc, rc, hc)), COLLAR, 0.5),
        lit(prim.cube, Mat4::from_translation(Vec3::new(b.x, b.y, block / 2.0)) * Mat4::from_scale(Vec3::new(0.09, 0.09, block)), FIXTURE, 0.15),
    ]
}

/// The translucent planes of the virtual walls along the controlled axes, and the box's
/// edges.
fn wall_items(scene: &PandaScene, prim: &Primitives) -> Vec<Item> {
    let (lo, hi) = (Vec3::from_array(scene.walls.min.map(|x| x as f32)), Vec3::from_array(scene.walls.max.map(|x| x as f32)));
    let size = hi - lo;
    let centre = (lo + hi) * 0.5;
    let mut out = Vec::new();
    let axes = scene.axis_indices().unwrap_or_default();
    // A box walled on every axis is seen through two or three planes at once: each is
    // fainter there, so the view through the box keeps its colours (the edges mark it).
    let fill = if axes.len() > 1 { Vec4::new(WALL.x, WALL.y, WALL.z, WALL.w * 0.4) } else { WALL };
    for i in axes {
        for at in [lo[i], hi[i]] {
            let mut c = centre;
            c[i] = at;
            let mut s = size;
            s[i] = 0.002;
            let m = Mat4::from_translation(c) * Mat4::from_scale(s);
            out.push(Item { mesh: prim.cube, instance: Instance::new(m, lin(fill), Shading::Unlit) });
        }
    }
    for axis in 0..3 {
        let (u, w) = ((axis + 1) % 3, (axis + 2) % 3);
        for (a, b) in [(lo[u], lo[w]), (lo[u], hi[w]), (hi[u], lo[w]), (hi[u], hi[w])] {
            let mut c = centre;
            c[u] = a;
            c[w] = b;
            let mut s = Vec3::splat(0.003);
            s[axis] = size[axis];
            let m = Mat4::from_translation(c) * Mat4::from_scale(s);
            out.push(Item { mesh: prim.cube, instance: Instance::new(m, lin(WALL_EDGE), Shading::Unlit) });
        }
    }
    out
}

/// The scene's tool, held by the gripper (in the panda_hand frame, z toward the fingers).
fn tool_parts(name: &str, prim: &Primitives, parts: &mut Vec<Part>) -> Result<(), String> {
    let mut add = |mesh, local: Mat4, rgb: [f32; 3]| parts.push(Part { link: "panda_hand".into(), local, mesh, color: linear([rgb[0], rgb[1], rgb[2], 1.0]) });
    let at = |x: f32, y: f32, z: f32| Mat4::from_translation(Vec3::new(x, y, z));
    match name {
        "none" | "gripper" => {}
        "sealing-gun" => {
            // A caulking gun: the cartridge between the fingers along the approach axis,
            // the nozzle beyond the fingertips, the frame, the trigger handle and the
            // plunger rod on the far side.
            add(prim.cylinder, at(0.0, 0.0, 0.15) * Mat4::from_scale(Vec3::new(0.026, 0.026, 0.2)), [0.85, 0.85, 0.80]);
            add(prim.cone, at(0.0, 0.0, 0.25) * Mat4::from_scale(Vec3::new(0.012, 0.012, 0.07)), [0.95, 0.95, 0.93]);
            add(prim.cube, at(0.0, 0.034, 0.15) * Mat4::from_scale(Vec3::new(0.012, 0.008, 0.21)), [0.75, 0.12, 0.10]);
            add(prim.cube, at(0.0, 0.075, 0.09) * Mat4::from_scale(Vec3::new(0.022, 0.07, 0.03)), [0.15, 0.15, 0.16]);
            add(prim.cylinder, at(0.0, 0.0, 0.02) * Mat4::from_scale(Vec3::new(0.004, 0.004, 0.1)), [0.7, 0.7, 0.72]);
        }
        other => return Err(format!("tool.name: unknown tool '{other}' (none, gripper, sealing-gun)")),
    }
    Ok(())
}
