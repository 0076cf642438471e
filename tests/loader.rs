//! What real scene files need from the loader: Mitsuba 0.x files upgraded, `<path>` search
//! folders, includes resolved from the including file, spectra as wavelength:value pairs,
//! integrators rendered as `path`, unreferenced top-level objects ignored with a warning,
//! unknown plugins rejected, all-degenerate meshes skipped.

mod common;
use common::*;
use roulette::scene::{build, xml};
use std::collections::HashMap;
use std::path::{Path, PathBuf};

fn tmpdir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("roulette-loader-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

const SENSOR: &str = r#"<sensor type="perspective"><float name="fov" value="40"/>
    <transform name="to_world"><lookat origin="0,0,5" target="0,0,0" up="0,1,0"/></transform>
    <film type="hdrfilm"><integer name="width" value="8"/><integer name="height" value="8"/></film></sensor>"#;

fn load(path: &Path) -> Result<roulette::scene::SceneDesc, String> {
    build::load(path.to_str().unwrap(), &HashMap::new()).map_err(|e| e.to_string())
}

#[test]
fn a_mitsuba_0_6_file_loads_as_mitsuba_3_upgrades_it() {
    let d = tmpdir("upgrade");
    let text = r#"<scene version="0.6.0">
      <integrator type="path"><integer name="maxDepth" value="7"/><integer name="rrDepth" value="3"/></integrator>
      <sensor type="perspective"><float name="fov" value="40"/><float name="focusDistance" value="3"/>
        <transform name="toWorld"><lookAt origin="0,0,5" target="0,0,0" up="0,1,0"/></transform>
        <sampler type="independent"><integer name="sampleCount" value="3"/></sampler>
        <film type="hdrfilm"><integer name="width" value="8"/><integer name="height" value="8"/>
          <boolean name="banner" value="false"/></film></sensor>
      <shape type="sphere"><bsdf type="diffuse"><spectrum name="diffuseReflectance" value="0.25"/></bsdf></shape>
      <shape type="sphere"><point name="center" x="3" y="0" z="0"/>
        <bsdf type="dielectric"><string name="intIOR" value="water"/></bsdf></shape>
    </scene>"#;
    std::fs::write(d.join("old.xml"), text).unwrap();
    let desc = load(&d.join("old.xml")).unwrap();
    assert!(desc.warnings.is_empty(), "{:?}", desc.warnings);
    assert_eq!((desc.integrator.max_depth, desc.integrator.rr_depth, desc.spp), (Some(7), 3, 3));
    let albedo = |i: usize| desc.materials[i].bsdf.albedo(roulette::math::Vec3::Z);
    assert_eq!(albedo(0), roulette::math::Color::splat(0.25));
    // The same names in a 3.x file are not renamed: they are unknown there.
    std::fs::write(d.join("new.xml"), text.replace("0.6.0", "3.0.0")).unwrap();
    let e = load(&d.join("new.xml")).map(|d| d.warnings.join("\n")).unwrap_or_else(|e| e);
    assert!(e.contains("maxDepth") || e.contains("toWorld") || e.contains("sampleCount"), "{e}");
}

#[test]
fn spectra_convert_as_mitsuba_does() {
    // Mitsuba 3.9.1 scalar_rgb gives these (see src/scene/spectrum.rs): a reflectance, an
    // emitter's radiance (no D65 weighting, not clipped) and a uniform emitter spectrum.
    let text = format!(
        r#"<scene version="3.0.0">{SENSOR}
      <shape type="sphere"><bsdf type="diffuse"><spectrum name="reflectance" value="400:0.1, 500:0.5, 600:0.9, 700:0.3"/></bsdf>
        <emitter type="area"><spectrum name="radiance" value="400:1 500:2 600:3 700:1"/></emitter></shape>
      <emitter type="point"><spectrum name="intensity" value="2"/></emitter>
    </scene>"#
    );
    let desc = desc_from_xml(&text, &[]);
    let r = desc.materials[0].bsdf.albedo(roulette::math::Vec3::Z);
    assert!((r - roulette::math::Vec3::new(0.854797, 0.68754, 0.265015)).abs().max_element() < 2e-5, "{r}");
    let e = desc.area_radiance[0].unwrap();
    assert!((e - roulette::math::Vec3::new(3.2733, 2.37093, 1.25253)).abs().max_element() < 1e-4, "{e}");
    let p = desc.point_lights[0].1;
    assert!((p - roulette::math::Vec3::new(2.40959, 1.89658, 1.81783)).abs().max_element() < 1e-4, "{p}");
    for bad in ["500:0.1, 400:0.2", "400:x", "400:0.1:2"] {
        let t = text.replace("400:0.1, 500:0.5, 600:0.9, 700:0.3", bad);
        let e = xml::parse_str(&t, "t.xml", Path::new("."), &HashMap::new())
            .and_then(|doc| build::build(&doc.root))
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default();
        assert!(e.contains("t.xml:") && e.contains("spectrum"), "{bad}: {e}");
    }
}

#[test]
fn search_paths_and_includes() {
    let d = tmpdir("paths");
    std::fs::create_dir_all(d.join("common/meshes")).unwrap();
    std::fs::create_dir_all(d.join("scenes/fragments")).unwrap();
    std::fs::write(d.join("common/meshes/tri.obj"), "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n").unwrap();
    // The fragment names the mesh relative to the search path, and is itself included by a
    // path relative to the including file.
    std::fs::write(
        d.join("scenes/fragments/shapes.xml"),
        r#"<scene version="3.0.0"><shape type="obj" id="t"><string name="filename" value="meshes/tri.obj"/></shape></scene>"#,
    )
    .unwrap();
    let main = format!(
        r#"<scene version="3.0.0"><path value="../common"/>{SENSOR}<include filename="fragments/shapes.xml"/>
           <emitter type="constant"/></scene>"#
    );
    std::fs::write(d.join("scenes/main.xml"), &main).unwrap();
    let desc = load(&d.join("scenes/main.xml")).unwrap();
    assert_eq!(desc.shapes.len(), 1);
    std::fs::write(d.join("scenes/bad.xml"), main.replace("../common", "../nowhere")).unwrap();
    let e = load(&d.join("scenes/bad.xml")).unwrap_err();
    assert!(e.contains("bad.xml:") && e.contains("<path>") && e.contains("nowhere"), "{e}");
}

#[test]
fn integrators_unreferenced_objects_and_degenerate_meshes() {
    let d = tmpdir("misc");
    let scene = |integrator: &str, extra: &str| {
        format!(r#"<scene version="3.0.0">{integrator}{SENSOR}<shape type="sphere"/>{extra}</scene>"#)
    };
    // volpath without media renders as path; direct as path with max_depth 2.
    let desc = desc_from_xml(
        &scene(r#"<integrator type="volpath"><integer name="max_depth" value="6"/></integrator>"#, ""),
        &[],
    );
    assert_eq!(desc.integrator.max_depth, Some(6));
    assert!(desc.warnings.iter().any(|w| w.contains("'volpath' is rendered as 'path'")));
    let desc = desc_from_xml(&scene(r#"<integrator type="direct"/>"#, ""), &[]);
    assert_eq!(desc.integrator.max_depth, Some(2));
    // An unknown integrator is an error that says what to pass.
    std::fs::write(d.join("bdpt.xml"), scene(r#"<integrator type="bdpt"/>"#, "")).unwrap();
    let e = load(&d.join("bdpt.xml")).unwrap_err();
    assert!(e.contains("bdpt.xml:") && e.contains("-D integrator=path"), "{e}");
    // Chosen through a parameter (as Bitterli's files do with $method): that parameter is named.
    std::fs::write(
        d.join("sppm.xml"),
        scene(r#"<default name="method" value="sppm"/><integrator type="$method"/>"#, ""),
    )
    .unwrap();
    let e = load(&d.join("sppm.xml")).unwrap_err();
    assert!(e.contains("'sppm' (from $method)") && e.contains("pass -D method=path"), "{e}");
    // An unreferenced top-level bsdf is ignored with a warning (even one roulette can't build);
    // a plugin no Mitsuba knows is an error.
    let desc = desc_from_xml(
        &scene("", r#"<bsdf type="bumpmap"><bsdf type="diffuse"/></bsdf><bsdf type="diffuse" id="x"/>"#),
        &[],
    );
    assert_eq!(
        desc.warnings.iter().filter(|w| w.contains("not referenced by any shape")).count(),
        2,
        "{:?}",
        desc.warnings
    );
    std::fs::write(d.join("frob.xml"), scene("", r#"<bsdf type="frobnicate" id="x"/>"#)).unwrap();
    let e = load(&d.join("frob.xml")).unwrap_err();
    assert!(e.contains("frob.xml:") && e.contains("frobnicate"), "{e}");
    // A top-level area emitter that shapes reference, declared after its use.
    let desc = desc_from_xml(
        &scene(
            "",
            r#"<shape type="sphere"><point name="center" x="3" y="0" z="0"/><ref id="e"/></shape>
                     <emitter type="area" id="e"><rgb name="radiance" value="2"/></emitter>"#,
        ),
        &[],
    );
    assert_eq!(desc.area_radiance[1], Some(roulette::math::Color::splat(2.0)));
    assert!(desc.warnings.is_empty(), "{:?}", desc.warnings);
    // A mesh with only degenerate triangles is skipped, with a warning.
    std::fs::write(d.join("flat.obj"), "v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n").unwrap();
    std::fs::write(
        d.join("flat.xml"),
        scene("", r#"<shape type="obj"><string name="filename" value="flat.obj"/></shape>"#),
    )
    .unwrap();
    let desc = load(&d.join("flat.xml")).unwrap();
    assert_eq!(desc.shapes.len(), 1, "only the sphere");
    assert!(desc.warnings.iter().any(|w| w.contains("no non-degenerate triangles")), "{:?}", desc.warnings);
}

#[test]
fn spectrum_files_and_srgb_colours() {
    // A .spd file gives the same colour as the same pairs inline; 0.x <srgb> is decoded.
    let d = tmpdir("spd");
    std::fs::write(d.join("r.spd"), "# a reflectance\n400 0.1\n500 0.5\n\n600 0.9  # peak\n700 0.3\n").unwrap();
    let file = format!(
        r##"<scene version="3.0.0">{SENSOR}
      <shape type="sphere"><bsdf type="diffuse"><spectrum name="reflectance" filename="r.spd"/></bsdf></shape>
      <shape type="sphere"><bsdf type="diffuse"><srgb name="reflectance" value="#ff8000"/></bsdf></shape>
      <shape type="sphere"><bsdf type="diffuse"><srgb name="reflectance" value="0.5, 0.5, 0.5"/></bsdf></shape>
    </scene>"##
    );
    std::fs::write(d.join("s.xml"), &file).unwrap();
    let desc = load(&d.join("s.xml")).unwrap();
    let r = desc.materials[0].bsdf.albedo(roulette::math::Vec3::Z);
    // The values of the inline test above (Mitsuba 3.9.1 scalar_rgb).
    assert!((r - roulette::math::Vec3::new(0.854797, 0.68754, 0.265015)).abs().max_element() < 2e-5, "{r}");
    let s = desc.materials[1].bsdf.albedo(roulette::math::Vec3::Z);
    // sRGB 0x80 = 128/255 decodes to 0.21586.
    assert!((s - roulette::math::Vec3::new(1.0, 0.21586, 0.0)).abs().max_element() < 1e-5, "{s}");
    let g = desc.materials[2].bsdf.albedo(roulette::math::Vec3::Z);
    assert!((g.x - 0.21404).abs() < 1e-5, "{g}");
    // A bad file names the file and the line.
    std::fs::write(d.join("r.spd"), "400 0.1\n390 0.5\n").unwrap();
    let e = load(&d.join("s.xml")).unwrap_err();
    assert!(e.contains("r.spd', line 2") && e.contains("increasing"), "{e}");
    std::fs::remove_file(d.join("r.spd")).unwrap();
    let e = load(&d.join("s.xml")).unwrap_err();
    assert!(e.contains("cannot read") && e.contains("r.spd"), "{e}");
}

#[test]
fn sampler_types_map_to_independent_or_sobol() {
    use roulette::sampler::SamplerKind;
    let with_count = |ty: &str, n: u32, extra: &str| {
        let text = format!(
            r#"<scene version="3.0.0"><sensor type="perspective"><float name="fov" value="40"/>
            <transform name="to_world"><lookat origin="0,0,5" target="0,0,0" up="0,1,0"/></transform>
            <sampler type="{ty}"><integer name="sample_count" value="{n}"/>{extra}</sampler>
            <film type="hdrfilm"><integer name="width" value="8"/><integer name="height" value="8"/></film></sensor>
            <shape type="sphere"/></scene>"#
        );
        xml::parse_str(&text, "s.xml", Path::new("."), &HashMap::new())
            .and_then(|doc| build::build(&doc.root))
            .map_err(|e| e.to_string())
    };
    let with = |ty: &str, extra: &str| with_count(ty, 16, extra);
    let d = with("independent", "").unwrap();
    assert_eq!((d.integrator.sampler, d.spp), (SamplerKind::Independent, 16));
    assert_eq!(settings_of(&d).sampler, SamplerKind::Independent);
    for ty in ["ldsampler", "sobol"] {
        let d = with(ty, "").unwrap();
        assert_eq!(d.integrator.sampler, SamplerKind::Sobol, "{ty}");
        assert!(d.warnings.is_empty(), "{ty}: {:?}", d.warnings);
        assert_eq!(settings_of(&d).sampler, SamplerKind::Sobol);
    }
    // Other stratified samplers render with sobol, saying so; their own parameters are read.
    let d = with("multijitter", r#"<boolean name="jitter" value="true"/>"#).unwrap();
    assert_eq!(d.integrator.sampler, SamplerKind::Sobol);
    assert_eq!(d.warnings.len(), 1, "{:?}", d.warnings);
    assert!(d.warnings[0].contains("s.xml:") && d.warnings[0].contains("multijitter"), "{:?}", d.warnings);
    // Counts are rounded up as Mitsuba 3.9.1's samplers round them (measured there).
    for (ty, n, m) in [
        ("ldsampler", 10, 16),
        ("ldsampler", 1, 4),
        ("ldsampler", 65, 256),
        ("stratified", 32, 36),
        ("multijitter", 32, 35),
        ("multijitter", 50, 56),
        ("orthogonal", 16, 25),
        ("orthogonal", 65, 121),
        ("independent", 10, 10),
    ] {
        let d = with_count(ty, n, "").unwrap();
        assert_eq!(d.spp, m, "{ty} {n}");
        assert_eq!(d.warnings.iter().any(|w| w.contains("rounded up")), n != m, "{ty} {n}: {:?}", d.warnings);
    }
    let e = with("fancy", "").unwrap_err();
    assert!(e.contains("s.xml:3") && e.contains("fancy") && e.contains("ldsampler"), "{e}");
}

#[test]
fn sdfgrid_files_and_their_errors() {
    let d = tmpdir("sdfgrid");
    // A 2×2×2 grid whose zero plane is x = 0.5.
    let mut vol = b"VOL\x03".to_vec();
    for v in [1i32, 2, 2, 2, 1] {
        vol.extend(v.to_le_bytes());
    }
    for v in [0f32, 0.0, 0.0, 1.0, 1.0, 1.0] {
        vol.extend(v.to_le_bytes());
    }
    for i in 0..8 {
        vol.extend(if i % 2 == 0 { -0.5f32 } else { 0.5 }.to_le_bytes());
    }
    std::fs::write(d.join("plane.vol"), &vol).unwrap();
    std::fs::write(d.join("short.vol"), &vol[..60]).unwrap();
    let scene = |shape: &str| format!(r#"<scene version="3.0.0">{SENSOR}{shape}</scene>"#);
    let write = |name: &str, shape: &str| {
        std::fs::write(d.join(name), scene(shape)).unwrap();
        load(&d.join(name))
    };
    let ok = write("ok.xml", r#"<shape type="sdfgrid"><string name="filename" value="plane.vol"/></shape>"#).unwrap();
    assert!(ok.warnings.is_empty(), "{:?}", ok.warnings);
    // Mitsuba's sdfgrid does not read flip_normals: a warning, and no flip.
    let flipped = write(
        "flip.xml",
        r#"<shape type="sdfgrid"><string name="filename" value="plane.vol"/><boolean name="flip_normals" value="true"/></shape>"#,
    )
    .unwrap();
    assert!(flipped.warnings.iter().any(|w| w.contains("flip_normals has no effect")), "{:?}", flipped.warnings);
    assert!(!flipped.shapes[0].flip_normals);
    // A sheared sphere (equal axis lengths, axes not orthogonal) is an ellipsoid: refused.
    let e = write(
        "shear.xml",
        r#"<shape type="sphere"><transform name="to_world"><matrix value="1 0.6 0 0  0 0.8 0 0  0 0 1 0  0 0 0 1"/></transform></shape>"#,
    )
    .map(|_| String::new())
    .unwrap_or_else(|e| e);
    assert!(e.contains("without shear") && e.contains("shear.xml:"), "{e}");
    let cases = [
        (r#"<shape type="sdfgrid"><string name="filename" value="nothere.vol"/></shape>"#, "nothere.vol"),
        (r#"<shape type="sdfgrid"><string name="filename" value="short.vol"/></shape>"#, "truncated"),
        (
            r#"<shape type="sdfgrid"><string name="filename" value="plane.vol"/>
                <string name="normals" value="falcao"/></shape>"#,
            "normals=\"falcao\"",
        ),
        (
            r#"<shape type="sdfgrid"><string name="filename" value="plane.vol"/>
                <emitter type="area"/></shape>"#,
            "cannot emit",
        ),
        (r#"<shape type="sdfgrid"/>"#, "needs a 'filename'"),
    ];
    for (i, (shape, what)) in cases.iter().enumerate() {
        let e = write(&format!("bad{i}.xml"), shape).map(|_| String::new()).unwrap_or_else(|e| e);
        assert!(e.contains(what) && e.contains(&format!("bad{i}.xml:")), "case {i}: {e}");
    }
}
