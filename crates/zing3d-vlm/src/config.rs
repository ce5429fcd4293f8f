//! Configuration: the `[vlm]` TOML table, CLI overrides, environment, and their resolution.
//!
//! Resolution order, per setting:
//! - backend, model: CLI option > config file > default (`gemini`, and per backend
//!   `gemini-2.5-flash` / `gpt-4o-mini`);
//! - base URL: CLI `--base-url` > `ZING3D_GEMINI_BASE_URL` / `ZING3D_OPENAI_BASE_URL` > config
//!   file > `https://generativelanguage.googleapis.com` / `https://api.openai.com/v1`;
//! - API key: `GEMINI_API_KEY` / `OPENAI_API_KEY` > config file. Keys are never serialized and
//!   their `Debug` form is `***`.

use std::fmt;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Deserializer, Serialize};

use crate::encode::ImageEncodeConfig;
use crate::error::{Error, Result};
use crate::parse::AnswerLimits;
use crate::tokens::PriceTable;
use crate::transport_config::TransportConfig;
use zing3d_scene2d::{BoxConvention, ModelResize, QWEN_FACTOR, QWEN25_MAX_PIXELS, QWEN25_MIN_PIXELS};

/// Default Gemini REST base URL.
pub const DEFAULT_GEMINI_BASE_URL: &str = "https://generativelanguage.googleapis.com";
/// Default OpenAI base URL.
pub const DEFAULT_OPENAI_BASE_URL: &str = "https://api.openai.com/v1";
/// Default Gemini model.
pub const DEFAULT_GEMINI_MODEL: &str = "gemini-2.5-flash";
/// Default OpenAI model.
pub const DEFAULT_OPENAI_MODEL: &str = "gpt-4o-mini";
/// Environment variable for the Gemini key.
pub const GEMINI_API_KEY_ENV: &str = "GEMINI_API_KEY";
/// Environment variable for the OpenAI key.
pub const OPENAI_API_KEY_ENV: &str = "OPENAI_API_KEY";
/// Environment variable for the Gemini base URL.
pub const GEMINI_BASE_URL_ENV: &str = "ZING3D_GEMINI_BASE_URL";
/// Environment variable for the OpenAI base URL.
pub const OPENAI_BASE_URL_ENV: &str = "ZING3D_OPENAI_BASE_URL";
/// Environment variable for the cache directory.
pub const CACHE_DIR_ENV: &str = "ZING3D_CACHE_DIR";

/// An API key. Its `Debug` and `Display` print `***`; it cannot be serialized.
#[derive(Clone, PartialEq, Eq)]
pub struct ApiKey(String);

impl ApiKey {
    /// Wraps a key (surrounding whitespace removed).
    #[must_use]
    pub fn new(key: &str) -> Self {
        Self(key.trim().to_owned())
    }

    /// The key itself, for the request header only.
    #[must_use]
    pub fn expose(&self) -> &str {
        &self.0
    }
}

impl fmt::Debug for ApiKey {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("ApiKey(***)")
    }
}

impl fmt::Display for ApiKey {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("***")
    }
}

impl<'de> Deserialize<'de> for ApiKey {
    fn deserialize<D: Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        String::deserialize(d).map(|s| Self::new(&s))
    }
}

/// Which backend, parsed from its name.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum BackendKind {
    /// Google Gemini REST API.
    Gemini,
    /// Any OpenAI-compatible chat-completions server.
    OpenAi,
    /// Recorded answers `chunk_NN.json` in a directory.
    Replay(PathBuf),
    /// The simulated VLM over a synthetic dataset (`zing3d-synth`). This crate knows only its name:
    /// the caller builds the backend from the dataset and hands it to [`crate::VlmRunner::with_backend`].
    Sim,
}

impl BackendKind {
    /// Parses `gemini`, `openai` or `replay:<dir>`.
    ///
    /// # Errors
    /// [`Error::Config`] for any other name.
    pub fn parse(name: &str) -> Result<Self> {
        let name = name.trim();
        match name {
            "gemini" => Ok(Self::Gemini),
            "openai" => Ok(Self::OpenAi),
            "sim" => Ok(Self::Sim),
            _ => match name.strip_prefix("replay:") {
                Some(dir) if !dir.is_empty() => Ok(Self::Replay(PathBuf::from(dir))),
                _ => Err(Error::Config(format!(
                    "unknown backend `{name}`: expected gemini, openai, sim or replay:<dir>"
                ))),
            },
        }
    }

