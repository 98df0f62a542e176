//! `phyxel`: the command line of the DPCM engine.

mod app;
mod args;
mod audio_args;
mod bench;
mod listen;
mod messages;
mod output_args;
mod presets;
mod record;
mod render;
mod run;
mod selftest;
mod send;
mod source_args;
mod upstream;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(
    name = "phyxel",
    version,
    about = "Real-time Dynamic Particle Coating Method: a screen of physical pins engraved by moving markers",
    long_about = "phyxel simulates the Dynamic Particle Coating Method (Sillam, Evrard, Luciani 2007): a grid of \
                  phyxels (masses tied to the ground and to their neighbours) engraved by moving markers.\n\n\
                  Without a subcommand it opens the app on the default scene (lake-boats); on a machine without \
                  a display it simulates the default preset (ripples) headless instead and writes an animation \
                  into out/ripples/."
)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Subcommand)]
enum Command {
    /// The interactive application (what `phyxel` with no arguments opens).
    App(app::AppArgs),
    /// Simulate a preset headless and write deformation frames.
    Run(run::RunArgs),
    /// List the built-in presets, one line each.
    Presets {
        /// Each preset's whole description, its scene and what it compares.
        #[arg(long)]
        long: bool,
        /// Print the gallery page (Markdown) whose pictures `scripts/gallery` renders into DIR.
        #[arg(long, value_name = "DIR", conflicts_with = "long")]
        markdown: Option<String>,
    },
    /// Print a preset's per-step coefficients and stability margin.
    Check {
        /// A built-in preset name or a TOML file.
        preset: String,
        /// Exit successfully even if the model is unstable.
        #[arg(long)]
        force: bool,
    },
    /// Benchmark the paper's configuration (Table 1) against a bare stencil.
    Bench(bench::BenchArgs),
    /// Replay a motion file (.gms, .csv) to the network: UDP frames, OSC bundles or TCP.
    Send(send::SendArgs),
    /// Record the markers arriving on the network into a GMS file.
    Record(record::RecordArgs),
    /// Simulate in real time, fed by network sources, printing stats each second.
    Listen(listen::ListenArgs),
    /// Run an upstream mass-interaction scene (smoke, boats, …) and stream its masses as markers.
    Upstream(upstream::UpstreamArgs),
    /// Render a preset offscreen into a video (mp4 via ffmpeg), a GIF or PNG frames.
    Render(render::RenderArgs),
    /// Check the kernels against the reference, and with --gpu the GPU against the CPU, from this binary.
    Selftest(selftest::SelftestArgs),
}

fn main() -> ExitCode {
    // a closed pipe (`phyxel presets | head`) ends the program quietly, as
    // for any Unix tool, instead of a panic in println!
    #[cfg(unix)]
    // SAFETY: restoring the default disposition of a signal, before any thread starts
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    #[cfg(unix)]
    quiet_wayland_probe();
    messages::init();
    let cli = Cli::parse();
    // the docs check (scripts/check-docs) parses each command line the docs show, running none
    if std::env::var_os("PHYXEL_PARSE_ONLY").is_some() {
        return ExitCode::SUCCESS;
    }
    let result = match cli.command {
        None => {
            // the app on a display; the headless default run without one
            if phyxel_app::display_available() {
                app::app_cmd(app::AppArgs {
                    preset: app::DEFAULT_PRESET.into(),
                    after: 90,
                    size: [1500.0, 900.0],
                    ..Default::default()
                })
            } else {
                println!("phyxel: no display, so no window: simulating the default scene headless instead (`phyxel app` opens the app where there is a display)");
                run::run_cmd(run::default_run())
            }
        }
        Some(Command::App(a)) => app::app_cmd(a),
        Some(Command::Run(a)) => run::run_cmd(a),
        Some(Command::Presets { long, markdown }) => presets::list_presets(long, markdown.as_deref()),
        Some(Command::Check { preset, force }) => presets::check(&preset, force),
        Some(Command::Bench(a)) => bench::bench_cmd(a),
        Some(Command::Send(a)) => send::send_cmd(a),
        Some(Command::Record(a)) => record::record_cmd(a),
        Some(Command::Listen(a)) => listen::listen_cmd(a),
        Some(Command::Upstream(a)) => upstream::upstream_cmd(a),
        Some(Command::Render(a)) => render::render_cmd(a),
        Some(Command::Selftest(a)) => selftest::selftest_cmd(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(2)
        }
    }
}

/// What `phyxel` (and so `cargo run --release`) does with no arguments.
/// Without `XDG_RUNTIME_DIR` (a headless machine, a container), the system's
/// Vulkan driver prints "error: XDG_RUNTIME_DIR is invalid" twice each time
/// phyxel looks for a GPU (its window-system part probes for Wayland), which
/// reads like a failure of phyxel's own. With no Wayland display there is
/// nothing to find: the variable is pointed at a private folder of this
/// user's, so that the probe stays quiet. Called before any thread starts.
#[cfg(unix)]
fn quiet_wayland_probe() {
    use std::os::unix::fs::{DirBuilderExt, MetadataExt};
    if std::env::var_os("XDG_RUNTIME_DIR").is_some() || std::env::var_os("WAYLAND_DISPLAY").is_some() {
        return;
    }
    // SAFETY: getuid cannot fail
    let uid = unsafe { libc::getuid() };
    let dir = std::env::temp_dir().join(format!("phyxel-runtime-{uid}"));
    let _ = std::fs::DirBuilder::new().mode(0o700).create(&dir);
    // only a folder of this user's that no one else may enter
    let ours = std::fs::symlink_metadata(&dir).is_ok_and(|m| m.is_dir() && m.uid() == uid && m.mode() & 0o077 == 0);
    if ours {
        std::env::set_var("XDG_RUNTIME_DIR", &dir);
    }
}
