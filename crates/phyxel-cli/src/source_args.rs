//! The listening side's options, shared by `record` and `listen`: where to
//! listen, how, and with what calibration.

use std::io::Write;
use std::path::PathBuf;
use std::sync::Arc;

use anyhow::{bail, Context, Result};
use clap::Args;

use phyxel_io::source::{Counters, LiveSource, Mapping, Shared, SourceSpec, SourceStats, Timing, Transport};

use phyxel_io::wire::udp::ByteOrder;
use phyxel_session::sources::MAX_SOURCES;

/// The listening side's shared options: where, how, with what calibration.
#[derive(Args)]
pub struct SourceArgs {
    /// Listen for the paper's UDP frames on ADDR (`:PORT` for every interface). Repeatable.
    #[arg(long, value_name = "ADDR")]
    udp: Vec<String>,
    /// Listen for OSC (/phyxel/..., TUIO /tuio/2Dcur) on ADDR. Repeatable.
    #[arg(long, value_name = "ADDR")]
    osc: Vec<String>,
    /// Accept a TCP byte stream of frames on ADDR. Repeatable.
    #[arg(long, value_name = "ADDR")]
    tcp: Vec<String>,
    /// Sources from a TOML file (`[[source]]` tables with per-source calibration; see docs/sources.md).
    #[arg(long, value_name = "FILE.toml")]
    sources: Option<PathBuf>,
    /// Byte order of UDP/TCP frames.
    #[arg(long, value_enum, default_value_t = ByteOrder::Auto)]
    order: ByteOrder,
    /// Interpolate positions between frames instead of holding the newest.
    #[arg(long)]
    interpolate: bool,
    /// Multiply incoming x and y (and z) by S.
    #[arg(long, value_parser = crate::args::scale_factor, value_name = "S", default_value_t = 1.0)]
    scale: f32,
    /// Add X,Y to incoming positions (after scaling).
    #[arg(long, value_name = "X,Y", value_parser = parse_pair, allow_hyphen_values = true)]
    offset: Option<[f32; 2]>,
    /// Exchange incoming x and y.
    #[arg(long)]
    swap_xy: bool,
    /// Negate incoming x.
    #[arg(long)]
    flip_x: bool,
    /// Negate incoming y.
    #[arg(long)]
    flip_y: bool,
    /// World height of incoming 2D markers (default: the model's 2D marker height).
    #[arg(long, value_name = "Z")]
    height: Option<f32>,
    /// Let a sender's markers go after this many seconds without a frame
    /// (0: hold them until the next frame, however long).
    #[arg(long, value_name = "SECONDS", default_value_t = phyxel_io::source::DEFAULT_SILENCE, value_parser = non_negative)]
    silence: f64,
    /// Take input only from these senders: addresses, networks or host
    /// names (`127.0.0.1`, `192.168.10.0/24`, `::1`), comma-separated or
    /// repeated; the rest is dropped and counted (`not_allowed`). Default: anyone.
    #[arg(long, value_name = "ADDR[,ADDR…]", value_delimiter = ',')]
    allow: Vec<String>,
    /// Let `/phyxel/param/…` from the OSC sources change the model (off by default).
    #[arg(long)]
    live_params: bool,
}

fn non_negative(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v >= 0.0 && v.is_finite() => Ok(v),
        _ => Err(format!("expected seconds ≥ 0, got `{s}`")),
    }
}

pub(crate) fn parse_pair(s: &str) -> Result<[f32; 2], String> {
    let (a, b) = s.split_once(',').ok_or_else(|| format!("expected X,Y, got `{s}`"))?;
    let p = |v: &str| v.trim().parse::<f32>().map_err(|_| format!("`{v}` is not a number"));
    Ok([p(a)?, p(b)?])
}

#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct SourcesFile {
    source: Vec<SourceSpec>,
}

impl SourceArgs {
    pub fn is_empty(&self) -> bool {
        self.udp.is_empty() && self.osc.is_empty() && self.tcp.is_empty() && self.sources.is_none()
    }

