//! Turns the neutral XML tree into a [`SceneDesc`]: one function per kind of plugin.
//! Unsupported plugins are errors naming file, line, tag and type; properties that nobody
//! read become warnings with their location.

use super::error::{Result, SceneError};
use super::meshio;
use super::xml::{self, Object};
use super::{IntegratorDesc, SceneDesc};
use crate::bsdf::conductors::{conductor_names, named_conductor};
use crate::bsdf::microfacet::{Distribution, Microfacet};
use crate::bsdf::{
    named_ior, Bsdf, Bxdf, Conductor, Dielectric, Diffuse, Material, Phong, Plastic, Principled, RoughConductor,
    RoughDielectric, RoughDiffuse, RoughPlastic, Side, TexBinding, TexParam, ThinDielectric,
};
use crate::camera::{Camera, FovAxis};
use crate::film::{Film, Filter};
use crate::geometry::mesh::TriangleMesh;
use crate::geometry::shape::{Shape, ShapeGeom};
use crate::geometry::sphere::Sphere;
use crate::geometry::transform::Transform;
use crate::math::{Color, Vec2, Vec3};
use crate::sampler::SamplerKind;
use crate::texture::{FilterType, Image, Texture, UvTransform, WrapMode};
use std::cell::RefCell;
use std::collections::HashMap;
use std::path::Path;
use std::path::PathBuf;
use std::rc::Rc;
use std::sync::Arc;

/// A built-in scene, addressed as `builtin:NAME`: the XML text and the `<default>`s it changes
/// (a `-D` on the command line still wins over them).
pub struct Builtin {
    pub name: &'static str,
    pub text: &'static str,
    pub defaults: &'static [(&'static str, &'static str)],
}

const ROOM: &str = include_str!("../../scenes/room.xml");

/// The built-in scenes (the files in `scenes/`, embedded).
pub const BUILTINS: &[Builtin] = &[
    Builtin { name: "cornell-box", text: include_str!("../../scenes/cornell-box.xml"), defaults: &[] },
    Builtin { name: "white-room", text: ROOM, defaults: &[("rho", "0.95")] },
    Builtin { name: "dark-room", text: ROOM, defaults: &[("rho", "0.1"), ("le", "300")] },
    Builtin { name: "glass", text: include_str!("../../scenes/glass.xml"), defaults: &[] },
    Builtin { name: "furnace", text: include_str!("../../scenes/furnace.xml"), defaults: &[] },
];

/// BSDF plugins of Mitsuba 3 and 0.6 (an unreferenced one of these is ignored; another name
/// is an unknown plugin).
const MITSUBA_BSDFS: &[&str] = &[
    "diffuse",
    "dielectric",
    "thindielectric",
    "roughdielectric",
    "conductor",
    "roughconductor",
    "plastic",
    "roughplastic",
    "pplastic",
    "bumpmap",
    "normalmap",
    "blendbsdf",
    "mask",
    "twosided",
    "principled",
    "principledthin",
    "hair",
    "measured",
    "null",
    "polarizer",
    "retarder",
    "circular",
    "measured_polarized",
    "roughdiffuse",
    "phong",
    "ward",
    "coating",
    "roughcoating",
    "difftrans",
    "irawan",
    "hk",
    "mixturebsdf",
    "dipole",
    "sssbrdf",
];

/// Texture plugins of Mitsuba 3 and 0.6.
const MITSUBA_TEXTURES: &[&str] = &[
    "bitmap",
    "checkerboard",
    "mesh_attribute",
    "volume",
    "scale",
    "vertexcolors",
    "wireframe",
    "curvature",
    "gridtexture",
];

/// Largest film the renderer will allocate (bytes); beyond it a render is refused.
pub const MAX_FILM_BYTES: u64 = 8 << 30;

/// Loads `builtin:NAME` or a Mitsuba XML file, with `-D` parameters. As in Mitsuba 3, a
/// parameter no `$name` of the scene refers to is an error (a misspelt `-D` would otherwise
/// change nothing, silently).
pub fn load(source: &str, params: &HashMap<String, String>) -> Result<SceneDesc> {
    load_with(source, params, true)
}

/// [`load`], with `strict = false` ignoring the parameters the scene does not use (for
/// callers that offer the same ones to every scene, as `roulette bench` does).
pub fn load_with(source: &str, params: &HashMap<String, String>, strict: bool) -> Result<SceneDesc> {
    let doc = if let Some(name) = source.strip_prefix("builtin:") {
        let b = BUILTINS.iter().find(|b| b.name == name).ok_or_else(|| {
            let names: Vec<String> = BUILTINS.iter().map(|b| format!("builtin:{}", b.name)).collect();
            SceneError::Msg(format!("unknown built-in scene '{source}' (available: {})", names.join(", ")))
        })?;
        let mut params = params.clone();
        for (k, v) in b.defaults {
            params.entry(k.to_string()).or_insert_with(|| v.to_string());
        }
        xml::parse_str(b.text, source, Path::new("."), &params)?
    } else {
        xml::parse_file(Path::new(source), params)?
    };
    if strict {
        let mut unused: Vec<(&String, &String)> = params.iter().filter(|(k, _)| !doc.used.contains(*k)).collect();
        if !unused.is_empty() {
            unused.sort();
            let given: Vec<String> = unused.iter().map(|(k, v)| format!("{k}={v}")).collect();
            let names: Vec<String> = unused.iter().map(|(k, _)| format!("${k}")).collect();
            let known = if doc.used.is_empty() {
                "it has no parameters".to_string()
            } else {
                format!("its parameters: {}", doc.used.iter().cloned().collect::<Vec<_>>().join(", "))
            };
            return Err(SceneError::Msg(format!(
                "{source}: unused parameter{} {}: the scene has no {} ({known})",
                if unused.len() > 1 { "s" } else { "" },
                given.join(", "),
                names.join(", "),
            )));
        }
    }
    let mut desc = build(&doc.root)?;
    desc.warnings.splice(0..0, doc.warnings);
    desc.content_hash = doc.root.content_hash();
    Ok(desc)
}

fn unsupported(o: &Object, supported: &str) -> SceneError {
    SceneError::at(&o.loc, format!("unsupported plugin {} (supported {} types: {supported})", o.describe(), o.tag))
}

pub fn build(root: &Rc<Object>) -> Result<SceneDesc> {
    let mut warnings = Vec::new();
    let mut integrator = IntegratorDesc::default();
    let mut sensor = None;
    let mut shapes = Vec::new();
    let mut materials = Vec::new();
    let mut groups = Vec::new();
    let mut area_radiance = Vec::new();
    let mut environment = None;
    let mut point_lights = Vec::new();
    let mut spot_lights = Vec::new();
    let mut directional_lights = Vec::new();
    let mut envmap = None;
    let mut integrators = 0;
    let cache = ImageCache::default();
    cache.prefetch(root);
    for c in &root.children {
        match c.tag.as_str() {
            "integrator" => {
                integrators += 1;
                if integrators > 1 {
                    return Err(SceneError::at(&c.loc, "more than one <integrator>"));
                }
                integrator = build_integrator(c, &mut warnings)?;
            }
            "sensor" => {
                if sensor.is_some() {
                    warnings.push(format!("{}: warning: only the first <sensor> is rendered", c.loc));
                    continue;
                }
                sensor = Some(build_sensor(c, &mut warnings)?);
            }
            "shape" if c.ty == "shapegroup" => {
                // Built where instances reference it.
                if std::rc::Rc::strong_count(c) == 1 {
                    warnings.push(format!("{}: warning: shapegroup is not instanced and is ignored", c.loc));
                    c.touch_all();
                }
            }
            "shape" if c.ty == "instance" => {
                for shape in build_instance(c, &cache, &mut groups, &mut materials, &mut warnings)? {
                    shapes.push(shape);
                    area_radiance.push(None);
                }
            }
            "shape" => {
                let (parts, w) = build_shape(c, shapes.len(), &cache)?;
                warnings.extend(w);
                let Some((shape, bsdf, emitter)) = parts else { continue };
                let mut shape = shape;
                shape.material = materials.len() as u32;
                materials.push(bsdf);
                shapes.push(shape);
                area_radiance.push(emitter);
            }
            "emitter" => match c.ty.as_str() {
                "constant" => {
                    if environment.is_some() || envmap.is_some() {
                        return Err(SceneError::at(&c.loc, "more than one environment emitter"));
                    }
                    environment = Some(non_negative(c, "radiance", c.color("radiance", Color::ONE)?)?);
                }
                "point" => {
                    let intensity = non_negative(c, "intensity", c.color("intensity", Color::ONE)?)?;
                    let m = c.transform("to_world")?;
                    let pos = match c.point_opt("position")? {
                        Some(p) => p,
                        None => m.transform_point3(Vec3::ZERO),
                    };
                    point_lights.push((pos, intensity));
                }
                "spot" => spot_lights.push(build_spot(c, &cache, &mut warnings)?),
                "envmap" => {
                    if environment.is_some() || envmap.is_some() {
                        return Err(SceneError::at(&c.loc, "more than one environment emitter"));
                    }
                    envmap = Some(std::sync::Arc::new(build_envmap(c, &cache)?));
                }
                "directional" => {
                    let irradiance = non_negative(c, "irradiance", c.color("irradiance", Color::ONE)?)?;
                    let m = c.transform("to_world")?;
                    // Mitsuba: `direction`, else to_world's +z.
                    let d = match c.point_opt("direction")? {
                        Some(d) => d,
                        None => m.transform_vector3(Vec3::Z),
                    };
                    if !(d.is_finite() && d.length_squared() > 0.0) {
                        return Err(SceneError::at(
                            &c.loc_of("direction"),
                            "a directional light needs a non-zero direction",
                        ));
                    }
                    directional_lights.push((d.normalize(), irradiance));
                }
                // Declared at the top level for shapes to reference (as Mitsuba allows).
                "area" if c.id.is_some() => {
                    if std::rc::Rc::strong_count(c) == 1 {
                        warnings.push(format!(
                            "{}: warning: area emitter \"{}\" is not referenced by any shape and is ignored",
                            c.loc,
                            c.id.as_deref().unwrap_or_default()
                        ));
                        c.touch_all();
                    }
                }
                "area" => {
                    return Err(SceneError::at(
                        &c.loc,
                        "an area emitter must be nested inside a <shape> or have an id that shapes reference",
                    ))
                }
                _ => return Err(unsupported(c, "area (inside a shape), constant, envmap, point, spot, directional")),
            },
            // Declared for reference by id; built where they are used.
            // Declared for reference by id and built where they are used. One that nothing uses is
            // ignored with a warning, as Mitsuba ignores it (Bitterli's exporter writes
            // anonymous top-level bsdfs); a type that no Mitsuba version knows is an error.
            "bsdf" | "texture" => {
                let known = if c.tag == "bsdf" { MITSUBA_BSDFS } else { MITSUBA_TEXTURES };
                if !known.contains(&c.ty.as_str()) {
                    return Err(SceneError::at(
                        &c.loc,
                        format!("unknown plugin {} (not a Mitsuba {})", c.describe(), c.tag),
                    ));
                }
                if std::rc::Rc::strong_count(c) == 1 {
                    warnings.push(format!(
                        "{}: warning: {}{} is not referenced by any shape and is ignored",
                        c.loc,
                        c.describe(),
                        c.id.as_ref().map(|i| format!(" (id \"{i}\")")).unwrap_or_default()
                    ));
                    c.touch_all();
                }
            }
            // Declared for shapes to reference by id (`<ref id=… name="interior"/>`), built
            // where they are used.
            "medium" if c.id.is_some() => {
                if std::rc::Rc::strong_count(c) == 1 {
                    warnings.push(format!(
                        "{}: warning: {} (id \"{}\") is not referenced by any shape and is ignored",
                        c.loc,
                        c.describe(),
                        c.id.as_deref().unwrap_or_default()
                    ));
                    c.touch_all();
                }
            }
            other => {
                return Err(SceneError::at(
                    &c.loc,
                    format!("unsupported element <{other} type=\"{}\"> at scene level", c.ty),
                ))
            }
        }
    }
    let (camera, filter, spp, seed, sampler) =
        sensor.ok_or_else(|| SceneError::at(&root.loc, "the scene has no <sensor>: nothing to render from"))?;
    integrator.sampler = sampler;
    if !integrator.volumetric && shapes.iter().any(|s| s.medium.is_some()) {
        warnings.push(format!(
            "{}: warning: the scene's media are ignored: its integrator is 'path', which renders none (as \
             Mitsuba's); name volpath to render them",
            root.loc
        ));
        for s in &mut shapes {
            s.medium = None;
        }
    }
    if shapes.is_empty()
        && environment.is_none()
        && envmap.is_none()
        && point_lights.is_empty()
        && spot_lights.is_empty()
        && directional_lights.is_empty()
    {
        warnings.push(format!("{}: warning: the scene is empty", root.loc));
    }
    let mut unused = Vec::new();
    let mut seen = Vec::new();
    root.unused(&mut unused, &mut seen);
    warnings.extend(unused);
    Ok(SceneDesc {
        camera,
        filter,
        spp,
        seed,
        integrator,
        shapes,
        materials,
        rect_solid_angle: false,
        area_radiance,
        environment,
        point_lights,
        spot_lights,
        directional_lights,
        envmap,
        warnings,
        content_hash: 0,
    })
}

