//! Mitsuba 3 XML, parsed into a neutral tree of objects and properties (as Mitsuba does),
//! with `<default>` parameters, `$name` substitution, `<include>`, `id` and `<ref>` resolved
//! here. Nothing about plugins is known at this stage; `build.rs` turns the tree into a scene
//! and every property that nobody read is reported with its location.

use super::error::{Loc, Result, SceneError};
use super::spectrum::{spectrum_to_rgb, uniform_to_rgb, SpectrumKind};
use crate::math::{Mat4, Vec3};
use std::cell::Cell;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::rc::Rc;
use std::sync::Arc;

#[derive(Clone, Debug)]
pub enum Value {
    Int(i64),
    Float(f64),
    Bool(bool),
    Str(String),
    Rgb(Vec3),
    /// `<spectrum>` as wavelength:value pairs (nm, increasing).
    Spectrum(Vec<(f64, f64)>),
    /// `<spectrum>` with one value: converted by where it is used.
    UniformSpectrum(f64),
    Point(Vec3),
    Vector(Vec3),
    Transform(Mat4),
}

impl Value {
    pub fn kind(&self) -> &'static str {
        match self {
            Value::Int(_) => "integer",
            Value::Float(_) => "float",
            Value::Bool(_) => "boolean",
            Value::Str(_) => "string",
            Value::Rgb(_) => "rgb",
            Value::Spectrum(_) => "spectrum",
            Value::UniformSpectrum(_) => "spectrum",
            Value::Point(_) => "point",
            Value::Vector(_) => "vector",
            Value::Transform(_) => "transform",
        }
    }
}

#[derive(Clone, Debug)]
pub struct Prop {
    pub name: String,
    pub value: Value,
    pub loc: Loc,
    pub used: Cell<bool>,
}

/// A plugin instance: `<shape type="obj" id="..">` with its properties and nested objects.
#[derive(Clone, Debug)]
pub struct Object {
    pub tag: String,
    pub ty: String,
    pub id: Option<String>,
    /// The `name` attribute of a nested object (e.g. twosided's `bsdf`), if any.
    pub name: Option<String>,
    /// The parameter that gave the `type` (`type="$integrator"`), for error messages.
    pub ty_param: Option<String>,
    pub loc: Loc,
    pub props: Vec<Prop>,
    pub children: Vec<Rc<Object>>,
    /// The name each child is bound to, in the same order as `children`: a nested object's
    /// `name` attribute, or a `<ref name="…" id="…"/>`'s (the referenced object keeps its own).
    pub child_names: Vec<Option<String>>,
    /// Directory of the file it came from, for relative mesh paths.
    pub dir: PathBuf,
    /// The document's search path (`<path>` entries, then the root scene's folder), shared by
    /// all its objects; see [`Object::resolve`].
    pub search: SearchPath,
}

/// Folders where files named by a scene are looked for, after the naming file's own folder.
pub type SearchPath = Rc<std::cell::RefCell<Vec<PathBuf>>>;

impl Object {
    /// A file this object names: an absolute path as it is; else the first that exists of the
    /// object's own folder, the `<path>` folders (the last declared first) and the root scene's
    /// folder, as Mitsuba's file resolver looks; else the own-folder path (for the error).
    pub fn resolve(&self, name: &str) -> PathBuf {
        let own = self.dir.join(name);
        if Path::new(name).is_absolute() || own.exists() {
            return own;
        }
        self.search.borrow().iter().map(|d| d.join(name)).find(|p| p.exists()).unwrap_or(own)
    }

    pub fn describe(&self) -> String {
        format!("<{} type=\"{}\">", self.tag, self.ty)
    }

    fn find(&self, name: &str) -> Option<&Prop> {
        self.props.iter().rev().find(|p| p.name == name)
    }

    pub fn has(&self, name: &str) -> bool {
        self.find(name).is_some()
    }

    /// Marks a property as read without interpreting it (formats we accept and ignore).
    /// Marks this object's properties and those of its nested objects as read (for objects
    /// that are knowingly ignored).
    pub fn touch_all(&self) {
        for p in &self.props {
            p.used.set(true);
        }
        for c in &self.children {
            c.touch_all();
        }
    }

    pub fn touch(&self, name: &str) {
        if let Some(p) = self.find(name) {
            p.used.set(true);
        }
    }

    fn get(&self, name: &str) -> Option<&Prop> {
        let p = self.find(name)?;
        p.used.set(true);
        Some(p)
    }

    fn wrong(&self, p: &Prop, want: &str) -> SceneError {
        SceneError::at(
            &p.loc,
            format!("property '{}' of {} must be {want}, found {}", p.name, self.describe(), p.value.kind()),
        )
    }

    pub fn float(&self, name: &str, default: f32) -> Result<f32> {
        Ok(self.float_opt(name)?.unwrap_or(default))
    }

    pub fn float_opt(&self, name: &str) -> Result<Option<f32>> {
        match self.get(name) {
            None => Ok(None),
            Some(p) => match p.value {
                Value::Float(v) | Value::UniformSpectrum(v) => Ok(Some(v as f32)),
                Value::Int(v) => Ok(Some(v as f32)),
                _ => Err(self.wrong(p, "a float")),
            },
        }
    }

    pub fn int(&self, name: &str, default: i64) -> Result<i64> {
        match self.get(name) {
            None => Ok(default),
            Some(p) => match p.value {
                Value::Int(v) => Ok(v),
                _ => Err(self.wrong(p, "an integer")),
            },
        }
    }

    pub fn bool(&self, name: &str, default: bool) -> Result<bool> {
        match self.get(name) {
            None => Ok(default),
            Some(p) => match p.value {
                Value::Bool(v) => Ok(v),
                _ => Err(self.wrong(p, "a boolean")),
            },
        }
    }

    pub fn string_opt(&self, name: &str) -> Result<Option<(String, Loc)>> {
        match self.get(name) {
            None => Ok(None),
            Some(p) => match &p.value {
                Value::Str(v) => Ok(Some((v.clone(), p.loc.clone()))),
                _ => Err(self.wrong(p, "a string")),
            },
        }
    }