    pub fn specs(&self) -> Result<Vec<SourceSpec>> {
        let mapping = Mapping {
            swap_xy: self.swap_xy,
            flip_x: self.flip_x,
            flip_y: self.flip_y,
            scale: [self.scale; 3],
            offset: self.offset.map_or([0.0; 3], |o| [o[0], o[1], 0.0]),
            height: self.height,
            ..Mapping::default()
        };
        let mut out = Vec::new();
        for (t, list) in [(Transport::Udp, &self.udp), (Transport::Osc, &self.osc), (Transport::Tcp, &self.tcp)] {
            for a in list {
                let mut s = SourceSpec::new(t, a);
                s.order = self.order;
                s.timing = if self.interpolate { Timing::Interpolate } else { Timing::Hold };
                s.mapping = mapping.clone();
                s.silence = self.silence;
                s.allow = (!self.allow.is_empty()).then(|| self.allow.clone());
                s.params = self.live_params && t == Transport::Osc;
                out.push(s);
            }
        }
        if let Some(p) = &self.sources {
            let text = std::fs::read_to_string(p).with_context(|| format!("cannot read {}", p.display()))?;
            let f: SourcesFile = toml::from_str(&text).map_err(|e| {
                let line = e.span().map_or(1, |s| text[..s.start].matches('\n').count() + 1);
                anyhow::anyhow!("{}:{line}: {}", p.display(), e.message())
            })?;
            if f.source.len() > MAX_SOURCES as usize {
                bail!(
                    "{}: {} sources, more than the {MAX_SOURCES} a session holds; nothing was opened",
                    p.display(),
                    f.source.len()
                );
            }
            out.extend(f.source);
        }
        for s in &out {
            // every source's allow list is read before any port is bound
            s.allow_list().map_err(|e| anyhow::anyhow!("source `{}`: {e}", s.display_name()))?;
        }
        if out.is_empty() {
            bail!("no source: give --udp, --osc or --tcp ADDR (or --sources FILE.toml)");
        }
        Ok(out)
    }
}

/// A started source's name, address and counters (kept when the source itself goes into the merge).
pub struct Watched {
    pub name: String,
    pub address: String,
    pub counters: Arc<Counters>,
}

impl Watched {
    /// A network source just opened, its `listening: … on ADDR` line printed.
    pub fn listening(spec: &phyxel_io::source::SourceSpec, h: &phyxel_session::SourceHandle) -> Watched {
        let address = h.local.clone().unwrap_or_default();
        println!("listening: {} on {address}", spec.display_name());
        if let Some(e) = &h.exposure {
            println!("  {e}");
        }
        let counters = h.counters.clone().expect("a network source counts");
        Watched { name: spec.display_name(), address, counters }
    }

    pub fn stats(&self) -> SourceStats {
        self.counters.snapshot(&self.name, &self.address)
    }
}

pub fn start_sources(specs: &[SourceSpec], shared: &Shared) -> Result<(Vec<LiveSource>, Vec<Watched>)> {
    let mut live = Vec::new();
    let mut watched = Vec::new();
    for s in specs {
        let l = LiveSource::start(s, shared).with_context(|| format!("source `{}`", s.display_name()))?;
        println!("listening: {} on {}", l.name, l.local);
        println!("  {}", l.exposure);
        watched.push(Watched { name: l.name.clone(), address: l.local.to_string(), counters: l.counters().clone() });
        live.push(l);
    }
    std::io::stdout().flush().ok();
    Ok((live, watched))
}

pub fn print_source_summary(s: &SourceStats) {
    let reasons: Vec<String> = s.invalid_by_reason.iter().map(|(k, v)| format!("{k} {v}")).collect();
    println!(
        "{} ({}): {} frames received, {} taken, {} invalid{}, {} lost, {} out of order, {} params applied, {} refused{}",
        s.name,
        s.address,
        s.received,
        s.taken,
        s.invalid,
        if reasons.is_empty() { String::new() } else { format!(" ({})", reasons.join(", ")) },
        s.lost,
        s.out_of_order,
        s.params_applied,
        s.params_refused,
        [
            (s.not_allowed, "not allowed"),
            (s.connections_refused, "connections refused"),
            (s.unstable_markers, "markers left out (unstable)")
        ]
        .iter()
        .filter(|(n, _)| *n > 0)
        .map(|(n, what)| format!(", {n} {what}"))
        .collect::<String>()
    );
}