/// The rotation (or mirroring) part of a uniformly scaling `m` with scale `scale`, if it is
/// not the identity: a sphere's own axes.
fn rotation_of(m: &crate::math::Mat4, scale: f32) -> Option<crate::math::Mat3> {
    let r = crate::math::Mat3::from_mat4(*m) * (1.0 / scale);
    (!r.abs_diff_eq(crate::math::Mat3::IDENTITY, 1e-6)).then_some(r)
}

/// A shape group as its instances share it: the members' geometry, and each member's shape
/// (material index, flags, name) for its instances to copy.
struct BuiltGroup {
    group: std::sync::Arc<crate::geometry::shape::Group>,
    members: Vec<Shape>,
}

/// Mitsuba's `instance` of a `shapegroup`: one shape per member of the group, whose geometry
/// (built once per group, in the group's space) is traced through the group's own
/// acceleration structure under the instance's `to_world`. Members' materials are shared by
/// all instances.
fn build_instance(
    o: &Object,
    cache: &ImageCache,
    groups: &mut Vec<(Rc<Object>, BuiltGroup)>,
    materials: &mut Vec<Material>,
    warnings: &mut Vec<String>,
) -> Result<Vec<Shape>> {
    let refs: Vec<&Rc<Object>> = o.children.iter().filter(|c| c.tag == "shape").collect();
    let [group] = refs.as_slice() else {
        return Err(SceneError::at(&o.loc, "an instance needs exactly one referenced shapegroup"));
    };
    if group.ty != "shapegroup" {
        return Err(SceneError::at(&o.loc, format!("an instance references {}, not a shapegroup", group.describe())));
    }
    let m = o.transform("to_world")?;
    let xf = Transform::new(m);
    if !m.is_finite() || !xf.inv.is_finite() {
        return Err(SceneError::at(&o.loc_of("to_world"), "the instance's to_world is singular"));
    }
    let k = match groups.iter().position(|(g, _)| Rc::ptr_eq(g, group)) {
        Some(k) => k,
        None => {
            let mut geoms = Vec::new();
            let mut members = Vec::new();
            for (k, c) in group.children.iter().enumerate() {
                if c.tag != "shape" || matches!(c.ty.as_str(), "shapegroup" | "instance") {
                    return Err(SceneError::at(&c.loc, format!("a shapegroup holds shapes, not {}", c.describe())));
                }
                let (parts, w) = build_shape(c, k, cache)?;
                warnings.extend(w);
                let Some((mut shape, material, emitter)) = parts else { continue };
                if emitter.is_some() {
                    return Err(SceneError::at(&c.loc, "shapes in a shapegroup cannot emit light (as in Mitsuba)"));
                }
                shape.rect = None;
                shape.material = materials.len() as u32;
                materials.push(material);
                // The template keeps an empty mesh: instances copy it, not the geometry.
                geoms.push(std::mem::replace(&mut shape.geom, ShapeGeom::Mesh(TriangleMesh::default())));
                members.push(shape);
            }
            let group_geom = std::sync::Arc::new(crate::geometry::shape::Group::new(geoms));
            groups.push(((*group).clone(), BuiltGroup { group: group_geom, members }));
            groups.len() - 1
        }
    };
    let built = &groups[k].1;
    let inst = std::sync::Arc::new(crate::geometry::shape::Instance { group: built.group.clone(), to_world: xf });
    Ok(built
        .members
        .iter()
        .enumerate()
        .map(|(j, member)| Shape {
            geom: ShapeGeom::Instanced(inst.clone(), j as u32),
            name: format!("{} (instance at {})", member.name, o.loc),
            ..member.clone()
        })
        .collect())
}

/// Mitsuba's `spot`: `to_world` (position and orientation: it shines along +z), `intensity`,
/// `cutoff_angle` (20°) and `beam_width` (¾ of the cutoff), in degrees.
fn build_spot(o: &Object, cache: &ImageCache, warnings: &mut Vec<String>) -> Result<crate::lights::Spot> {
    let intensity = non_negative(o, "intensity", o.color("intensity", Color::ONE)?)?;
    let m = o.transform("to_world")?;
    let lin = crate::math::Mat3::from_mat4(m);
    if !m.is_finite() || lin.determinant() == 0.0 {
        return Err(SceneError::at(&o.loc_of("to_world"), "the spot light's to_world is singular"));
    }
    let cutoff = o.float("cutoff_angle", 20.0)?;
    let beam = o.float("beam_width", cutoff * 0.75)?;
    if !(cutoff > 0.0 && cutoff <= 180.0) {
        return Err(SceneError::at(
            &o.loc_of("cutoff_angle"),
            format!("cutoff_angle must be in (0, 180] degrees, found {cutoff}"),
        ));
    }
    if !(beam > 0.0 && beam <= cutoff) {
        return Err(SceneError::at(
            &o.loc_of("beam_width"),
            format!("beam_width must be in (0, cutoff_angle], found {beam}"),
        ));
    }
    // The projected texture: a bitmap or checkerboard, as Mitsuba requires (it must vary).
    if o.has("texture") {
        return Err(SceneError::at(
            &o.loc_of("texture"),
            "a spot light's texture must be a texture (bitmap or checkerboard), not a constant",
        ));
    }
    let mut texture = None;
    for (name, t, loc) in nested_textures(o, cache, warnings)? {
        if name != "texture" {
            return Err(SceneError::at(
                &loc,
                format!("a spot light has no texture parameter '{name}' (only 'texture')"),
            ));
        }
        texture = Some(t);
    }
    Ok(crate::lights::Spot {
        position: m.transform_point3(Vec3::ZERO),
        to_local: lin.inverse(),
        intensity,
        cutoff: cutoff.to_radians(),
        beam_width: beam.to_radians(),
        texture,
    })
}

/// Mitsuba's `envmap` from an OpenEXR or Radiance HDR file (`filename`, `scale`, `to_world`).
fn build_envmap(o: &Object, cache: &ImageCache) -> Result<crate::lights::envmap::EnvMap> {
    let (fname, loc) = o
        .string_opt("filename")?
        .ok_or_else(|| SceneError::at(&o.loc, format!("{} needs a 'filename'", o.describe())))?;
    let path = o.resolve(&fname);
    let img = cache.get(&path, false, &loc)?;
    if img.channels != 3 {
        return Err(SceneError::at(&loc, format!("envmap '{}': needs an RGB image", path.display())));
    }
    let (w, h) = (img.width, img.height);
    let px: Vec<Color> =
        (0..w * h).map(|i| Color::new(img.value(3 * i), img.value(3 * i + 1), img.value(3 * i + 2))).collect();
    if w < 2 || h < 3 {
        return Err(SceneError::at(&loc, format!("envmap '{}': {w}×{h} pixels; at least 2×3 needed", path.display())));
    }
    if w > u16::MAX as usize {
        // The sampling tables index a row's cells with u16 (DistributionRows).
        return Err(SceneError::at(&loc, format!("envmap '{}': {w} pixels wide; at most 65535", path.display())));
    }
    if px.iter().any(|c| !c.is_finite() || c.min_element() < 0.0) {
        return Err(SceneError::at(&loc, format!("envmap '{}': holds negative or non-finite pixels", path.display())));
    }
    let scale = o.float("scale", 1.0)?;
    if !(scale.is_finite() && scale >= 0.0) {
        return Err(SceneError::at(&o.loc_of("scale"), "envmap scale must be a non-negative number"));
    }
    let m = o.transform("to_world")?;
    if !m.is_finite() || m.determinant() == 0.0 {
        return Err(SceneError::at(&o.loc_of("to_world"), "the envmap's to_world is singular"));
    }
    Ok(crate::lights::envmap::EnvMap::new(w, h, &px, scale, m))
}

fn non_negative(o: &Object, name: &str, c: Color) -> Result<Color> {
    if c.min_element() < 0.0 {
        return Err(SceneError::at(&o.loc_of(name), format!("'{name}' of {} must not be negative", o.describe())));
    }
    Ok(c)
}

