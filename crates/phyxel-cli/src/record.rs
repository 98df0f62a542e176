//! `phyxel record`: the markers arriving on the network into a GMS take.

use std::path::PathBuf;
use std::sync::atomic::Ordering::Relaxed;
use std::sync::mpsc;
use std::time::{Duration, Instant};

use anyhow::Result;
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};

use phyxel_io::record::Recorder;
use phyxel_io::source::{Shared, SourceStats};

use crate::args::stop_flag;
use crate::source_args::{print_source_summary, start_sources, SourceArgs, Watched};

#[derive(Args)]
pub struct RecordArgs {
    #[command(flatten)]
    sources: SourceArgs,
    /// The GMS file to write.
    #[arg(long, value_name = "FILE.gms")]
    out: PathBuf,
    /// Stop after S seconds (default: at Ctrl-C).
    #[arg(long, value_parser = crate::args::positive_number, value_name = "S")]
    seconds: Option<f64>,
    /// Channels to reserve for markers that appear after the first frame.
    #[arg(long, default_value_t = 64)]
    slots: usize,
    /// Frequency written in the file (default: measured from the arrivals).
    #[arg(long, value_parser = crate::args::positive_number, value_name = "HZ")]
    rate: Option<f64>,
    /// Write the markers' own parameters (radius, stiffness, viscosity, flattening) as tracks
    /// even if the first frame carries none (default: when the first frame does).
    #[arg(long)]
    parameters: bool,
}

pub fn record_cmd(a: RecordArgs) -> Result<()> {
    let specs = a.sources.specs()?;
    let (tx, rx) = mpsc::sync_channel(8192);
    let shared = Shared { tap: Some(tx), ..Shared::default() };
    let (live, watched) = start_sources(&specs, &shared)?;
    drop(shared);
    // the file is created (and so checked) before any traffic
    let mut rec = Recorder::new(&a.out, a.slots, a.rate)?.with_parameters(a.parameters);
    let stop = stop_flag();
    let start = Instant::now();
    let bar = ProgressBar::new_spinner();
    bar.set_style(ProgressStyle::with_template("{spinner} recording {msg}").unwrap());
    let mut last_tick = Instant::now();
    println!(
        "recording into {}{} — Ctrl-C stops",
        a.out.display(),
        a.seconds.map(|s| format!(" for {s} s")).unwrap_or_default()
    );
    while !stop.load(Relaxed) && a.seconds.is_none_or(|s| start.elapsed().as_secs_f64() < s) {
        match rx.recv_timeout(Duration::from_millis(50)) {
            Ok(p) => rec.push(&p.markers, p.received_at)?,
            Err(mpsc::RecvTimeoutError::Timeout) => rec.idle()?,
            Err(mpsc::RecvTimeoutError::Disconnected) => break,
        }
        if last_tick.elapsed() > Duration::from_millis(200) {
            let s: Vec<SourceStats> = watched.iter().map(Watched::stats).collect();
            bar.set_message(format!(
                "{} frames, {} markers, invalid {}, lost {}",
                rec.frames(),
                s.iter().map(|s| s.markers).sum::<u64>(),
                s.iter().map(|s| s.invalid).sum::<u64>(),
                s.iter().map(|s| s.lost).sum::<u64>()
            ));
            bar.tick();
            last_tick = Instant::now();
        }
    }
    drop(live);
    // frames still queued when the sources stopped
    while let Ok(p) = rx.try_recv() {
        rec.push(&p.markers, p.received_at)?;
    }
    bar.finish_and_clear();
    let (unrecorded, unrecorded_params) = (rec.unrecorded, rec.unrecorded_params);
    let n = rec.finish()?;
    println!("recorded {n} frames into {}", a.out.display());
    if unrecorded > 0 {
        eprintln!(
            "warning: {unrecorded} marker positions found no free channel and were left out (pass a larger --slots)"
        );
    }
    if unrecorded_params > 0 {
        eprintln!(
            "warning: {unrecorded_params} markers sent their own parameters after a first frame without any; \
             the file has no parameter tracks, so those were left out (their positions are recorded; \
             pass --parameters)"
        );
    }
    for w in &watched {
        print_source_summary(&w.stats());
    }
    Ok(())
}
