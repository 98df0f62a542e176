//! `phyxel bench`: the paper's configuration (Table 1) against a bare
//! stencil, on each backend asked for.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};

use phyxel::bench::{self, BenchConfig};
use phyxel::coefficients::Coefficients;
use phyxel::{Backend, CpuSimulation};

use phyxel_session::BackendChoice;

use crate::args::parse_grid;

/// The backends a bench measures: one choice, or both side by side.
#[derive(Clone)]
pub struct Backends(Vec<BackendChoice>);

fn parse_backends(s: &str) -> Result<Backends, String> {
    match s {
        "all" => Ok(Backends(vec![BackendChoice::Cpu, BackendChoice::Gpu])),
        _ => Ok(Backends(vec![s.parse()?])),
    }
}

impl Backends {
    /// Whether the CPU is measured, and the GPU to measure (`gpu`: any
    /// adapter, a software one included; `auto`: a hardware one, else the CPU).
    fn resolve(&self) -> Result<(bool, Option<std::sync::Arc<phyxel_gpu::Gpu>>), phyxel_gpu::GpuError> {
        let mut cpu = false;
        let mut gpu = None;
        for b in &self.0 {
            match b.gpu()? {
                Some(g) => gpu = Some(g),
                None => cpu = true,
            }
        }
        Ok((cpu, gpu))
    }
}

#[derive(Args)]
pub struct BenchArgs {
    /// Grid size WxH.
    #[arg(long, default_value = "1100x1100", value_parser = parse_grid)]
    grid: [usize; 2],
    /// Marker counts, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "1,20,50,100,300,1000,10000")]
    markers: Vec<usize>,
    /// Timed steps per row (after a warm-up of a tenth as many).
    #[arg(long, default_value_t = 500)]
    steps: usize,
    /// Worker threads (default: all cores).
    #[arg(long)]
    threads: Option<usize>,
    /// Backends to measure: cpu, gpu (a software one included), auto, or all (cpu and gpu side by side).
    #[arg(long, value_name = "BACKEND", default_value = "cpu", value_parser = parse_backends)]
    backend: Backends,
    /// Also write the results as JSON.
    #[arg(long, value_name = "FILE")]
    json: Option<PathBuf>,
    /// Instead of the table: the simulation's steps/s with a quiet UDP source
    /// and while a flood of datagrams, half malformed, hits it.
    #[arg(long)]
    flood: bool,
    /// With --flood: datagrams to send.
    #[arg(long, default_value_t = 100_000)]
    datagrams: u64,
    /// Instead of the table: frames of 300 markers at 1 kHz into a UDP source
    /// for --seconds (5 by default here) while every core is kept busy on
    /// purpose, with the kernel's default receive buffer and with phyxel's:
    /// the frames each lost.
    #[arg(long)]
    under_load: bool,
    /// Instead of the table: the step time of each upstream scene alone; or,
    /// given scenes (`--upstream smoke,rain`), the whole chain at --grid: the
    /// scene's markers read by the session each step.
    #[arg(long, value_name = "SCENES", num_args = 0..=1, value_delimiter = ',', default_missing_value = "")]
    upstream: Option<Vec<String>>,
    /// Instead of the table: what computing the markers' reactions and each
    /// live output cost a step (the first of --markers, 300 by default).
    #[arg(long)]
    outputs: bool,
    /// Instead of the table: a sounding model at audio rate (the struck-membrane skin at 64² and
    /// 128², its marker and a listening point, stepped through the session a sample a step)
    /// against real time.
    #[arg(long)]
    audio: bool,
    /// Instead of the table: the volume's table (the 3D DPCM), cubes of --cubes phyxels a side
    /// × --markers (1, 300, 1000 by default), on each --backend.
    #[arg(long = "3d")]
    volume: bool,
    /// With --3d: the cubes' sides, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "64,128,256")]
    cubes: Vec<usize>,
    /// With --3d: seconds of timing per row at the most.
    #[arg(long, default_value_t = 4.0)]
    seconds: f64,
}