    /// An rgb colour, or a float meaning grey.
    pub fn color_opt(&self, name: &str) -> Result<Option<Vec3>> {
        match self.get(name) {
            None => Ok(None),
            Some(p) => match &p.value {
                Value::Rgb(v) => Ok(Some(*v)),
                Value::Float(v) => Ok(Some(Vec3::splat(*v as f32))),
                Value::Int(v) => Ok(Some(Vec3::splat(*v as f32))),
                Value::Spectrum(s) => Ok(Some(spectrum_to_rgb(s, self.spectrum_kind(name)))),
                Value::UniformSpectrum(c) => Ok(Some(uniform_to_rgb(*c, self.spectrum_kind(name)))),
                _ => Err(self.wrong(p, "an rgb colour or a float")),
            },
        }
    }

    /// How a `<spectrum>` property of this object converts to RGB (as Mitsuba decides it: by
    /// the element it sits in and its name).
    fn spectrum_kind(&self, name: &str) -> SpectrumKind {
        if self.tag == "emitter" {
            SpectrumKind::Emission
        } else if matches!(name, "eta" | "k" | "int_ior" | "ext_ior") {
            SpectrumKind::Ior
        } else {
            SpectrumKind::Reflectance
        }
    }

    pub fn color(&self, name: &str, default: Vec3) -> Result<Vec3> {
        Ok(self.color_opt(name)?.unwrap_or(default))
    }

    pub fn point_opt(&self, name: &str) -> Result<Option<Vec3>> {
        match self.get(name) {
            None => Ok(None),
            Some(p) => match p.value {
                Value::Point(v) | Value::Vector(v) => Ok(Some(v)),
                _ => Err(self.wrong(p, "a point")),
            },
        }
    }

    pub fn transform(&self, name: &str) -> Result<Mat4> {
        match self.get(name) {
            None => Ok(Mat4::IDENTITY),
            Some(p) => match p.value {
                Value::Transform(m) => Ok(m),
                _ => Err(self.wrong(p, "a transform")),
            },
        }
    }

    pub fn loc_of(&self, name: &str) -> Loc {
        self.find(name).map(|p| p.loc.clone()).unwrap_or_else(|| self.loc.clone())
    }

    /// A hash of what this object describes: tags, types, properties (after `$name`
    /// substitution and includes) and the bytes of every mesh file it names. Two loads hash
    /// equal exactly when they would build the same scene; `roulette study` keys its cached
    /// references by it. Locations and comments do not count.
    pub fn content_hash(&self) -> u64 {
        let mut h = crate::hash::Fnv64::new();
        self.hash_into(&mut h);
        h.finish()
    }

    fn hash_into(&self, h: &mut crate::hash::Fnv64) {
        for s in [&self.tag, &self.ty] {
            h.write_str(s);
        }
        h.write_str(self.name.as_deref().unwrap_or(""));
        for p in &self.props {
            h.write_str(&p.name);
            h.write_str(&format!("{:?}", p.value));
            if p.name == "filename" {
                if let Value::Str(f) = &p.value {
                    match std::fs::read(self.resolve(f)) {
                        Ok(bytes) => h.write(&bytes),
                        Err(_) => h.write_str("<unreadable>"),
                    }
                }
            }
        }
        h.write_u64(self.children.len() as u64);
        for (c, name) in self.children.iter().zip(&self.child_names) {
            h.write_str(name.as_deref().unwrap_or(""));
            c.hash_into(h);
        }
    }

    /// Every property nobody read, in this object and below (each shared object once).
    pub fn unused(self: &Rc<Self>, out: &mut Vec<String>, seen: &mut Vec<*const Object>) {
        let ptr = Rc::as_ptr(self);
        if seen.contains(&ptr) {
            return;
        }
        seen.push(ptr);
        for p in &self.props {
            if !p.used.get() {
                out.push(format!("{}: warning: property '{}' of {} was not used", p.loc, p.name, self.describe()));
            }
        }
        for c in &self.children {
            c.unused(out, seen);
        }
    }
}

/// The parsed file: the `<scene>` object with its children.
pub struct Document {
    pub root: Rc<Object>,
    /// What the parse itself has to say (e.g. a rotation axis that is not unit length).
    pub warnings: Vec<String>,
    /// The parameters some `$name` of the file (or of a file it includes) referred to.
    pub used: std::collections::BTreeSet<String>,
}

struct Parser<'p> {
    params: HashMap<String, String>,
    ids: HashMap<String, Rc<Object>>,
    /// Parameters given on the command line (they beat `<default>`).
    fixed: &'p HashMap<String, String>,
    depth: usize,
    /// The file being parsed is a Mitsuba 0.x/1.x one (`version` < 2.0.0): names are upgraded
    /// as Mitsuba 3 upgrades them (camelCase → snake_case, and the exceptions of
    /// [`upgrade_name`]).
    upgrade: bool,
    search: SearchPath,
    warnings: std::cell::RefCell<Vec<String>>,
    used: std::cell::RefCell<std::collections::BTreeSet<String>>,
}

/// Mitsuba 3's rule for names in files older than 2.0.0: at each lower→upper case boundary an
/// underscore, and the run of capitals lowercased (`toWorld` → `to_world`, `intIOR` →
/// `int_ior`, `maxDepth` → `max_depth`).
pub fn camel_to_snake(name: &str) -> String {
    let c: Vec<char> = name.chars().collect();
    let mut out = String::with_capacity(name.len() + 4);
    let mut i = 0;
    while i < c.len() {
        if i > 0 && c[i - 1].is_ascii_lowercase() && c[i].is_ascii_uppercase() {
            out.push('_');
            while i < c.len() && c[i].is_ascii_uppercase() {
                out.push(c[i].to_ascii_lowercase());
                i += 1;
            }
            continue;
        }
        out.push(c[i]);
        i += 1;
    }
    out
}