    /// Short name (`gemini`, `openai`, `replay`).
    #[must_use]
    pub fn name(&self) -> &'static str {
        match self {
            Self::Gemini => "gemini",
            Self::OpenAi => "openai",
            Self::Replay(_) => "replay",
            Self::Sim => "sim",
        }
    }
}

/// Box convention setting (`box_convention` key).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BoxConventionSetting {
    /// From the model name ([`BoxConvention::default_for_model`]); replay uses Gemini's.
    #[default]
    Auto,
    /// `[ymin, xmin, ymax, xmax]` on 0..1000.
    GeminiYxyx1000,
    /// `[x1, y1, x2, y2]` on 0..1000.
    Xyxy1000,
    /// `[x1, y1, x2, y2]` in pixels of the image as sent.
    XyxyAbsolute,
    /// `[x1, y1, x2, y2]` in pixels of the Qwen2.5-VL smart-resized image.
    Qwen25Absolute,
}

/// The `[vlm]` configuration. A TOML file overrides only the keys it names.
#[derive(Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct VlmConfig {
    /// `gemini`, `openai` or `replay:<dir>`.
    pub backend: String,
    /// Model name; default per backend.
    pub model: Option<String>,
    /// Base URL; see the module docs for the resolution order.
    pub base_url: Option<String>,
    /// API key (prefer the environment variables). Never serialized.
    #[serde(skip_serializing)]
    pub api_key: Option<ApiKey>,
    /// Sampling temperature.
    pub temperature: f32,
    /// Most answer tokens.
    pub max_output_tokens: u32,
    /// Gemini thinking budget in tokens (0 turns thinking off on Flash; unset: model default).
    pub thinking_budget: Option<i32>,
    /// How the model writes boxes.
    pub box_convention: BoxConventionSetting,
    /// `min_pixels` of the Qwen smart-resize (Qwen2.5-VL conventions).
    pub qwen_min_pixels: u64,
    /// `max_pixels` of the Qwen smart-resize.
    pub qwen_max_pixels: u64,
    /// Ask for segmentation masks (Gemini 2.5 only).
    pub masks: bool,
    /// Send the JSON Schema as structured output.
    pub structured_output: bool,
    /// Retries after an invalid answer, with the error fed back.
    pub validation_retries: u32,
    /// Chunk calls in flight.
    pub concurrency: usize,
    /// Use the on-disk answer cache.
    pub cache: bool,
    /// Cache directory; default `$ZING3D_CACHE_DIR`, else `$XDG_CACHE_HOME/zing3d/vlm`, else
    /// `$HOME/.cache/zing3d/vlm`.
    pub cache_dir: Option<PathBuf>,
    /// Image encoding.
    pub image: ImageEncodeConfig,
    /// Transport.
    pub transport: TransportConfig,
    /// Bounds on an answer.
    pub limits: AnswerLimits,
    /// How image tokens are estimated where the server reports none: `auto` (by backend and model),
    /// `gemini-tiles`, `openai-tiles`, `qwen-patches` or `fixed:N` (see [`crate::ImageTokenRule`]).
    pub image_token_rule: String,
    /// Prices per million tokens by model name, for the run report's cost; none built in.
    pub prices: PriceTable,
    /// The chunk prompt: `chunk_2dsg.v2` (compact answers, the default) or `chunk_2dsg.v1` (the first).
    pub chunk_prompt: String,
}

impl fmt::Debug for VlmConfig {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("VlmConfig")
            .field("backend", &self.backend)
            .field("model", &self.model)
            .field("base_url", &self.base_url)
            .field("api_key", &self.api_key.as_ref().map(|_| "***"))
            .field("temperature", &self.temperature)
            .field("max_output_tokens", &self.max_output_tokens)
            .field("thinking_budget", &self.thinking_budget)
            .field("box_convention", &self.box_convention)
            .field("qwen_min_pixels", &self.qwen_min_pixels)
            .field("qwen_max_pixels", &self.qwen_max_pixels)
            .field("masks", &self.masks)
            .field("structured_output", &self.structured_output)
            .field("validation_retries", &self.validation_retries)
            .field("concurrency", &self.concurrency)
            .field("cache", &self.cache)
            .field("cache_dir", &self.cache_dir)
            .field("image", &self.image)
            .field("transport", &self.transport)
            .field("limits", &self.limits)
            .field("image_token_rule", &self.image_token_rule)
            .field("prices", &self.prices)
            .field("chunk_prompt", &self.chunk_prompt)
            .finish()
    }
}