pub fn bench_cmd(a: BenchArgs) -> Result<()> {
    phyxel_session::Placement::check_threads(a.threads).map_err(|e| anyhow::anyhow!("--threads: {e}"))?;
    if a.flood {
        return crate::listen::flood_bench(a.grid, a.threads, a.datagrams, 100);
    }
    if a.under_load {
        let seconds = if a.seconds == 4.0 { 5.0 } else { a.seconds };
        return crate::listen::under_load_bench(seconds, 300, 1000.0);
    }
    if let Some(names) = &a.upstream {
        let names: Vec<String> = names.iter().filter(|n| !n.is_empty()).cloned().collect();
        if names.is_empty() {
            return crate::upstream::bench_upstream();
        }
        return crate::upstream::bench_coated(&names, a.grid, a.threads, a.steps.max(256) as u64);
    }
    if a.audio {
        return bench_audio(a.threads);
    }
    if a.outputs {
        let m = if a.markers == [1, 20, 50, 100, 300, 1000, 10000] { 300 } else { a.markers[0] };
        return bench_outputs(a.grid, a.threads, m, a.steps.max(1000));
    }
    anyhow::ensure!(a.steps > 0, "--steps must be at least 1");
    if a.volume {
        let markers =
            if a.markers == [1, 20, 50, 100, 300, 1000, 10000] { vec![1, 300, 1000] } else { a.markers.clone() };
        return bench_volume(&a.cubes, &markers, &a, a.json.as_deref());
    }
    let cfg = BenchConfig {
        grid: a.grid,
        markers: a.markers.clone(),
        steps: a.steps,
        warmup: (a.steps / 10).max(5),
        threads: a.threads,
    };
    let mut reports = Vec::new();
    let (cpu, gpu) = a.backend.resolve()?;
    if cpu {
        let threads = a.threads;
        let mut make = |c: Coefficients| -> Box<dyn Backend> { Box::new(CpuSimulation::with_threads(c, threads)) };
        reports.push(bench_one(&cfg, "cpu", &mut make));
    }
    if let Some(gpu) = gpu {
        if gpu.is_software() {
            eprintln!("note: {} is a software rasteriser: its figures say nothing of a real GPU", gpu.describe());
        }
        // fail here, with the reason, rather than inside the timing loop
        let probe = Coefficients::new(&bench::model(cfg.grid), &phyxel::model::Origin::BuiltIn("bench".into()))?;
        drop(phyxel_gpu::GpuSimulation::new(gpu.clone(), probe)?);
        let mut make = |c: Coefficients| -> Box<dyn Backend> {
            Box::new(phyxel_gpu::GpuSimulation::new(gpu.clone(), c).expect("the GPU took this grid a moment ago"))
        };
        reports.push(bench_one(&cfg, "gpu", &mut make));
    }
    for r in &reports {
        print_report(r, &cfg);
    }
    if reports.len() == 2 {
        println!("\nside by side (steps/s)");
        println!("{:>8} {:>12} {:>12} {:>12}", "markers", "cpu", "gpu", "paper (Hz)");
        println!(
            "{:>8} {:>12.0} {:>12.0} {:>12}",
            "bare", reports[0].bare_steps_per_s, reports[1].bare_steps_per_s, "—"
        );
        for (c, g) in reports[0].results.iter().zip(&reports[1].results) {
            let paper = bench::paper_figure(c.markers).map(|p| format!("{p:.0}")).unwrap_or_else(|| "—".into());
            println!("{:>8} {:>12.0} {:>12.0} {:>12}", c.markers, c.steps_per_s, g.steps_per_s, paper);
        }
    }
    if let Some(path) = &a.json {
        let one = |r: &bench::BenchReport| {
            serde_json::json!({
                "grid": r.grid,
                "backend": r.backend,
                "threads": if r.backend == "cpu" { serde_json::json!(a.threads.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))) } else { serde_json::Value::Null },
                "describe": r.describe,
                "bare_steps_per_s": r.bare_steps_per_s,
                "results": r.results,
            })
        };
        let json = if reports.len() == 1 {
            one(&reports[0])
        } else {
            serde_json::json!(reports.iter().map(one).collect::<Vec<_>>())
        };
        std::fs::write(path, serde_json::to_string_pretty(&json)?)
            .with_context(|| format!("cannot write {}", path.display()))?;
        println!("results written to {}", path.display());
    }
    Ok(())
}

/// GB/s with the digits that matter: a real card moves hundreds, a software
/// rasteriser a fraction of one (which "0" would hide).
fn bandwidth(gbs: f64) -> String {
    if gbs >= 10.0 {
        format!("{gbs:.0}")
    } else {
        format!("{gbs:.2}")
    }
}

/// The state a step moves per phyxel at the least: heights z[n] and z[n−1]
/// and the rest length read, z[n+1] and the rest length written (f32 each).
pub const STATE_BYTES_PER_PHYXEL: f64 = 20.0;