/// A property name of an old file as Mitsuba 3 reads it, in an object of plugin type `ty`.
fn upgrade_name(name: &str, ty: &str) -> String {
    let n = camel_to_snake(name);
    if ty == "diffuse" && n == "diffuse_reflectance" {
        return "reflectance".into();
    }
    n
}

/// Parses a `version` attribute "a.b.c" into (a, b, c).
fn parse_version(v: &str) -> Option<(u32, u32, u32)> {
    let p: Vec<u32> = v.trim().split('.').map(|x| x.parse().ok()).collect::<Option<_>>()?;
    match p.as_slice() {
        [a, b, c] => Some((*a, *b, *c)),
        _ => None,
    }
}

/// Parses XML text. `file` names the source in messages; `dir` resolves relative paths.
pub fn parse_str(text: &str, file: &str, dir: &Path, params: &HashMap<String, String>) -> Result<Document> {
    let search: SearchPath = Rc::new(std::cell::RefCell::new(vec![dir.to_path_buf()]));
    let mut p = Parser {
        params: params.clone(),
        ids: HashMap::new(),
        fixed: params,
        depth: 0,
        upgrade: false,
        search,
        warnings: Default::default(),
        used: Default::default(),
    };
    let root = p.parse_doc(text, file, dir)?;
    // References to objects declared later (Mitsuba resolves them after the parse too).
    let root = resolve_refs(&root, &p.ids, &mut HashMap::new(), &mut Vec::new())?;
    Ok(Document { root, warnings: p.warnings.into_inner(), used: p.used.into_inner() })
}

/// Tag of the placeholder a `<ref>` to a not-yet-declared id leaves in the tree.
const FORWARD_REF: &str = "ref";

/// Replaces forward-reference placeholders by their objects, rebuilding only the objects that
/// contain one (each once: `memo`), and rejects unknown ids and reference cycles.
fn resolve_refs(
    o: &Rc<Object>,
    ids: &HashMap<String, Rc<Object>>,
    memo: &mut HashMap<*const Object, Rc<Object>>,
    stack: &mut Vec<*const Object>,
) -> Result<Rc<Object>> {
    if o.tag == FORWARD_REF {
        let id = o.id.clone().unwrap_or_default();
        let target = ids
            .get(&id)
            .ok_or_else(|| SceneError::at(&o.loc, format!("<ref id=\"{id}\"> refers to no declared object")))?;
        return resolve_refs(target, ids, memo, stack);
    }
    let key = Rc::as_ptr(o);
    if let Some(r) = memo.get(&key) {
        return Ok(r.clone());
    }
    if stack.contains(&key) {
        return Err(SceneError::at(&o.loc, format!("{} refers back to itself (a reference cycle)", o.describe())));
    }
    stack.push(key);
    let mut children = Vec::with_capacity(o.children.len());
    let mut changed = false;
    for c in &o.children {
        let r = resolve_refs(c, ids, memo, stack)?;
        changed |= !Rc::ptr_eq(&r, c);
        children.push(r);
    }
    stack.pop();
    let r = if changed { Rc::new(Object { children, ..(**o).clone() }) } else { o.clone() };
    memo.insert(key, r.clone());
    Ok(r)
}

pub fn parse_file(path: &Path, params: &HashMap<String, String>) -> Result<Document> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| SceneError::Msg(format!("{}: cannot read scene file: {e}", path.display())))?;
    let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
    parse_str(&text, &path.display().to_string(), &dir, params)
}

const PROPERTY_TAGS: &[&str] =
    &["integer", "float", "boolean", "string", "rgb", "srgb", "spectrum", "point", "vector", "transform"];
const OBJECT_TAGS: &[&str] = &[
    "integrator",
    "sensor",
    "sampler",
    "film",
    "rfilter",
    "shape",
    "bsdf",
    "emitter",
    "texture",
    "medium",
    "phase",
    "volume",
];

