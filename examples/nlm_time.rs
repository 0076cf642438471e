//! Milliseconds per call of the learned terminations' NL-means pixel estimate on a 128×128
//! image (BENCHMARKS.md): `cargo run --release --example nlm_time`.
use roulette::math::Color;

fn main() {
    let (w, h) = (128u32, 128u32);
    let n = (w * h) as usize;
    let img: Vec<Color> = (0..n).map(|i| Color::splat(((i * 7919) % 101) as f32 / 50.0)).collect();
    let var: Vec<Color> = (0..n).map(|i| Color::splat(0.01 + ((i * 31) % 17) as f32 / 100.0)).collect();
    let calls = 20;
    let t = std::time::Instant::now();
    let mut check = 0.0;
    for _ in 0..calls {
        check += roulette::render::denoise::nl_means(&img, &var, w, h)[5].x;
    }
    let ms = t.elapsed().as_secs_f64() * 1000.0 / calls as f64;
    println!("nl_means 128×128: {ms:.2} ms per call on {} threads (checksum {check})", rayon::current_num_threads());
}
