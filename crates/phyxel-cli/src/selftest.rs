//! `phyxel selftest`: the backends' agreement checks run by the binary
//! itself (`phyxel_gpu::selftest`, the same code as the test suite), so
//! that a machine with a card and no crate registry checks a release
//! binary copied to it (docs/gpu.md#measuring-a-card).

use std::path::PathBuf;
use std::time::Duration;

use anyhow::{bail, Context, Result};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};

use phyxel_gpu::selftest::{self, Event, Options};
use phyxel_gpu::{AdapterChoice, Gpu};

#[derive(Args)]
pub struct SelftestArgs {
    /// Check the GPU too: every preset, random coats and volumes against the
    /// CPU, each rendering mode against its reference picture, long runs in
    /// constant memory. Takes the first adapter, a software one included;
    /// without one this fails, saying why.
    #[arg(long)]
    gpu: bool,
    /// Random coats to draw (each run on the reference, the fast CPU kernel and the GPU).
    #[arg(long, default_value_t = Options::default().coats)]
    coats: usize,
    /// Random volumes to draw.
    #[arg(long, default_value_t = Options::default().volumes)]
    volumes: usize,
    /// The random cases' first seed (the same seed draws the same cases).
    #[arg(long, default_value_t = Options::default().seed)]
    seed: u64,
    /// Also write the outcomes as JSON.
    #[arg(long, value_name = "FILE")]
    json: Option<PathBuf>,
}

pub fn selftest_cmd(a: SelftestArgs) -> Result<()> {
    let gpu = if a.gpu {
        let g = Gpu::new(AdapterChoice::Any).context("`selftest --gpu` needs a GPU adapter")?;
        let i = &g.info;
        println!("adapter: {}", g.describe());
        println!("driver:  {} {}", i.driver, i.driver_info);
        Some(g)
    } else {
        println!("the CPU kernels against the reference (`--gpu` checks the GPU too)");
        None
    };
    let options = Options { coats: a.coats, volumes: a.volumes, seed: a.seed };
    let bar = ProgressBar::new_spinner();
    bar.set_style(ProgressStyle::with_template("{spinner} {msg} {elapsed}").expect("a fixed template"));
    bar.enable_steady_tick(Duration::from_millis(200));
    let outcomes = selftest::run(gpu.as_ref(), &options, &mut |e| match e {
        Event::Starting { check, index, total } => bar.set_message(format!("{}/{total} {check}", index + 1)),
        // printed past the spinner, which a pipe or a log does not show
        Event::Done(o) => bar.suspend(|| match &o.result {
            Ok(what) => println!("ok    {} ({:.1} s): {what}", o.check, o.seconds),
            Err(why) => println!("FAIL  {} ({:.1} s): {why}", o.check, o.seconds),
        }),
    });
    bar.finish_and_clear();
    if let Some(path) = &a.json {
        let rows: Vec<_> = outcomes
            .iter()
            .map(|o| {
                serde_json::json!({
                    "check": o.check,
                    "passed": o.result.is_ok(),
                    "detail": match &o.result { Ok(s) | Err(s) => s },
                    "seconds": o.seconds,
                })
            })
            .collect();
        let adapter = gpu.as_ref().map(|g| g.describe());
        let doc = serde_json::json!({ "adapter": adapter, "checks": rows });
        std::fs::write(path, serde_json::to_string_pretty(&doc)?)
            .with_context(|| format!("writing {}", path.display()))?;
    }
    let failed = outcomes.iter().filter(|o| o.result.is_err()).count();
    let seconds: f64 = outcomes.iter().map(|o| o.seconds).sum();
    if failed > 0 {
        bail!("{failed} of {} checks failed ({seconds:.0} s)", outcomes.len());
    }
    println!("all {} checks passed ({seconds:.0} s)", outcomes.len());
    Ok(())
}