fn bench_one(cfg: &BenchConfig, name: &str, make: &mut bench::MakeBackend) -> bench::BenchReport {
    let total = (cfg.steps * (cfg.markers.len() + 1)) as u64;
    let bar = ProgressBar::new(total);
    bar.set_style(
        ProgressStyle::with_template(&format!("bench {name} {{bar:40.cyan/blue}} {{pos}}/{{len}} steps  eta {{eta}}"))
            .unwrap(),
    );
    let report = bench::run(cfg, name, make, &mut || bar.inc(1));
    bar.finish_and_clear();
    report
}

fn print_report(report: &bench::BenchReport, cfg: &BenchConfig) {
    println!(
        "phyxel bench — {}×{} phyxels, {}, {} steps per row; moore topology, visco-elastic links, plastic ground, markers R = 10 phyxels on random paths",
        report.grid[0], report.grid[1], report.describe, cfg.steps
    );
    println!(
        "bare stencil (8-neighbour visco-elastic, no plastic, no markers): {:.0} steps/s, {:.3} ns per phyxel-step",
        report.bare_steps_per_s,
        1e9 / (report.bare_steps_per_s * (report.grid[0] * report.grid[1]) as f64)
    );
    // the floor (CPU): the one-marker step plus every pair within R at the
    // marker law's packed-lane cost, over the threads
    let one = report.results.iter().find(|r| r.markers == 1).map(|r| r.steps_per_s);
    let floor_ns = (report.backend == "cpu").then(bench::law_ns_per_pair);
    let threads = cfg.threads.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get())) as f64;
    if let Some(ns) = floor_ns {
        println!("marker law alone: {ns:.3} ns a pair on one core (the floor under any exact kernel)");
    }
    println!(
        "{:>8} {:>10} {:>15} {:>8} {:>11} {:>11} {:>9} {:>11} {:>9}",
        "markers", "steps/s", "ns/phyxel-step", "of bare", "pairs/step", "floor", "of floor", "paper (Hz)", "vs paper"
    );
    for r in &report.results {
        let paper = bench::paper_figure(r.markers);
        let floor = match (floor_ns, one) {
            (Some(ns), Some(one)) => Some(1.0 / (1.0 / one + r.pairs_per_step * ns * 1e-9 / threads)),
            _ => None,
        };
        println!(
            "{:>8} {:>10.0} {:>15.3} {:>7.2}× {:>11.0} {:>11} {:>9} {:>11} {:>9}",
            r.markers,
            r.steps_per_s,
            r.ns_per_phyxel_step,
            report.bare_steps_per_s / r.steps_per_s,
            r.pairs_per_step,
            floor.map(|f| format!("{f:.0}")).unwrap_or_else(|| "—".into()),
            floor.map(|f| format!("{:.0}%", 100.0 * r.steps_per_s / f)).unwrap_or_else(|| "—".into()),
            paper.map(|p| format!("{p:.0}")).unwrap_or_else(|| "—".into()),
            paper.map(|p| format!("{:.0}×", r.steps_per_s / p)).unwrap_or_else(|| "—".into()),
        );
    }
    if report.backend == "gpu" {
        // ~20 bytes of state a phyxel a step: z[n], z[n−1] and the rest length read, z[n+1] and it written
        let bytes = STATE_BYTES_PER_PHYXEL * (report.grid[0] * report.grid[1]) as f64;
        for r in &report.results {
            println!(
                "{:>8} markers: {} GB/s of state moved ({STATE_BYTES_PER_PHYXEL} B a phyxel-step)",
                r.markers,
                bandwidth(r.steps_per_s * bytes / 1e9)
            );
        }
    }
    if let (Some(one), Some(big)) = (one, report.results.iter().max_by_key(|r| r.markers)) {
        if big.markers > 1 {
            println!("{} markers cost {:.2}× one marker", big.markers, one / big.steps_per_s);
        }
    }
}

