//! Reading triangle meshes from Wavefront OBJ and STL (binary or ASCII) files.

use std::fs::File;
use std::io::BufReader;
use std::path::Path;

use super::{Mesh, Orientation, ORIENTATION_COMMENT};
use crate::{Error, Result};

/// Loads a triangle mesh from an `.obj` or `.stl` file (by extension; an unknown extension is
/// tried as STL when it starts like one, else as OBJ). Polygons are triangulated; all objects
/// of an OBJ file are merged. Errors name the file: missing or unreadable, not parseable,
/// truncated, no triangles, indices out of range, or non-finite coordinates.
pub fn load_mesh(path: &Path) -> Result<Mesh> {
    let meta = std::fs::metadata(path).map_err(|e| Error::io(path, e))?;
    if meta.len() == 0 {
        return Err(Error::format(path, "file is empty"));
    }
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(|e| e.to_ascii_lowercase());
    let mesh = match ext.as_deref() {
        Some("stl") => load_stl(path)?,
        Some("obj") => load_obj(path)?,
        _ => {
            let head = std::fs::read(path).map_err(|e| Error::io(path, e))?;
            let text_start = String::from_utf8_lossy(&head[..head.len().min(256)]).to_string();
            let looks_obj = text_start
                .lines()
                .any(|l| l.starts_with("v ") || l.starts_with("f ") || l.starts_with('#'));
            if looks_obj {
                load_obj(path)?
            } else {
                load_stl(path)?
            }
        }
    };
    check_mesh(&mesh.vertices, &mesh.indices).map_err(|message| Error::format(path, message))?;
    Ok(mesh)
}

fn load_obj(path: &Path) -> Result<Mesh> {
    let options = tobj::LoadOptions {
        triangulate: true,
        single_index: true,
        ignore_points: true,
        ignore_lines: true,
    };
    let file = File::open(path).map_err(|e| Error::io(path, e))?;
    // Materials are irrelevant to the shape, so `mtllib` files are never opened: a name
    // such as /dev/zero or a FIFO would otherwise be read without end.
    let no_materials = |_: &Path| -> tobj::MTLLoadResult { Ok(Default::default()) };
    let (models, _materials) =
        tobj::load_obj_buf(&mut BufReader::new(file), &options, no_materials)
            .map_err(|e| Error::format(path, format!("not a readable OBJ file ({e})")))?;
    let mut mesh = Mesh {
        orientation: orientation_comment(path)?,
        ..Mesh::default()
    };
    for model in &models {
        let m = &model.mesh;
        if m.positions.len() % 3 != 0 {
            return Err(Error::format(path, "vertex list is truncated"));
        }
        let base = mesh.vertices.len();
        if base + m.positions.len() / 3 > u32::MAX as usize {
            return Err(Error::format(path, "too many vertices"));
        }
        mesh.vertices
            .extend(m.positions.chunks_exact(3).map(|p| [p[0], p[1], p[2]]));
        let count = m.positions.len() / 3;
        for tri in m.indices.chunks(3) {
            if tri.len() < 3 {
                return Err(Error::format(path, "face list is truncated"));
            }
            let mut t = [0u32; 3];
            for (slot, &k) in t.iter_mut().zip(tri) {
                if k as usize >= count {
                    return Err(Error::format(
                        path,
                        format!("face refers to vertex {} of {count}", k as usize + 1),
                    ));
                }
                *slot = (base + k as usize) as u32;
            }
            mesh.indices.push(t);
        }
    }
    Ok(mesh)
}

/// The orientation preset named by an `# aero-orientation: NAME` line among the leading
/// comments of an OBJ file, if any.
fn orientation_comment(path: &Path) -> Result<Option<Orientation>> {
    use std::io::BufRead;
    let file = File::open(path).map_err(|e| Error::io(path, e))?;
    for line in BufReader::new(file).lines().take(16) {
        let Ok(line) = line else {
            break;
        };
        if let Some(name) = line.trim().strip_prefix(ORIENTATION_COMMENT) {
            return Orientation::preset(name)
                .map(Some)
                .map_err(|e| Error::format(path, format!("bad {ORIENTATION_COMMENT} line: {e}")));
        }
        if !line.starts_with('#') && !line.trim().is_empty() {
            break;
        }
    }
    Ok(None)
}

