//! Mesh files for `--mesh-root` (STL, DAE, OBJ) read with mesh-loader, the reader
//! rapier3d-meshloader uses, into the renderer's vertices.

use std::path::Path;

use glam::Vec3;

use super::geometry::Vertex;

/// The triangles of every mesh in `path`, merged. Faces without normals are shaded flat.
pub fn load(path: &Path) -> Result<(Vec<Vertex>, Vec<u32>), String> {
    let scene = mesh_loader::Loader::default().merge_meshes(true).load(path).map_err(|e| format!("{}: cannot read the mesh: {e}", path.display()))?;
    let mut vertices = Vec::new();
    let mut indices = Vec::new();
    for mesh in &scene.meshes {
        let smooth = mesh.normals.len() == mesh.vertices.len();
        for f in &mesh.faces {
            let p = f.map(|i| mesh.vertices.get(i as usize).copied());
            let [Some(a), Some(b), Some(c)] = p else {
                return Err(format!("{}: a face refers to a vertex that is not there", path.display()));
            };
            let (a, b, c) = (Vec3::from_array(a), Vec3::from_array(b), Vec3::from_array(c));
            let flat = (b - a).cross(c - a).normalize_or_zero();
            for (k, p) in [a, b, c].into_iter().enumerate() {
                let n = if smooth { Vec3::from_array(mesh.normals[f[k] as usize]).normalize_or(flat) } else { flat };
                indices.push(vertices.len() as u32);
                vertices.push(Vertex { position: p.to_array(), normal: n.to_array() });
            }
        }
    }
    if indices.is_empty() {
        return Err(format!("{}: the mesh has no triangles", path.display()));
    }
    Ok((vertices, indices))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_ascii_stl_loads_and_an_empty_one_is_an_error() {
        let dir = std::env::temp_dir().join(format!("qlmpvic-mesh-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let tri = dir.join("tri.stl");
        std::fs::write(&tri, "solid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\nendloop\nendfacet\nendsolid t\n").unwrap();
        let (v, i) = load(&tri).unwrap();
        assert_eq!((v.len(), i.len()), (3, 3));
        assert!((Vec3::from_array(v[0].normal) - Vec3::Z).length() < 1e-6, "{:?}", v[0].normal);
        let empty = dir.join("empty.stl");
        std::fs::write(&empty, "solid e\nendsolid e\n").unwrap();
        assert!(load(&empty).unwrap_err().contains("no triangles"));
        std::fs::remove_dir_all(&dir).ok();
    }
}
