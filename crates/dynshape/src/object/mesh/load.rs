//! Parsing OBJ (tobj) and STL (stl_io) bytes into vertex and triangle lists (file units, not yet
//! validated). The OBJ text is first scanned line by line so that a bad vertex or face is reported
//! with its line number (tobj's own errors carry none).

use std::io::Cursor;

use nalgebra::Vector3;

use super::MeshSource;
use crate::error::{Error, quoted_number};

/// Vertex positions (file units) and triangles (vertex indices).
type Parts = (Vec<Vector3<f64>>, Vec<[usize; 3]>);

/// Vertices and triangles of every object and group of an OBJ file, merged (indices offset; the
/// duplicate positions at group seams are welded later).
pub(super) fn obj(bytes: &[u8], source: MeshSource) -> Result<Parts, Error> {
    scan_obj(bytes, source)?;
    let options =
        tobj::LoadOptions { triangulate: true, ignore_points: true, ignore_lines: true, ..Default::default() };
    // Materials are ignored: the loader never opens the `mtllib` file.
    let (models, _materials) =
        tobj::load_obj_buf(&mut Cursor::new(bytes), &options, |_| Err(tobj::LoadError::OpenFileFailed)).map_err(
            |e| source.err(format!("not a readable OBJ file: {e}"), "give a Wavefront OBJ file (v and f lines)"),
        )?;
    let mut vertices = Vec::new();
    let mut triangles = Vec::new();
    for m in &models {
        let base = vertices.len();
        vertices.extend(m.mesh.positions.chunks_exact(3).map(|p| Vector3::new(p[0], p[1], p[2])));
        triangles.extend(
            m.mesh.indices.chunks_exact(3).map(|t| [t[0] as usize + base, t[1] as usize + base, t[2] as usize + base]),
        );
    }
    Ok((vertices, triangles))
}

/// Checks every `v` line (three finite coordinates) and every `f` line (at least three vertex
/// references, each to an existing vertex: 1-based, or negative = relative to the last one).
fn scan_obj(bytes: &[u8], source: MeshSource) -> Result<(), Error> {
    let text = std::str::from_utf8(bytes).map_err(|e| {
        let line = bytes[..e.valid_up_to()].iter().filter(|&&b| b == b'\n').count() + 1;
        source.err(format!("line {line} is not UTF-8 text"), "give a Wavefront OBJ text file")
    })?;
    let mut vertex_count: i64 = 0;
    for (l, raw) in text.lines().enumerate() {
        let line = l + 1;
        let mut words = raw.split_whitespace();
        match words.next() {
            Some("v") => {
                vertex_count += 1;
                let coords: Vec<&str> = words.take(3).collect();
                // Only the offending word is quoted, and only when it reads as a number.
                let bad = coords.iter().position(|w| !w.parse::<f64>().is_ok_and(f64::is_finite));
                if coords.len() < 3 || bad.is_some() {
                    let what = match bad {
                        Some(k) => format!("coordinate {} is {}", k + 1, quoted_number(coords[k])),
                        None => format!("has {} coordinates", coords.len()),
                    };
                    return Err(source.err(
                        format!(
                            "line {line}: vertex {} (0-based) needs three finite coordinates ({what})",
                            vertex_count - 1
                        ),
                        "write `v x y z` with finite numbers",
                    ));
                }
            }
            Some("f") => {
                let refs: Vec<&str> = words.collect();
                if refs.len() < 3 {
                    return Err(source.err(
                        format!("line {line}: a face of {} vertices, fewer than three", refs.len()),
                        "give faces of three or more vertices",
                    ));
                }
                for r in refs {
                    let first = r.split('/').next().unwrap_or("");
                    let ok = match first.parse::<i64>() {
                        Ok(i) if i > 0 => i <= vertex_count,
                        Ok(i) if i < 0 => -i <= vertex_count,
                        _ => false,
                    };
                    if !ok {
                        return Err(source.err(
                            format!(
                                "line {line}: face vertex {} does not name one of the {vertex_count} vertices defined before it",
                                quoted_number(r)
                            ),
                            "use 1-based vertex numbers (or negative ones, relative to the last vertex)",
                        ));
                    }
                }
            }
            _ => {}
        }
    }
    Ok(())
}

/// Vertices (f32 in the file, exact in f64) and triangles of an STL file, binary or ASCII.
/// stl_io merges bit-identical corners; nearly equal ones are welded later.
pub(super) fn stl(bytes: &[u8], source: MeshSource) -> Result<Parts, Error> {
    let mesh = stl_io::read_stl(&mut Cursor::new(bytes)).map_err(|e| {
        source.err(format!("not a readable STL file: {e}"), "give a binary or ASCII STL file (`solid ... endsolid`)")
    })?;
    let vertices =
        mesh.vertices.iter().map(|v| Vector3::new(f64::from(v[0]), f64::from(v[1]), f64::from(v[2]))).collect();
    let triangles = mesh.faces.iter().map(|f| f.vertices).collect();
    Ok((vertices, triangles))
}