/// Integrators that roulette renders as `path`: the same expectation without media (volpath
/// and its variants; `moment` is path plus moments), or with max_depth 2 (`direct`).
fn integrator_as_path(o: &Object, warnings: &mut Vec<String>) -> Result<Option<u32>> {
    match o.ty.as_str() {
        "path" => Ok(None),
        "volpath" | "volpathmis" | "prbvolpath" | "moment" => {
            if o.ty == "moment" {
                warnings.push(format!(
                    "{}: warning: integrator 'moment' is rendered as 'path' (the image of its nested integrator; \
                     --variance writes the per-pixel variance its second moments give)",
                    o.loc
                ));
            } else {
                warnings.push(format!(
                    "{}: warning: integrator '{}' is rendered as 'path' with absorbing media (roulette renders \
                     no scattering media: a scattering one is an error)",
                    o.loc, o.ty
                ));
            }
            for p in ["hide_emitters", "max_depth", "rr_depth"] {
                o.touch(p);
            }
            // moment's nested integrator, if any, is what it wraps: read its depths.
            Ok(None)
        }
        // The EARS authors' path tracer (Mitsuba 0.6): the same estimator family; its RRS
        // settings are roulette's --termination.
        "recursive_path" => {
            warnings.push(format!(
                "{}: warning: integrator 'recursive_path' is rendered as 'path'; its roulette and splitting \
                 settings are ignored (choose a rule with --termination)",
                o.loc
            ));
            for p in &o.props {
                if !matches!(p.name.as_str(), "max_depth" | "rr_depth" | "hide_emitters") {
                    p.used.set(true);
                }
            }
            Ok(None)
        }
        "direct" => {
            warnings.push(format!(
                "{}: warning: integrator 'direct' is rendered as 'path' with max_depth 2 (direct light only)",
                o.loc
            ));
            for p in ["emitter_samples", "bsdf_samples", "shading_samples", "hide_emitters"] {
                o.touch(p);
            }
            Ok(Some(2))
        }
        other => Err(SceneError::at(
            &o.loc,
            match &o.ty_param {
                // The file chooses its integrator through a parameter: name that one.
                Some(p) => format!(
                    "integrator '{other}' (from ${p}) is not supported: roulette renders 'path' \
                     (termination rules are its --termination option); pass -D {p}=path"
                ),
                None => format!(
                    "integrator '{other}' is not supported: roulette renders 'path' (termination rules are its \
                     --termination option); if the file names its integrator through a parameter, pass \
                     -D integrator=path, otherwise change the file's <integrator type=\"{other}\">"
                ),
            },
        )),
    }
}

fn build_integrator(o: &Object, warnings: &mut Vec<String>) -> Result<IntegratorDesc> {
    let forced_depth = integrator_as_path(o, warnings)?;
    // moment wraps another integrator: its settings are the inner one's.
    let inner = o.children.iter().find(|c| c.tag == "integrator");
    let o: &Object = match (o.ty.as_str(), inner) {
        ("moment", Some(i)) => {
            integrator_as_path(i, warnings)?;
            i
        }
        _ => o,
    };
    // Mitsuba's volumetric path tracers render media; its `path` ignores them.
    let volumetric = matches!(o.ty.as_str(), "volpath" | "volpathmis" | "prbvolpath");
    if let Some(d) = forced_depth {
        o.touch("max_depth");
        return Ok(IntegratorDesc { max_depth: Some(d), ..IntegratorDesc::default() });
    }
    let md = o.int("max_depth", -1)?;
    let max_depth = match md {
        -1 => None,
        d if d >= 0 && d <= u32::MAX as i64 => Some(d as u32),
        d => {
            return Err(SceneError::at(
                &o.loc_of("max_depth"),
                format!("max_depth must be -1 (unbounded) or ≥ 0, found {d}"),
            ))
        }
    };
    let rr = o.int("rr_depth", 5)?;
    if rr < 0 || rr > u32::MAX as i64 {
        return Err(SceneError::at(&o.loc_of("rr_depth"), format!("rr_depth must be ≥ 0, found {rr}")));
    }
    // Parsed (and any error reported with this location) by PathSettings::from_desc.
    let termination = o.string_opt("termination")?;
    Ok(IntegratorDesc {
        max_depth,
        rr_depth: rr as u32,
        hide_emitters: o.bool("hide_emitters", false)?,
        termination,
        volumetric,
        ..IntegratorDesc::default()
    })
}

type SensorParts = (Camera, Filter, u32, u64, SamplerKind);

fn build_sensor(o: &Object, warnings: &mut Vec<String>) -> Result<SensorParts> {
    if o.ty != "perspective" {
        return Err(unsupported(o, "perspective"));
    }
    let mut width = 768i64;
    let mut height = 576i64;
    let mut filter = Filter::gaussian(0.5);
    let mut spp = 4i64;
    let mut seed = 0i64;
    let mut sampler = SamplerKind::Independent;
    for c in &o.children {
        match c.tag.as_str() {
            "film" => {
                if c.ty != "hdrfilm" {
                    return Err(unsupported(c, "hdrfilm"));
                }
                width = c.int("width", 768)?;
                height = c.int("height", 576)?;
                // Output-format settings, and 0.x ones that changed nothing in the image (banner,
                // high_quality_edges; gamma only tone-mapped LDR output).
                for ignored in [
                    "pixel_format",
                    "component_format",
                    "file_format",
                    "rfilter",
                    "sample_border",
                    "banner",
                    "high_quality_edges",
                    "attach_log",
                    "gamma",
                ] {
                    c.touch(ignored);
                }
                if width < 1 || height < 1 {
                    return Err(SceneError::at(
                        &c.loc,
                        format!("film size {width}×{height}: width and height must be at least 1"),
                    ));
                }
                let bytes = Film::bytes_for(width as u64, height as u64);
                if width > 1 << 20 || height > 1 << 20 || bytes > MAX_FILM_BYTES {
                    return Err(SceneError::at(
                        &c.loc,
                        format!(
                            "film size {width}×{height} would need about {:.1} GiB of memory (limit {} GiB); refusing",
                            bytes as f64 / (1u64 << 30) as f64,
                            MAX_FILM_BYTES >> 30
                        ),
                    ));
                }
                for f in &c.children {
                    if f.tag != "rfilter" {
                        return Err(SceneError::at(&f.loc, format!("unexpected {} inside <film>", f.describe())));
                    }
                    filter = match f.ty.as_str() {
                        "box" => Filter::Box,
                        "tent" => {
                            let r = f.float("radius", 1.0)?;
                            if r <= 0.0 {
                                return Err(SceneError::at(&f.loc, "tent radius must be positive"));
                            }
                            Filter::Tent { radius: r }
                        }
                        "gaussian" => {
                            let s = f.float("stddev", 0.5)?;
                            if s <= 0.0 {
                                return Err(SceneError::at(&f.loc, "gaussian stddev must be positive"));
                            }
                            Filter::gaussian(s)
                        }
                        _ => return Err(unsupported(f, "box, tent, gaussian")),
                    };
                }
            }
            "sampler" => {
                sampler =
                    match c.ty.as_str() {
                        "independent" => SamplerKind::Independent,
                        // Mitsuba's low-discrepancy samplers (3's ldsampler, 0.x's sobol) are
                        // what roulette's sobol is: a padded scrambled (0, 2)-sequence.
                        "ldsampler" | "sobol" => SamplerKind::Sobol,
                        // Other stratified samplers: the same kind of error reduction.
                        "stratified" | "multijitter" | "orthogonal" | "halton" | "hammersley" => {
                            warnings.push(format!(
                                "{}: warning: <sampler type=\"{}\"> is rendered with roulette's sobol sampler \
                             (stratified too; the image's expectation is the same)",
                                c.loc, c.ty
                            ));
                            SamplerKind::Sobol
                        }
                        _ => return Err(unsupported(
                            c,
                            "independent, ldsampler, sobol, stratified, multijitter, orthogonal, halton, hammersley",
                        )),
                    };
                // The 0.x and 3 parameters of the stratified samplers that roulette's sobol
                // does not need (it scrambles every dimension).
                for ignored in ["dimension", "jitter", "strength", "scramble"] {
                    c.touch(ignored);
                }
                spp = c.int("sample_count", 4)?;
                seed = c.int("seed", 0)?;
                // Mitsuba 3's stratified samplers round the count up to their pattern's size.
                let rounded = mitsuba_sample_count(&c.ty, spp);
                if rounded != spp {
                    warnings.push(format!(
                        "{}: warning: sample_count {spp} is rounded up to {rounded}, as Mitsuba's {} rounds it",
                        c.loc, c.ty
                    ));
                    spp = rounded;
                }
            }
            _ => return Err(SceneError::at(&c.loc, format!("unexpected {} inside a sensor", c.describe()))),
        }
    }
    if spp < 1 || spp > u32::MAX as i64 {
        return Err(SceneError::at(&o.loc, format!("sample_count must be between 1 and 2^32 − 1, found {spp}")));
    }
    let fov = match (o.float_opt("fov")?, o.string_opt("focal_length")?) {
        (Some(f), _) => f,
        (None, fl) => {
            // Mitsuba: a focal length on 35 mm film, measured along the diagonal.
            let (s, loc) = fl.unwrap_or(("50mm".into(), o.loc.clone()));
            let mm: f32 = s
                .trim_end_matches("mm")
                .parse()
                .map_err(|_| SceneError::at(&loc, format!("focal_length \"{s}\" is not like \"50mm\"")))?;
            if mm <= 0.0 {
                return Err(SceneError::at(&loc, "focal_length must be positive"));
            }
            let diag = (36.0f32 * 36.0 + 24.0 * 24.0).sqrt();
            return finish_camera(
                o,
                2.0 * (diag / (2.0 * mm)).atan().to_degrees(),
                Some(FovAxis::Diagonal),
                width,
                height,
                filter,
                spp,
                seed,
                sampler,
            );
        }
    };
    finish_camera(o, fov, None, width, height, filter, spp, seed, sampler)
}

/// The sample count Mitsuba 3's sampler of type `ty` renders when asked for `n` (measured on
/// Mitsuba 3.9.1): `ldsampler` a power of 4 (at least 4), `stratified` a square,
/// `multijitter` ⌊√n⌋ × ⌈n / ⌊√n⌋⌉, `orthogonal` the square of a prime; others n.
fn mitsuba_sample_count(ty: &str, n: i64) -> i64 {
    if !(1..=1 << 31).contains(&n) {
        return n; // Refused below.
    }
    let isqrt = |n: i64| {
        let mut r = (n as f64).sqrt() as i64;
        while r * r > n {
            r -= 1;
        }
        while (r + 1) * (r + 1) <= n {
            r += 1;
        }
        r
    };
    let square_at_least = |n: i64| {
        let r = isqrt(n);
        if r * r == n {
            r
        } else {
            r + 1
        }
    };
    match ty {
        "ldsampler" => {
            let mut m = 4;
            while m < n {
                m *= 4;
            }
            m
        }
        "stratified" => square_at_least(n).pow(2),
        "multijitter" => {
            let rx = isqrt(n).max(1);
            rx * ((n + rx - 1) / rx)
        }
        "orthogonal" => {
            let is_prime = |p: i64| p >= 2 && (2..).take_while(|d| d * d <= p).all(|d| p % d != 0);
            let mut p = square_at_least(n).max(2);
            while !is_prime(p) {
                p += 1;
            }
            p * p
        }
        _ => n,
    }
}

