//! `grainlaw bench` (filled in below).
#[derive(Clone, Debug, clap::Args)]
pub struct BenchArgs {}
pub fn run(_: &BenchArgs) -> Result<(), String> { Ok(()) }
