//! `info`, `gray`, `blur`, `warp`: the image stages one at a time.

use std::path::PathBuf;

use birdseye::frame::Rgba8;
use birdseye::gpu;
use birdseye::stages;
use birdseye::Result;

use super::common::BackendArg;

#[derive(clap::Args, Debug)]
pub struct InfoArgs {
    #[command(flatten)]
    pub backend: BackendArg,
}

pub fn info(args: InfoArgs) -> Result<()> {
    let adapters = gpu::list_adapters();
    if adapters.is_empty() {
        println!("adapters: none found");
    } else {
        println!("adapters:");
        for a in &adapters {
            println!("  {a}");
        }
    }
    match args.backend.context()? {
        Some(ctx) => println!("using: {}", ctx.adapter),
        None => println!("using: CPU twins (no GPU context)"),
    }
    Ok(())
}

#[derive(clap::Args, Debug)]
pub struct GrayArgs {
    #[arg(long)]
    pub input: PathBuf,
    #[arg(long)]
    pub output: PathBuf,
    #[command(flatten)]
    pub backend: BackendArg,
}

pub fn gray(args: GrayArgs) -> Result<()> {
    let img = Rgba8::load(&args.input)?;
    let out = match args.backend.context()? {
        Some(ctx) => stages::gray::gpu::gray(&ctx, &img)?,
        None => stages::gray::cpu::gray(&img),
    };
    out.save(&args.output)
}