impl Parser<'_> {
    fn parse_doc(&mut self, text: &str, file: &str, dir: &Path) -> Result<Rc<Object>> {
        let file: Arc<str> = Arc::from(file);
        let doc = roxmltree::Document::parse(text).map_err(|e| {
            let pos = e.pos();
            SceneError::at(&Loc { file: file.clone(), line: pos.row, col: pos.col }, format!("malformed XML: {e}"))
        })?;
        let root = doc.root_element();
        let loc = loc_of(&doc, &root, &file);
        if root.tag_name().name() != "scene" {
            return Err(SceneError::at(
                &loc,
                format!("the root element must be <scene>, found <{}>", root.tag_name().name()),
            ));
        }
        // Each file is read by its own version (an included file by its own root's).
        let old = match root.attribute("version") {
            None => false,
            Some(v) => match parse_version(v) {
                Some((major, _, _)) => major < 2,
                None => {
                    return Err(SceneError::at(&loc, format!("version \"{v}\" is not of the form MAJOR.MINOR.PATCH")))
                }
            },
        };
        let saved = std::mem::replace(&mut self.upgrade, old);
        let mut scene = Object {
            tag: "scene".into(),
            ty: "scene".into(),
            ty_param: None,
            id: None,
            name: None,
            loc,
            props: Vec::new(),
            children: Vec::new(),
            child_names: Vec::new(),
            dir: dir.to_path_buf(),
            search: self.search.clone(),
        };
        let r = self.parse_children(&doc, root, &file, dir, &mut scene);
        self.upgrade = saved;
        r?;
        Ok(Rc::new(scene))
    }

    fn attr(
        &self,
        doc: &roxmltree::Document,
        n: &roxmltree::Node,
        file: &Arc<str>,
        key: &str,
    ) -> Result<Option<String>> {
        match n.attribute(key) {
            None => Ok(None),
            Some(v) => self.substitute(v, &loc_of(doc, n, file)).map(Some),
        }
    }

    fn req_attr(&self, doc: &roxmltree::Document, n: &roxmltree::Node, file: &Arc<str>, key: &str) -> Result<String> {
        self.attr(doc, n, file, key)?.ok_or_else(|| {
            SceneError::at(&loc_of(doc, n, file), format!("<{}> needs a '{key}' attribute", n.tag_name().name()))
        })
    }

    /// Replaces `$name` with its parameter value.
    fn substitute(&self, s: &str, loc: &Loc) -> Result<String> {
        if !s.contains('$') {
            return Ok(s.to_string());
        }
        let mut out = String::new();
        let mut chars = s.char_indices().peekable();
        while let Some((i, c)) = chars.next() {
            if c != '$' {
                out.push(c);
                continue;
            }
            let start = i + 1;
            let mut end = start;
            while let Some(&(j, c2)) = chars.peek() {
                if c2.is_ascii_alphanumeric() || c2 == '_' {
                    end = j + c2.len_utf8();
                    chars.next();
                } else {
                    break;
                }
            }
            let name = &s[start..end];
            if name.is_empty() {
                out.push('$');
                continue;
            }
            match self.params.get(name) {
                Some(v) => {
                    out.push_str(v);
                    if !self.used.borrow().contains(name) {
                        self.used.borrow_mut().insert(name.to_string());
                    }
                }
                None => {
                    return Err(SceneError::at(
                        loc,
                        format!("parameter ${name} has no value: add <default name=\"{name}\" value=\"...\"/> or pass -D {name}=VALUE"),
                    ))
                }
            }
        }
        Ok(out)
    }

    fn parse_children(
        &mut self,
        doc: &roxmltree::Document,
        node: roxmltree::Node,
        file: &Arc<str>,
        dir: &Path,
        obj: &mut Object,
    ) -> Result<()> {
        for child in node.children().filter(|c| c.is_element()) {
            let tag = child.tag_name().name();
            let loc = loc_of(doc, &child, file);
            match tag {
                "default" => {
                    if obj.tag != "scene" {
                        return Err(SceneError::at(&loc, "<default> is only allowed directly inside <scene>"));
                    }
                    let name = self.req_attr(doc, &child, file, "name")?;
                    let value = self.req_attr(doc, &child, file, "value")?;
                    if !self.fixed.contains_key(&name) {
                        self.params.insert(name, value);
                    }
                }
                "include" => {
                    if obj.tag != "scene" {
                        return Err(SceneError::at(&loc, "<include> is only allowed directly inside <scene>"));
                    }
                    let fname = self.req_attr(doc, &child, file, "filename")?;
                    // Relative to the including file, then the search path.
                    let own = dir.join(&fname);
                    let path = if own.exists() {
                        own
                    } else {
                        self.search.borrow().iter().map(|d| d.join(&fname)).find(|p| p.exists()).unwrap_or(own)
                    };
                    if self.depth > 16 {
                        return Err(SceneError::at(&loc, "<include> nested more than 16 deep (a cycle?)"));
                    }
                    let text = std::fs::read_to_string(&path).map_err(|e| {
                        SceneError::at(&loc, format!("cannot read included file '{}': {e}", path.display()))
                    })?;
                    let sub_dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
                    self.depth += 1;
                    let sub = self.parse_doc(&text, &path.display().to_string(), &sub_dir)?;
                    self.depth -= 1;
                    let sub = Rc::try_unwrap(sub).expect("fresh include root has one owner");
                    obj.props.extend(sub.props);
                    obj.children.extend(sub.children);
                    obj.child_names.extend(sub.child_names);
                }
                "path" => {
                    if obj.tag != "scene" {
                        return Err(SceneError::at(&loc, "<path> is only allowed directly inside <scene>"));
                    }
                    let value = self.req_attr(doc, &child, file, "value")?;
                    let folder = dir.join(&value);
                    if !folder.is_dir() {
                        return Err(SceneError::at(
                            &loc,
                            format!("<path>: folder '{}' does not exist", folder.display()),
                        ));
                    }
                    // Later entries are searched first, as Mitsuba prepends them.
                    self.search.borrow_mut().insert(0, folder);
                }
                "ref" => {
                    let id = self.req_attr(doc, &child, file, "id")?;
                    // A later declaration is resolved after the parse (resolve_refs).
                    let target = self.ids.get(&id).cloned().unwrap_or_else(|| {
                        Rc::new(Object {
                            tag: FORWARD_REF.into(),
                            ty: String::new(),
                            ty_param: None,
                            id: Some(id.clone()),
                            name: None,
                            loc: loc.clone(),
                            props: Vec::new(),
                            children: Vec::new(),
                            child_names: Vec::new(),
                            dir: dir.to_path_buf(),
                            search: self.search.clone(),
                        })
                    });
                    obj.children.push(target);
                    let name = self.attr(doc, &child, file, "name")?;
                    obj.child_names.push(if self.upgrade { name.map(|n| camel_to_snake(&n)) } else { name });
                }
                t if PROPERTY_TAGS.contains(&t) => {
                    let mut name = self.req_attr(doc, &child, file, "name")?;
                    if self.upgrade {
                        name = upgrade_name(&name, &obj.ty);
                    }
                    let value = self.parse_value(doc, &child, file, t)?;
                    obj.props.push(Prop { name, value, loc, used: Cell::new(false) });
                }
                t if OBJECT_TAGS.contains(&t) => {
                    let ty = self.req_attr(doc, &child, file, "type")?;
                    let ty_param = child
                        .attribute("type")
                        .and_then(|t| t.strip_prefix('$'))
                        .filter(|p| p.chars().all(|c| c.is_alphanumeric() || c == '_'))
                        .map(str::to_string);
                    let id = self.attr(doc, &child, file, "id")?;
                    let mut name = self.attr(doc, &child, file, "name")?;
                    if self.upgrade {
                        name = name.map(|n| camel_to_snake(&n));
                    }
                    let mut o = Object {
                        tag: t.into(),
                        ty,
                        ty_param,
                        id: id.clone(),
                        name,
                        loc,
                        props: Vec::new(),
                        children: Vec::new(),
                        child_names: Vec::new(),
                        dir: dir.to_path_buf(),
                        search: self.search.clone(),
                    };
                    self.parse_children(doc, child, file, dir, &mut o)?;
                    let o = Rc::new(o);
                    if let Some(id) = id {
                        if self.ids.insert(id.clone(), o.clone()).is_some() {
                            return Err(SceneError::at(&o.loc, format!("id \"{id}\" is declared twice")));
                        }
                    }
                    obj.child_names.push(o.name.clone());
                    obj.children.push(o);
                }
                other => {
                    return Err(SceneError::at(&loc, format!("unknown element <{other}> inside <{}>", obj.tag)));
                }
            }
        }
        Ok(())
    }

    fn parse_value(&self, doc: &roxmltree::Document, n: &roxmltree::Node, file: &Arc<str>, tag: &str) -> Result<Value> {
        let loc = loc_of(doc, n, file);
        let name = n.attribute("name").unwrap_or("");
        let value = |p: &Self| p.req_attr(doc, n, file, "value");
        Ok(match tag {
            "integer" => {
                let v = value(self)?;
                Value::Int(v.trim().parse::<i64>().map_err(|_| {
                    SceneError::at(&loc, format!("integer property '{name}': cannot parse \"{v}\" as an integer"))
                })?)
            }
            "float" => Value::Float(parse_float(&value(self)?, &loc, name)? as f64),
            "boolean" => {
                let v = value(self)?;
                match v.trim().to_ascii_lowercase().as_str() {
                    "true" | "1" => Value::Bool(true),
                    "false" | "0" => Value::Bool(false),
                    _ => {
                        return Err(SceneError::at(
                            &loc,
                            format!("boolean property '{name}': \"{v}\" is not true or false"),
                        ))
                    }
                }
            }
            "string" => Value::Str(value(self)?),
            "rgb" => {
                let v = parse_floats(&value(self)?, &loc, name)?;
                match v.len() {
                    1 => Value::Rgb(Vec3::splat(v[0])),
                    3 => Value::Rgb(Vec3::new(v[0], v[1], v[2])),
                    k => {
                        return Err(SceneError::at(
                            &loc,
                            format!("rgb property '{name}' needs 1 or 3 values, found {k}"),
                        ))
                    }
                }
            }
            "spectrum" => {
                if let Some(f) = self.attr(doc, n, file, "filename")? {
                    // A spectrum file (.spd): "wavelength value" per line, '#' comments.
                    let own = Path::new(&**file).parent().unwrap_or(Path::new(".")).join(&f);
                    let path = if Path::new(&f).is_absolute() || own.exists() {
                        own
                    } else {
                        self.search.borrow().iter().map(|d| d.join(&f)).find(|p| p.exists()).unwrap_or(own)
                    };
                    let text = std::fs::read_to_string(&path).map_err(|e| {
                        SceneError::at(
                            &loc,
                            format!("spectrum property '{name}': cannot read '{}': {e}", path.display()),
                        )
                    })?;
                    let pairs = parse_spd(&text).map_err(|(line, e)| {
                        SceneError::at(&loc, format!("spectrum file '{}', line {line}: {e}", path.display()))
                    })?;
                    return Ok(Value::Spectrum(pairs));
                }
                let v = value(self)?;
                if v.contains(':') {
                    let mut pairs = Vec::new();
                    for tok in v.split(|c: char| c == ',' || c.is_whitespace()).filter(|t| !t.is_empty()) {
                        let bad = || {
                            SceneError::at(&loc, format!("spectrum property '{name}': '{tok}' is not WAVELENGTH:VALUE"))
                        };
                        let (w, x) = tok.split_once(':').ok_or_else(bad)?;
                        let (w, x): (f64, f64) =
                            (w.trim().parse().map_err(|_| bad())?, x.trim().parse().map_err(|_| bad())?);
                        if !(w.is_finite() && x.is_finite()) {
                            return Err(bad());
                        }
                        if pairs.last().is_some_and(|&(p, _): &(f64, f64)| w <= p) {
                            return Err(SceneError::at(
                                &loc,
                                format!(
                                    "spectrum property '{name}': wavelengths must increase ({w} after {})",
                                    pairs.last().map_or(0.0, |p: &(f64, f64)| p.0)
                                ),
                            ));
                        }
                        pairs.push((w, x));
                    }
                    if pairs.is_empty() {
                        return Err(SceneError::at(&loc, format!("spectrum property '{name}' has no values")));
                    }
                    Value::Spectrum(pairs)
                } else {
                    let f = parse_floats(&v, &loc, name)?;
                    if f.len() != 1 {
                        return Err(SceneError::at(
                            &loc,
                            format!("spectrum property '{name}' must be a single value or WAVELENGTH:VALUE pairs"),
                        ));
                    }
                    Value::UniformSpectrum(f[0] as f64)
                }
            }
            // Mitsuba 0.x: an sRGB-encoded colour, "#rrggbb" or three values in [0, 1].
            "srgb" => {
                let v = value(self)?;
                let enc = if let Some(hex) = v.trim().strip_prefix('#') {
                    let ok = hex.len() == 6 && hex.chars().all(|c| c.is_ascii_hexdigit());
                    if !ok {
                        return Err(SceneError::at(&loc, format!("srgb property '{name}': '{v}' is not #rrggbb")));
                    }
                    let byte = |i: usize| u8::from_str_radix(&hex[i..i + 2], 16).unwrap_or(0) as f32 / 255.0;
                    Vec3::new(byte(0), byte(2), byte(4))
                } else {
                    let f = parse_floats(&v, &loc, name)?;
                    match f.len() {
                        1 => Vec3::splat(f[0]),
                        3 => Vec3::new(f[0], f[1], f[2]),
                        k => {
                            return Err(SceneError::at(
                                &loc,
                                format!("srgb property '{name}' needs 3 values, found {k}"),
                            ))
                        }
                    }
                };
                let lin = |c: f32| crate::texture::load::srgb_to_linear(c.clamp(0.0, 1.0));
                Value::Rgb(Vec3::new(lin(enc.x), lin(enc.y), lin(enc.z)))
            }
            "point" | "vector" => {
                let v = if let Some(v) = self.attr(doc, n, file, "value")? {
                    let f = parse_floats(&v, &loc, name)?;
                    match f.len() {
                        1 => Vec3::splat(f[0]),
                        3 => Vec3::new(f[0], f[1], f[2]),
                        k => return Err(SceneError::at(&loc, format!("{tag} '{name}' needs 3 values, found {k}"))),
                    }
                } else {
                    self.xyz(doc, n, file, 0.0)?
                };
                if tag == "point" {
                    Value::Point(v)
                } else {
                    Value::Vector(v)
                }
            }
            "transform" => Value::Transform(self.parse_transform(doc, n, file)?),
            _ => unreachable!("tag list is closed"),
        })
    }

    fn xyz(&self, doc: &roxmltree::Document, n: &roxmltree::Node, file: &Arc<str>, default: f32) -> Result<Vec3> {
        let loc = loc_of(doc, n, file);
        let mut v = Vec3::splat(default);
        for (i, k) in ["x", "y", "z"].iter().enumerate() {
            if let Some(s) = self.attr(doc, n, file, k)? {
                v[i] = parse_float(&s, &loc, k)?;
            }
        }
        Ok(v)
    }

    fn parse_transform(&self, doc: &roxmltree::Document, n: &roxmltree::Node, file: &Arc<str>) -> Result<Mat4> {
        let mut m = Mat4::IDENTITY;
        for c in n.children().filter(|c| c.is_element()) {
            let loc = loc_of(doc, &c, file);
            let tag = c.tag_name().name();
            let three = |s: String, what: &str| -> Result<Vec3> {
                let f = parse_floats(&s, &loc, what)?;
                match f.len() {
                    1 => Ok(Vec3::splat(f[0])),
                    3 => Ok(Vec3::new(f[0], f[1], f[2])),
                    k => Err(SceneError::at(&loc, format!("<{tag}> needs 1 or 3 values, found {k}"))),
                }
            };
            let op = match tag {
                "translate" => {
                    let v = match self.attr(doc, &c, file, "value")? {
                        Some(s) => three(s, "translate")?,
                        None => self.xyz(doc, &c, file, 0.0)?,
                    };
                    Mat4::from_translation(v)
                }
                "scale" => {
                    let v = match self.attr(doc, &c, file, "value")? {
                        Some(s) => three(s, "scale")?,
                        None => self.xyz(doc, &c, file, 1.0)?,
                    };
                    Mat4::from_scale(v)
                }
                "rotate" => {
                    let axis = match self.attr(doc, &c, file, "value")? {
                        Some(s) => three(s, "rotate")?,
                        None => self.xyz(doc, &c, file, 0.0)?,
                    };
                    let angle = parse_float(&self.req_attr(doc, &c, file, "angle")?, &loc, "angle")?;
                    if axis.length_squared() == 0.0 {
                        return Err(SceneError::at(&loc, "<rotate> needs a non-zero axis (x, y, z or value)"));
                    }
                    let len = axis.length();
                    if self.upgrade || (len - 1.0).abs() <= 1e-5 {
                        // Mitsuba 0.x normalised the axis (and a unit axis is its own).
                        Mat4::from_axis_angle(axis / len, angle.to_radians())
                    } else {
                        // Mitsuba 3 does not: Rodrigues' formula with the axis as given,
                        // cos θ·I + sin θ·[a]× + (1 − cos θ)·a aᵀ, which also scales and shears.
                        // Its images are what this renders, so the same matrix, said aloud.
                        self.warnings.borrow_mut().push(format!(
                            "{loc}: warning: <rotate> axis ({}, {}, {}) has length {len:.4}: Mitsuba 3 uses it \
                             as given, so the matrix scales as well as rotates (so does roulette, to render \
                             what Mitsuba renders); give a unit axis for a pure rotation",
                            axis.x, axis.y, axis.z
                        ));
                        let (s, c) = angle.to_radians().sin_cos();
                        let a = axis;
                        let k = glam::Mat3::from_cols(
                            Vec3::new(0.0, a.z, -a.y),
                            Vec3::new(-a.z, 0.0, a.x),
                            Vec3::new(a.y, -a.x, 0.0),
                        );
                        let outer = glam::Mat3::from_cols(a * a.x, a * a.y, a * a.z);
                        Mat4::from_mat3(glam::Mat3::IDENTITY * c + k * s + outer * (1.0 - c))
                    }
                }
                "matrix" => {
                    let f = parse_floats(&self.req_attr(doc, &c, file, "value")?, &loc, "matrix")?;
                    match f.len() {
                        16 => Mat4::from_cols_array(&f.try_into().unwrap()).transpose(),
                        9 => Mat4::from_mat3(glam::Mat3::from_cols_array(&f.try_into().unwrap()).transpose()),
                        k => return Err(SceneError::at(&loc, format!("<matrix> needs 16 (or 9) values, found {k}"))),
                    }
                }
                // Mitsuba 0.5 spelled it lookAt.
                "lookat" | "lookAt" => {
                    let get = |k: &str| -> Result<Vec3> {
                        let s = self.req_attr(doc, &c, file, k)?;
                        let f = parse_floats(&s, &loc, k)?;
                        if f.len() != 3 {
                            return Err(SceneError::at(&loc, format!("<lookat> '{k}' needs 3 values")));
                        }
                        Ok(Vec3::new(f[0], f[1], f[2]))
                    };
                    let origin = get("origin")?;
                    let target = get("target")?;
                    let up = match self.attr(doc, &c, file, "up")? {
                        Some(_) => get("up")?,
                        None => Vec3::Y,
                    };
                    lookat(origin, target, up).ok_or_else(|| {
                        SceneError::at(&loc, "<lookat>: origin equals target, or up is parallel to the view direction")
                    })?
                }
                other => return Err(SceneError::at(&loc, format!("unknown transform operation <{other}>"))),
            };
            m = op * m;
        }
        Ok(m)
    }
}

