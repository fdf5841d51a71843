//! Unit primitives and loaded meshes in one vertex and index buffer; instances place,
//! scale and colour them.

use bytemuck::{Pod, Zeroable};
use glam::{Mat3, Mat4, Vec3, Vec4};

#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable, PartialEq)]
pub struct Vertex {
    pub position: [f32; 3],
    pub normal: [f32; 3],
}

/// Per-instance data: model matrix, normal matrix, colour, shading parameters.
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable, PartialEq)]
pub struct Instance {
    pub model: [[f32; 4]; 4],
    pub normal: [[f32; 3]; 3],
    pub color: [f32; 4],
    /// x: shading mode ([`Shading`]), y: specular strength.
    pub params: [f32; 4],
}

/// How an instance is shaded (`params.x` in shaders/scene.wgsl).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Shading {
    Lit {
        specular: f32,
    },
    Unlit,
    /// Lit, with the floor's grid.
    Floor,
}

impl Instance {
    pub fn new(model: Mat4, color: Vec4, shading: Shading) -> Self {
        let n = Mat3::from_mat4(model).inverse().transpose();
        let (mode, spec) = match shading {
            Shading::Lit { specular } => (0.0, specular),
            Shading::Unlit => (1.0, 0.0),
            Shading::Floor => (2.0, 0.05),
        };
        Instance {
            model: model.to_cols_array_2d(),
            normal: [n.x_axis.to_array(), n.y_axis.to_array(), n.z_axis.to_array()],
            color: color.to_array(),
            params: [mode, spec, 0.0, 0.0],
        }
    }
}

/// A mesh's range in the shared buffers.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct MeshId(pub u32);

#[derive(Clone, Copy, Debug)]
pub struct MeshRange {
    pub first_index: u32,
    pub index_count: u32,
    pub base_vertex: i32,
    /// A sphere holding the mesh: centre (xyz) and radius (w), in its own frame.
    pub bound: Vec4,
}

/// The unit primitives every scene uses.
#[derive(Clone, Copy, Debug)]
pub struct Primitives {
    /// Cube of side 1 centred at the origin.
    pub cube: MeshId,
    /// Radius 1, z from -0.5 to 0.5, capped.
    pub cylinder: MeshId,
    /// Radius 1.
    pub sphere: MeshId,
    /// A half sphere of radius 1 (z >= 0), open at z = 0 with the cylinder's segments: a
    /// capsule's end (the other half would lie inside the cylinder), its rim on the
    /// cylinder's ring.
    pub dome: MeshId,
    /// Base radius 1 at z = 0, apex at z = 1.
    pub cone: MeshId,
}

#[derive(Default)]
pub struct MeshSet {
    pub vertices: Vec<Vertex>,
    pub indices: Vec<u32>,
    pub ranges: Vec<MeshRange>,
}

impl MeshSet {
    pub fn add(&mut self, vertices: &[Vertex], indices: &[u32]) -> MeshId {
        let range = MeshRange {
            first_index: self.indices.len() as u32,
            index_count: indices.len() as u32,
            base_vertex: self.vertices.len() as i32,
            bound: bounding_sphere(vertices),
        };
        self.vertices.extend_from_slice(vertices);
        self.indices.extend_from_slice(indices);
        self.ranges.push(range);
        MeshId(self.ranges.len() as u32 - 1)
    }

    /// A set holding the unit primitives.
    pub fn with_primitives() -> (Self, Primitives) {
        let mut set = MeshSet::default();
        let (v, i) = cube();
        let cube = set.add(&v, &i);
        let (v, i) = cylinder(CYLINDER_SEGMENTS);
        let cylinder = set.add(&v, &i);
        let (v, i) = sphere(SPHERE_SEGMENTS, SPHERE_RINGS);
        let sphere = set.add(&v, &i);
        let (v, i) = dome(CYLINDER_SEGMENTS, SPHERE_RINGS / 2);
        let dome = set.add(&v, &i);
        let (v, i) = cone(24);
        let cone = set.add(&v, &i);
        (set, Primitives { cube, cylinder, sphere, dome, cone })
    }
}

/// The sphere about the vertices' box centre through the farthest vertex.
fn bounding_sphere(vertices: &[Vertex]) -> Vec4 {
    let points = || vertices.iter().map(|v| Vec3::from_array(v.position));
    let (lo, hi) = points().fold((Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)), |(lo, hi), p| (lo.min(p), hi.max(p)));
    if vertices.is_empty() {
        return Vec4::ZERO;
    }
    let centre = 0.5 * (lo + hi);
    centre.extend(points().map(|p| p.distance(centre)).fold(0.0, f32::max))
}

fn vtx(p: Vec3, n: Vec3) -> Vertex {
    Vertex { position: p.to_array(), normal: n.to_array() }
}

fn cube() -> (Vec<Vertex>, Vec<u32>) {
    let mut v = Vec::new();
    let mut idx = Vec::new();
    for axis in 0..3 {
        for sign in [-1.0f32, 1.0] {
            let mut n = Vec3::ZERO;
            n[axis] = sign;
            let (u, w) = (
                Vec3::from_array(std::array::from_fn(|k| if k == (axis + 1) % 3 { 1.0 } else { 0.0 })),
                Vec3::from_array(std::array::from_fn(|k| if k == (axis + 2) % 3 { 1.0 } else { 0.0 })),
            );
            let base = v.len() as u32;
            for (a, b) in [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)] {
                v.push(vtx(0.5 * (n + u * a + w * b), n));
            }
            // Counter-clockwise seen from outside.
            if sign > 0.0 {
                idx.extend([base, base + 1, base + 2, base, base + 2, base + 3]);
            } else {
                idx.extend([base, base + 2, base + 1, base, base + 3, base + 2]);
            }
        }
    }
    (v, idx)
}