#[allow(clippy::too_many_arguments)]
fn finish_camera(
    o: &Object,
    fov: f32,
    axis_override: Option<FovAxis>,
    width: i64,
    height: i64,
    filter: Filter,
    spp: i64,
    seed: i64,
    sampler: SamplerKind,
) -> Result<SensorParts> {
    if !(fov > 0.0 && fov < 180.0) {
        return Err(SceneError::at(&o.loc_of("fov"), format!("fov must be in (0, 180) degrees, found {fov}")));
    }
    let axis = match o.string_opt("fov_axis")? {
        None => FovAxis::X,
        Some((s, loc)) => match s.as_str() {
            "x" => FovAxis::X,
            "y" => FovAxis::Y,
            "smaller" => FovAxis::Smaller,
            "larger" => FovAxis::Larger,
            "diagonal" => FovAxis::Diagonal,
            _ => {
                return Err(SceneError::at(
                    &loc,
                    format!("fov_axis \"{s}\" is not one of x, y, smaller, larger, diagonal"),
                ))
            }
        },
    };
    let axis = axis_override.unwrap_or(axis);
    // A pinhole has no focus: 0.x files (and thinlens habits) set it anyway.
    o.touch("focus_distance");
    let near = o.float("near_clip", 1e-2)?;
    let far = o.float("far_clip", 1e4)?;
    if !(near > 0.0 && far > near) {
        return Err(SceneError::at(&o.loc, format!("need 0 < near_clip < far_clip, found {near} and {far}")));
    }
    let to_world = o.transform("to_world")?;
    if !to_world.is_finite() || Transform::new(to_world).inv.is_nan() {
        return Err(SceneError::at(&o.loc_of("to_world"), "the sensor's to_world is singular"));
    }
    let camera = Camera::new(to_world, fov, axis, near, far, width as u32, height as u32);
    Ok((camera, filter, spp as u32, seed as u64, sampler))
}

/// A shape with its BSDF and emitter (None: skipped, see the warnings), and warnings.
type ShapeParts = (Option<(Shape, Material, Option<Color>)>, Vec<String>);

fn build_shape(o: &Object, index: usize, cache: &ImageCache) -> Result<ShapeParts> {
    let m = o.transform("to_world")?;
    let xf = Transform::new(m);
    if !m.is_finite() || !xf.inv.is_finite() {
        return Err(SceneError::at(&o.loc_of("to_world"), format!("{}: to_world is singular", o.describe())));
    }
    let flip_normals = o.bool("flip_normals", false)?;
    let mut warnings = Vec::new();
    let mut rect = None;
    let mut axes = None;
    let geom = match o.ty.as_str() {
        "sphere" => {
            let c = o.point_opt("center")?.unwrap_or(Vec3::ZERO);
            let r = o.float("radius", 1.0)?;
            if r <= 0.0 {
                return Err(SceneError::at(&o.loc_of("radius"), "sphere radius must be positive"));
            }
            let sx = m.x_axis.truncate().length();
            let sy = m.y_axis.truncate().length();
            let sz = m.z_axis.truncate().length();
            // Equal axis lengths and orthogonal axes: a similarity (a shear would make an
            // ellipsoid, as would unequal scales; an instance of a group may do either).
            let rot = crate::math::Mat3::from_mat4(m) * (1.0 / sx);
            let orthogonal = (rot.transpose() * rot).abs_diff_eq(crate::math::Mat3::IDENTITY, 1e-4);
            if (sx - sy).abs() > 1e-4 * sx || (sx - sz).abs() > 1e-4 * sx || !orthogonal {
                return Err(SceneError::at(
                    &o.loc_of("to_world"),
                    "a sphere's to_world must scale uniformly, without shear (no ellipsoids; an instance of a \
                     shapegroup holding the sphere may stretch it)",
                ));
            }
            axes = rotation_of(&m, sx).map(Box::new);
            ShapeGeom::Sphere(Sphere { center: m.transform_point3(c), radius: r * sx })
        }
        "rectangle" | "cube" | "disk" | "cylinder" => {
            let mut mesh = match o.ty.as_str() {
                "rectangle" => rectangle(),
                "cube" => cube(),
                "cylinder" => cylinder(o, 512)?,
                _ => disk(256),
            };
            // Mitsuba transforms these shapes' normals with to_world; a mirroring transform
            // must not turn them inside out, so the winding follows the transformed normal.
            if xf.swaps_handedness() {
                for t in mesh.indices.iter_mut() {
                    t.swap(1, 2);
                }
            }
            // Flat shapes take their faces' normals; the cylinder keeps its smooth ones.
            transform_mesh(&mut mesh, &xf, o.ty != "cylinder");
            if o.ty == "rectangle" {
                let p = &mesh.positions;
                let (c, ex, ey) = (p[0], p[1] - p[0], p[3] - p[0]);
                // Sheared rectangles are parallelograms: those stay on area sampling.
                if ex.dot(ey).abs() <= 1e-5 * ex.length() * ey.length() {
                    rect = Some([c, ex, ey]);
                }
            }
            ShapeGeom::Mesh(mesh)
        }
        "obj" | "ply" | "serialized" => {
            let (fname, loc) = o
                .string_opt("filename")?
                .ok_or_else(|| SceneError::at(&o.loc, format!("{} needs a 'filename'", o.describe())))?;
            let path = o.resolve(&fname);
            if !path.is_file() {
                return Err(SceneError::at(&loc, format!("mesh file '{}' does not exist", path.display())));
            }
            let key = match o.ty.as_str() {
                "obj" => o.bool("flip_tex_coords", true)? as i64,
                "serialized" => o.int("shape_index", 0)?,
                _ => 0,
            };
            if key < 0 {
                return Err(SceneError::at(&o.loc_of("shape_index"), "shape_index must not be negative"));
            }
            let cached = cache.take_mesh(&path, key);
            let (mut mesh, file_face_normals) = cached
                .unwrap_or_else(|| read_mesh(&path, &o.ty, key))
                .map_err(|e| SceneError::at(&loc, format!("mesh '{}': {e}", path.display())))?;
            let face_normals = o.bool("face_normals", false)? || file_face_normals;
            let dropped = meshio::validate(&mut mesh)
                .map_err(|e| SceneError::at(&loc, format!("mesh '{}': {e}", path.display())))?;
            if dropped > 0 {
                warnings.push(format!(
                    "{loc}: warning: mesh '{}': dropped {dropped} degenerate (zero-area) triangles",
                    path.display()
                ));
            }
            if mesh.indices.is_empty() {
                // Mitsuba skips such a mesh; so does roulette (the whole shape, with its emitter).
                warnings.push(format!(
                    "{loc}: warning: mesh '{}' has no non-degenerate triangles; the shape is skipped",
                    path.display()
                ));
                o.touch_all();
                return Ok((None, warnings));
            }
            if face_normals {
                mesh.normals.clear();
            } else if mesh.normals.is_empty() {
                mesh.compute_vertex_normals();
            }
            transform_mesh(&mut mesh, &xf, face_normals);
            ShapeGeom::Mesh(mesh)
        }
        "sdfgrid" => {
            let (fname, loc) = o.string_opt("filename")?.ok_or_else(|| {
                SceneError::at(&o.loc, "sdfgrid needs a 'filename' (a Mitsuba .vol grid; 'grid' is Python-only)")
            })?;
            let path = o.resolve(&fname);
            let bytes = std::fs::read(&path)
                .map_err(|e| SceneError::at(&loc, format!("SDF grid '{}': {e}", path.display())))?;
            let (res, data) = crate::geometry::sdfgrid::read_vol(&bytes)
                .map_err(|e| SceneError::at(&loc, format!("SDF grid '{}': {e}", path.display())))?;
            let normals = o.string_opt("normals")?.map(|(v, _)| v);
            let smooth = match normals.as_deref().unwrap_or("smooth") {
                "smooth" => true,
                "analytic" => false,
                other => {
                    return Err(SceneError::at(
                        &o.loc_of("normals"),
                        format!("normals=\"{other}\": expected \"smooth\" or \"analytic\""),
                    ))
                }
            };
            // Mitsuba's flag for differentiable rendering; the image does not depend on it.
            o.touch("watertight");
            let grid = crate::geometry::sdfgrid::SdfGrid::new(res, data, xf, smooth)
                .map_err(|e| SceneError::at(&loc, format!("SDF grid '{}': {e}", path.display())))?;
            ShapeGeom::SdfGrid(std::sync::Arc::new(grid))
        }
        _ => return Err(unsupported(o, "obj, ply, serialized, sphere, rectangle, cube, disk, cylinder, sdfgrid")),
    };
    // Mitsuba's sdfgrid does not read flip_normals: neither does roulette's (it says so).
    let flip_normals = if o.ty == "sdfgrid" && flip_normals {
        warnings.push(format!(
            "{}: warning: flip_normals has no effect on an sdfgrid (Mitsuba's ignores it too)",
            o.loc_of("flip_normals")
        ));
        false
    } else {
        flip_normals
    };
    if matches!(o.ty.as_str(), "rectangle" | "cube" | "disk" | "sphere" | "cylinder") {
        o.touch("face_normals");
    }
    let mut bsdf = None;
    let mut emitter = None;
    let mut media = crate::geometry::shape::ShapeMedia { interior: None, exterior: None };
    for (c, given_name) in o.children.iter().zip(&o.child_names) {
        match c.tag.as_str() {
            "medium" => {
                let which = given_name.clone().or_else(|| c.name.clone()).unwrap_or_default();
                let slot = match which.as_str() {
                    "interior" => &mut media.interior,
                    "exterior" => &mut media.exterior,
                    _ => {
                        return Err(SceneError::at(
                            &c.loc,
                            format!("a shape's {} needs name=\"interior\" or name=\"exterior\"", c.describe()),
                        ))
                    }
                };
                if slot.is_some() {
                    return Err(SceneError::at(&c.loc, format!("a shape can have only one {which} medium")));
                }
                *slot = Some(build_medium(c)?);
            }
            "bsdf" => {
                if bsdf.is_some() {
                    return Err(SceneError::at(&c.loc, "a shape can have only one bsdf"));
                }
                bsdf = Some(build_bsdf(c, cache, &mut warnings)?);
            }
            "emitter" => {
                if c.ty != "area" {
                    return Err(SceneError::at(
                        &c.loc,
                        format!("{} cannot be attached to a shape (only area)", c.describe()),
                    ));
                }
                if emitter.is_some() {
                    return Err(SceneError::at(&c.loc, "a shape can have only one emitter"));
                }
                if o.ty == "sdfgrid" {
                    return Err(SceneError::at(&c.loc, "an sdfgrid cannot emit light (as in Mitsuba)"));
                }
                emitter = Some(non_negative(c, "radiance", c.color("radiance", Color::ONE)?)?);
            }
            _ => return Err(SceneError::at(&c.loc, format!("unexpected {} inside a shape", c.describe()))),
        }
    }
    // Mitsuba's default: diffuse 0.5, or a black diffuse (no reflection) on an emitter.
    let default_reflectance = if emitter.is_some() { 0.0 } else { 0.5 };
    let bsdf = bsdf.unwrap_or_else(|| {
        Material::constant(Bsdf::single(Bxdf::Diffuse(Diffuse { reflectance: Color::splat(default_reflectance) })))
    });
    let name = o.id.clone().unwrap_or_else(|| format!("shape #{index}"));
    let medium = (media.interior.is_some() || media.exterior.is_some()).then_some(media);
    let shape = Shape { geom, material: 0, light: None, flip_normals, name, rect, axes, medium };
    Ok((Some((shape, bsdf, emitter)), warnings))
}