/// Mitsuba's look-at: camera +z toward the target, +y up, +x to the left.
/// The (wavelength, value) pairs of a spectrum file, or the failing line and why.
pub fn parse_spd(text: &str) -> std::result::Result<Vec<(f64, f64)>, (usize, String)> {
    let mut pairs: Vec<(f64, f64)> = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let line = line.split('#').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        let f: Vec<&str> = line.split_whitespace().collect();
        let [w, v] = f.as_slice() else {
            return Err((i + 1, format!("expected 'wavelength value', found '{line}'")));
        };
        let (w, v): (f64, f64) = match (w.parse(), v.parse()) {
            (Ok(w), Ok(v)) => (w, v),
            _ => return Err((i + 1, format!("'{line}' is not two numbers"))),
        };
        if !(w.is_finite() && v.is_finite()) || pairs.last().is_some_and(|&(p, _)| w <= p) {
            return Err((i + 1, "wavelengths must be finite and increasing".into()));
        }
        pairs.push((w, v));
    }
    if pairs.is_empty() {
        return Err((0, "no values".into()));
    }
    Ok(pairs)
}

pub fn lookat(origin: Vec3, target: Vec3, up: Vec3) -> Option<Mat4> {
    let dir = (target - origin).try_normalize()?;
    let left = up.normalize().cross(dir).try_normalize()?;
    let new_up = dir.cross(left);
    Some(Mat4::from_cols(left.extend(0.0), new_up.extend(0.0), dir.extend(0.0), origin.extend(1.0)))
}

