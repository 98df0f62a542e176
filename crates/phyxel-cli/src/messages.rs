//! How phyxel's warnings and errors read on stderr: `warning: file:line: …`,
//! one plain line each — no timestamps, no internal module paths, and
//! colour only on a terminal when `NO_COLOR` is unset.

use std::fmt;
use std::io::IsTerminal;

use tracing::{Event, Level, Subscriber};
use tracing_subscriber::fmt::format::Writer;
use tracing_subscriber::fmt::{FmtContext, FormatEvent, FormatFields};
use tracing_subscriber::registry::LookupSpan;

/// Whether stderr gets colour: a terminal, and no `NO_COLOR` (no-color.org).
pub fn colour() -> bool {
    std::io::stderr().is_terminal() && std::env::var_os("NO_COLOR").is_none_or(|v| v.is_empty())
}

/// Install the formatter; `PHYXEL_LOG` sets the level (default: phyxel's
/// warnings, and none of the graphics drivers' complaints while looking
/// for a GPU on a machine that has none — errors that matter come back
/// through wgpu's API and are said by phyxel).
pub fn init() {
    let colour = colour();
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_env("PHYXEL_LOG")
                .unwrap_or_else(|_| "warn,wgpu_hal=off,wgpu_core=off".into()),
        )
        .with_writer(std::io::stderr)
        .with_ansi(colour)
        .event_format(Plain { colour })
        .init();
}

/// `level: message`, like a compiler's diagnostics.
struct Plain {
    colour: bool,
}

impl<S, N> FormatEvent<S, N> for Plain
where
    S: Subscriber + for<'a> LookupSpan<'a>,
    N: for<'a> FormatFields<'a> + 'static,
{
    fn format_event(&self, ctx: &FmtContext<'_, S, N>, mut w: Writer<'_>, event: &Event<'_>) -> fmt::Result {
        let (word, code) = match *event.metadata().level() {
            Level::ERROR => ("error", "31"),
            Level::WARN => ("warning", "33"),
            Level::INFO => ("info", "32"),
            Level::DEBUG => ("debug", "34"),
            Level::TRACE => ("trace", "35"),
        };
        if self.colour {
            write!(w, "\x1b[1;{code}m{word}\x1b[0m: ")?;
        } else {
            write!(w, "{word}: ")?;
        }
        ctx.field_format().format_fields(w.by_ref(), event)?;
        writeln!(w)
    }
}