fn ring(segments: u32) -> impl Iterator<Item = (f32, f32)> {
    (0..=segments).map(move |s| {
        let a = s as f32 / segments as f32 * std::f32::consts::TAU;
        (a.cos(), a.sin())
    })
}

fn cylinder(segments: u32) -> (Vec<Vertex>, Vec<u32>) {
    let mut v = Vec::new();
    let mut idx = Vec::new();
    for (c, s) in ring(segments) {
        let n = Vec3::new(c, s, 0.0);
        v.push(vtx(Vec3::new(c, s, -0.5), n));
        v.push(vtx(Vec3::new(c, s, 0.5), n));
    }
    for k in 0..segments {
        let a = 2 * k;
        idx.extend([a, a + 2, a + 3, a, a + 3, a + 1]);
    }
    for (z, nz) in [(-0.5f32, -1.0f32), (0.5, 1.0)] {
        let centre = v.len() as u32;
        v.push(vtx(Vec3::new(0.0, 0.0, z), Vec3::Z * nz));
        for (c, s) in ring(segments) {
            v.push(vtx(Vec3::new(c, s, z), Vec3::Z * nz));
        }
        for k in 0..segments {
            let (a, b) = (centre + 1 + k, centre + 2 + k);
            if nz > 0.0 {
                idx.extend([centre, a, b])
            } else {
                idx.extend([centre, b, a])
            }
        }
    }
    (v, idx)
}

/// A cylinder's segments around (a dome's too).
const CYLINDER_SEGMENTS: u32 = 28;
/// A sphere's segments around and rings from pole to pole.
const SPHERE_SEGMENTS: u32 = 24;
const SPHERE_RINGS: u32 = 14;

fn sphere(segments: u32, rings: u32) -> (Vec<Vertex>, Vec<u32>) {
    latitudes(segments, rings, rings)
}

/// The upper `rings` of a sphere of `2 rings`.
fn dome(segments: u32, rings: u32) -> (Vec<Vertex>, Vec<u32>) {
    latitudes(segments, 2 * rings, rings)
}

/// The last `keep` of `rings` latitude bands from the south pole to the north pole (all of
/// them: a sphere), without the zero-area triangles at the poles.
fn latitudes(segments: u32, rings: u32, keep: u32) -> (Vec<Vertex>, Vec<u32>) {
    let mut v = Vec::new();
    let mut idx = Vec::new();
    let first = rings - keep;
    for r in first..=rings {
        let phi = r as f32 / rings as f32 * std::f32::consts::PI;
        for (c, s) in ring(segments) {
            let p = Vec3::new(phi.sin() * c, phi.sin() * s, -phi.cos());
            v.push(vtx(p, p));
        }
    }
    let w = segments + 1;
    for r in 0..keep {
        for k in 0..segments {
            let (a, b) = (r * w + k, (r + 1) * w + k);
            if first + r != 0 {
                idx.extend([a, a + 1, b + 1]);
            }
            if first + r + 1 != rings {
                idx.extend([a, b + 1, b]);
            }
        }
    }
    (v, idx)
}

fn cone(segments: u32) -> (Vec<Vertex>, Vec<u32>) {
    let mut v = Vec::new();
    let mut idx = Vec::new();
    let slope = std::f32::consts::FRAC_1_SQRT_2;
    for (c, s) in ring(segments) {
        let n = Vec3::new(c * slope, s * slope, slope);
        v.push(vtx(Vec3::new(c, s, 0.0), n));
        v.push(vtx(Vec3::Z, n));
    }
    for k in 0..segments {
        let a = 2 * k;
        idx.extend([a, a + 2, a + 1]);
    }
    let centre = v.len() as u32;
    v.push(vtx(Vec3::ZERO, -Vec3::Z));
    for (c, s) in ring(segments) {
        v.push(vtx(Vec3::new(c, s, 0.0), -Vec3::Z));
    }
    for k in 0..segments {
        idx.extend([centre, centre + 2 + k, centre + 1 + k]);
    }
    (v, idx)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn primitives_are_closed_and_face_outward() {
        let (set, p) = MeshSet::with_primitives();
        for id in [p.cube, p.cylinder, p.sphere, p.dome, p.cone] {
            let r = set.ranges[id.0 as usize];
            let idx = &set.indices[r.first_index as usize..(r.first_index + r.index_count) as usize];
            let at = |i: u32| Vec3::from_array(set.vertices[(r.base_vertex as u32 + i) as usize].position);
            // Signed volume by the divergence theorem: positive when triangles wind outward.
            let vol: f32 = idx.chunks(3).map(|t| at(t[0]).dot(at(t[1]).cross(at(t[2]))) / 6.0).sum();
            let expect = match id {
                x if x == p.cube => 1.0,
                x if x == p.cylinder => std::f32::consts::PI,
                x if x == p.sphere => 4.0 / 3.0 * std::f32::consts::PI,
                // Open at z = 0, through the origin: the missing disc adds no volume.
                x if x == p.dome => 2.0 / 3.0 * std::f32::consts::PI,
                _ => std::f32::consts::PI / 3.0,
            };
            assert!((vol - expect).abs() < 0.03 * expect, "mesh {id:?}: volume {vol}, expected {expect}");
        }
    }
}