fn loc_of(doc: &roxmltree::Document, n: &roxmltree::Node, file: &Arc<str>) -> Loc {
    let pos = doc.text_pos_at(n.range().start);
    Loc { file: file.clone(), line: pos.row, col: pos.col }
}

fn parse_float(s: &str, loc: &Loc, name: &str) -> Result<f32> {
    let v: f64 =
        s.trim().parse().map_err(|_| SceneError::at(loc, format!("'{name}': cannot parse \"{s}\" as a number")))?;
    if !v.is_finite() || v.abs() > f32::MAX as f64 {
        return Err(SceneError::at(loc, format!("'{name}': \"{s}\" is not a finite number")));
    }
    Ok(v as f32)
}

fn parse_floats(s: &str, loc: &Loc, name: &str) -> Result<Vec<f32>> {
    s.split(|c: char| c == ',' || c.is_whitespace())
        .filter(|t| !t.is_empty())
        .map(|t| parse_float(t, loc, name))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn doc(text: &str, dir: &Path) -> Document {
        parse_str(text, "t.xml", dir, &HashMap::new()).unwrap()
    }

    fn transform_of(body: &str) -> Mat4 {
        let d = doc(&format!("<scene version=\"3.0.0\"><shape type=\"sphere\"><transform name=\"to_world\">{body}</transform></shape></scene>"), Path::new("."));
        d.root.children[0].transform("to_world").unwrap()
    }

    #[test]
    fn a_rotation_axis_is_used_as_given_as_mitsuba_3_does() {
        // Mitsuba 3.9.1's ScalarTransform4f().rotate([0, 1, 1], 15), printed there (rows).
        let want =
            [[0.9659258, -0.25881904, 0.25881904], [0.25881904, 1.0, 0.03407419], [-0.25881904, 0.03407419, 1.0]];
        let text = r#"<scene version="3.0.0"><shape type="sphere"><transform name="to_world">
            <rotate x="0" y="1" z="1" angle="15"/></transform></shape></scene>"#;
        let d = doc(text, Path::new("."));
        let m = d.root.children[0].transform("to_world").unwrap();
        for (r, row) in want.iter().enumerate() {
            for (c, &v) in row.iter().enumerate() {
                assert!((m.row(r)[c] - v).abs() < 1e-6, "({r}, {c}): {} vs {v}", m.row(r)[c]);
            }
        }
        assert!(d.warnings.iter().any(|w| w.contains("has length 1.4142")), "{:?}", d.warnings);
        // A 0.x file's axis is normalised (Mitsuba 0.6 did), and a unit axis says nothing.
        let old = doc(&text.replace("3.0.0", "0.6.0"), Path::new("."));
        let m = old.root.children[0].transform("to_world").unwrap();
        assert!((glam::Mat3::from_mat4(m).determinant() - 1.0).abs() < 1e-5 && old.warnings.is_empty());
        assert!(doc(&text.replace("y=\"1\" z=\"1\"", "y=\"1\""), Path::new(".")).warnings.is_empty());
    }

    #[test]
    fn transforms_apply_in_order() {
        // Each operation left-multiplies: scale then translate moves (1,0,0) to (3,0,0).
        let m = transform_of(r#"<scale value="2"/><translate x="1"/>"#);
        assert!((m.transform_point3(Vec3::X) - Vec3::new(3.0, 0.0, 0.0)).length() < 1e-6);
        let m = transform_of(r#"<translate x="1"/><scale value="2"/>"#);
        assert!((m.transform_point3(Vec3::X) - Vec3::new(4.0, 0.0, 0.0)).length() < 1e-6);
        // Rotation about +y by 90°: +x goes to −z (right-handed).
        let m = transform_of(r#"<rotate y="1" angle="90"/>"#);
        assert!((m.transform_vector3(Vec3::X) - Vec3::new(0.0, 0.0, -1.0)).length() < 1e-6);
        // matrix is row-major, as Mitsuba writes it.
        let m = transform_of(r#"<matrix value="1 0 0 5  0 1 0 0  0 0 1 0  0 0 0 1"/>"#);
        assert!((m.transform_point3(Vec3::ZERO) - Vec3::new(5.0, 0.0, 0.0)).length() < 1e-6);
        // scale with only one component leaves the others at 1.
        let m = transform_of(r#"<scale y="3"/>"#);
        assert!((m.transform_vector3(Vec3::ONE) - Vec3::new(1.0, 3.0, 1.0)).length() < 1e-6);
    }

    #[test]
    fn old_files_are_upgraded_as_mitsuba_3_does() {
        for (a, b) in [
            ("toWorld", "to_world"),
            ("intIOR", "int_ior"),
            ("maxDepth", "max_depth"),
            ("sampleCount", "sample_count"),
            ("fovAxis", "fov_axis"),
            ("cropOffsetX", "crop_offset_x"),
            ("radiance", "radiance"),
            ("UV", "UV"),
            ("alpha_u", "alpha_u"),
        ] {
            assert_eq!(camel_to_snake(a), b);
        }
        let text = |version: &str| {
            format!(
                r#"<scene version="{version}"><shape type="sphere"><float name="maxRadius" value="2"/>
                   <bsdf type="diffuse"><rgb name="diffuseReflectance" value="0.5"/></bsdf>
                   <transform name="toWorld"><lookAt origin="0,0,1" target="0,0,0" up="0,1,0"/></transform></shape></scene>"#
            )
        };
        let d = doc(&text("0.6.0"), Path::new("."));
        let s = &d.root.children[0];
        assert!(s.has("max_radius") && s.has("to_world") && !s.has("toWorld"));
        assert!(s.children[0].has("reflectance"));
        // A 3.x file keeps its names as written.
        let d = doc(&text("3.0.0"), Path::new("."));
        assert!(d.root.children[0].has("toWorld") && d.root.children[0].children[0].has("diffuseReflectance"));
        assert!(parse_str("<scene version=\"0.6\"/>", "t.xml", Path::new("."), &HashMap::new()).is_err());
    }

    #[test]
    fn forward_references_resolve_and_cycles_are_errors() {
        let d = doc(
            r#"<scene version="3.0.0"><shape type="sphere"><ref id="m"/></shape>
               <bsdf type="twosided" id="m"><ref id="w"/></bsdf><bsdf type="diffuse" id="w"/></scene>"#,
            Path::new("."),
        );
        let shape = &d.root.children[0];
        assert_eq!(shape.children[0].ty, "twosided");
        assert_eq!(shape.children[0].children[0].ty, "diffuse");
        // The shape's bsdf is the very object declared at the top level.
        assert!(Rc::ptr_eq(&shape.children[0], &d.root.children[1]));
        for bad in [
            r#"<scene version="3.0.0"><shape type="sphere"><ref id="nothing"/></shape></scene>"#,
            r#"<scene version="3.0.0"><bsdf type="twosided" id="a"><ref id="b"/></bsdf><bsdf type="twosided" id="b"><ref id="a"/></bsdf></scene>"#,
        ] {
            let e = parse_str(bad, "t.xml", Path::new("."), &HashMap::new()).err().map(|e| e.to_string());
            assert!(e.as_deref().is_some_and(|e| e.contains("t.xml:1:")), "{e:?}");
        }
    }

    #[test]
    fn refs_keep_their_name() {
        let d = doc(
            r#"<scene version="3.0.0"><bsdf type="diffuse" id="w"/>
               <bsdf type="twosided" id="t"><ref name="bsdf" id="w"/><bsdf type="diffuse" name="back"/></bsdf>
               <shape type="sphere"><ref id="t"/></shape></scene>"#,
            Path::new("."),
        );
        let t = &d.root.children[1];
        assert_eq!(t.child_names, vec![Some("bsdf".to_string()), Some("back".to_string())]);
        assert_eq!(t.children[0].id.as_deref(), Some("w"));
        assert_eq!(d.root.children[2].child_names, vec![None]);
    }

    #[test]
    fn lookat_is_mitsubas() {
        // Camera +z toward the target, +x to the left of the view.
        let m = lookat(Vec3::new(0.0, 0.0, 3.9), Vec3::ZERO, Vec3::Y).unwrap();
        assert!((m.transform_vector3(Vec3::Z) - Vec3::new(0.0, 0.0, -1.0)).length() < 1e-6);
        assert!((m.transform_vector3(Vec3::X) - Vec3::new(-1.0, 0.0, 0.0)).length() < 1e-6);
        assert!(lookat(Vec3::ZERO, Vec3::ZERO, Vec3::Y).is_none());
    }

    #[test]
    fn include_defaults_refs_and_substitution() {
        let dir = std::env::temp_dir().join(format!("roulette-xml-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(
            dir.join("mat.xml"),
            r#"<scene version="3.0.0"><bsdf type="diffuse" id="m"><rgb name="reflectance" value="$r"/></bsdf></scene>"#,
        )
        .unwrap();
        let text = r#"<scene version="3.0.0">
            <default name="r" value="0.25"/>
            <include filename="mat.xml"/>
            <shape type="sphere" id="s"><ref id="m"/></shape>
        </scene>"#;
        let d = doc(text, &dir);
        let shape = d.root.children.iter().find(|c| c.tag == "shape").unwrap();
        assert_eq!(shape.children[0].id.as_deref(), Some("m"));
        assert_eq!(shape.children[0].color_opt("reflectance").unwrap(), Some(Vec3::splat(0.25)));
        // -D beats <default>.
        let p: HashMap<String, String> = [("r".to_string(), "0.5".to_string())].into();
        let d = parse_str(text, "t.xml", &dir, &p).unwrap();
        let shape = d.root.children.iter().find(|c| c.tag == "shape").unwrap();
        assert_eq!(shape.children[0].color_opt("reflectance").unwrap(), Some(Vec3::splat(0.5)));
        // A parameter referred to only in an included file counts as used; one nobody refers
        // to is not in the set (the loader refuses it: `build::load`).
        let p: HashMap<String, String> = [("r", "0.5"), ("nobody", "1")].map(|(k, v)| (k.into(), v.into())).into();
        let d = parse_str(text, "t.xml", &dir, &p).unwrap();
        assert_eq!(d.used.iter().map(String::as_str).collect::<Vec<_>>(), ["r"]);
        // A ref to nothing and a duplicate id are errors with a line.
        let e = parse_str(
            r#"<scene version="3.0.0"><shape type="sphere"><ref id="q"/></shape></scene>"#,
            "t.xml",
            &dir,
            &HashMap::new(),
        );
        assert!(matches!(e, Err(SceneError::At { .. })));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
