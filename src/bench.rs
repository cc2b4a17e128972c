//! `skein bench`: lockstep tick cost against agent count, distributed vs in-process vs the
//! raw zenoh floor (SPEC §8).

use anyhow::Result;
use clap::Args;

#[derive(Args, Debug, Clone)]
pub struct BenchArgs {}

pub fn run(_a: BenchArgs) -> Result<u8> {
    Ok(0)
}
