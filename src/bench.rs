//! `roulette bench`: samples/s and rays/s on the Cornell box and on the Cornell box with a
//! bumpy sphere of at least one million triangles, BVH build time, and peak memory.
//! `--write-scenes DIR` writes the mesh scene as XML + PLY so that Mitsuba can render
//! exactly the same thing (see BENCHMARKS.md).

use anyhow::{Context, Result};
use roulette::integrator::{PathIntegrator, PathSettings};
use roulette::render::render_image;
use roulette::scene::{build, Scene};
use std::collections::HashMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

#[derive(clap::Args)]
pub struct BenchArgs {
    /// Samples per pixel for each scene.
    #[arg(long, default_value_t = 16)]
    pub spp: u32,
    /// Image resolution (square).
    #[arg(long, default_value_t = 256)]
    pub res: u32,
    /// Latitude rings of the bumpy sphere (triangles ≈ 4·rings²).
    #[arg(long, default_value_t = 512)]
    pub rings: u32,
    /// Repetitions of each render (the best is reported).
    #[arg(long, default_value_t = 3)]
    pub repeat: u32,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Write the mesh scene (cornell-mesh.xml + bumpy.ply) into this folder and exit.
    #[arg(long)]
    pub write_scenes: Option<PathBuf>,
}

/// A UV sphere of radius `r` with a gentle bump pattern; binary little-endian PLY.
fn write_bumpy_ply(path: &Path, rings: u32) -> Result<usize> {
    let (nt, np) = (rings as usize, 2 * rings as usize);
    let mut f =
        std::io::BufWriter::new(std::fs::File::create(path).with_context(|| format!("create {}", path.display()))?);
    let nverts = (nt + 1) * np;
    let nfaces = 2 * nt * np - 2 * np;
    write!(
        f,
        "ply\nformat binary_little_endian 1.0\nelement vertex {nverts}\nproperty float x\nproperty float y\nproperty float z\nelement face {nfaces}\nproperty list uchar int vertex_indices\nend_header\n"
    )?;
    for i in 0..=nt {
        let th = std::f64::consts::PI * i as f64 / nt as f64;
        for j in 0..np {
            let ph = 2.0 * std::f64::consts::PI * j as f64 / np as f64;
            let r = 1.0 + 0.04 * (9.0 * th).sin() * (11.0 * ph).sin();
            for c in [r * th.sin() * ph.cos(), r * th.cos(), r * th.sin() * ph.sin()] {
                f.write_all(&(c as f32).to_le_bytes())?;
            }
        }
    }
    let id = |i: usize, j: usize| (i * np + j % np) as i32;
    for i in 0..nt {
        for j in 0..np {
            let (a, b, c, d) = (id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1));
            let mut tri = |x: i32, y: i32, z: i32| -> std::io::Result<()> {
                f.write_all(&[3u8])?;
                for k in [x, y, z] {
                    f.write_all(&k.to_le_bytes())?;
                }
                Ok(())
            };
            if i != 0 {
                tri(a, d, b)?;
            }
            if i + 1 != nt {
                tri(b, d, c)?;
            }
        }
    }
    Ok(nfaces)
}

const MESH_SHAPE: &str = r#"    <shape type="ply" id="bumpy">
        <string name="filename" value="bumpy.ply"/>
        <boolean name="face_normals" value="true"/>
        <transform name="to_world"><scale value="0.4"/><translate value="0, -0.55, 0"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.6, 0.6, 0.7"/></bsdf>
    </shape>
</scene>"#;

fn write_mesh_scene(dir: &Path, rings: u32) -> Result<(PathBuf, usize)> {
    std::fs::create_dir_all(dir).with_context(|| format!("create {}", dir.display()))?;
    let tris = write_bumpy_ply(&dir.join("bumpy.ply"), rings)?;
    let cornell = build::BUILTINS[0].text;
    let text = cornell.replace("</scene>", MESH_SHAPE);
    let xml = dir.join("cornell-mesh.xml");
    std::fs::write(&xml, text).with_context(|| format!("write {}", xml.display()))?;
    Ok((xml, tris))
}

fn peak_rss_mb() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb / 1024.0)
}

fn bench_scene(label: &str, source: &str, a: &BenchArgs) -> Result<()> {
    let params: HashMap<String, String> =
        [("spp".to_string(), a.spp.to_string()), ("res".to_string(), a.res.to_string())].into();
    let t0 = std::time::Instant::now();
    // Offered to every scene; used where it has them.
    let desc = build::load_with(source, &params, false)?;
    let load = t0.elapsed().as_secs_f64();
    let spp = desc.spp;
    let integrator = PathIntegrator::new(PathSettings::from_desc(&desc.integrator)?);
    let scene = Scene::new(desc);
    let never = AtomicBool::new(false);
    let mut best: Option<(f64, u64, u64)> = None;
    for _ in 0..a.repeat.max(1) {
        let out = render_image(&scene, &integrator, spp, 0, a.threads, &never, &|_| {});
        let r = (out.seconds, out.stats.samples, out.stats.rays);
        if best.is_none_or(|b| r.0 < b.0) {
            best = Some(r);
        }
    }
    let (secs, samples, rays) = best.unwrap();
    println!(
        "{label:<14} {:>9} tris  load {:>6.3} s  {:<6} {:>6.3} s ({:>6.1} MB)  render {:>7.3} s  {:>7.3} M samples/s  {:>7.3} M rays/s  {:.2} rays/sample",
        scene.triangle_count,
        load - 0.0,
        scene.accel_kind.name(),
        scene.bvh_build_seconds,
        scene.accel_bytes as f64 / 1e6,
        secs,
        samples as f64 / secs / 1e6,
        rays as f64 / secs / 1e6,
        rays as f64 / samples as f64
    );
    Ok(())
}

pub fn run(a: BenchArgs) -> Result<()> {
    if a.spp == 0 || a.res == 0 || a.rings < 4 {
        anyhow::bail!("bench: --spp and --res must be positive and --rings at least 4");
    }
    if let Some(dir) = &a.write_scenes {
        let (xml, tris) = write_mesh_scene(dir, a.rings)?;
        println!("wrote {} ({tris} triangles)", xml.display());
        return Ok(());
    }
    println!(
        "roulette bench: {}×{} at {} spp, max_depth −1, rr_depth 5, {} threads, best of {}",
        a.res,
        a.res,
        a.spp,
        a.threads.unwrap_or_else(rayon::current_num_threads),
        a.repeat
    );
    bench_scene("cornell-box", "builtin:cornell-box", &a)?;
    let dir = std::env::temp_dir().join(format!("roulette-bench-{}", std::process::id()));
    let (xml, _) = write_mesh_scene(&dir, a.rings)?;
    let r = bench_scene("cornell-mesh", xml.to_str().unwrap_or_default(), &a);
    let _ = std::fs::remove_dir_all(&dir);
    r?;
    if let Some(mb) = peak_rss_mb() {
        println!("peak memory (VmHWM) {mb:.0} MB");
    }
    Ok(())
}