/// Mitsuba's `homogeneous` medium, as far as roulette renders media: purely absorbing
/// (`albedo` 0), so that a path through it is attenuated by Beer–Lambert's exp(−σt·d) and
/// nothing scatters (what Mitsuba's `volpath` computes in expectation for such a medium).
/// Returns σt·scale.
fn build_medium(o: &Object) -> Result<Color> {
    if o.ty != "homogeneous" {
        return Err(unsupported(o, "homogeneous (absorbing only)"));
    }
    let albedo = o.color("albedo", Color::splat(0.75))?;
    if albedo != Color::ZERO {
        return Err(SceneError::at(
            &o.loc_of("albedo"),
            format!("{}: roulette renders absorbing media only (albedo 0), found albedo {albedo}", o.describe()),
        ));
    }
    let sigma_t = o.color("sigma_t", Color::ONE)?;
    let scale = o.float("scale", 1.0)?;
    let s = sigma_t * scale;
    if !(s.is_finite() && s.min_element() >= 0.0) {
        return Err(SceneError::at(
            &o.loc_of("sigma_t"),
            format!("sigma_t × scale must be finite and non-negative, found {s}"),
        ));
    }
    // Sampling options of Mitsuba's volpath, and a phase function, mean nothing without scattering.
    for ignored in ["sample_emitters", "has_spectral_extinction"] {
        o.touch(ignored);
    }
    for c in &o.children {
        if c.tag == "phase" {
            c.touch_all();
        } else {
            return Err(SceneError::at(&c.loc, format!("unexpected {} inside a homogeneous medium", c.describe())));
        }
    }
    Ok(s)
}

fn transform_mesh(mesh: &mut TriangleMesh, xf: &Transform, face_normals: bool) {
    for p in mesh.positions.iter_mut() {
        *p = xf.point(*p);
    }
    if face_normals {
        mesh.normals.clear();
    }
    for n in mesh.normals.iter_mut() {
        *n = xf.normal(*n).normalize_or_zero();
    }
}

fn rectangle() -> TriangleMesh {
    TriangleMesh {
        positions: vec![
            Vec3::new(-1.0, -1.0, 0.0),
            Vec3::new(1.0, -1.0, 0.0),
            Vec3::new(1.0, 1.0, 0.0),
            Vec3::new(-1.0, 1.0, 0.0),
        ],
        normals: vec![],
        indices: vec![[0, 1, 2], [0, 2, 3]],
        // Mitsuba's rectangle: uv = (local x, local y) mapped from [−1, 1]² to [0, 1]².
        uvs: vec![Vec2::new(0.0, 0.0), Vec2::new(1.0, 0.0), Vec2::new(1.0, 1.0), Vec2::new(0.0, 1.0)],
    }
}

/// Mitsuba 3's cube, vertex for vertex: [−1, 1]³, four vertices per face with their uv, two
/// triangles per face (the table is what Mitsuba 3.9.1's `cube` holds).
fn cube() -> TriangleMesh {
    #[rustfmt::skip]
    const P: [[f32; 3]; 24] = [
        [1., -1., -1.], [1., -1., 1.], [-1., -1., 1.], [-1., -1., -1.],
        [1., 1., -1.], [-1., 1., -1.], [-1., 1., 1.], [1., 1., 1.],
        [1., -1., -1.], [1., 1., -1.], [1., 1., 1.], [1., -1., 1.],
        [1., -1., 1.], [1., 1., 1.], [-1., 1., 1.], [-1., -1., 1.],
        [-1., -1., 1.], [-1., 1., 1.], [-1., 1., -1.], [-1., -1., -1.],
        [1., 1., -1.], [1., -1., -1.], [-1., -1., -1.], [-1., 1., -1.],
    ];
    const UV: [[f32; 2]; 4] = [[0., 1.], [1., 1.], [1., 0.], [0., 0.]];
    let mut m = TriangleMesh::default();
    for (i, p) in P.iter().enumerate() {
        m.positions.push(Vec3::from(*p));
        m.uvs.push(Vec2::from(UV[i % 4]));
    }
    for f in 0..6u32 {
        let b = 4 * f;
        m.indices.push([b, b + 1, b + 2]);
        m.indices.push([b + 3, b, b + 2]);
    }
    m
}

/// Mitsuba's `cylinder` (`p0` (0, 0, 0), `p1` (0, 0, 1), `radius` 1; open, normals outward)
/// in object space, before `to_world`: `n` flat segments around the axis with the exact
/// normals at their edges (smooth shading) and Mitsuba's uv (φ/2π in the frame Mitsuba builds
/// around p1 − p0, and the fraction along the axis). The chord's sagitta is r(1 − cos π/n).
fn cylinder(o: &Object, n: u32) -> Result<TriangleMesh> {
    let p0 = o.point_opt("p0")?.unwrap_or(Vec3::ZERO);
    let p1 = o.point_opt("p1")?.unwrap_or(Vec3::Z);
    let r = o.float("radius", 1.0)?;
    let axis = p1 - p0;
    let len = axis.length();
    if !(r > 0.0 && r.is_finite()) {
        return Err(SceneError::at(&o.loc_of("radius"), "cylinder radius must be positive"));
    }
    if !(len > 0.0 && len.is_finite()) {
        return Err(SceneError::at(&o.loc_of("p1"), "a cylinder needs p0 and p1 apart"));
    }
    let f = crate::math::Frame::from_normal(axis / len);
    let mut m = TriangleMesh::default();
    for i in 0..=n {
        let phi = 2.0 * std::f32::consts::PI * i as f32 / n as f32;
        let radial = f.s * phi.cos() + f.t * phi.sin();
        for v in [0.0f32, 1.0] {
            m.positions.push(p0 + radial * r + axis * v);
            m.normals.push(radial);
            m.uvs.push(Vec2::new(i as f32 / n as f32, v));
        }
    }
    for i in 0..n {
        let (a, b) = (2 * i, 2 * i + 2);
        // Counter-clockwise seen from outside.
        m.indices.push([a, b, b + 1]);
        m.indices.push([a, b + 1, a + 1]);
    }
    Ok(m)
}

/// The unit disk in z = 0 facing +z, as a fan of `n` triangles.
fn disk(n: u32) -> TriangleMesh {
    // uv = (r, φ/2π) as Mitsuba's disk, interpolated over each triangle of the fan: each
    // triangle has its own centre vertex, at the angle of its middle (one shared centre at
    // v = 0 would scale v by r: a spiral), and the seam's rim vertex repeats at v = 1. v errs
    // by at most half a triangle's angle (1/2n of a turn) near the centre, r by 1 − cos(π/n).
    let mut m = TriangleMesh::default();
    for i in 0..=n {
        let a = 2.0 * std::f32::consts::PI * (i % n) as f32 / n as f32;
        m.positions.push(Vec3::new(a.cos(), a.sin(), 0.0));
        m.uvs.push(Vec2::new(1.0, i as f32 / n as f32));
    }
    for i in 0..n {
        m.positions.push(Vec3::ZERO);
        m.uvs.push(Vec2::new(0.0, (i as f32 + 0.5) / n as f32));
        m.indices.push([n + 1 + i, i, i + 1]);
    }
    m
}

fn color_or(o: &Object, name: &str, d: f32) -> Result<Color> {
    non_negative(o, name, o.color(name, Color::splat(d))?)
}

fn ior(o: &Object, name: &str, default: f32) -> Result<f32> {
    let loc = o.loc_of(name);
    match o.string_opt(name) {
        Ok(Some((s, loc))) => named_ior(&s)
            .ok_or_else(|| SceneError::at(&loc, format!("unknown index of refraction name \"{s}\" for '{name}'"))),
        Ok(None) => Ok(default),
        // Not a string: a number.
        Err(_) => {
            let v = o.float(name, default)?;
            if v <= 0.0 {
                return Err(SceneError::at(&loc, format!("'{name}' must be positive")));
            }
            Ok(v)
        }
    }
}

/// Decoded images, shared by every texture that names the same file the same way (so that a
/// scene loads each image once).
#[derive(Default)]
pub struct ImageCache {
    images: RefCell<HashMap<(PathBuf, bool), Arc<Image>>>,
    /// Mesh files decoded ahead of the build, by (path, obj flip_tex_coords or serialized
    /// shape_index).
    /// With the number of shapes that will ask for each (the last one takes it).
    #[allow(clippy::type_complexity)]
    meshes: RefCell<HashMap<(PathBuf, i64), (usize, std::result::Result<(TriangleMesh, bool), String>)>>,
}

impl ImageCache {
    fn get(&self, path: &Path, raw: bool, loc: &super::error::Loc) -> Result<Arc<Image>> {
        let key = (path.to_path_buf(), raw);
        if let Some(img) = self.images.borrow().get(&key) {
            return Ok(img.clone());
        }
        if !path.is_file() {
            return Err(SceneError::at(loc, format!("image file '{}' does not exist", path.display())));
        }
        let img = Arc::new(crate::texture::load::load(path, raw).map_err(|e| SceneError::at(loc, e))?);
        self.images.borrow_mut().insert(key, img.clone());
        Ok(img)
    }

