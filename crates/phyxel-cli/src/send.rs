//! `phyxel send`: a motion file replayed to the network as UDP frames, OSC bundles or a TCP stream.

use std::path::PathBuf;

use anyhow::{bail, Result};
use clap::{ArgGroup, Args};
use indicatif::{ProgressBar, ProgressStyle};

use phyxel_io::send::{self, SendOptions, Wire};

use crate::args::stop_flag;

#[derive(Args)]
#[command(group(ArgGroup::new("to").required(true).args(["udp", "osc", "tcp"])))]
pub struct SendArgs {
    /// A motion file: .gms or .csv (`t,id,x,y[,z]`).
    file: PathBuf,
    /// Send the paper's UDP frames to HOST:PORT.
    #[arg(long, value_name = "HOST:PORT")]
    udp: Option<String>,
    /// Send OSC bundles (/phyxel/frame + /phyxel/marker) to HOST:PORT.
    #[arg(long, value_name = "HOST:PORT")]
    osc: Option<String>,
    /// Send the frames as a TCP byte stream to HOST:PORT.
    #[arg(long, value_name = "HOST:PORT")]
    tcp: Option<String>,
    /// Frames per second (default: the file's own timing).
    #[arg(long, value_parser = crate::args::positive_number, value_name = "HZ")]
    rate: Option<f64>,
    /// Start again at the end, until Ctrl-C.
    #[arg(long = "loop")]
    looped: bool,
    /// Send 3D frames (flag 0xFFFFFFFE), even if the file is 2D (z = 0).
    #[arg(long = "3d")]
    three_d: bool,
    /// Big-endian words instead of little-endian.
    #[arg(long)]
    big_endian: bool,
}

pub fn send_cmd(a: SendArgs) -> Result<()> {
    let mut store = phyxel_io::open_motion(&a.file)?;
    let (wire, target) = match (&a.udp, &a.osc, &a.tcp) {
        (Some(t), _, _) => (Wire::Udp, t),
        (_, Some(t), _) => (Wire::Osc, t),
        (_, _, Some(t)) => (Wire::Tcp, t),
        _ => unreachable!("clap requires one"),
    };
    let n = store.frame_count();
    if n == 0 {
        bail!("{}: the file holds no frames", a.file.display());
    }
    let rate = a.rate.or_else(|| store.rate());
    println!(
        "phyxel send: {} ({n} frames{}) to {target} as {}{}",
        a.file.display(),
        rate.map(|r| format!(" at {r} Hz")).unwrap_or_else(|| " at the file's times".into()),
        match wire {
            Wire::Udp => "UDP frames",
            Wire::Osc => "OSC bundles",
            Wire::Tcp => "a TCP stream",
        },
        if a.looped { ", looping (Ctrl-C stops)" } else { "" }
    );
    let bar = if a.looped { ProgressBar::new_spinner() } else { ProgressBar::new(n) };
    bar.set_style(
        ProgressStyle::with_template("{bar:40.cyan/blue} {pos}/{len} frames  {per_sec}  eta {eta}")
            .unwrap()
            .progress_chars("█▉▊▋▌▍▎▏ "),
    );
    let opts = SendOptions {
        wire,
        rate: a.rate,
        looped: a.looped,
        three_d: a.three_d.then_some(true),
        big_endian: a.big_endian,
    };
    let stop = stop_flag();
    let r = send::send(store.as_mut(), target, &opts, &stop, &mut |k| {
        if k % 16 == 0 {
            bar.set_position(k)
        }
    })?;
    bar.finish_and_clear();
    println!(
        "sent {} frames ({} bytes) in {:.2} s: {:.0} frames/s; latest frame {:.2} ms behind its time",
        r.frames,
        r.bytes,
        r.seconds,
        r.frames as f64 / r.seconds.max(1e-9),
        r.max_late_s * 1e3
    );
    if r.params_dropped > 0 {
        eprintln!(
            "warning: {} frames had markers with their own parameters (radius, stiffness, …), which the paper's \
             frames cannot carry: they were sent as positions only; send with --osc to keep them",
            r.params_dropped
        );
    }
    Ok(())
}
