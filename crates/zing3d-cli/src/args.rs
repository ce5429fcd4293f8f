//! Flags shared by the commands, and their translation into library configuration (in one place).

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::Args;
use zing3d_datasets::{Dataset, DatasetFormat, ReadOptions};

/// Which dataset to read and which of its frames.
#[derive(Debug, Clone, Args)]
pub struct DatasetArgs {
    /// Dataset folder (or manifest file).
    pub path: PathBuf,
    /// Layout, when auto-detection guesses wrong: replica, 7scenes, open3d, tum, scannet, habitat, manifest.
    #[arg(long)]
    pub format: Option<String>,
    /// Read every N-th frame.
    #[arg(long, default_value_t = 1)]
    pub stride: usize,
    /// First frame to read (position in the dataset's frame list).
    #[arg(long, default_value_t = 0)]
    pub start: usize,
    /// Stop before this frame.
    #[arg(long)]
    pub end: Option<usize>,
    /// Read at most this many frames.
    #[arg(long)]
    pub max_frames: Option<usize>,
    /// Skip unreadable frames with a warning instead of stopping.
    #[arg(long)]
    pub lenient: bool,
}

impl DatasetArgs {
    /// The library's read options for these flags.
    pub fn read_options(&self) -> ReadOptions {
        ReadOptions {
            stride: self.stride,
            start: self.start,
            end: self.end,
            max_frames: self.max_frames,
            lenient: self.lenient,
        }
    }

    /// Opens the dataset.
    pub fn open(&self) -> Result<Dataset> {
        let options = self.read_options();
        let dataset = match &self.format {
            Some(name) => {
                let Some(format) = DatasetFormat::from_name(name) else {
                    bail!(
                        "unknown format {name:?}; expected one of replica, 7scenes, open3d, tum, scannet, habitat, manifest"
                    );
                };
                zing3d_datasets::open_as(&self.path, format, &options)
            }
            None => zing3d_datasets::open(&self.path, &options),
        };
        dataset.with_context(|| format!("cannot open dataset {}", self.path.display()))
    }
}