/// `phyxel bench --outputs`: steps/s of a session on the bench model with
/// `markers` markers on random walks, without and with reactions and each
/// live output (at 60 Hz of model time, to receivers on this machine that
/// read everything); each row the best of [`ROUNDS`] runs of `steps` steps.
fn bench_outputs(grid: [usize; 2], threads: Option<usize>, markers: usize, steps: usize) -> Result<()> {
    use phyxel_session::{OutputKind, OutputSpec, Placement, Session};
    use std::io::Read;
    use std::time::Instant;

    // receivers that take everything, as a program on the other end would
    let udp = std::net::UdpSocket::bind("127.0.0.1:0")?;
    let tcp = std::net::TcpListener::bind("127.0.0.1:0")?;
    let (udp_at, tcp_at) = (udp.local_addr()?.to_string(), tcp.local_addr()?.to_string());
    std::thread::spawn(move || {
        let mut b = vec![0u8; 65536];
        while udp.recv(&mut b).is_ok() {}
    });
    std::thread::spawn(move || {
        for c in tcp.incoming().flatten() {
            std::thread::spawn(move || {
                let mut c = c;
                let mut b = vec![0u8; 1 << 16];
                while c.read(&mut b).is_ok_and(|n| n > 0) {}
            });
        }
    });
    let shm = format!("phyxel-bench-{}", std::process::id());
    let rows: Vec<(&str, bool, Option<OutputSpec>)> = vec![
        ("no output", false, None),
        ("reactions only", true, None),
        ("OSC, markers", false, Some(OutputSpec::new(OutputKind::Osc(udp_at.clone())))),
        (
            "OSC, markers + 64×64 field",
            false,
            Some(OutputSpec { heights: Some([64, 64]), ..OutputSpec::new(OutputKind::Osc(udp_at.clone())) }),
        ),
        ("UDP forces frames", false, Some(OutputSpec::new(OutputKind::Udp(udp_at)))),
        ("TCP forces frames", false, Some(OutputSpec::new(OutputKind::Tcp(tcp_at)))),
        ("shared memory, whole field", false, Some(OutputSpec::new(OutputKind::Shm(shm)))),
    ];
    let model = bench::model(grid);
    let origin = phyxel::model::Origin::BuiltIn("bench".into());
    let coef = Coefficients::new(&model, &origin)?;
    let placement = Placement::new(BackendChoice::Cpu).with_threads(threads);
    println!(
        "phyxel bench --outputs — {}×{} phyxels, {markers} markers on random walks, outputs at 60 Hz of a {:.0} Hz model; best of {ROUNDS} × {steps} steps",
        grid[0],
        grid[1],
        1.0 / coef.tech
    );
    println!("{:<28} {:>10} {:>12} {:>10}", "", "steps/s", "µs/step", "cost");
    // the rows in rounds, each round every row once: a shared machine's
    // slow spells then fall on every row alike; each row's best round counts
    let mut best = vec![f64::INFINITY; rows.len()];
    for _ in 0..ROUNDS {
        for (k, (_, react, spec)) in rows.iter().enumerate() {
            let mut s = Session::new(model.clone(), origin.clone(), coef.clone(), placement.clone())?;
            s.add_marker_source(Box::new(bench::random_walks(&coef, markers)))?;
            s.track_reactions(*react);
            if let Some(spec) = spec {
                s.add_output(spec.clone())?;
            }
            s.step((steps / 10) as u64)?;
            let t0 = Instant::now();
            s.step(steps as u64)?;
            best[k] = best[k].min(t0.elapsed().as_secs_f64() / steps as f64);
        }
    }
    for (k, (name, _, _)) in rows.iter().enumerate() {
        let cost = if k == 0 { "—".to_string() } else { format!("{:+.1}%", 100.0 * (best[k] / best[0] - 1.0)) };
        println!("{:<28} {:>10.0} {:>12.1} {:>10}", name, 1.0 / best[k], best[k] * 1e6, cost);
    }
    Ok(())
}

/// `phyxel bench --audio`: the struck membrane at 64² and 128² heard at one
/// point, through the session as `run --audio` steps it; steps/s against
/// its rate, best of [`ROUNDS`] runs of a second of sound.
fn bench_audio(threads: Option<usize>) -> Result<()> {
    use phyxel_session::{Placement, Session};
    use std::time::Instant;

    println!("phyxel bench --audio — struck-membrane at 48 kHz, its marker, one listening point; best of {ROUNDS} × 1 s of sound");
    println!("{:>8} {:>12} {:>10} {:>14}", "grid", "steps/s", "µs/step", "× real time");
    for n in [64usize, 128] {
        let mut best = f64::INFINITY;
        let mut rate = 0.0;
        let mut describe = String::new();
        for _ in 0..ROUNDS {
            let placement = Placement::new(BackendChoice::Cpu).with_threads(threads);
            let mut s = Session::open("struck-membrane", Some([n, n]), false, placement)?;
            s.start_own_source()?;
            s.listen(&[phyxel::audio::ListenSpec::phyxel(n / 3, n / 2, phyxel::audio::Quantity::Displacement)], 1)?;
            s.listening_mut().expect("listening").keep(true);
            rate = 1.0 / s.coefficients().tech;
            let steps = rate.round() as u64;
            let t0 = Instant::now();
            s.step(steps)?;
            best = best.min(t0.elapsed().as_secs_f64() / steps as f64);
            describe = s.simulation().describe();
        }
        println!(
            "{:>8} {:>12.0} {:>10.2} {:>13.2}×   {describe}",
            format!("{n}²"),
            1.0 / best,
            best * 1e6,
            1.0 / (best * rate)
        );
    }
    Ok(())
}

