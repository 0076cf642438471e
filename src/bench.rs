//! `roulette bench`: samples/s and rays/s on the Cornell box and on a mesh of at least one
//! million triangles, and BVH build time. Figures go to BENCHMARKS.md.

use anyhow::Result;

#[derive(clap::Args)]
pub struct BenchArgs {
    /// Samples per pixel for each scene.
    #[arg(long, default_value_t = 16)]
    pub spp: u32,
}

pub fn run(_a: BenchArgs) -> Result<()> {
    anyhow::bail!("bench: not written yet")
}