fn load_stl(path: &Path) -> Result<Mesh> {
    check_binary_stl_size(path)?;
    let file = File::open(path).map_err(|e| Error::io(path, e))?;
    let mut reader = BufReader::new(file);
    let indexed = stl_io::read_stl(&mut reader)
        .map_err(|e| Error::format(path, format!("not a readable STL file ({e})")))?;
    if indexed.vertices.len() > u32::MAX as usize {
        return Err(Error::format(path, "too many vertices"));
    }
    let mut mesh = Mesh {
        vertices: indexed.vertices.iter().map(|v| v.0).collect(),
        indices: Vec::with_capacity(indexed.faces.len()),
        orientation: None,
    };
    for face in &indexed.faces {
        let mut t = [0u32; 3];
        for (slot, &k) in t.iter_mut().zip(&face.vertices) {
            if k >= mesh.vertices.len() {
                return Err(Error::format(path, "face refers to a missing vertex"));
            }
            *slot = k as u32;
        }
        mesh.indices.push(t);
    }
    Ok(mesh)
}

/// A binary STL (one not starting with `solid`) must hold the 50-byte records its header
/// announces; a shorter file is reported as truncated rather than as a bare read error.
fn check_binary_stl_size(path: &Path) -> Result<()> {
    use std::io::Read;
    let mut head = [0u8; 84];
    let mut file = File::open(path).map_err(|e| Error::io(path, e))?;
    let len = file.metadata().map_err(|e| Error::io(path, e))?.len();
    let mut got = 0;
    while got < head.len() {
        match file
            .read(&mut head[got..])
            .map_err(|e| Error::io(path, e))?
        {
            0 => break,
            n => got += n,
        }
    }
    if head[..got.min(5)].eq_ignore_ascii_case(b"solid") {
        return Ok(());
    }
    if got < 84 {
        return Err(Error::format(
            path,
            format!("truncated binary STL: {len} bytes, shorter than the 84-byte header"),
        ));
    }
    let count = u32::from_le_bytes([head[80], head[81], head[82], head[83]]) as u64;
    let needed = 84 + 50 * count;
    if len < needed {
        return Err(Error::format(
            path,
            format!("truncated binary STL: the header announces {count} triangles ({needed} bytes) but the file has {len} bytes"),
        ));
    }
    Ok(())
}

/// Checks a mesh for what no voxeliser can work with; returns the problem as text.
pub(super) fn check_mesh(
    vertices: &[[f32; 3]],
    indices: &[[u32; 3]],
) -> std::result::Result<(), String> {
    if indices.is_empty() {
        return Err("mesh contains no triangles".to_string());
    }
    if let Some(k) = vertices
        .iter()
        .position(|v| !v.iter().all(|c| c.is_finite()))
    {
        return Err(format!(
            "vertex {} has a non-finite coordinate {:?}",
            k + 1,
            vertices[k]
        ));
    }
    let n = vertices.len();
    if let Some(t) = indices
        .iter()
        .position(|t| t.iter().any(|&k| k as usize >= n))
    {
        return Err(format!(
            "triangle {} refers to a vertex beyond the {n} vertices",
            t + 1
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn material_libraries_are_never_opened() {
        let dir = std::env::temp_dir().join(format!("aero-mtllib-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("tri.obj");
        // /dev/zero has no line end: reading it as a material library never returns.
        std::fs::write(
            &path,
            "mtllib /dev/zero\nmtllib missing.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 1\nf 1 2 3\n",
        )
        .unwrap();
        let mesh = load_mesh(&path).unwrap();
        assert_eq!((mesh.vertices.len(), mesh.indices.len()), (3, 1));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
