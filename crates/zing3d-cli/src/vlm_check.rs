//! `zing3d vlm-check`: one tiny real request to the configured VLM, or a diagnosis of why it fails.

use anyhow::{Result, bail};
use clap::Args;

use crate::args::VlmArgs;

/// Arguments of `zing3d vlm-check`.
#[derive(Debug, Args)]
pub struct VlmCheckArgs {
    #[command(flatten)]
    pub vlm: VlmArgs,
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
}

pub fn run(args: &VlmCheckArgs) -> Result<()> {
    let config = args.vlm.resolve()?;
    let report = zing3d_vlm::vlm_check(&config);
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        println!("backend   {}", report.backend);
        println!("model     {}", report.model);
        if !report.base_url.is_empty() {
            println!("base url  {}", report.base_url);
        }
        println!("latency   {:.0} ms", report.latency_ms);
        println!("tokens    {} in, {} out", report.tokens.input_tokens, report.tokens.output_tokens);
        if let Some(a) = &report.answer_excerpt {
            println!("answer    {a}");
        }
    }
    match &report.diagnosis {
        None => Ok(()),
        Some(d) => bail!("{d}"),
    }
}
