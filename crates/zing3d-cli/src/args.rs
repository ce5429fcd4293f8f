//! Flags shared by the commands, and their translation into library configuration (in one place).

use std::path::PathBuf;
use std::sync::LazyLock;

use anyhow::{Context, Result};
use clap::Args;
use clap::ValueEnum;
use clap::builder::PossibleValue;
use zing3d_datasets::{Dataset, DatasetFormat, ReadOptions};
use zing3d_mapping::{GroundingKind, MappingConfig};

/// Which dataset to read and which of its frames.
#[derive(Debug, Clone, Args)]
pub struct DatasetArgs {
    /// Dataset folder (or manifest file).
    pub path: PathBuf,
    /// Layout, when auto-detection guesses wrong.
    #[arg(long, value_enum, ignore_case = true)]
    pub format: Option<FormatArg>,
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
    /// Largest image side accepted, pixels; bigger images are refused before they are decoded.
    #[arg(long, default_value_t = zing3d_datasets::DEFAULT_MAX_IMAGE_DIMENSION)]
    pub max_image_dimension: u32,
    #[command(flatten)]
    pub bag: BagArgs,
}

/// How a ROS 2 bag becomes frames; each flag is needed only when the bag has no obvious choice.
#[derive(Debug, Clone, Args)]
#[command(next_help_heading = "ROS 2 bags")]
pub struct BagArgs {
    /// Colour topic (sensor_msgs/Image or CompressedImage).
    #[arg(long)]
    pub color_topic: Option<String>,
    /// Depth topic (16UC1 millimetres, 32FC1 metres, or compressedDepth).
    #[arg(long)]
    pub depth_topic: Option<String>,
    /// The depth camera's sensor_msgs/CameraInfo topic.
    #[arg(long)]
    pub camera_info_topic: Option<String>,
    /// The TF frame poses are given in (default: the first of map, odom, world the camera connects to,
    /// else the root of the camera's tree).
    #[arg(long)]
    pub world_frame: Option<String>,
    /// The camera's TF frame (default: the depth images' frame_id).
    #[arg(long)]
    pub camera_frame: Option<String>,
    /// A nav_msgs/Odometry or geometry_msgs/PoseStamped topic of poses, joined to TF.
    #[arg(long)]
    pub pose_topic: Option<String>,
    /// Colour and depth stamps this far apart still make one frame, milliseconds.
    #[arg(long, default_value_t = 20.0)]
    pub sync_tolerance_ms: f64,
    /// Axes of the camera frame: optical (x right, y down, z forward) or body (x forward, z up).
    #[arg(long, value_enum, default_value = "optical")]
    pub camera_axes: CameraAxesArg,
}

/// `--camera-axes`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum CameraAxesArg {
    /// ROS optical frames (`*_optical_frame`).
    Optical,
    /// Body frames (`camera_link`).
    Body,
}

impl BagArgs {
    /// The readers' bag options.
    pub fn options(&self) -> zing3d_datasets::BagOptions {
        zing3d_datasets::BagOptions {
            color_topic: self.color_topic.clone(),
            depth_topic: self.depth_topic.clone(),
            camera_info_topic: self.camera_info_topic.clone(),
            world_frame: self.world_frame.clone(),
            camera_frame: self.camera_frame.clone(),
            pose_topic: self.pose_topic.clone(),
            sync_tolerance_ms: self.sync_tolerance_ms,
            camera_axes: match self.camera_axes {
                CameraAxesArg::Optical => zing3d_datasets::CameraAxes::Optical,
                CameraAxesArg::Body => zing3d_datasets::CameraAxes::Body,
            },
        }
    }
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
            limits: zing3d_datasets::ImageLimits {
                max_dimension: self.max_image_dimension,
                ..zing3d_datasets::ImageLimits::default()
            },
            confine_to: None,
            bag: self.bag.options(),
        }
    }

    /// The `--format` flag as a layout, if given.
    pub fn format(&self) -> Option<DatasetFormat> {
        self.format.map(|f| f.0)
    }

    /// Opens the dataset.
    pub fn open(&self) -> Result<Dataset> {
        let options = self.read_options();
        let dataset = match self.format() {
            Some(format) => zing3d_datasets::open_as(&self.path, format, &options),
            None => zing3d_datasets::open(&self.path, &options),
        };
        dataset.with_context(|| format!("cannot open dataset {}", self.path.display()))
    }
}

