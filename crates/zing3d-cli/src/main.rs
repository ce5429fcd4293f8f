//! `zing3d`: open-vocabulary incremental 3D scene graphs from posed RGB-D frames.
//!
//! A thin binary: flags are parsed here and turned into library configuration in `args.rs`; the work is
//! done by the library crates.

mod args;
mod build;
mod demo;
mod eval;
mod export;
mod fuse;
mod inspect;
mod query;
mod serve;
mod synth;
mod view;
mod vlm_check;

use clap::{Parser, Subcommand};

/// Open-vocabulary incremental 3D scene graphs for robots, from posed RGB-D frames.
#[derive(Debug, Parser)]
#[command(
    name = "zing3d",
    version,
    about,
    propagate_version = true,
    after_help = "Exit codes: 0 success; 1 error (bad input or options, or a build that applied no chunk); \
                  2 usage error; 3 a build finished with some chunks failed (its graph holds the others; \
                  --allow-failed-chunks makes that 0)."
)]
struct Cli {
    /// More log output (-v info, -vv debug); RUST_LOG overrides.
    #[arg(short, long, action = clap::ArgAction::Count, global = true)]
    verbose: u8,
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Offline demo: a synthetic scene, built with the simulated VLM, evaluated, with a viewer page.
    Demo(demo::DemoArgs),
    /// Describe a dataset: format, frames, resolution, intrinsics, depth and trajectory.
    Inspect(inspect::InspectArgs),
    /// Back-project every frame into one voxel-downsampled coloured point cloud (binary PLY).
    Fuse(fuse::FuseArgs),
    /// Build the 3D scene graph of a dataset, chunk by chunk, with a VLM.
    Build(build::BuildArgs),
    /// Export a built graph.json to GraphML, node-link JSON, DOT or PLY.
    Export(export::ExportArgs),
    /// Score a graph.json against exact truth (--truth) or a reviewer inventory (--inventory).
    Eval(eval::EvalArgs),
    /// Write the self-contained viewer page of a graph.json.
    View(view::ViewArgs),
    /// Generate a synthetic multi-room scene with exact truth, written as a dataset.
    Synth(synth::SynthArgs),
    /// Ask a built graph a navigation query: the goal, a reachable target near it, the pruned set.
    Query(query::QueryArgs),
    /// Serve live mapping over HTTP: sessions take frames (or read a dataset), the graph grows in a
    /// durable store, readers follow it (changes, events, the live viewer at /).
    Serve(serve::ServeArgs),
    /// Send one tiny request to the configured VLM and report latency and tokens, or what is wrong.
    VlmCheck(vlm_check::VlmCheckArgs),
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    init_logging(cli.verbose);
    if !matches!(cli.command, Command::Serve(_)) {
        end_quietly_on_a_closed_pipe();
    }
    let result = match cli.command {
        Command::Inspect(a) => inspect::run(&a),
        Command::Fuse(a) => fuse::run(&a),
        Command::Build(a) => build::run(&a),
        Command::Serve(a) => serve::run(&a),
        Command::Export(a) => export::run(&a),
        Command::VlmCheck(a) => vlm_check::run(&a),
        Command::Synth(a) => synth::run(&a),
        Command::Demo(a) => demo::run(&a),
        Command::Eval(a) => eval::run(&a),
        Command::View(a) => view::run(&a),
        Command::Query(a) => query::run(&a),
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => match e.downcast_ref::<Exit>() {
            Some(exit) => {
                eprintln!("{exit}");
                std::process::ExitCode::from(exit.code)
            }
            None => {
                eprintln!("error: {e:#}");
                std::process::ExitCode::from(EXIT_ERROR)
            }
        },
    }
}

/// A command whose output goes into a pipe that closes (`zing3d eval ... | head -1`) ends there,
/// quietly, as `cat` or ripgrep do, instead of panicking in `println!`: the default action of
/// `SIGPIPE` is restored (Rust ignores it so that writes fail with `EPIPE`). Not for `serve`, whose
/// sockets close under it all the time.
#[allow(unsafe_code)] // the one unsafe call of the workspace: there is no safe API for it in std
fn end_quietly_on_a_closed_pipe() {
    #[cfg(unix)]
    // SAFETY: `signal` with `SIG_DFL` only sets the disposition of SIGPIPE back to its default; it is
    // called before this process starts any thread and touches no memory of the program.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

/// `n` and the noun, plural unless `n` is 1 ("1 room", "3 rooms"; nouns with a plain `-s` plural).
pub(crate) fn counted(n: usize, noun: &str) -> String {
    if n == 1 { format!("1 {noun}") } else { format!("{n} {noun}s") }
}

/// What a build made, in one line: objects, rooms, relations (those the exports hold; the contradicted
/// ones, kept in graph.json, said apart).
pub(crate) fn built_line(s: &zing3d_pipeline::BuildSummary) -> String {
    let contradicted = if s.relations_contradicted > 0 {
        format!(" (and {} contradicted, left out of the exports)", s.relations_contradicted)
    } else {
        String::new()
    };
    format!(
        "built {} in {} with {}{contradicted} from {}",
        counted(s.objects, "object"),
        counted(s.rooms, "room"),
        counted(s.relations, "relation"),
        counted(s.chunks, "chunk")
    )
}

/// Exit code of an error: nothing or not everything was done (no chunk applied, bad input, bad options).
pub const EXIT_ERROR: u8 = 1;
/// Exit code of a usage error (clap's own).
pub const EXIT_USAGE: u8 = 2;
/// Exit code of a build that finished with some chunks failed; its graph holds the others.
pub const EXIT_CHUNKS_FAILED: u8 = 3;

/// A command's end with a given exit code and message (the work it did is written).
#[derive(Debug)]
pub struct Exit {
    /// The process exit code.
    pub code: u8,
    /// What to tell the user.
    pub message: String,
}

impl std::fmt::Display for Exit {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for Exit {}

/// Whether stderr takes colour: a terminal, and `NO_COLOR` unset (<https://no-color.org>).
fn stderr_has_color() -> bool {
    use std::io::IsTerminal as _;
    std::io::stderr().is_terminal() && std::env::var_os("NO_COLOR").is_none_or(|v| v.is_empty())
}

fn init_logging(verbose: u8) {
    let default = match verbose {
        0 => "warn",
        1 => "info",
        _ => "debug",
    };
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(default));
    tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_ansi(stderr_has_color())
        .with_target(false)
        .init();
}

#[cfg(test)]
mod tests {
    use super::counted;

    #[test]
    fn counts_of_one_are_singular_and_the_rest_plural_not_1_rooms() {
        assert_eq!(counted(1, "room"), "1 room");
        assert_eq!(counted(1, "object"), "1 object");
        assert_eq!(counted(0, "object"), "0 objects");
        assert_eq!(counted(16, "relation"), "16 relations");
    }
}