    /// Decodes, in parallel, every image that the scene's bitmaps and environment maps name
    /// (what the sequential build will then find here). Failures are left for the build to
    /// report with their location.
    fn prefetch(&self, root: &Object) {
        fn walk(o: &Object, out: &mut Vec<(PathBuf, bool)>) {
            let image = (o.tag == "texture" && o.ty == "bitmap") || (o.tag == "emitter" && o.ty == "envmap");
            if image && o.has("filename") {
                if let Ok(Some((f, _))) = o.string_opt("filename") {
                    let raw = o.tag == "texture"
                        && (o.bool("raw", false).unwrap_or(false) || o.float_opt("gamma").ok().flatten() == Some(1.0));
                    out.push((o.resolve(&f), raw));
                }
            }
            for c in &o.children {
                walk(c, out);
            }
        }
        // Mesh files, keyed as `load_mesh` looks them up.
        fn walk_meshes(o: &Object, out: &mut Vec<(PathBuf, String, i64)>) {
            if o.tag == "shape" && matches!(o.ty.as_str(), "obj" | "ply" | "serialized") {
                if let Ok(Some((f, _))) = o.string_opt("filename") {
                    let key = match o.ty.as_str() {
                        "obj" => o.bool("flip_tex_coords", true).unwrap_or(true) as i64,
                        "serialized" => o.int("shape_index", 0).unwrap_or(0),
                        _ => 0,
                    };
                    out.push((o.resolve(&f), o.ty.clone(), key));
                }
            }
            for c in &o.children {
                walk_meshes(c, out);
            }
        }
        let mut meshes = Vec::new();
        walk_meshes(root, &mut meshes);
        meshes.sort();
        let mut uses: HashMap<(PathBuf, i64), usize> = HashMap::new();
        for (p, _, k) in &meshes {
            *uses.entry((p.clone(), *k)).or_default() += 1;
        }
        meshes.dedup();
        let loaded: Vec<_> = {
            use rayon::prelude::*;
            meshes
                .into_par_iter()
                .filter(|(p, _, _)| p.is_file())
                .map(|(p, ty, key)| {
                    let m = read_mesh(&p, &ty, key);
                    let n = uses[&(p.clone(), key)];
                    ((p, key), (n, m))
                })
                .collect()
        };
        self.meshes.borrow_mut().extend(loaded);
        let mut wanted = Vec::new();
        walk(root, &mut wanted);
        wanted.sort();
        wanted.dedup();
        use rayon::prelude::*;
        let decoded: Vec<_> = wanted
            .into_par_iter()
            .filter(|(p, _)| p.is_file())
            .filter_map(|(p, raw)| crate::texture::load::load(&p, raw).ok().map(|img| ((p, raw), Arc::new(img))))
            .collect();
        self.images.borrow_mut().extend(decoded);
    }

    /// A prefetched mesh: a copy while other shapes will ask for it, else the mesh itself.
    fn take_mesh(&self, path: &Path, key: i64) -> Option<std::result::Result<(TriangleMesh, bool), String>> {
        let mut meshes = self.meshes.borrow_mut();
        let k = (path.to_path_buf(), key);
        let (n, m) = meshes.get_mut(&k)?;
        if *n > 1 {
            *n -= 1;
            return Some(m.clone());
        }
        meshes.remove(&k).map(|(_, m)| m)
    }

    /// Bytes of decoded texels held.
    pub fn bytes(&self) -> usize {
        self.images.borrow().values().map(|i| i.bytes()).sum()
    }
}

/// Reads a mesh file: OBJ (`key`: flip_tex_coords), PLY, or shape `key` of a serialized file;
/// with whether the file asks for face normals.
fn read_mesh(path: &Path, ty: &str, key: i64) -> std::result::Result<(TriangleMesh, bool), String> {
    match ty {
        "obj" => meshio::load_obj(path, key != 0).map(|m| (m, false)),
        "ply" => meshio::load_ply(path).map(|m| (m, false)),
        _ => {
            if key < 0 {
                return Err("shape_index must not be negative".into());
            }
            meshio::load_serialized(path, key as usize)
        }
    }
}

/// The `to_uv` of a texture (Mitsuba 0.x's `uscale` and friends are refused, not guessed).
fn to_uv(o: &Object) -> Result<UvTransform> {
    for old in ["uoffset", "voffset", "uscale", "vscale"] {
        if o.has(old) {
            return Err(SceneError::at(
                &o.loc_of(old),
                format!("'{old}' (Mitsuba 0.x) is not upgraded; write a <transform name=\"to_uv\"> instead"),
            ));
        }
    }
    let m = o.transform("to_uv")?;
    if !m.is_finite() {
        return Err(SceneError::at(&o.loc_of("to_uv"), "to_uv is not finite"));
    }
    Ok(UvTransform::from_mat4(&m))
}

/// A `<texture>`: `bitmap` or `checkerboard`, with Mitsuba 3's parameters and defaults.
fn build_texture(o: &Object, cache: &ImageCache, warnings: &mut Vec<String>) -> Result<Texture> {
    match o.ty.as_str() {
        "bitmap" => {
            let (fname, loc) = o
                .string_opt("filename")?
                .ok_or_else(|| SceneError::at(&o.loc, format!("{} needs a 'filename'", o.describe())))?;
            let mut raw = o.bool("raw", false)?;
            // Mitsuba 0.x: gamma 1 is linear data (3.x's raw); −1 or 2.2 the sRGB default.
            if let Some(g) = o.float_opt("gamma")? {
                if g == 1.0 {
                    raw = true;
                } else if g != -1.0 && (g - 2.2).abs() > 1e-6 {
                    return Err(SceneError::at(
                        &o.loc_of("gamma"),
                        format!("bitmap gamma {g} is not supported (1 = raw, −1 or 2.2 = sRGB)"),
                    ));
                }
            }
            let filter = match o.string_opt("filter_type")? {
                None => FilterType::Bilinear,
                Some((f, floc)) => match f.as_str() {
                    "bilinear" => FilterType::Bilinear,
                    "nearest" => FilterType::Nearest,
                    // Mitsuba 0.x's mipmapped filters (3.x rejects them): the closest 3.x filter.
                    "trilinear" | "ewa" => {
                        warnings.push(format!(
                            "{floc}: warning: filter_type \"{f}\" (Mitsuba 0.x) is rendered as bilinear"
                        ));
                        FilterType::Bilinear
                    }
                    _ => {
                        return Err(SceneError::at(
                            &floc,
                            format!("filter_type \"{f}\" is not one of bilinear, nearest"),
                        ))
                    }
                },
            };
            let wrap = match o.string_opt("wrap_mode")? {
                None => WrapMode::Repeat,
                Some((w, wloc)) => match w.as_str() {
                    "repeat" => WrapMode::Repeat,
                    "mirror" => WrapMode::Mirror,
                    "clamp" => WrapMode::Clamp,
                    _ => {
                        return Err(SceneError::at(
                            &wloc,
                            format!("wrap_mode \"{w}\" is not one of repeat, mirror, clamp"),
                        ))
                    }
                },
            };
            let image = cache.get(&o.resolve(&fname), raw, &loc)?;
            Ok(Texture::bitmap(image, filter, wrap, to_uv(o)?))
        }
        "checkerboard" => Ok(Texture::Checkerboard {
            color0: color_or(o, "color0", 0.4)?,
            color1: color_or(o, "color1", 0.2)?,
            to_uv: to_uv(o)?,
        }),
        _ => Err(unsupported(o, "bitmap, checkerboard")),
    }
}

/// The textures nested in (or referenced by) a BSDF, by the parameter name they bind.
fn nested_textures(
    o: &Object,
    cache: &ImageCache,
    warnings: &mut Vec<String>,
) -> Result<Vec<(String, Texture, super::error::Loc)>> {
    let mut out = Vec::new();
    for (c, name) in o.children.iter().zip(&o.child_names) {
        if c.tag != "texture" {
            continue;
        }
        // A bumpmap's one texture may go unnamed (Mitsuba takes it whatever its name).
        let unnamed = (o.ty == "bumpmap").then(|| "height".to_string());
        let name = name.clone().or_else(|| c.name.clone()).or(unnamed).ok_or_else(|| {
            SceneError::at(
                &c.loc,
                format!("{} inside {} needs a name (the parameter it sets)", c.describe(), o.describe()),
            )
        })?;
        if o.has(&name) {
            return Err(SceneError::at(&c.loc, format!("'{name}' is given both as a value and as a texture")));
        }
        out.push((name, build_texture(c, cache, warnings)?, c.loc.clone()));
    }
    Ok(out)
}

/// The parameter a texture named `name` drives on a BSDF of type `ty`.
fn tex_param(ty: &str, name: &str) -> Option<TexParam> {
    Some(match (ty, name) {
        ("diffuse" | "roughdiffuse", "reflectance")
        | ("plastic" | "roughplastic" | "roughdiffuse" | "phong", "diffuse_reflectance") => TexParam::Reflectance,
        ("roughdiffuse", "alpha") => TexParam::Alpha,
        (
            "conductor" | "roughconductor" | "plastic" | "roughplastic" | "dielectric" | "roughdielectric"
            | "thindielectric",
            "specular_reflectance",
        ) => TexParam::SpecularReflectance,
        ("dielectric" | "roughdielectric" | "thindielectric", "specular_transmittance") => {
            TexParam::SpecularTransmittance
        }
        ("roughconductor" | "roughdielectric", "alpha") => TexParam::Alpha,
        ("roughconductor" | "roughdielectric", "alpha_u") => TexParam::AlphaU,
        ("roughconductor" | "roughdielectric", "alpha_v") => TexParam::AlphaV,
        ("principled", "base_color") => TexParam::Reflectance,
        ("principled", name) => PRINCIPLED_SCALARS.iter().find(|p| p.0 == name)?.1,
        _ => return None,
    })
}

/// A BSDF model and the textures that drive its parameters.
type BxdfParts = (Bxdf, Vec<(TexParam, Texture)>);

/// The BSDF models `build_bxdf` builds (wrappers are built by `build_bsdf`).
const BXDF_TYPES: &[&str] = &[
    "diffuse",
    "roughdiffuse",
    "phong",
    "conductor",
    "roughconductor",
    "plastic",
    "roughplastic",
    "dielectric",
    "roughdielectric",
    "thindielectric",
    "principled",
];

/// The principled BSDF's scalar parameters: name, texture binding, default, has-flag.
const PRINCIPLED_SCALARS: &[(&str, TexParam, f32, u16)] = {
    use crate::bsdf::principled::has;
    &[
        ("roughness", TexParam::Roughness, 0.5, 0),
        ("anisotropic", TexParam::Anisotropic, 0.0, has::ANISOTROPIC),
        ("metallic", TexParam::Metallic, 0.0, has::METALLIC),
        ("spec_trans", TexParam::SpecTrans, 0.0, has::SPEC_TRANS),
        ("spec_tint", TexParam::SpecTint, 0.0, has::SPEC_TINT),
        ("sheen", TexParam::Sheen, 0.0, has::SHEEN),
        ("sheen_tint", TexParam::SheenTint, 0.0, has::SHEEN_TINT),
        ("flatness", TexParam::Flatness, 0.0, has::FLATNESS),
        ("clearcoat", TexParam::Clearcoat, 0.0, has::CLEARCOAT),
        ("clearcoat_gloss", TexParam::ClearcoatGloss, 0.0, 0),
    ]
};

