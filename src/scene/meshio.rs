//! Mesh files: Wavefront OBJ (through tobj) and PLY (ASCII and binary, read here).
//! Both return positions, optional normals and triangles in object space; validation
//! (NaN vertices, bad indices, degenerate triangles) happens in [`validate`].

use crate::geometry::mesh::TriangleMesh;
use crate::math::{Vec2, Vec3};
use std::io::{BufRead, BufReader, Read};
use std::path::Path;

/// `flip_tex_coords` (Mitsuba's default: true) stores v as 1 − v, the convention of most OBJ files.
pub fn load_obj(path: &Path, flip_tex_coords: bool) -> Result<TriangleMesh, String> {
    let opts = tobj::LoadOptions { triangulate: true, single_index: true, ignore_points: true, ignore_lines: true };
    let (models, _materials) = tobj::load_obj(path, &opts).map_err(|e| format!("cannot load OBJ: {e}"))?;
    let mut mesh = TriangleMesh::default();
    let mut all_have_normals = true;
    let mut all_have_uvs = true;
    for m in &models {
        let base = mesh.positions.len() as u32;
        let mm = &m.mesh;
        for p in mm.positions.chunks_exact(3) {
            mesh.positions.push(Vec3::new(p[0], p[1], p[2]));
        }
        if mm.normals.len() == mm.positions.len() {
            for n in mm.normals.chunks_exact(3) {
                mesh.normals.push(Vec3::new(n[0], n[1], n[2]));
            }
        } else {
            all_have_normals = false;
        }
        if 3 * mm.texcoords.len() == 2 * mm.positions.len() && !mm.texcoords.is_empty() {
            for t in mm.texcoords.chunks_exact(2) {
                mesh.uvs.push(Vec2::new(t[0], if flip_tex_coords { 1.0 - t[1] } else { t[1] }));
            }
        } else {
            all_have_uvs = false;
        }
        for t in mm.indices.chunks_exact(3) {
            mesh.indices.push([base + t[0], base + t[1], base + t[2]]);
        }
    }
    if !all_have_normals {
        mesh.normals.clear();
    }
    if !all_have_uvs {
        mesh.uvs.clear();
    }
    Ok(mesh)
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Scalar {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    F32,
    F64,
}

impl Scalar {
    fn parse(s: &str) -> Option<Scalar> {
        Some(match s {
            "char" | "int8" => Scalar::I8,
            "uchar" | "uint8" => Scalar::U8,
            "short" | "int16" => Scalar::I16,
            "ushort" | "uint16" => Scalar::U16,
            "int" | "int32" => Scalar::I32,
            "uint" | "uint32" => Scalar::U32,
            "float" | "float32" => Scalar::F32,
            "double" | "float64" => Scalar::F64,
            _ => return None,
        })
    }
    fn size(self) -> usize {
        match self {
            Scalar::I8 | Scalar::U8 => 1,
            Scalar::I16 | Scalar::U16 => 2,
            Scalar::I32 | Scalar::U32 | Scalar::F32 => 4,
            Scalar::F64 => 8,
        }
    }
}

struct PlyProp {
    name: String,
    ty: Scalar,
    /// Some(count type) for list properties.
    list: Option<Scalar>,
}

struct PlyElement {
    name: String,
    count: usize,
    props: Vec<PlyProp>,
}

#[derive(Clone, Copy, PartialEq)]
enum Format {
    Ascii,
    Le,
    Be,
}

fn read_scalar<R: Read>(r: &mut R, ty: Scalar, fmt: Format) -> Result<f64, String> {
    let mut buf = [0u8; 8];
    let n = ty.size();
    r.read_exact(&mut buf[..n]).map_err(|_| "PLY file ends before its data does".to_string())?;
    let b = &mut buf[..n];
    if fmt == Format::Be {
        b.reverse();
    }
    Ok(match ty {
        Scalar::I8 => b[0] as i8 as f64,
        Scalar::U8 => b[0] as f64,
        Scalar::I16 => i16::from_le_bytes([b[0], b[1]]) as f64,
        Scalar::U16 => u16::from_le_bytes([b[0], b[1]]) as f64,
        Scalar::I32 => i32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
        Scalar::U32 => u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
        Scalar::F32 => f32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
        Scalar::F64 => f64::from_le_bytes(buf),
    })
}

pub fn load_ply(path: &Path) -> Result<TriangleMesh, String> {
    let f = std::fs::File::open(path).map_err(|e| format!("cannot open PLY file: {e}"))?;
    let mut r = BufReader::new(f);
    let mut line = String::new();
    let mut header_line = 0;
    let next_line =
        |r: &mut BufReader<std::fs::File>, line: &mut String, header_line: &mut usize| -> Result<(), String> {
            line.clear();
            *header_line += 1;
            let n = r.read_line(line).map_err(|e| format!("cannot read PLY header: {e}"))?;
            if n == 0 {
                return Err("PLY header has no end_header".into());
            }
            Ok(())
        };
    next_line(&mut r, &mut line, &mut header_line)?;
    if line.trim() != "ply" {
        return Err("not a PLY file (first line is not 'ply')".into());
    }
    let mut fmt = None;
    let mut elements: Vec<PlyElement> = Vec::new();
    loop {
        next_line(&mut r, &mut line, &mut header_line)?;
        let toks: Vec<&str> = line.split_whitespace().collect();
        match toks.as_slice() {
            ["format", f, _] => {
                fmt = Some(match *f {
                    "ascii" => Format::Ascii,
                    "binary_little_endian" => Format::Le,
                    "binary_big_endian" => Format::Be,
                    other => return Err(format!("PLY format '{other}' is unknown")),
                })
            }
            ["comment", ..] | ["obj_info", ..] | [] => {}
            ["element", name, count] => elements.push(PlyElement {
                name: name.to_string(),
                count: count.parse().map_err(|_| format!("PLY element count '{count}' is not a number"))?,
                props: Vec::new(),
            }),
            ["property", "list", ct, ty, name] => {
                let el = elements.last_mut().ok_or("PLY property before any element")?;
                let (ct, ty) = (Scalar::parse(ct), Scalar::parse(ty));
                match (ct, ty) {
                    (Some(ct), Some(ty)) => el.props.push(PlyProp { name: name.to_string(), ty, list: Some(ct) }),
                    _ => return Err(format!("PLY header line {header_line}: unknown property type")),
                }
            }
            ["property", ty, name] => {
                let el = elements.last_mut().ok_or("PLY property before any element")?;
                let ty = Scalar::parse(ty).ok_or(format!("PLY header line {header_line}: unknown type '{ty}'"))?;
                el.props.push(PlyProp { name: name.to_string(), ty, list: None });
            }
            ["end_header"] => break,
            _ => return Err(format!("PLY header line {header_line} is not understood: '{}'", line.trim())),
        }
    }
    let fmt = fmt.ok_or("PLY header has no format line")?;
    let mut mesh = TriangleMesh::default();
    let mut rest = Vec::new();
    let mut text_tokens: std::vec::IntoIter<String> = Vec::new().into_iter();
    if fmt == Format::Ascii {
        let mut s = String::new();
        r.read_to_string(&mut s).map_err(|e| format!("cannot read PLY data: {e}"))?;
        text_tokens = s.split_whitespace().map(str::to_string).collect::<Vec<_>>().into_iter();
    } else {
        r.read_to_end(&mut rest).map_err(|e| format!("cannot read PLY data: {e}"))?;
    }
    // A header may claim more than the file holds (10^12 faces in a small file): every
    // element needs at least its scalars (and its lists' counts), so the claim is checked
    // against the data before anything is read or allocated.
    let available = if fmt == Format::Ascii { text_tokens.len() as u128 } else { rest.len() as u128 };
    let mut needed: u128 = 0;
    for el in &elements {
        let per: u128 = el
            .props
            .iter()
            .map(|p| if fmt == Format::Ascii { 1 } else { p.list.map_or(p.ty, |ct| ct).size() as u128 })
            .sum();
        needed = needed.saturating_add((el.count as u128).saturating_mul(per));
        if needed > available {
            return Err(format!(
                "PLY header claims {} {} elements, at least {needed} {} of data, but the file holds {available}",
                el.count,
                el.name,
                if fmt == Format::Ascii { "values" } else { "bytes" }
            ));
        }
    }
    let mut cursor = std::io::Cursor::new(rest);
    let mut read = |ty: Scalar| -> Result<f64, String> {
        if fmt == Format::Ascii {
            let t = text_tokens.next().ok_or("PLY file ends before its data does")?;
            t.parse::<f64>().map_err(|_| format!("PLY value '{t}' is not a number"))
        } else {
            read_scalar(&mut cursor, ty, fmt)
        }
    };
    let mut has_normals = false;
    let mut has_uvs = false;
    for el in &elements {
        let idx = |n: &str| el.props.iter().position(|p| p.name == n);
        let (ix, iy, iz) = (idx("x"), idx("y"), idx("z"));
        let (inx, iny, inz) = (idx("nx"), idx("ny"), idx("nz"));
        // Texture coordinates under any of the names Mitsuba's PLY reader accepts.
        let iu = ["u", "s", "texture_u", "texture_s"].iter().find_map(|n| idx(n));
        let iv = ["v", "t", "texture_v", "texture_t"].iter().find_map(|n| idx(n));
        let iface = idx("vertex_indices").or(idx("vertex_index"));
        if el.name == "vertex" && (ix.is_none() || iy.is_none() || iz.is_none()) {
            return Err("PLY vertex element lacks x, y or z".into());
        }
        has_normals |= el.name == "vertex" && inx.is_some() && iny.is_some() && inz.is_some();
        has_uvs |= el.name == "vertex" && iu.is_some() && iv.is_some();
        let mut vals = vec![0f64; el.props.len()];
        let mut list = Vec::new();
        for _ in 0..el.count {
            for (k, p) in el.props.iter().enumerate() {
                match p.list {
                    None => vals[k] = read(p.ty)?,
                    Some(ct) => {
                        let n = read(ct)?;
                        if !(0.0..=1e6).contains(&n) {
                            return Err(format!("PLY list length {n} is invalid"));
                        }
                        let items: Vec<f64> = (0..n as usize).map(|_| read(p.ty)).collect::<Result<_, _>>()?;
                        if Some(k) == iface {
                            list = items;
                        }
                    }
                }
            }
            if el.name == "vertex" {
                mesh.positions.push(Vec3::new(
                    vals[ix.unwrap()] as f32,
                    vals[iy.unwrap()] as f32,
                    vals[iz.unwrap()] as f32,
                ));
                if let (Some(a), Some(b), Some(c)) = (inx, iny, inz) {
                    mesh.normals.push(Vec3::new(vals[a] as f32, vals[b] as f32, vals[c] as f32));
                }
                if let (Some(a), Some(b)) = (iu, iv) {
                    mesh.uvs.push(Vec2::new(vals[a] as f32, vals[b] as f32));
                }
            } else if el.name == "face" {
                if list.len() < 3 {
                    return Err(format!("PLY face with {} vertices", list.len()));
                }
                for i in 1..list.len() - 1 {
                    mesh.indices.push([list[0] as u32, list[i] as u32, list[i + 1] as u32]);
                }
            }
        }
    }
    if !has_normals {
        mesh.normals.clear();
    }
    if !has_uvs {
        mesh.uvs.clear();
    }
    Ok(mesh)
}

/// Checks a loaded mesh: finite vertices and in-range indices are required; triangles of
/// zero area are dropped and counted. Returns the number dropped.
pub fn validate(mesh: &mut TriangleMesh) -> Result<usize, String> {
    if let Some((i, p)) = mesh.positions.iter().enumerate().find(|(_, p)| !p.is_finite()) {
        return Err(format!("vertex {i} has a non-finite position {p}"));
    }
    if !mesh.normals.is_empty() && mesh.normals.len() != mesh.positions.len() {
        return Err("normal count differs from vertex count".into());
    }
    if !mesh.uvs.is_empty() && mesh.uvs.len() != mesh.positions.len() {
        return Err("texture coordinate count differs from vertex count".into());
    }
    if let Some((i, uv)) = mesh.uvs.iter().enumerate().find(|(_, uv)| !uv.is_finite()) {
        return Err(format!("vertex {i} has non-finite texture coordinates {uv}"));
    }
    let nv = mesh.positions.len() as u32;
    if let Some((i, t)) = mesh.indices.iter().enumerate().find(|(_, t)| t.iter().any(|&v| v >= nv)) {
        return Err(format!("triangle {i} refers to vertex {:?}, but there are only {nv} vertices", t));
    }
    let before = mesh.indices.len();
    let positions = &mesh.positions;
    mesh.indices.retain(|t| {
        let [a, b, c] = t.map(|i| positions[i as usize]);
        let n = (b - a).cross(c - a);
        n.length_squared() > 0.0 && n.is_finite()
    });
    for n in mesh.normals.iter_mut() {
        if !n.is_finite() || n.length_squared() == 0.0 {
            *n = Vec3::ZERO;
        }
    }
    Ok(before - mesh.indices.len())
}

/// Mitsuba's `serialized` format: shapes one after another, each a 2-byte identifier 0x041C,
/// a 2-byte version (3 or 4) and a zlib stream holding flags, (version 4) a name, vertex and
/// triangle counts, positions, optional normals, texture coordinates and colours, then indices;
/// the file ends with each shape's offset (u64 in version 4, u32 in 3) and the shape count.
/// Returns the mesh and whether the file asks for face normals.
pub fn load_serialized(path: &Path, shape_index: usize) -> Result<(TriangleMesh, bool), String> {
    const ID: u16 = 0x041C;
    const HAS_NORMALS: u32 = 0x0001;
    const HAS_TEXCOORDS: u32 = 0x0002;
    const HAS_COLORS: u32 = 0x0008;
    const FACE_NORMALS: u32 = 0x0010;
    const DOUBLE: u32 = 0x2000;
    let bytes = std::fs::read(path).map_err(|e| format!("cannot read: {e}"))?;
    let u16_at = |i: usize| bytes.get(i..i + 2).map(|b| u16::from_le_bytes([b[0], b[1]]));
    if u16_at(0) != Some(ID) {
        return Err("not a Mitsuba serialized mesh (bad file identifier)".into());
    }
    let version = u16_at(2).ok_or("truncated header")?;
    if version != 3 && version != 4 {
        return Err(format!("serialized format version {version} is not supported (3 or 4)"));
    }
    let n = bytes.len();
    let count = bytes.get(n.saturating_sub(4)..).filter(|b| b.len() == 4).ok_or("truncated file")?;
    let count = u32::from_le_bytes([count[0], count[1], count[2], count[3]]) as usize;
    if shape_index >= count {
        return Err(format!("shape_index {shape_index} is out of range: the file holds {count} shapes"));
    }
    let width = if version == 4 { 8 } else { 4 };
    let table = n.checked_sub(4 + width * count).ok_or("truncated offset table")?;
    let at = table + width * shape_index;
    let offset = if version == 4 {
        u64::from_le_bytes(bytes[at..at + 8].try_into().unwrap()) as usize
    } else {
        u32::from_le_bytes(bytes[at..at + 4].try_into().unwrap()) as usize
    };
    if offset + 4 > table || u16_at(offset) != Some(ID) {
        return Err(format!("shape {shape_index}: bad offset {offset}"));
    }
    let mut z = flate2::read::ZlibDecoder::new(&bytes[offset + 4..table]);
    // Read as the data comes (a header's counts may lie: no buffer is sized by them alone).
    let mut read = |k: usize| -> Result<Vec<u8>, String> {
        let mut b = Vec::new();
        (&mut z)
            .take(k as u64)
            .read_to_end(&mut b)
            .map_err(|e| format!("shape {shape_index}: corrupt compressed data ({e})"))?;
        if b.len() != k {
            return Err(format!("shape {shape_index}: the compressed data ends early"));
        }
        Ok(b)
    };
    let flags = u32::from_le_bytes(read(4)?.try_into().unwrap());
    if version == 4 {
        // The shape's name, NUL-terminated.
        while read(1)?[0] != 0 {}
    }
    let nv = u64::from_le_bytes(read(8)?.try_into().unwrap());
    let nt = u64::from_le_bytes(read(8)?.try_into().unwrap());
    if nv > (1 << 31) || nt > (1 << 31) {
        return Err(format!("shape {shape_index}: absurd counts ({nv} vertices, {nt} triangles)"));
    }
    let (nv, nt) = (nv as usize, nt as usize);
    // Single precision unless flagged double (as Mitsuba reads it: some writers set neither).
    let double = flags & DOUBLE != 0;
    let mut floats = |k: usize| -> Result<Vec<f32>, String> {
        Ok(if double {
            read(8 * k)?.chunks_exact(8).map(|c| f64::from_le_bytes(c.try_into().unwrap()) as f32).collect()
        } else {
            read(4 * k)?.chunks_exact(4).map(|c| f32::from_le_bytes(c.try_into().unwrap())).collect()
        })
    };
    let p = floats(3 * nv)?;
    let mut mesh = TriangleMesh {
        positions: p.chunks_exact(3).map(|c| Vec3::new(c[0], c[1], c[2])).collect(),
        ..Default::default()
    };
    if flags & HAS_NORMALS != 0 {
        mesh.normals = floats(3 * nv)?.chunks_exact(3).map(|c| Vec3::new(c[0], c[1], c[2])).collect();
    }
    if flags & HAS_TEXCOORDS != 0 {
        mesh.uvs = floats(2 * nv)?.chunks_exact(2).map(|c| Vec2::new(c[0], c[1])).collect();
    }
    if flags & HAS_COLORS != 0 {
        floats(3 * nv)?;
    }
    let idx: Vec<u32> = if nv > u32::MAX as usize {
        read(24 * nt)?.chunks_exact(8).map(|c| u64::from_le_bytes(c.try_into().unwrap()) as u32).collect()
    } else {
        read(12 * nt)?.chunks_exact(4).map(|c| u32::from_le_bytes(c.try_into().unwrap())).collect()
    };
    mesh.indices = idx.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
    Ok((mesh, flags & FACE_NORMALS != 0))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tmp(name: &str, text: &str) -> std::path::PathBuf {
        let p = std::env::temp_dir().join(format!("roulette-meshio-{}-{name}", std::process::id()));
        std::fs::write(&p, text).unwrap();
        p
    }

    #[test]
    fn serialized_shapes_read_as_mitsuba_reads_them() {
        // reference/make_serialized_test.py wrote the file and checked it with Mitsuba 3.
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("reference/scenes/two-shapes.serialized");
        let (quad, face) = load_serialized(&path, 0).unwrap();
        assert!(!face);
        assert_eq!(quad.positions[2], Vec3::new(1.0, 1.0, 0.0));
        assert_eq!(quad.normals, vec![Vec3::Z; 4]);
        assert_eq!(quad.uvs[3], Vec2::new(0.0, 1.0));
        assert_eq!(quad.indices, vec![[0, 1, 2], [0, 2, 3]]);
        let (tri, face) = load_serialized(&path, 1).unwrap();
        assert!(face && tri.normals.is_empty() && tri.uvs.is_empty());
        assert_eq!(tri.positions, vec![Vec3::new(0.0, 0.0, 1.0), Vec3::new(2.0, 0.0, 1.0), Vec3::new(0.0, 3.0, 1.0)]);
        assert!(load_serialized(&path, 2).unwrap_err().contains("out of range: the file holds 2 shapes"));
        // Truncated: the offset table is cut.
        let bytes = std::fs::read(&path).unwrap();
        let cut = std::env::temp_dir().join(format!("roulette-cut-{}.serialized", std::process::id()));
        std::fs::write(&cut, &bytes[..bytes.len() - 30]).unwrap();
        assert!(load_serialized(&cut, 1).is_err());
        std::fs::remove_file(&cut).ok();
    }

    #[test]
    fn obj_and_ply_texture_coordinates() {
        let obj = "v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0.25 0.5\nvt 1 0\nvt 0 1\nf 1/1 2/2 3/3\n";
        let p = tmp("a.obj", obj);
        let m = load_obj(&p, true).unwrap();
        assert_eq!(m.uvs, vec![Vec2::new(0.25, 0.5), Vec2::new(1.0, 1.0), Vec2::new(0.0, 0.0)]);
        let m = load_obj(&p, false).unwrap();
        assert_eq!(m.uvs[1], Vec2::new(1.0, 0.0));
        // Barycentrics (b1, b2) = (0.5, 0.25): uv = 0.25·uv0 + 0.5·uv1 + 0.25·uv2.
        let uv = m.uv_at(0, Vec2::new(0.5, 0.25));
        assert!((uv - Vec2::new(0.5625, 0.375)).length() < 1e-6, "{uv}");
        let ply = "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n\
                   property float s\nproperty float t\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n\
                   0 0 0 0.1 0.2\n1 0 0 0.3 0.4\n0 1 0 0.5 0.6\n3 0 1 2\n";
        let m = load_ply(&tmp("a.ply", ply)).unwrap();
        assert_eq!(m.uvs, vec![Vec2::new(0.1, 0.2), Vec2::new(0.3, 0.4), Vec2::new(0.5, 0.6)]);
        // Without texture coordinates a hit's uv is its barycentrics, as in Mitsuba.
        let m = load_obj(&tmp("b.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"), true).unwrap();
        assert!(m.uvs.is_empty());
        assert_eq!(m.uv_at(0, Vec2::new(0.3, 0.6)), Vec2::new(0.3, 0.6));
    }
}
