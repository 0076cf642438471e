//! The command line: default render, outputs, and bad input. Every bad input must give a
//! message naming the file (and line where there is one) and exit code 2, never a panic.

use std::path::{Path, PathBuf};
use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_roulette"))
}

fn tmpdir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("roulette-cli-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Runs `roulette render <args>` in `dir`; returns (exit code, stderr).
fn render_in(dir: &Path, args: &[&str]) -> (i32, String) {
    let out = bin().current_dir(dir).arg("render").args(args).output().unwrap();
    (out.status.code().unwrap_or(-1), String::from_utf8_lossy(&out.stderr).into_owned())
}

const GOOD: &str = r#"<scene version="3.0.0">
  <sensor type="perspective">
    <float name="fov" value="40"/>
    <transform name="to_world"><lookat origin="0,0,5" target="0,0,0" up="0,1,0"/></transform>
    <sampler type="independent"><integer name="sample_count" value="2"/></sampler>
    <film type="hdrfilm"><integer name="width" value="8"/><integer name="height" value="8"/></film>
  </sensor>
  SHAPES
</scene>"#;

fn scene_with(dir: &Path, shapes: &str) -> PathBuf {
    let p = dir.join("s.xml");
    std::fs::write(&p, GOOD.replace("SHAPES", shapes)).unwrap();
    p
}

fn expect_error(dir: &Path, args: &[&str], needles: &[&str]) {
    let (code, err) = render_in(dir, args);
    assert_eq!(code, 2, "args {args:?}: expected exit 2, got {code}; stderr:\n{err}");
    assert!(!err.contains("panicked"), "panic for {args:?}:\n{err}");
    for n in needles {
        assert!(err.contains(n), "args {args:?}: stderr lacks '{n}':\n{err}");
    }
}

#[test]
fn default_render_writes_exr_and_png() {
    let d = tmpdir("default");
    let (code, err) = render_in(&d, &["-D", "spp=2", "-D", "res=32", "--quiet"]);
    assert_eq!(code, 0, "{err}");
    assert!(d.join("cornell-box.exr").exists() && d.join("cornell-box.png").exists());
    for k in ["samples/s", "rays/s", "rays/sample", "NaN/Inf samples: 0"] {
        assert!(err.contains(k), "summary lacks {k}:\n{err}");
    }
    // EXR metadata and readback.
    let (w, h, px) = roulette::image::read_exr(&d.join("cornell-box.exr")).unwrap();
    assert_eq!((w, h), (32, 32));
    assert!(px.iter().all(|p| p.is_finite()) && px.iter().any(|p| p.x > 0.0));
    let (code, err) = render_in(&d, &["-D", "spp=1", "-D", "res=16", "-o", "x.png", "--quiet"]);
    assert_eq!(code, 0, "{err}");
    assert!(d.join("x.png").exists());
}

#[test]
fn malformed_xml_names_line_and_column() {
    let d = tmpdir("malformed");
    std::fs::write(d.join("bad.xml"), "<scene version=\"3.0.0\">\n  <shape type=\"sphere\">\n</scene>\n").unwrap();
    expect_error(&d, &["bad.xml"], &["bad.xml:3:", "malformed XML"]);
}

#[test]
fn missing_files() {
    let d = tmpdir("missing");
    expect_error(&d, &["nope.xml"], &["nope.xml", "cannot read"]);
    let s = scene_with(&d, r#"<shape type="obj"><string name="filename" value="gone.obj"/></shape>"#);
    expect_error(&d, &[s.to_str().unwrap()], &["s.xml:8:", "gone.obj"]);
    expect_error(&d, &["builtin:nothing"], &["unknown built-in scene", "builtin:cornell-box"]);
}

#[test]
fn envmap_too_small_or_too_wide() {
    // The map's sampling tables need 2 × 3 pixels and index a row's cells with u16: a map
    // outside that is refused with the file, the line and the reason, not a panic.
    let d = tmpdir("envmap-size");
    let meta = roulette::image::ExrMeta { spp: 1, seconds: 0.0, seed: 0 };
    for (name, w, h, needle) in [("narrow.exr", 1u32, 3u32, "at least 2×3"), ("wide.exr", 65536, 3, "at most 65535")] {
        let px = vec![roulette::math::Color::ONE; (w * h) as usize];
        roulette::image::write_exr(&d.join(name), w, h, &px, None, &meta).unwrap();
        let s =
            scene_with(&d, &format!(r#"<emitter type="envmap"><string name="filename" value="{name}"/></emitter>"#));
        expect_error(&d, &[s.to_str().unwrap()], &["s.xml:8:", name, needle]);
    }
}

#[test]
fn unknown_plugin_and_unknown_element() {
    let d = tmpdir("plugin");
    let s = scene_with(&d, r#"<shape type="sphere"><bsdf type="hair"/></shape>"#);
    expect_error(&d, &[s.to_str().unwrap()], &["s.xml:8:", "unsupported plugin <bsdf type=\"hair\">"]);
    // An unsupported BSDF with a texture is still reported as unsupported (not as a texture
    // it cannot take).
    let s = scene_with(
        &d,
        r#"<shape type="sphere"><bsdf type="principledthin"><texture type="checkerboard" name="base_color"/></bsdf></shape>"#,
    );
    expect_error(&d, &[s.to_str().unwrap()], &["s.xml:8:", "unsupported plugin <bsdf type=\"principledthin\">"]);
    let s = scene_with(&d, r#"<shape type="teapot"/>"#);
    expect_error(&d, &[s.to_str().unwrap()], &["s.xml:8:", "<shape type=\"teapot\">"]);
    let s = scene_with(&d, r#"<sphere/>"#);
    expect_error(&d, &[s.to_str().unwrap()], &["s.xml:8:", "unknown element <sphere>"]);
}

#[test]
fn undefined_parameter() {
    let d = tmpdir("param");
    let s = scene_with(&d, r#"<shape type="sphere"><float name="radius" value="$r"/></shape>"#);
    expect_error(&d, &[s.to_str().unwrap()], &["s.xml:8:", "$r"]);
    // With -D it renders.
    let (code, err) = render_in(&d, &[s.to_str().unwrap(), "-D", "r=0.5", "--quiet", "-o", "a.exr"]);
    assert_eq!(code, 0, "{err}");
    expect_error(&d, &[s.to_str().unwrap(), "-D", "r"], &["NAME=VALUE"]);
    // A parameter the scene never refers to is refused, as Mitsuba 3 refuses it: a misspelt
    // -D would otherwise change nothing, silently. The message names it and what there is.
    expect_error(
        &d,
        &[s.to_str().unwrap(), "-D", "r=0.5", "-D", "radius=2"],
        &["unused parameter radius=2", "$radius", "its parameters: r"],
    );
    expect_error(
        &d,
        &["-D", "rho=0.5", "-D", "res=8"],
        &["builtin:cornell-box", "unused parameter rho=0.5", "max_depth, res, rr_depth, spp"],
    );
    let s = scene_with(&d, r#"<shape type="sphere"/>"#);
    expect_error(
        &d,
        &[s.to_str().unwrap(), "-D", "a=1", "-D", "b=2"],
        &["unused parameters a=1, b=2", "$a, $b", "it has no parameters"],
    );
}

#[test]
fn an_unwritable_output_is_one_clear_error() {
    let d = tmpdir("unwritable");
    let (code, err) = render_in(&d, &["-D", "res=4", "--spp", "1", "--quiet", "-o", "no/such/folder/x.exr"]);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("cannot write no/such/folder/x.exr: "), "{err}");
    // The I/O error once, not once from the EXR writer and again as its source.
    let line = err.lines().find(|l| l.starts_with("error: ")).unwrap();
    let parts: Vec<&str> = line.split(": ").collect();
    assert!(parts.windows(2).all(|w| w[0] != w[1]), "{line}");
    assert_eq!(parts.iter().filter(|p| p.contains("x.exr")).count(), 1, "{line}");
}

#[test]
fn zero_spp_and_bad_resolution() {
    let d = tmpdir("spp");
    expect_error(&d, &["--spp", "0"], &["--spp 0: samples per pixel must be at least 1"]);
    expect_error(&d, &["-D", "spp=0"], &["sample_count"]);
    expect_error(&d, &["-D", "res=0"], &["cornell-box", "at least 1"]);
    expect_error(&d, &["-D", "res=200000"], &["GiB", "refusing"]);
    expect_error(&d, &["--threads", "0"], &["--threads"]);
    expect_error(&d, &["-o", "x.jpg"], &[".exr or .png"]);
}

#[test]
fn non_finite_numbers() {
    let d = tmpdir("nan");
    let s = scene_with(&d, r#"<shape type="sphere"><float name="radius" value="nan"/></shape>"#);
    expect_error(&d, &[s.to_str().unwrap()], &["s.xml:8:", "not a finite number"]);
    let s = scene_with(&d, r#"<shape type="sphere"><point name="center" value="1, inf, 0"/></shape>"#);
    expect_error(&d, &[s.to_str().unwrap()], &["s.xml:8:", "not a finite number"]);
}

#[test]
fn bad_meshes() {
    let d = tmpdir("mesh");
    std::fs::write(d.join("nan.obj"), "v 0 0 0\nv 1 0 0\nv 0 nan 0\nf 1 2 3\n").unwrap();
    let s = scene_with(&d, r#"<shape type="obj"><string name="filename" value="nan.obj"/></shape>"#);
    expect_error(&d, &[s.to_str().unwrap()], &["s.xml:8:", "nan.obj", "non-finite"]);
    // Degenerate triangles are dropped with a warning; a mesh of only those is an error.
    std::fs::write(d.join("deg.obj"), "v 0 0 0\nv 1 0 0\nv 2 0 0\nv 0 1 0\nf 1 2 3\nf 1 2 4\n").unwrap();
    let s = scene_with(&d, r#"<shape type="obj"><string name="filename" value="deg.obj"/></shape>"#);
    let (code, err) = render_in(&d, &[s.to_str().unwrap(), "--quiet", "-o", "a.exr"]);
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("dropped 1 degenerate"), "{err}");
    std::fs::write(d.join("alldeg.obj"), "v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n").unwrap();
    // A mesh of degenerate triangles only is skipped with a warning, as Mitsuba skips it.
    let s = scene_with(&d, r#"<shape type="obj"><string name="filename" value="alldeg.obj"/></shape>"#);
    let (code, err) = render_in(&d, &[s.to_str().unwrap(), "--quiet", "-o", "a.exr"]);
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("alldeg.obj' has no non-degenerate triangles; the shape is skipped"), "{err}");
    std::fs::write(d.join("bad.ply"), "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n").unwrap();
    let s = scene_with(&d, r#"<shape type="ply"><string name="filename" value="bad.ply"/></shape>"#);
    expect_error(&d, &[s.to_str().unwrap()], &["bad.ply", "refers to vertex"]);
}

#[test]
fn unused_property_is_a_warning_with_its_line() {
    let d = tmpdir("unused");
    let s = scene_with(&d, r#"<shape type="sphere"><float name="radiuss" value="1"/></shape>"#);
    let (code, err) = render_in(&d, &[s.to_str().unwrap(), "--quiet", "-o", "a.exr"]);
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("s.xml:8:") && err.contains("'radiuss'") && err.contains("not used"), "{err}");
}

#[test]
fn termination_options() {
    let d = tmpdir("term");
    expect_error(&d, &["--termination", "rr:sometimes"], &["rr:sometimes", "valid forms", "cutoff:N"]);
    expect_error(&d, &["--dielectric", "both"], &["select, split, split:K"]);
    let (code, err) = render_in(
        &d,
        &["-D", "spp=2", "-D", "res=16", "--quiet", "-o", "a.exr", "--termination", "cutoff:2", "--stats", "s.json"],
    );
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("termination cutoff:2 (biased"), "{err}");
    let json: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(d.join("s.json")).unwrap()).unwrap();
    assert_eq!(json["biased"], true);
    assert_eq!(json["ended_by_roulette"], 0.0);
    let hist = json["path_length_histogram"].as_array().unwrap();
    // No path has more than 2 scattering events under cutoff:2.
    assert!(hist.iter().skip(3).all(|v| v.as_u64() == Some(0)));
    // The scene file's integrator can name the rule too; the command line wins.
    let s = d.join("t.xml");
    std::fs::write(
        &s,
        GOOD.replace("SHAPES", r#"<shape type="sphere"/>"#).replace(
            "<sensor",
            r#"<integrator type="path"><string name="termination" value="rr:albedo,start=0"/></integrator><sensor"#,
        ),
    )
    .unwrap();
    let (code, err) = render_in(&d, &[s.to_str().unwrap(), "--quiet", "-o", "a.exr"]);
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("termination rr:albedo,start=0 (unbiased)"), "{err}");
    let (_, err) = render_in(&d, &[s.to_str().unwrap(), "--quiet", "-o", "a.exr", "--termination", "rr:cycles"]);
    assert!(err.contains("termination rr:cycles"), "{err}");
    // A rule without its own start follows --rr-depth wherever it was named: the scene file's
    // rr:mitsuba renders exactly as the default rule does under the same --rr-depth (a sphere
    // under a sky: roulette from depth 0 plays on every ray that leaves the sphere).
    let text = std::fs::read_to_string(&s).unwrap();
    let lit = |t: &str| t.replace(r#"<shape type="sphere"/>"#, r#"<shape type="sphere"/><emitter type="constant"/>"#);
    std::fs::write(&s, lit(&text.replace("rr:albedo,start=0", "rr:mitsuba"))).unwrap();
    let u = d.join("u.xml");
    std::fs::write(&u, lit(&text.replace(r#"<string name="termination" value="rr:albedo,start=0"/>"#, ""))).unwrap();
    let (sf, uf) = (s.to_str().unwrap(), u.to_str().unwrap());
    let common = ["--quiet", "--spp", "16"];
    let (c1, e1) = render_in(&d, &[&[sf, "-o", "file.exr", "--rr-depth", "0"][..], &common].concat());
    let (c2, e2) = render_in(&d, &[&[uf, "-o", "default.exr", "--rr-depth", "0"][..], &common].concat());
    let (c3, e3) = render_in(&d, &[&[sf, "-o", "five.exr"][..], &common].concat());
    assert_eq!((c1, c2, c3), (0, 0, 0), "{e1}\n{e2}\n{e3}");
    assert!(e1.contains("termination rr:mitsuba (unbiased), roulette from depth 0 (rr_depth 0)"), "{e1}");
    // rr_depth counts bounces as Mitsuba does: 5 is the decision after the fifth, at vertex 4.
    assert!(e3.contains("roulette from depth 4 (rr_depth 5)"), "{e3}");
    let read = |f: &str| roulette::image::read_exr(&d.join(f)).unwrap().2;
    assert_eq!(read("file.exr"), read("default.exr"));
    assert_ne!(read("file.exr"), read("five.exr"), "roulette from depth 0 should change the image");
    std::fs::write(&s, text.replace("rr:albedo,start=0", "rr:bogus")).unwrap();
    expect_error(&d, &[s.to_str().unwrap()], &["t.xml:", "rr:bogus"]);
}

#[test]
fn learned_termination_renders_reports_and_rejects_bad_input() {
    let d = tmpdir("learned");
    let args = ["-D", "res=32", "--spp", "12", "--termination", "ears", "--aov", "splitting", "--quiet"];
    let (code, err) = render_in(&d, &[&args[..], &["-o", "e.exr", "--stats", "s.json"]].concat());
    assert_eq!(code, 0, "{err}");
    for k in ["termination ears", "learned: 10 iterations: 3 pretraining with rr:mitsuba", "cache 585 cells"] {
        assert!(err.contains(k), "summary lacks '{k}':\n{err}");
    }
    // The splitting AOV is a channel of its own, with factors in EARS's clamp (0 where a
    // pixel had no decision at the first bounce).
    let img = exr::prelude::read_all_flat_layers_from_file(d.join("e.exr")).unwrap();
    let ch = img.layer_data[0].channel_data.list.iter().find(|c| c.name.to_string() == "splitting").expect("channel");
    let values: Vec<f32> = ch.sample_data.values_as_f32().collect();
    assert_eq!(values.len(), 32 * 32);
    assert!(values.iter().all(|&q| q == 0.0 || (0.05..=20.0).contains(&q)), "{values:?}");
    assert!(values.iter().any(|&q| q != 1.0 && q > 0.0), "no learned factor at the first bounce");
    let json: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(d.join("s.json")).unwrap()).unwrap();
    assert_eq!(json["scene_termination"], "ears");
    let its = json["learned"]["iterations"].as_array().unwrap();
    assert_eq!(its.iter().map(|i| i["spp"].as_u64().unwrap()).sum::<u64>(), 12);
    assert_eq!(its[3]["learned"], true);
    // Bad input: exit 2 with the flag and the valid forms named.
    expect_error(&d, &["--termination", "ears:zap"], &["--termination", "ears:zap", "learned forms"]);
    expect_error(&d, &["--termination", "ears,min=0"], &["min=0", "(0, 1]"]);
    expect_error(&d, &["--time", "5", "--checkpoint", "c.rpart"], &["--time with --checkpoint"]);
    expect_error(&d, &["--time", "5", "--shard", "0/2"], &["--time with --shard 0/2"]);
    expect_error(&d, &["--time", "inf"], &["--time inf", "positive"]);
    expect_error(&d, &["--termination", "ears", "--time", "0"], &["--time 0", "positive"]);
    expect_error(&d, &["--termination", "ears", "--time", "1", "--spp", "4"], &["--time or --spp"]);
    expect_error(&d, &["--aov", "splitting"], &["--aov splitting needs a learned termination"]);
}

#[test]
fn learned_termination_on_a_time_budget() {
    let d = tmpdir("learned-time");
    let (code, err) =
        render_in(&d, &["-D", "res=16", "--termination", "adrrs", "--time", "1.5", "--quiet", "-o", "a.exr"]);
    assert_eq!(code, 0, "{err}");
    let secs: f64 = err.split("time ").nth(1).unwrap().split(' ').next().unwrap().parse().unwrap();
    // The budget covers rendering and training; the last pass may overshoot a little.
    assert!(secs > 1.0 && secs < 3.0, "{secs} s:\n{err}");
    assert!(err.contains("learned: ") && err.contains(" learned ("), "{err}");
}

#[test]
fn a_scene_file_may_name_a_learned_termination() {
    let d = tmpdir("learned-file");
    let integ = |t: &str| {
        GOOD.replace(
            "<sensor",
            &format!("<integrator type=\"path\"><string name=\"termination\" value=\"{t}\"/></integrator>\n  <sensor"),
        )
        .replace(
            "SHAPES",
            r#"<shape type="sphere"><emitter type="area"><rgb name="radiance" value="1"/></emitter></shape>"#,
        )
    };
    std::fs::write(d.join("l.xml"), integ("ears:rr")).unwrap();
    let (code, err) = render_in(&d, &["l.xml", "--spp", "4", "--quiet", "-o", "l.exr"]);
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("termination ears:rr") && err.contains("learned: 4 iterations"), "{err}");
    // The command line wins.
    let (code, err) = render_in(&d, &["l.xml", "--spp", "4", "--quiet", "-o", "l.exr", "--termination", "rr:albedo"]);
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("termination rr:albedo") && !err.contains("learned:"), "{err}");
    std::fs::write(d.join("bad.xml"), integ("ears,max=0")).unwrap();
    expect_error(&d, &["bad.xml"], &["bad.xml:2:", "termination 'ears,max=0'", "max=0"]);
}

#[test]
fn a_classic_render_for_a_time_budget() {
    let d = tmpdir("timed");
    let (code, err) = render_in(&d, &["-D", "res=16", "--time", "0.4", "--quiet", "-o", "t.exr", "--stats", "t.json"]);
    assert_eq!(code, 0, "{err}");
    let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(d.join("t.json")).unwrap()).unwrap();
    // Passes until the budget is spent: many samples fit in 0.4 s at 16², and the time is
    // the budget's (the last pass is shortened to end near it; 3 s allows a loaded machine).
    let (spp, secs) = (s["spp"].as_u64().unwrap(), s["seconds"].as_f64().unwrap());
    assert!(spp > 8 && (0.35..3.0).contains(&secs), "{spp} spp in {secs} s");
    assert_eq!(s["samples"].as_u64().unwrap(), spp * 256);
    let (_, _, px) = roulette::image::read_exr(&d.join("t.exr")).unwrap();
    assert!(px.iter().all(|p| p.is_finite() && p.max_element() > 0.0));
}