/// Mitsuba 3's `principled`: every parameter a float or a texture but `eta` and `specular`
/// (floats; at most one of them), the three sampling rates. A feature is on when it is
/// textured or non-zero, as in Mitsuba.
fn build_principled(o: &Object, textured: &[&str], mean_of: &dyn Fn(&str) -> Option<Color>) -> Result<Principled> {
    let mut v = [0f32; 10];
    let mut flags = 0u16;
    for (k, &(name, _, default, flag)) in PRINCIPLED_SCALARS.iter().enumerate() {
        v[k] = if textured.contains(&name) {
            flags |= flag;
            mean_of(name).map_or(default, |c| c.x)
        } else {
            let x = o.float(name, default)?;
            if !(x.is_finite() && (0.0..=1.0).contains(&x)) {
                return Err(SceneError::at(&o.loc_of(name), format!("principled {name} must be in [0, 1], found {x}")));
            }
            if x != 0.0 {
                flags |= flag;
            }
            x
        };
    }
    let st = flags & crate::bsdf::principled::has::SPEC_TRANS != 0;
    let eta = match (o.float_opt("eta")?, o.has("specular")) {
        (Some(_), true) => {
            return Err(SceneError::at(&o.loc_of("specular"), "principled: give eta or specular, not both"));
        }
        (Some(e), false) => {
            if !(e.is_finite() && e > 0.0) {
                return Err(SceneError::at(&o.loc_of("eta"), format!("principled eta must be positive, found {e}")));
            }
            if st && e == 1.0 {
                1.001
            } else {
                e
            }
        }
        (None, _) => {
            let s = o.float("specular", 0.5)?;
            if !(s.is_finite() && (0.0..12.5).contains(&s)) {
                return Err(SceneError::at(
                    &o.loc_of("specular"),
                    format!("principled specular must be in [0, 12.5) (0.08·specular is the reflectance at normal incidence), found {s}"),
                ));
            }
            let s = if st && s == 0.0 { 1e-3 } else { s };
            2.0 / (1.0 - (0.08 * s).sqrt()) - 1.0
        }
    };
    let rate = |name: &str| -> Result<f32> {
        let r = o.float(name, 1.0)?;
        if !(r.is_finite() && r >= 0.0) {
            return Err(SceneError::at(
                &o.loc_of(name),
                format!("principled {name} must be a non-negative number, found {r}"),
            ));
        }
        Ok(r)
    };
    Ok(Principled {
        base_color: match mean_of("base_color") {
            Some(m) => m,
            None => color_or(o, "base_color", 0.5)?,
        },
        roughness: v[0],
        anisotropic: v[1],
        metallic: v[2],
        spec_trans: v[3],
        spec_tint: v[4],
        sheen: v[5],
        sheen_tint: v[6],
        flatness: v[7],
        clearcoat: v[8],
        clearcoat_gloss: v[9],
        eta,
        rate_spec: rate("main_specular_sampling_rate")?,
        rate_clearcoat: rate("clearcoat_sampling_rate")?,
        rate_diffuse: rate("diffuse_reflectance_sampling_rate")?,
        has: flags,
    })
}

fn build_bxdf(o: &Object, cache: &ImageCache, warnings: &mut Vec<String>) -> Result<BxdfParts> {
    // An unsupported type is said so before its parameters are looked at.
    if !BXDF_TYPES.contains(&o.ty.as_str()) {
        return Err(unsupported(
            o,
            "diffuse, roughdiffuse, phong, conductor, roughconductor, plastic, roughplastic, dielectric, roughdielectric, thindielectric, principled, twosided, mask, normalmap, bumpmap, blendbsdf",
        ));
    }
    let textures = nested_textures(o, cache, warnings)?;
    let mut bound = Vec::new();
    for (name, tex, loc) in &textures {
        let param = tex_param(&o.ty, name).ok_or_else(|| {
            SceneError::at(loc, format!("{} takes no texture for '{name}' (give a value)", o.describe()))
        })?;
        bound.push((name.clone(), param, tex.clone()));
    }
    // A textured colour stands at its mean in the model built once (what the plastics' lobe
    // choice reads, as in Mitsuba); every hit then sets the texture's value.
    let mean_of = |name: &str| bound.iter().find(|b| b.0 == name).map(|b| Color::splat(b.2.mean()));
    let color_or = |o: &Object, name: &str, d: f32| -> Result<Color> {
        match mean_of(name) {
            Some(m) => Ok(m),
            None => color_or(o, name, d),
        }
    };
    let textured: Vec<&str> = bound.iter().map(|b| b.0.as_str()).collect();
    let microfacet = |o: &Object| microfacet(o, &textured);
    let bxdf = match o.ty.as_str() {
        "diffuse" => Bxdf::Diffuse(Diffuse { reflectance: color_or(o, "reflectance", 0.5)? }),
        "roughdiffuse" => {
            // Mitsuba 0.6 (3.x has no roughdiffuse): `reflectance` or `diffuse_reflectance`.
            let name = if o.has("diffuse_reflectance") || textured.contains(&"diffuse_reflectance") {
                "diffuse_reflectance"
            } else {
                "reflectance"
            };
            let alpha = if textured.contains(&"alpha") { 0.2 } else { o.float("alpha", 0.2)? };
            if !(alpha.is_finite() && alpha >= 0.0) {
                return Err(SceneError::at(&o.loc_of("alpha"), format!("roughness must be a non-negative number, found {alpha}")));
            }
            Bxdf::RoughDiffuse(RoughDiffuse {
                reflectance: color_or(o, name, 0.5)?,
                alpha,
                fast_approx: o.bool("use_fast_approx", false)?,
            })
        }
        "conductor" => Bxdf::Conductor(Conductor {
            specular_reflectance: color_or(o, "specular_reflectance", 1.0)?,
            eta_k: conductor_ior(o)?,
        }),
        "roughconductor" => Bxdf::RoughConductor(RoughConductor {
            distr: microfacet(o)?,
            eta_k: conductor_ior(o)?,
            specular_reflectance: color_or(o, "specular_reflectance", 1.0)?,
        }),
        "plastic" => {
            let int = ior(o, "int_ior", 1.49)?;
            let ext = ior(o, "ext_ior", 1.000277)?;
            Bxdf::Plastic(Plastic::new(
                int / ext,
                color_or(o, "diffuse_reflectance", 0.5)?,
                color_or(o, "specular_reflectance", 1.0)?,
                o.bool("nonlinear", false)?,
            ))
        }
        "roughplastic" => {
            let distr = microfacet(o)?;
            if distr.alpha_u != distr.alpha_v {
                return Err(SceneError::at(
                    &o.loc,
                    "roughplastic is isotropic (as in Mitsuba): give alpha, not alpha_u/alpha_v",
                ));
            }
            let int = ior(o, "int_ior", 1.49)?;
            let ext = ior(o, "ext_ior", 1.000277)?;
            Bxdf::RoughPlastic(RoughPlastic::new(
                distr,
                int / ext,
                color_or(o, "diffuse_reflectance", 0.5)?,
                color_or(o, "specular_reflectance", 1.0)?,
                o.bool("nonlinear", false)?,
            ))
        }
        "phong" => {
            // Mitsuba 0.6 (3.x has no phong).
            let n = o.float("exponent", 30.0)?;
            if !(n.is_finite() && n >= 0.0) {
                return Err(SceneError::at(&o.loc_of("exponent"), format!("exponent must be a non-negative number, found {n}")));
            }
            Bxdf::Phong(Phong::new(color_or(o, "diffuse_reflectance", 0.5)?, color_or(o, "specular_reflectance", 0.2)?, n))
        }
        "roughdielectric" => {
            let int = ior(o, "int_ior", 1.5046)?;
            let ext = ior(o, "ext_ior", 1.000277)?;
            Bxdf::RoughDielectric(RoughDielectric::new(
                microfacet(o)?,
                int / ext,
                color_or(o, "specular_reflectance", 1.0)?,
                color_or(o, "specular_transmittance", 1.0)?,
            ))
        }
        "dielectric" | "thindielectric" => {
            let int = ior(o, "int_ior", 1.5046)?;
            let ext = ior(o, "ext_ior", 1.000277)?;
            let specular_reflectance = color_or(o, "specular_reflectance", 1.0)?;
            let specular_transmittance = color_or(o, "specular_transmittance", 1.0)?;
            if o.ty == "dielectric" {
                Bxdf::Dielectric(Dielectric { eta: int / ext, specular_reflectance, specular_transmittance })
            } else {
                Bxdf::ThinDielectric(ThinDielectric { eta: int / ext, specular_reflectance, specular_transmittance })
            }
        }
        "principled" => Bxdf::Principled(build_principled(o, &textured, &mean_of)?),
        _ => {
            return Err(unsupported(
                o,
                "diffuse, roughdiffuse, phong, conductor, roughconductor, plastic, roughplastic, dielectric, roughdielectric, thindielectric, principled, twosided, mask, normalmap, bumpmap, blendbsdf",
            ))
        }
    };
    let mut check = bxdf;
    for (name, param, _) in &bound {
        if !check.set_param(*param, Color::ONE) {
            return Err(SceneError::at(&o.loc, format!("{} takes no texture for '{name}'", o.describe())));
        }
    }
    Ok((bxdf, bound.into_iter().map(|(_, p, t)| (p, t)).collect()))
}

/// A conductor's complex index of refraction, as Mitsuba reads it: a named `material` (its
/// RGB values, see `bsdf::conductors`), or `eta`/`k` (defaults 0 and 1), or with neither
/// (`material="none"`, the default) a Fresnel factor of exactly 1 (None).
fn conductor_ior(o: &Object) -> Result<Option<(Color, Color)>> {
    // Mitsuba 0.x's `extEta` (the outside medium's index; 3.x rejects it): the conductor's
    // relative index is (eta + ik) / ext_eta, as 0.x computes it.
    let ext = o.float("ext_eta", 1.0)?;
    if !(ext.is_finite() && ext > 0.0) {
        return Err(SceneError::at(&o.loc_of("ext_eta"), format!("ext_eta must be positive, found {ext}")));
    }
    Ok(conductor_ior_abs(o)?.map(|(eta, k)| (eta / ext, k / ext)))
}

