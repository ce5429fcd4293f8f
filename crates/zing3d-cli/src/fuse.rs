//! `zing3d fuse`: every frame back-projected into one voxel-downsampled coloured cloud.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;
use zing3d_geometry::{BackProjectOptions, ColorSource, DepthRange, VoxelGrid, integrate_depth, write_ply};

use crate::args::DatasetArgs;

/// Frames decoded and integrated in parallel before merging, bounding memory.
const BATCH_FRAMES: usize = 16;

/// Arguments of `zing3d fuse`.
#[derive(Debug, Args)]
pub struct FuseArgs {
    #[command(flatten)]
    pub dataset: DatasetArgs,
    /// Output PLY file.
    #[arg(long)]
    pub out: PathBuf,
    /// Voxel size, metres.
    #[arg(long, default_value_t = 0.02)]
    pub voxel: f32,
    /// Ignore depth beyond this, metres.
    #[arg(long, default_value_t = 4.0)]
    pub max_depth: f32,
    /// Ignore depth nearer than this, metres.
    #[arg(long, default_value_t = 0.1)]
    pub min_depth: f32,
}

pub fn run(args: &FuseArgs) -> Result<()> {
    let dataset = args.dataset.open()?;
    let options = BackProjectOptions {
        depth_range: DepthRange { min_m: args.min_depth, max_m: args.max_depth },
        pixel_stride: 1,
    };
    options.depth_range.validate().context("bad --min-depth/--max-depth")?;
    let mut global = VoxelGrid::new(args.voxel).context("bad --voxel")?;
    let bar = ProgressBar::new(dataset.len() as u64).with_style(
        ProgressStyle::with_template("{spinner} fusing [{bar:40}] {pos}/{len} frames {per_sec} eta {eta}")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    let mut skipped = 0usize;
    let mut points_in = 0usize;
    let indices: Vec<usize> = (0..dataset.len()).collect();
    for batch in indices.chunks(BATCH_FRAMES) {
        let grids: Vec<Result<(VoxelGrid, usize)>> = batch
            .par_iter()
            .map(|&i| {
                let frame = dataset.load(i)?;
                let mut grid = VoxelGrid::new(args.voxel)?;
                let color = ColorSource { image: &frame.color, intrinsics: frame.color_intrinsics.as_ref() };
                let n = integrate_depth(
                    &mut grid,
                    &frame.depth,
                    &frame.intrinsics,
                    &frame.world_from_camera,
                    Some(&color),
                    None,
                    &options,
                )?;
                Ok((grid, n))
            })
            .collect();
        for r in grids {
            match r {
                Ok((g, n)) => {
                    global.merge(&g)?;
                    points_in += n;
                }
                Err(e) if dataset.is_lenient() => {
                    bar.suspend(|| tracing::warn!("skipping frame: {e:#}"));
                    skipped += 1;
                }
                Err(e) => return Err(e),
            }
            bar.inc(1);
        }
    }
    bar.finish_and_clear();
    if global.is_empty() {
        bail!("no valid depth in range {}..{} m in any frame", args.min_depth, args.max_depth);
    }
    let cloud = global.to_cloud();
    let comment = format!(
        "zing3d fuse of {} ({} frames, {} m voxels)",
        dataset.root().display(),
        dataset.len() - skipped,
        args.voxel
    );
    let comment = comment.replace(['\n', '\r'], " ");
    let mut bytes = Vec::new();
    write_ply(&mut bytes, &cloud, &[&comment]).context("cannot encode the cloud as PLY")?;
    zing3d_io::write_atomic(&args.out, &bytes)
        .with_context(|| format!("cannot write {}", args.out.display()))?;
    eprintln!(
        "fused {} frames ({} skipped): {} points -> {} voxels of {} m, written to {}",
        dataset.len() - skipped,
        skipped,
        points_in,
        cloud.len(),
        args.voxel,
        args.out.display()
    );
    Ok(())
}