/// The VLM backend options shared by every command that calls a VLM.
#[derive(Debug, Clone, Args)]
pub struct VlmArgs {
    /// Backend: gemini, openai, or replay:<dir> (recorded chunk_NN.json answers).
    #[arg(long = "vlm")]
    pub vlm: Option<String>,
    /// Base URL of the API (proxies, self-hosted servers); also ZING3D_GEMINI_BASE_URL /
    /// ZING3D_OPENAI_BASE_URL.
    #[arg(long)]
    pub base_url: Option<String>,
    /// Model name.
    #[arg(long)]
    pub model: Option<String>,
    /// Chunk calls in flight.
    #[arg(long)]
    pub concurrency: Option<usize>,
    /// Bypass the on-disk answer cache.
    #[arg(long)]
    pub no_cache: bool,
    /// TOML file with VLM settings (keys may also come from GEMINI_API_KEY / OPENAI_API_KEY).
    #[arg(long)]
    pub vlm_config: Option<PathBuf>,
    /// Longest VLM answer accepted, bytes (config `limits.max_answer_bytes`, default 4 MiB).
    #[arg(long)]
    pub max_answer_bytes: Option<usize>,
    /// Most objects kept from one chunk answer (config `limits.max_objects`, default 300).
    #[arg(long)]
    pub max_objects_per_chunk: Option<usize>,
    /// Most relations kept from one chunk answer (config `limits.max_relations`, default 2000).
    #[arg(long)]
    pub max_relations_per_chunk: Option<usize>,
    /// Largest HTTP response body read, bytes (config `transport.max_response_bytes`, default 32 MiB).
    #[arg(long)]
    pub max_response_bytes: Option<u64>,
    /// Accept answers that name none of the chunk's frames (recorded for other frames), reading their
    /// boxes by position (config `limits.accept_foreign_frames`; refused by default).
    #[arg(long)]
    pub accept_foreign_answers: bool,
    /// Longest side of the images sent to the VLM, pixels, or `full` for the frames' own size (config
    /// `image.max_long_side_px`, default 1024); boxes map back to the full frame exactly.
    #[arg(long, value_parser = zing3d_vlm::parse_image_side)]
    pub max_image_side: Option<u32>,
}

impl VlmArgs {
    /// The resolved VLM configuration: flags over environment over file over defaults.
    pub fn resolve(&self) -> Result<zing3d_vlm::ResolvedVlmConfig> {
        let file = match &self.vlm_config {
            Some(p) => zing3d_vlm::VlmConfig::load(p)?,
            None => zing3d_vlm::VlmConfig::default(),
        };
        let overrides = zing3d_vlm::VlmOverrides {
            backend: self.vlm.clone(),
            base_url: self.base_url.clone(),
            model: self.model.clone(),
            concurrency: self.concurrency,
            no_cache: self.no_cache,
        };
        let mut file = file;
        let limits = &mut file.limits;
        if let Some(n) = self.max_answer_bytes {
            limits.max_answer_bytes = n;
        }
        if let Some(n) = self.max_objects_per_chunk {
            limits.max_objects = n;
        }
        if let Some(n) = self.max_relations_per_chunk {
            limits.max_relations = n;
        }
        if let Some(n) = self.max_response_bytes {
            file.transport.max_response_bytes = n;
        }
        if self.accept_foreign_answers {
            file.limits.accept_foreign_frames = true;
        }
        if let Some(px) = self.max_image_side {
            file.image.max_long_side_px = px;
        }
        Ok(file.resolve(&overrides)?)
    }
}

/// `--format`: a dataset layout, named as the readers name it (aliases included, any case).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FormatArg(pub DatasetFormat);

impl ValueEnum for FormatArg {
    fn value_variants<'a>() -> &'a [Self] {
        static ALL: LazyLock<Vec<FormatArg>> = LazyLock::new(|| DatasetFormat::ALL.map(FormatArg).to_vec());
        &ALL
    }

    fn to_possible_value(&self) -> Option<PossibleValue> {
        Some(PossibleValue::new(self.0.name()).aliases(self.0.aliases().iter().copied()))
    }
}

/// `--grounding`: how 2D objects are grounded in pixels, named as the engine names it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct GroundingArg(pub GroundingKind);

impl ValueEnum for GroundingArg {
    fn value_variants<'a>() -> &'a [Self] {
        static ALL: LazyLock<Vec<GroundingArg>> =
            LazyLock::new(|| GroundingKind::ALL.map(GroundingArg).to_vec());
        &ALL
    }

    fn to_possible_value(&self) -> Option<PossibleValue> {
        Some(
            PossibleValue::new(self.0.name())
                .aliases(self.0.aliases().iter().copied())
                .help(self.0.summary()),
        )
    }
}

/// The engine's settings: a TOML file and the flags over it (`build` and `serve`).
#[derive(Debug, Clone, Args)]
pub struct EngineArgs {
    /// TOML file with engine settings (see docs/mapping.md; `build --print-config` shows every key);
    /// flags override it.
    #[arg(long)]
    pub mapping_config: Option<PathBuf>,
    /// Grounding of 2D objects in pixels (default: the settings' `grounding`, box-depth unless
    /// --mapping-config says otherwise).
    #[arg(long, value_enum)]
    pub grounding: Option<GroundingArg>,
}

impl EngineArgs {
    /// The engine settings: the file when given, `--grounding` over it, `explain` added, validated.
    pub fn mapping_config(&self, explain: bool) -> Result<MappingConfig> {
        let mut mapping = match &self.mapping_config {
            Some(path) => MappingConfig::load(path)?,
            None => MappingConfig::default(),
        };
        if let Some(g) = self.grounding {
            mapping.grounding = g.0;
        }
        mapping.explain |= explain;
        mapping.validate()?;
        Ok(mapping)
    }
}
