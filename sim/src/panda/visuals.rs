//! The robot's look as loaded from its URDF: every `<visual>` of every link, with its
//! origin, shape and colour (what the renderer draws, posed each frame from the
//! simulation's link poses).
//!
//! Meshes: `package://<pkg>/<path>` is resolved against the mesh root (`--mesh-root DIR`:
//! DIR/<pkg>/<path>, or DIR/<path> when DIR is the package itself), `file://` and plain
//! paths against the URDF's folder. A mesh that is not there, an unknown material, or a
//! mesh format other than STL, DAE (Collada) and OBJ is an error naming the file, the
//! link and the element; nothing is silently dropped (rapier's loader would drop it).

use std::path::{Path, PathBuf};

use nalgebra::Isometry3;

use super::model::origin_pose;

/// The geometry of one visual, in the visual's frame.
#[derive(Clone, Debug, PartialEq)]
pub enum Shape {
    Box {
        size: [f64; 3],
    },
    /// Along the frame's z axis, centred.
    Cylinder {
        radius: f64,
        length: f64,
    },
    /// Along z, `length` between the cap centres.
    Capsule {
        radius: f64,
        length: f64,
    },
    Sphere {
        radius: f64,
    },
    /// A mesh file, found, scaled per axis.
    Mesh {
        path: PathBuf,
        scale: [f64; 3],
    },
}

/// One `<visual>` of a link.
#[derive(Clone, Debug, PartialEq)]
pub struct LinkVisual {
    pub link: String,
    /// Pose of the visual in the link frame.
    pub origin: Isometry3<f64>,
    pub shape: Shape,
    /// Linear RGBA from the material (URDF colours are taken as sRGB-free 0-1 values).
    pub rgba: [f32; 4],
}

/// The default colour of a visual without a material (Panda white).
pub const DEFAULT_RGBA: [f32; 4] = [0.93, 0.93, 0.92, 1.0];

/// Every visual of `urdf`, meshes resolved against `mesh_root`.
pub fn load_visuals(urdf: &Path, mesh_root: Option<&Path>) -> Result<Vec<LinkVisual>, String> {
    let text = std::fs::read_to_string(urdf).map_err(|e| format!("{}: {e}", urdf.display()))?;
    let robot = urdf_rs::read_from_string(&text).map_err(|e| format!("{}: malformed URDF: {e}", urdf.display()))?;
    if let Some(root) = mesh_root {
        if !root.is_dir() {
            return Err(format!("--mesh-root {}: not a folder", root.display()));
        }
    }
    let base = urdf.parent().unwrap_or(Path::new("."));
    let mut out = Vec::new();
    for link in &robot.links {
        for (i, v) in link.visual.iter().enumerate() {
            let at = || format!("{}: link '{}' <visual> {}", urdf.display(), link.name, i + 1);
            let shape = match &v.geometry {
                urdf_rs::Geometry::Box { size } => Shape::Box { size: size.0 },
                urdf_rs::Geometry::Cylinder { radius, length } => Shape::Cylinder { radius: *radius, length: *length },
                urdf_rs::Geometry::Capsule { radius, length } => Shape::Capsule { radius: *radius, length: *length },
                urdf_rs::Geometry::Sphere { radius } => Shape::Sphere { radius: *radius },
                urdf_rs::Geometry::Mesh { filename, scale } => {
                    let path = resolve_mesh(filename, base, mesh_root).map_err(|e| format!("{}: <mesh filename=\"{filename}\">: {e}", at()))?;
                    Shape::Mesh { path, scale: scale.map(|s| s.0).unwrap_or([1.0; 3]) }
                }
            };
            let rgba = match &v.material {
                None => DEFAULT_RGBA,
                Some(m) => match &m.color {
                    Some(c) => c.rgba.0.map(|x| x as f32),
                    None if m.name.is_empty() => DEFAULT_RGBA,
                    None => robot
                        .materials
                        .iter()
                        .find(|g| g.name == m.name)
                        .and_then(|g| g.color.as_ref())
                        .map(|c| c.rgba.0.map(|x| x as f32))
                        .ok_or_else(|| format!("{}: <material name=\"{}\"> has no colour here or at the top level", at(), m.name))?,
                },
            };
            out.push(LinkVisual { link: link.name.clone(), origin: origin_pose(v.origin.xyz.0, v.origin.rpy.0), shape, rgba });
        }
    }
    Ok(out)
}