/// Rounds of `bench --outputs`.
const ROUNDS: usize = 5;

/// `phyxel bench --3d`: steps per second of the volume benchmark
/// (`phyxel::bench::volume_model`) per cube and marker count, on each backend asked for.
fn bench_volume(cubes: &[usize], markers: &[usize], a: &BenchArgs, json: Option<&std::path::Path>) -> Result<()> {
    use phyxel::volume::{VolumeBackend, VolumeCoefficients, VolumeCpu};
    for &n in cubes {
        anyhow::ensure!((3..=1024).contains(&n), "--cubes: a side of {n} phyxels (3 to 1024)");
        let m = bench::volume_model(n);
        VolumeCoefficients::new(&m, &phyxel::model::Origin::BuiltIn("bench-3d".into()))?;
    }
    let (cpu, gpu) = a.backend.resolve()?;
    if let Some(g) = &gpu {
        if g.is_software() {
            eprintln!("note: {} is a software rasteriser: its figures say nothing of a real GPU", g.describe());
        }
        // fail here, with the reason, rather than inside the timing loop
        for &n in cubes {
            let m = bench::volume_model(n);
            let c = VolumeCoefficients::new(&m, &phyxel::model::Origin::BuiltIn("bench-3d".into()))?;
            drop(phyxel_gpu::GpuVolume::new(g.clone(), c).with_context(|| format!("bench --3d at {n}³ on the GPU"))?);
        }
    }
    let backends: Vec<&str> = [cpu.then_some("cpu"), gpu.as_ref().map(|_| "gpu")].into_iter().flatten().collect();
    let bar = ProgressBar::new((cubes.len() * markers.len() * backends.len()) as u64);
    bar.set_style(ProgressStyle::with_template("bench --3d {bar:40.cyan/blue} {pos}/{len} rows  {msg}").unwrap());
    let mut rows: Vec<(String, bench::VolumeBenchRow)> = Vec::new();
    let mut described = Vec::new();
    for &backend in &backends {
        let threads = a.threads;
        let mut make = |c: VolumeCoefficients| -> Box<dyn VolumeBackend> {
            match (&gpu, backend) {
                (Some(g), "gpu") => {
                    Box::new(phyxel_gpu::GpuVolume::new(g.clone(), c).expect("the GPU took this volume a moment ago"))
                }
                _ => Box::new(VolumeCpu::with_threads(c, threads)),
            }
        };
        let mut describe = String::new();
        for &n in cubes {
            for &k in markers {
                bar.set_message(format!("{backend}: {n}³, {k} markers"));
                let (row, d) = bench::time_volume(n, k, a.steps, a.seconds, &mut make);
                describe = d;
                rows.push((backend.to_string(), row));
                bar.inc(1);
            }
        }
        described.push(describe);
    }
    bar.finish_and_clear();
    println!(
        "phyxel bench --3d — {}; free phyxels, face links (visco-elastic), plastic ground, \
         markers R = 3 phyxels on random walks over the top",
        described.join("; ")
    );
    println!("{:>8} {:>10} {:>8} {:>12} {:>22}", "backend", "cube", "markers", "steps/s", "ns per phyxel-step");
    for (b, r) in &rows {
        println!(
            "{:>8} {:>10} {:>8} {:>12.1} {:>22.2}",
            b,
            format!("{}³", r.size[0]),
            r.markers,
            r.steps_per_s,
            r.ns_per_phyxel_step
        );
    }
    if let Some(path) = json {
        let results: Vec<serde_json::Value> = rows
            .iter()
            .map(|(b, r)| {
                let mut v = serde_json::to_value(r).unwrap_or_default();
                v["backend"] = serde_json::json!(b);
                v
            })
            .collect();
        let v = serde_json::json!({ "describe": described, "results": results });
        std::fs::write(path, serde_json::to_string_pretty(&v)?)
            .with_context(|| format!("cannot write {}", path.display()))?;
        println!("results written to {}", path.display());
    }
    Ok(())
}