impl Default for VlmConfig {
    fn default() -> Self {
        Self {
            backend: "gemini".into(),
            model: None,
            base_url: None,
            api_key: None,
            temperature: 0.0,
            max_output_tokens: 8192,
            thinking_budget: None,
            box_convention: BoxConventionSetting::Auto,
            qwen_min_pixels: QWEN25_MIN_PIXELS,
            qwen_max_pixels: QWEN25_MAX_PIXELS,
            masks: false,
            structured_output: true,
            validation_retries: 1,
            concurrency: 4,
            cache: true,
            cache_dir: None,
            image: ImageEncodeConfig::default(),
            transport: TransportConfig::default(),
            limits: AnswerLimits::default(),
            image_token_rule: "auto".into(),
            prices: PriceTable::new(),
            chunk_prompt: crate::prompt::CHUNK_2DSG_PROMPT.version.into(),
        }
    }
}

/// Options given on the command line, applied over the config file.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct VlmOverrides {
    /// `--vlm NAME`.
    pub backend: Option<String>,
    /// `--base-url URL`.
    pub base_url: Option<String>,
    /// `--model M`.
    pub model: Option<String>,
    /// `--concurrency K`.
    pub concurrency: Option<usize>,
    /// `--no-cache`.
    pub no_cache: bool,
}

/// The configuration after CLI, environment and file were combined; what backends are built from.
#[derive(Debug, Clone)]
pub struct ResolvedVlmConfig {
    /// The backend.
    pub backend: BackendKind,
    /// Model name.
    pub model: String,
    /// Base URL (network backends), without a trailing `/`.
    pub base_url: String,
    /// API key, if any.
    pub api_key: Option<ApiKey>,
    /// Environment variable the key is read from.
    pub api_key_env: &'static str,
    /// Box convention of the model.
    pub box_convention: BoxConvention,
    /// Cache directory, `None` when caching is off.
    pub cache_dir: Option<PathBuf>,
    /// All other settings, as in the file (with CLI overrides applied).
    pub settings: VlmConfig,
}

impl VlmConfig {
    /// Parses a TOML document holding the `[vlm]` keys at its top level.
    ///
    /// # Errors
    /// [`Error::Config`] on unknown keys or bad values.
    pub fn from_toml_str(text: &str) -> Result<Self> {
        let cfg: Self = toml::from_str(text).map_err(|e| Error::Config(e.to_string()))?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// Reads [`Self::from_toml_str`] from a file.
    ///
    /// # Errors
    /// [`Error::Io`] or [`Error::Config`].
    pub fn load(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|source| Error::Io {
            action: "read",
            path: path.to_owned(),
            source,
        })?;
        Self::from_toml_str(&text).map_err(|e| match e {
            Error::Config(detail) => Error::Document { path: path.to_owned(), detail },
            other => other,
        })
    }

    /// The effective configuration as TOML (keys redacted), for `--print-config`.
    #[must_use]
    pub fn to_toml_string(&self) -> String {
        toml::to_string_pretty(self).unwrap_or_default()
    }

    /// Checks every value.
    ///
    /// # Errors
    /// [`Error::Config`] naming the bad key.
    pub fn validate(&self) -> Result<()> {
        BackendKind::parse(&self.backend)?;
        if !(self.temperature.is_finite() && (0.0..=2.0).contains(&self.temperature)) {
            return Err(Error::Config(format!("temperature must be in 0..=2, got {}", self.temperature)));
        }
        if self.concurrency == 0 {
            return Err(Error::Config("concurrency must be at least 1".into()));
        }
        if self.max_output_tokens == 0 {
            return Err(Error::Config("max_output_tokens must be at least 1".into()));
        }
        if self.qwen_min_pixels > self.qwen_max_pixels {
            return Err(Error::Config("qwen_min_pixels must not exceed qwen_max_pixels".into()));
        }
        if let Some(url) = &self.base_url {
            check_url(url)?;
        }
        self.image.validate()?;
        self.limits.validate()?;
        crate::ImageTokenRule::parse(&self.image_token_rule, self.qwen_min_pixels, self.qwen_max_pixels)?;
        crate::prompt::chunk_prompt_template(&self.chunk_prompt)?;
        for (model, price) in &self.prices {
            price.validate(model)?;
        }
        self.transport.validate()
    }

    /// Combines this file configuration with CLI overrides and the process environment.
    ///
    /// # Errors
    /// [`Error::Config`] when the result is invalid.
    pub fn resolve(&self, overrides: &VlmOverrides) -> Result<ResolvedVlmConfig> {
        self.resolve_with_env(overrides, &|name| std::env::var(name).ok())
    }