/// The links that franka_description gives meshes for, the mesh's base name, and the
/// mesh's rotation in the link frame (the right finger is the left one turned about z).
pub const FRANKA_MESHES: [(&str, &str, [f64; 3]); 11] = [
    ("panda_link0", "link0", [0.0; 3]),
    ("panda_link1", "link1", [0.0; 3]),
    ("panda_link2", "link2", [0.0; 3]),
    ("panda_link3", "link3", [0.0; 3]),
    ("panda_link4", "link4", [0.0; 3]),
    ("panda_link5", "link5", [0.0; 3]),
    ("panda_link6", "link6", [0.0; 3]),
    ("panda_link7", "link7", [0.0; 3]),
    ("panda_hand", "hand", [0.0; 3]),
    ("panda_leftfinger", "finger", [0.0; 3]),
    ("panda_rightfinger", "finger", [0.0, 0.0, std::f64::consts::PI]),
];

/// Our visuals with the arm's links drawn by the franka_description meshes under
/// `mesh_root` instead (franka_ros layout: franka_description/meshes/visual/<link>.dae,
/// else .stl there or in meshes/collision/; `mesh_root` may be the package folder or the
/// folder above it). Our link frames are franka_description's (the published joint
/// origins), so the meshes sit on them as they are. The physics keeps our collision
/// shapes. A link whose mesh is not there is an error naming the link and the paths tried.
pub fn with_franka_meshes(ours: Vec<LinkVisual>, mesh_root: &Path) -> Result<Vec<LinkVisual>, String> {
    if !mesh_root.is_dir() {
        return Err(format!("--mesh-root {}: not a folder", mesh_root.display()));
    }
    let mut out: Vec<LinkVisual> = ours.into_iter().filter(|v| !FRANKA_MESHES.iter().any(|m| m.0 == v.link)).collect();
    for (link, mesh, rpy) in FRANKA_MESHES {
        let tried = [format!("meshes/visual/{mesh}.dae"), format!("meshes/visual/{mesh}.stl"), format!("meshes/collision/{mesh}.stl")];
        let found = tried.iter().find_map(|t| resolve_mesh(&format!("package://franka_description/{t}"), mesh_root, Some(mesh_root)).ok());
        let path = found
            .ok_or_else(|| format!("--mesh-root {}: no mesh for link '{link}' (looked for franka_description/{})", mesh_root.display(), tried.join(", ")))?;
        out.push(LinkVisual { link: link.into(), origin: origin_pose([0.0; 3], rpy), shape: Shape::Mesh { path, scale: [1.0; 3] }, rgba: DEFAULT_RGBA });
    }
    Ok(out)
}

