//! The live-output flags `run` and `listen` share (docs/output.md#live-output).

use clap::Args;

use phyxel_io::wire::out::Sample;
use phyxel_session::{OutputKind, OutputSpec, Session};

#[derive(Args, Default)]
pub struct OutputArgs {
    /// Send OSC bundles of what each marker feels (and, with --osc-heights, the field) to HOST:PORT.
    #[arg(long, value_name = "HOST:PORT")]
    pub osc_out: Vec<String>,
    /// Send forces frames (flag 0xFFFFFFFD, the paper's frame style) to HOST:PORT over UDP.
    #[arg(long, value_name = "HOST:PORT")]
    pub udp_out: Vec<String>,
    /// Send forces frames on a TCP stream to a program listening on HOST:PORT.
    #[arg(long, value_name = "HOST:PORT")]
    pub tcp_out: Vec<String>,
    /// Write the latest field into a shared-memory file (a bare NAME goes in /dev/shm).
    #[arg(long, value_name = "NAME")]
    pub shm: Vec<String>,
    /// Ticks per second of model time of every output above.
    #[arg(long, value_name = "HZ", default_value_t = 60.0, value_parser = crate::args::positive_number)]
    pub out_rate: f64,
    /// With --osc-out: also send the field downsampled to WxH.
    #[arg(long, value_name = "WxH", value_parser = crate::args::parse_grid)]
    pub osc_heights: Option<[usize; 2]>,
    /// With --osc-heights: f32 values, or u16 levels between each frame's lowest and highest.
    #[arg(long, value_name = "f32|u16", default_value = "f32")]
    pub osc_heights_format: Sample,
    /// With --shm: the field downsampled to WxH (default: the grid's size).
    #[arg(long, value_name = "WxH", value_parser = crate::args::parse_grid)]
    pub shm_size: Option<[usize; 2]>,
    /// Send what each marker feels back to the upstream model at HOST:PORT (forces frames over UDP),
    /// for a two-way coupling (`phyxel upstream … --feedback-listen`).
    #[arg(long, value_name = "HOST:PORT")]
    pub feedback: Option<String>,
    /// With --feedback: frames per second of model time.
    #[arg(long, value_name = "HZ", default_value_t = 500.0, value_parser = crate::args::positive_number)]
    pub feedback_rate: f64,
}

impl OutputArgs {
    /// Whether no live output is asked for.
    pub fn is_empty(&self) -> bool {
        self.osc_out.is_empty()
            && self.udp_out.is_empty()
            && self.tcp_out.is_empty()
            && self.shm.is_empty()
            && self.feedback.is_none()
    }

    /// The outputs asked for, each checked and opened in `session`.
    pub fn start(&self, session: &mut Session) -> anyhow::Result<()> {
        let mut specs = Vec::new();
        let spec = |kind: OutputKind| OutputSpec { rate: self.out_rate, ..OutputSpec::new(kind) };
        for a in &self.osc_out {
            let mut s = spec(OutputKind::Osc(a.clone()));
            s.heights = self.osc_heights;
            s.sample = self.osc_heights_format;
            specs.push(s);
        }
        specs.extend(self.udp_out.iter().map(|a| spec(OutputKind::Udp(a.clone()))));
        specs.extend(self.tcp_out.iter().map(|a| spec(OutputKind::Tcp(a.clone()))));
        for n in &self.shm {
            let mut s = spec(OutputKind::Shm(n.clone()));
            s.heights = self.shm_size;
            specs.push(s);
        }
        if let Some(a) = &self.feedback {
            specs.push(OutputSpec { rate: self.feedback_rate, ..OutputSpec::new(OutputKind::Udp(a.clone())) });
        }
        for s in specs {
            let what = s.describe();
            session.add_output(s)?;
            match session.outputs().last().and_then(|o| o.shm_file()) {
                Some(p) => println!("output: {what} ({})", p.display()),
                None => println!("output: {what}"),
            }
        }
        Ok(())
    }

    /// One line per output of what it sent.
    pub fn report(session: &Session) {
        for o in session.outputs() {
            let c = o.counters();
            let err = c.last_error.map(|e| format!(", {} failed (last: {e})", c.errors)).unwrap_or_default();
            println!("output: {} — {} sent, {} dropped{err}", o.spec().describe(), c.sent, c.dropped);
        }
    }
}