fn conductor_ior_abs(o: &Object) -> Result<Option<(Color, Color)>> {
    let material = o.string_opt("material")?;
    let explicit = o.has("eta") || o.has("k");
    match material {
        Some((m, loc)) if m != "none" => {
            if explicit {
                return Err(SceneError::at(
                    &loc,
                    format!("{}: give either a material or eta and k, not both", o.describe()),
                ));
            }
            let (eta, k) = named_conductor(&m).ok_or_else(|| {
                SceneError::at(
                    &loc,
                    format!("unknown conductor material \"{m}\" (known: {})", conductor_names().join(", ")),
                )
            })?;
            Ok(Some((Color::from(eta), Color::from(k))))
        }
        _ if explicit => {
            let (eta, k) = (o.color("eta", Color::ZERO)?, o.color("k", Color::ONE)?);
            if eta.min_element() < 0.0 || k.min_element() < 0.0 {
                return Err(SceneError::at(&o.loc_of("eta"), "a conductor's eta and k must not be negative"));
            }
            Ok(Some((eta, k)))
        }
        _ => Ok(None),
    }
}

/// A microfacet distribution with Mitsuba's parameters and defaults (Beckmann, α = 0.1,
/// visible-normal sampling).
fn microfacet(o: &Object, textured: &[&str]) -> Result<Microfacet> {
    let has = |n: &str| o.has(n) || textured.contains(&n);
    let distribution = match o.string_opt("distribution")? {
        None => Distribution::Beckmann,
        Some((d, loc)) => match d.as_str() {
            "beckmann" => Distribution::Beckmann,
            "ggx" => Distribution::Ggx,
            _ => return Err(SceneError::at(&loc, format!("distribution \"{d}\" is not one of beckmann, ggx"))),
        },
    };
    let (au, av) = match (has("alpha"), has("alpha_u"), has("alpha_v")) {
        (false, true, true) => (o.float("alpha_u", 0.1)?, o.float("alpha_v", 0.1)?),
        (_, false, false) => {
            let a = o.float("alpha", 0.1)?;
            (a, a)
        }
        _ => {
            return Err(SceneError::at(
                &o.loc,
                format!("{}: give either alpha, or both alpha_u and alpha_v", o.describe()),
            ))
        }
    };
    for (name, a) in [("alpha", au), ("alpha_v", av)] {
        if !(a.is_finite() && a >= 0.0) {
            return Err(SceneError::at(&o.loc_of(name), format!("roughness must be a non-negative number, found {a}")));
        }
    }
    Ok(Microfacet::new(distribution, au, av, o.bool("sample_visible", true)?))
}

fn build_bsdf(o: &Object, cache: &ImageCache, warnings: &mut Vec<String>) -> Result<Material> {
    let bind = |side: Side, t: Vec<(TexParam, Texture)>| {
        t.into_iter().map(move |(param, texture)| TexBinding { side, param, texture })
    };
    if o.ty == "mask" {
        return build_mask(o, cache, warnings);
    }
    if o.ty == "normalmap" || o.ty == "bumpmap" {
        return build_normalmap(o, cache, warnings);
    }
    if o.ty == "blendbsdf" {
        return build_blend(o, cache, warnings);
    }
    if o.ty != "twosided" {
        if !o.children.is_empty() && o.children.iter().any(|c| c.tag == "bsdf") {
            return Err(SceneError::at(&o.loc, format!("{} cannot contain a nested bsdf", o.describe())));
        }
        let (b, t) = build_bxdf(o, cache, warnings)?;
        return Ok(Material {
            bsdf: Bsdf::single(b),
            textures: bind(Side::Front, t).collect(),
            ..Material::constant(Bsdf::single(b))
        });
    }
    let nested: Vec<&Rc<Object>> = o.children.iter().filter(|c| c.tag == "bsdf").collect();
    let mut make = |c: &Object| -> Result<BxdfParts> {
        if matches!(c.ty.as_str(), "twosided" | "mask" | "normalmap" | "bumpmap" | "blendbsdf") {
            return Err(SceneError::at(
                &c.loc,
                format!("a twosided bsdf cannot contain a {} (put a mask around the twosided)", c.ty),
            ));
        }
        let b = build_bxdf(c, cache, warnings)?;
        if matches!(b.0, Bxdf::Dielectric(_) | Bxdf::RoughDielectric(_) | Bxdf::ThinDielectric(_)) {
            return Err(SceneError::at(&c.loc, "twosided cannot wrap a dielectric (it is two-sided already)"));
        }
        if let Bxdf::Principled(p) = &b.0 {
            if p.has & crate::bsdf::principled::has::SPEC_TRANS != 0 {
                return Err(SceneError::at(
                    &c.loc,
                    "twosided cannot wrap a principled bsdf with spec_trans (it transmits; Mitsuba refuses it too)",
                ));
            }
        }
        Ok(b)
    };
    match nested.as_slice() {
        [one] => {
            let (b, t) = make(one)?;
            Ok(Material {
                bsdf: Bsdf::two_sided(b, b),
                textures: bind(Side::Both, t).collect(),
                ..Material::constant(Bsdf::single(b))
            })
        }
        [front, back] => {
            let (f, tf) = make(front)?;
            let (b, tb) = make(back)?;
            Ok(Material {
                bsdf: Bsdf::two_sided(f, b),
                textures: bind(Side::Front, tf).chain(bind(Side::Back, tb)).collect(),
                opacity: None,
                perturb: None,
                blend: None,
            })
        }
        _ => Err(SceneError::at(&o.loc, "twosided needs one or two nested bsdfs")),
    }
}

/// Mitsuba's `blendbsdf`: `weight` (a float or a texture, default 0.5) and two nested BSDFs
/// (the second shown with probability weight).
fn build_blend(o: &Object, cache: &ImageCache, warnings: &mut Vec<String>) -> Result<Material> {
    let nested: Vec<&Rc<Object>> = o.children.iter().filter(|c| c.tag == "bsdf").collect();
    let [a, b] = nested.as_slice() else {
        return Err(SceneError::at(&o.loc, "a blendbsdf needs exactly two nested bsdfs"));
    };
    let first = build_bsdf(a, cache, warnings)?;
    let second = build_bsdf(b, cache, warnings)?;
    let textures = nested_textures(o, cache, warnings)?;
    let (weight, weight_texture) = match textures.as_slice() {
        [] => {
            let w = o.float("weight", 0.5)?;
            if !(0.0..=1.0).contains(&w) {
                return Err(SceneError::at(&o.loc_of("weight"), format!("weight must be in [0, 1], found {w}")));
            }
            (w, None)
        }
        [(name, tex, _)] if name == "weight" => (0.5, Some(tex.clone())),
        [(name, _, loc), ..] => {
            return Err(SceneError::at(loc, format!("a blendbsdf takes a texture only for 'weight', not '{name}'")))
        }
    };
    Ok(Material {
        blend: Some(Box::new(crate::bsdf::Blend { first: first.clone(), second, weight, weight_texture })),
        ..first
    })
}

/// Mitsuba's `normalmap` (a texture named `normalmap`: tangent-space normals, usually a raw
/// bitmap) and `bumpmap` (one texture of any name: a height field, times `scale`), over one
/// nested BSDF, with `flip_invalid_normals` and `use_shadowing_function` (both true).
fn build_normalmap(o: &Object, cache: &ImageCache, warnings: &mut Vec<String>) -> Result<Material> {
    let nested: Vec<&Rc<Object>> = o.children.iter().filter(|c| c.tag == "bsdf").collect();
    let [inner] = nested.as_slice() else {
        return Err(SceneError::at(&o.loc, format!("a {} needs exactly one nested bsdf", o.ty)));
    };
    if matches!(inner.ty.as_str(), "normalmap" | "bumpmap" | "blendbsdf") {
        return Err(SceneError::at(
            &inner.loc,
            format!("a {} cannot contain a {} (blend perturbed bsdfs instead)", o.ty, inner.ty),
        ));
    }
    let mut m = build_bsdf(inner, cache, warnings)?;
    let textures = nested_textures(o, cache, warnings)?;
    let kind = match (o.ty.as_str(), textures.as_slice()) {
        ("normalmap", [(name, tex, _)]) if name == "normalmap" => crate::bsdf::PerturbKind::Normal(tex.clone()),
        ("normalmap", _) => {
            return Err(SceneError::at(&o.loc, "a normalmap needs one texture named 'normalmap'"));
        }
        (_, [(_, tex, _)]) => {
            let scale = o.float("scale", 1.0)?;
            if !scale.is_finite() {
                return Err(SceneError::at(&o.loc_of("scale"), "bumpmap scale must be finite"));
            }
            crate::bsdf::PerturbKind::Bump { texture: tex.clone(), scale }
        }
        _ => return Err(SceneError::at(&o.loc, "a bumpmap needs exactly one nested texture (the height field)")),
    };
    m.perturb = Some(crate::bsdf::Perturbation {
        kind,
        flip_invalid: o.bool("flip_invalid_normals", true)?,
        shadowing: o.bool("use_shadowing_function", true)?,
    });
    Ok(m)
}

/// Mitsuba's `mask`: `opacity` (a float or a texture, default 0.5) over one nested BSDF.
fn build_mask(o: &Object, cache: &ImageCache, warnings: &mut Vec<String>) -> Result<Material> {
    let nested: Vec<&Rc<Object>> = o.children.iter().filter(|c| c.tag == "bsdf").collect();
    let [inner] = nested.as_slice() else {
        return Err(SceneError::at(&o.loc, "a mask needs exactly one nested bsdf"));
    };
    if inner.ty == "mask" {
        return Err(SceneError::at(&inner.loc, "a mask cannot contain another mask"));
    }
    if inner.ty == "normalmap" || inner.ty == "bumpmap" {
        return Err(SceneError::at(&inner.loc, format!("put the mask inside the {}, not the other way", inner.ty)));
    }
    if inner.ty == "blendbsdf" {
        return Err(SceneError::at(&inner.loc, "a mask over a blendbsdf is not supported: blend two masks instead"));
    }
    let mut m = build_bsdf(inner, cache, warnings)?;
    let textures = nested_textures(o, cache, warnings)?;
    match textures.as_slice() {
        [] => {
            let a = o.float("opacity", 0.5)?;
            if !(0.0..=1.0).contains(&a) {
                return Err(SceneError::at(&o.loc_of("opacity"), format!("opacity must be in [0, 1], found {a}")));
            }
            m.bsdf.opacity = a;
        }
        [(name, tex, _)] if name == "opacity" => {
            // Below 1 somewhere: the model built once is flagged as masked (per hit it is
            // the texture's value).
            m.bsdf.opacity = 0.5;
            m.opacity = Some(tex.clone());
        }
        [(name, _, loc), ..] => {
            return Err(SceneError::at(loc, format!("a mask takes a texture only for 'opacity', not '{name}'")))
        }
    }
    Ok(m)
}

/// Checks a samples-per-pixel count given from outside a scene file.
pub fn check_spp(spp: u64) -> std::result::Result<u32, String> {
    if spp == 0 {
        return Err("samples per pixel must be at least 1".into());
    }
    u32::try_from(spp).map_err(|_| format!("{spp} samples per pixel is too many (at most {})", u32::MAX))
}