/// The file a URDF mesh name points at; it must exist and be STL, DAE or OBJ.
pub fn resolve_mesh(filename: &str, urdf_dir: &Path, mesh_root: Option<&Path>) -> Result<PathBuf, String> {
    let path = if let Some(rest) = filename.strip_prefix("package://") {
        let root = mesh_root.ok_or("a package:// mesh needs --mesh-root DIR (the folder holding the package)")?;
        let with_pkg = root.join(rest);
        match rest.split_once('/') {
            Some((_, inner)) if !with_pkg.is_file() && root.join(inner).is_file() => root.join(inner),
            _ => with_pkg,
        }
    } else if let Some(rest) = filename.strip_prefix("file://") {
        PathBuf::from(rest)
    } else {
        urdf_dir.join(filename)
    };
    let ext = path.extension().and_then(|e| e.to_str()).map(|e| e.to_ascii_lowercase()).unwrap_or_default();
    if !["stl", "dae", "obj"].contains(&ext.as_str()) {
        return Err(format!("{}: mesh format '{ext}' is not supported (STL, DAE, OBJ)", path.display()));
    }
    if !path.is_file() {
        return Err(format!("{}: no such mesh file", path.display()));
    }
    Ok(path)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn assets() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets")
    }

    #[test]
    fn our_panda_has_white_links_dark_caps_and_two_fingers() {
        let v = load_visuals(&assets().join("panda/panda.urdf"), None).unwrap();
        assert!(v.len() > 30, "{} visuals", v.len());
        let dark = v.iter().filter(|x| x.rgba[0] < 0.3).count();
        let white = v.iter().filter(|x| x.rgba[0] > 0.8).count();
        assert!(dark >= 5 && white >= 10, "dark {dark}, white {white}");
        for f in ["panda_leftfinger", "panda_rightfinger", "panda_hand", "panda_link0"] {
            assert!(v.iter().any(|x| x.link == f), "{f} has no visual");
        }
    }

    #[test]
    fn franka_meshes_replace_our_arm_links_and_a_missing_one_is_named() {
        let dir = std::env::temp_dir().join(format!("qlmpvic-franka-{}", std::process::id()));
        let meshes = dir.join("franka_description/meshes/visual");
        std::fs::create_dir_all(&meshes).unwrap();
        for (_, m, _) in FRANKA_MESHES {
            std::fs::write(meshes.join(format!("{m}.stl")), b"solid x\nendsolid x\n").unwrap();
        }
        let ours = load_visuals(&assets().join("panda/panda.urdf"), None).unwrap();
        let v = with_franka_meshes(ours.clone(), &dir).unwrap();
        assert_eq!(v.iter().filter(|x| matches!(x.shape, Shape::Mesh { .. })).count(), 11);
        assert!(!v.iter().any(|x| x.link == "panda_link3" && !matches!(x.shape, Shape::Mesh { .. })), "our link3 geometry stayed");
        // The package folder itself works as the root too.
        assert!(with_franka_meshes(ours.clone(), &dir.join("franka_description")).is_ok());
        std::fs::remove_file(meshes.join("link4.stl")).unwrap();
        let e = with_franka_meshes(ours.clone(), &dir).unwrap_err();
        assert!(e.contains("link 'panda_link4'") && e.contains("meshes/visual/link4.dae"), "{e}");
        let e = with_franka_meshes(ours, &dir.join("nope")).unwrap_err();
        assert!(e.contains("--mesh-root") && e.contains("not a folder"), "{e}");
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn a_missing_mesh_or_root_is_an_error_naming_file_and_link() {
        let dir = std::env::temp_dir().join(format!("qlmpvic-visuals-{}", std::process::id()));
        std::fs::create_dir_all(dir.join("franka_description/meshes")).unwrap();
        std::fs::write(dir.join("franka_description/meshes/link0.stl"), b"solid x\nendsolid x\n").unwrap();
        let urdf = dir.join("arm.urdf");
        let write = |mesh: &str| {
            let t = format!(r#"<robot name="r"><link name="base"><visual><geometry><mesh filename="{mesh}"/></geometry></visual></link></robot>"#);
            std::fs::write(&urdf, t).unwrap();
        };
        write("package://franka_description/meshes/link0.stl");
        let ok = load_visuals(&urdf, Some(&dir)).unwrap();
        assert!(matches!(&ok[0].shape, Shape::Mesh { path, .. } if path.ends_with("meshes/link0.stl")));
        // The root may also be the package folder itself.
        assert!(load_visuals(&urdf, Some(&dir.join("franka_description"))).is_ok());
        let e = load_visuals(&urdf, None).unwrap_err();
        assert!(e.contains("arm.urdf") && e.contains("link 'base'") && e.contains("--mesh-root"), "{e}");
        let e = load_visuals(&urdf, Some(&dir.join("nope"))).unwrap_err();
        assert!(e.contains("--mesh-root") && e.contains("nope"), "{e}");
        write("package://franka_description/meshes/link9.stl");
        let e = load_visuals(&urdf, Some(&dir)).unwrap_err();
        assert!(e.contains("link9.stl: no such mesh file") && e.contains("link 'base'"), "{e}");
        write("meshes/link0.ply");
        let e = load_visuals(&urdf, Some(&dir)).unwrap_err();
        assert!(e.contains("'ply' is not supported"), "{e}");
        std::fs::write(&urdf, "<robot name=\"r\"><link name=\"a\"></robot>").unwrap();
        assert!(load_visuals(&urdf, None).unwrap_err().contains("malformed URDF"));
        std::fs::remove_dir_all(&dir).ok();
    }
}