    /// The settings of a run with the simulated VLM (`--vlm sim`, built by the caller with
    /// zing3d-synth's `SimVlm`): this configuration's run settings, backend `sim`, no cache.
    ///
    /// # Errors
    /// [`Error::Config`] when the result is invalid.
    pub fn resolve_sim(&self) -> Result<ResolvedVlmConfig> {
        self.resolve(&VlmOverrides { backend: Some("sim".into()), no_cache: true, ..VlmOverrides::default() })
    }

    /// [`Self::resolve`] with an explicit environment lookup (for tests).
    ///
    /// # Errors
    /// [`Error::Config`] when the result is invalid.
    pub fn resolve_with_env(
        &self,
        overrides: &VlmOverrides,
        env: &dyn Fn(&str) -> Option<String>,
    ) -> Result<ResolvedVlmConfig> {
        let mut settings = self.clone();
        if let Some(b) = &overrides.backend {
            settings.backend.clone_from(b);
        }
        if let Some(k) = overrides.concurrency {
            settings.concurrency = k;
        }
        if overrides.no_cache {
            settings.cache = false;
        }
        settings.validate()?;
        let backend = BackendKind::parse(&settings.backend)?;
        let env_nonempty = |name: &str| env(name).filter(|v| !v.trim().is_empty());
        let (default_url, url_env, key_env, default_model) = match backend {
            BackendKind::Gemini => {
                (DEFAULT_GEMINI_BASE_URL, GEMINI_BASE_URL_ENV, GEMINI_API_KEY_ENV, DEFAULT_GEMINI_MODEL)
            }
            BackendKind::OpenAi | BackendKind::Replay(_) | BackendKind::Sim => {
                (DEFAULT_OPENAI_BASE_URL, OPENAI_BASE_URL_ENV, OPENAI_API_KEY_ENV, DEFAULT_OPENAI_MODEL)
            }
        };
        let base_url = overrides
            .base_url
            .clone()
            .or_else(|| env_nonempty(url_env))
            .or_else(|| settings.base_url.clone())
            .unwrap_or_else(|| default_url.to_owned());
        check_url(&base_url)?;
        let base_url = base_url.trim().trim_end_matches('/').to_owned();
        let model = match &backend {
            BackendKind::Replay(dir) => format!("replay:{}", dir.display()),
            BackendKind::Sim => "sim".to_owned(),
            _ => overrides
                .model
                .clone()
                .or_else(|| settings.model.clone())
                .unwrap_or_else(|| default_model.to_owned()),
        };
        let api_key = env_nonempty(key_env)
            .map(|k| ApiKey::new(&k))
            .or_else(|| settings.api_key.clone())
            .filter(|k| !k.expose().is_empty());
        let qwen = ModelResize::QwenSmartResize {
            factor: QWEN_FACTOR,
            min_pixels: settings.qwen_min_pixels,
            max_pixels: settings.qwen_max_pixels,
        };
        let box_convention = match settings.box_convention {
            BoxConventionSetting::Auto => match backend {
                BackendKind::Replay(_) | BackendKind::Sim => BoxConvention::GeminiYxyx1000,
                _ => match BoxConvention::default_for_model(&model) {
                    BoxConvention::XyxyAbsolute { .. } => BoxConvention::XyxyAbsolute { resize: qwen },
                    other => other,
                },
            },
            BoxConventionSetting::GeminiYxyx1000 => BoxConvention::GeminiYxyx1000,
            BoxConventionSetting::Xyxy1000 => BoxConvention::Xyxy1000,
            BoxConventionSetting::XyxyAbsolute => BoxConvention::XyxyAbsolute { resize: ModelResize::None },
            BoxConventionSetting::Qwen25Absolute => BoxConvention::XyxyAbsolute { resize: qwen },
        };
        let cache_dir = settings.cache.then(|| {
            settings
                .cache_dir
                .clone()
                .or_else(|| env_nonempty(CACHE_DIR_ENV).map(PathBuf::from))
                .or_else(|| env_nonempty("XDG_CACHE_HOME").map(|d| PathBuf::from(d).join("zing3d/vlm")))
                .or_else(|| env_nonempty("HOME").map(|d| PathBuf::from(d).join(".cache/zing3d/vlm")))
        });
        Ok(ResolvedVlmConfig {
            backend,
            model,
            base_url,
            api_key,
            api_key_env: key_env,
            box_convention,
            cache_dir: cache_dir.flatten(),
            settings,
        })
    }
}

fn check_url(url: &str) -> Result<()> {
    let u = url.trim();
    if u.starts_with("http://") || u.starts_with("https://") {
        Ok(())
    } else {
        Err(Error::Config(format!("base URL `{u}` must start with http:// or https://")))
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn env_of(pairs: &'static [(&'static str, &'static str)]) -> impl Fn(&str) -> Option<String> {
        move |name| pairs.iter().find(|(k, _)| *k == name).map(|(_, v)| (*v).to_owned())
    }

    #[test]
    fn toml_overrides_only_what_it_names() {
        let cfg = VlmConfig::from_toml_str(
            "backend = \"openai\"\nmodel = \"qwen2.5-vl-7b\"\n[transport]\nmax_retries = 2\n",
        )
        .unwrap();
        assert_eq!(cfg.backend, "openai");
        assert_eq!(cfg.transport.max_retries, 2);
        assert_eq!(cfg.transport.connect_timeout_s, TransportConfig::default().connect_timeout_s);
        assert_eq!(cfg.concurrency, 4);
        assert!(VlmConfig::from_toml_str("bogus = 1").is_err());
        assert!(VlmConfig::from_toml_str("backend = \"claude\"").is_err());
        assert!(VlmConfig::from_toml_str("concurrency = 0").is_err());
    }

    #[test]
    fn base_url_order_is_cli_env_file_default() {
        let file = VlmConfig { base_url: Some("http://file.example".into()), ..VlmConfig::default() };
        let env = env_of(&[(GEMINI_BASE_URL_ENV, "http://env.example/")]);
        let cli = VlmOverrides { base_url: Some("http://cli.example".into()), ..VlmOverrides::default() };
        assert_eq!(file.resolve_with_env(&cli, &env).unwrap().base_url, "http://cli.example");
        assert_eq!(
            file.resolve_with_env(&VlmOverrides::default(), &env).unwrap().base_url,
            "http://env.example"
        );
        let no_env = env_of(&[]);
        assert_eq!(
            file.resolve_with_env(&VlmOverrides::default(), &no_env).unwrap().base_url,
            "http://file.example"
        );
        assert_eq!(
            VlmConfig::default().resolve_with_env(&VlmOverrides::default(), &no_env).unwrap().base_url,
            DEFAULT_GEMINI_BASE_URL
        );
        let openai = VlmOverrides { backend: Some("openai".into()), ..VlmOverrides::default() };
        let r = VlmConfig::default().resolve_with_env(&openai, &no_env).unwrap();
        assert_eq!(r.base_url, DEFAULT_OPENAI_BASE_URL);
        assert_eq!(r.model, DEFAULT_OPENAI_MODEL);
        assert!(r.api_key.is_none());
    }

    #[test]
    fn keys_come_from_env_then_file_and_are_redacted() {
        let file = VlmConfig::from_toml_str("api_key = \"file-secret-123\"").unwrap();
        let r = file.resolve_with_env(&VlmOverrides::default(), &env_of(&[])).unwrap();
        assert_eq!(r.api_key.as_ref().unwrap().expose(), "file-secret-123");
        let r = file
            .resolve_with_env(&VlmOverrides::default(), &env_of(&[(GEMINI_API_KEY_ENV, "env-secret-456")]))
            .unwrap();
        assert_eq!(r.api_key.as_ref().unwrap().expose(), "env-secret-456");
        let debug = format!("{r:?} {file:?}");
        assert!(!debug.contains("secret"), "{debug}");
        assert!(!file.to_toml_string().contains("secret"));
    }

    #[test]
    fn conventions_and_cache_resolve() {
        let env = env_of(&[("HOME", "/home/u")]);
        let cli = VlmOverrides {
            backend: Some("openai".into()),
            model: Some("Qwen/Qwen2.5-VL-7B-Instruct".into()),
            ..VlmOverrides::default()
        };
        let r = VlmConfig::default().resolve_with_env(&cli, &env).unwrap();
        assert_eq!(r.box_convention, BoxConvention::XyxyAbsolute { resize: ModelResize::QWEN25_DEFAULT });
        assert_eq!(r.cache_dir, Some(PathBuf::from("/home/u/.cache/zing3d/vlm")));
        let no_cache = VlmOverrides { no_cache: true, ..cli };
        assert_eq!(VlmConfig::default().resolve_with_env(&no_cache, &env).unwrap().cache_dir, None);
        let replay = VlmOverrides { backend: Some("replay:/tmp/x".into()), ..VlmOverrides::default() };
        let r = VlmConfig::default().resolve_with_env(&replay, &env).unwrap();
        assert_eq!(r.backend, BackendKind::Replay(PathBuf::from("/tmp/x")));
        assert_eq!(r.box_convention, BoxConvention::GeminiYxyx1000);
        assert!(BackendKind::parse("replay:").is_err());
    }
}
