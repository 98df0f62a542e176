//! The real-time chain as a user runs it: a motion file sent over loopback
//! into `phyxel listen` and `phyxel record`, in separate processes.

use std::io::{BufRead, BufReader, Cursor};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use phyxel::markers::csv::CsvMotion;
use phyxel::Marker;
use phyxel_io::wire::gms::{GmsReader, GmsWriter, Header};

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("phyxel-sources-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// 3 markers on circles, `n` frames at 100 Hz.
fn motion(n: usize) -> Vec<Vec<Marker>> {
    (0..n)
        .map(|f| {
            (0..3u32)
                .map(|k| {
                    let a = f as f32 * 0.05 + k as f32 * 2.0;
                    Marker::new_2d(k, 0.5 + 0.3 * a.cos(), 0.5 + 0.3 * a.sin())
                })
                .collect()
        })
        .collect()
}

fn write_gms(path: &Path, frames: &[Vec<Marker>]) {
    let names: Vec<String> = (0..3).map(|k| format!("marker {k}")).collect();
    let mut w = GmsWriter::new(Cursor::new(Vec::new()), &Header::for_markers("circles", 100.0, &names, false)).unwrap();
    for f in frames {
        let v: Vec<f32> = f.iter().flat_map(|m| [m.x, m.y]).collect();
        w.write_tracks(&v).unwrap();
    }
    std::fs::write(path, w.finish().unwrap().into_inner()).unwrap();
}

/// Start `phyxel ARGS`, wait for its "listening: … on ADDR" line, return the child and ADDR.
fn start_listening(args: &[&str]) -> (Child, String, std::thread::JoinHandle<String>) {
    let (child, mut addrs, log) = start_listening_n(args, 1);
    (child, addrs.remove(0), log)
}

/// Start `phyxel ARGS` and wait for `n` "listening: … on ADDR" lines: their addresses, in order.
fn start_listening_n(args: &[&str], n: usize) -> (Child, Vec<String>, std::thread::JoinHandle<String>) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_phyxel"))
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("start phyxel");
    let out = child.stdout.take().unwrap();
    let (tx, rx) = std::sync::mpsc::channel();
    let reader = std::thread::spawn(move || {
        let mut all = String::new();
        for line in BufReader::new(out).lines() {
            let line = line.unwrap();
            if let Some(addr) = line.strip_prefix("listening: ").and_then(|l| l.rsplit(" on ").next()) {
                let _ = tx.send(addr.to_string());
            }
            all.push_str(&line);
            all.push('\n');
        }
        all
    });
    let addrs = (0..n).map(|_| rx.recv_timeout(Duration::from_secs(60)).expect("phyxel printed its address")).collect();
    (child, addrs, reader)
}

fn send(file: &Path, wire: &str, addr: &str) {
    let o = Command::new(env!("CARGO_BIN_EXE_phyxel"))
        .args(["send", file.to_str().unwrap(), wire, addr])
        .output()
        .expect("run phyxel send");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

#[test]
fn a_gms_file_sent_over_udp_and_osc_is_what_the_simulation_used() {
    let d = tmp("round-trip");
    let frames = motion(100);
    let file = d.join("circles.gms");
    write_gms(&file, &frames);
    for wire in ["--udp", "--osc"] {
        let used = d.join(format!("used{wire}.csv"));
        let stats = d.join(format!("stats{wire}.json"));
        let (child, addr, reader) = start_listening(&[
            "listen",
            wire,
            "127.0.0.1:0",
            "--grid",
            "64x64",
            "--seconds",
            "2.5",
            "--used-markers",
            used.to_str().unwrap(),
            "--stats-json",
            stats.to_str().unwrap(),
            "--fast",
        ]);
        send(&file, wire, &addr);
        let o = child.wait_with_output().unwrap();
        let log = reader.join().unwrap();
        assert!(o.status.success(), "{log}");
        assert!(log.contains("steps/s") && log.contains("frames/s"), "a stats line each second:\n{log}");
        // the frames the steps took are the file's, exactly and in order; a
        // step takes the newest frame, so under load (two frames within one
        // step) a frame may be superseded, never altered or reordered
        let got = CsvMotion::from_file(&used).unwrap();
        let mut got: Vec<&Vec<Marker>> = got.frames().iter().map(|f| &f.1).collect();
        // a second after the sender's last frame its markers are let go
        // (`--silence`): empty steps at the end, and only there
        while got.last().is_some_and(|g| g.is_empty()) {
            got.pop();
        }
        // (how many a step supersedes depends on the machine's load: most survive)
        assert!(got.len() >= 50, "{wire}: {} of 100 frames used\n{log}", got.len());
        let mut k = 0;
        for (n, g) in got.iter().enumerate() {
            while k < frames.len() && frames[k] != **g {
                k += 1;
            }
            assert!(k < frames.len(), "{wire}: used frame {n} is not the file's next frame: {g:?}");
            k += 1;
        }
        let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&stats).unwrap()).unwrap();
        let src = &s["sources"][0];
        assert_eq!(src["received"], 100, "{s}");
        assert_eq!(src["lost"], 0, "{s}");
        assert_eq!(src["invalid"], 0, "{s}");
    }
}

#[test]
fn a_recording_killed_midway_is_a_valid_file() {
    let d = tmp("record");
    let frames = motion(60);
    let file = d.join("circles.gms");
    write_gms(&file, &frames);
    for (signal, name) in [("-KILL", "killed.gms"), ("-TERM", "stopped.gms")] {
        let out = d.join(name);
        let (mut child, addr, reader) =
            start_listening(&["record", "--udp", "127.0.0.1:0", "--out", out.to_str().unwrap()]);
        send(&file, "--udp", &addr);
        // let the recorder see the silence and sync, then stop it the hard or the polite way
        std::thread::sleep(Duration::from_millis(600));
        let k = Command::new("kill").args([signal, &child.id().to_string()]).status().unwrap();
        assert!(k.success());
        let t = Instant::now();
        while child.try_wait().unwrap().is_none() && t.elapsed() < Duration::from_secs(10) {
            std::thread::sleep(Duration::from_millis(20));
        }
        let _ = child.kill();
        let log = reader.join().unwrap();
        let mut r = GmsReader::open(&out).unwrap();
        assert_eq!(r.frame_count(), 60, "{signal}: {:?}\n{log}", r.warnings());
        if signal == "-TERM" {
            assert!(log.contains("recorded 60 frames"), "{log}");
            assert!(r.warnings().is_empty(), "{:?}", r.warnings());
            assert!((r.header().freq - 100.0).abs() < 20.0, "measured rate {}", r.header().freq);
        }
        let mut m = Vec::new();
        for (k, e) in frames.iter().enumerate() {
            r.read_markers(k as u64, &mut m).unwrap();
            assert_eq!(&m, e, "{signal}: frame {k}");
        }
    }
}

fn phyxel(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_phyxel")).args(args).output().expect("run phyxel")
}

#[test]
fn bad_sources_and_files_get_clear_errors() {
    let d = tmp("errors");
    let bad = d.join("bad.toml");
    std::fs::write(&bad, "[[source]]\ntransport = \"udp\"\naddress = \":0\"\nscal = 3\n").unwrap();
    let o = phyxel(&["listen", "--sources", bad.to_str().unwrap(), "--seconds", "1"]);
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && e.contains("bad.toml:4") && e.contains("scal"), "{e}");
    let o = phyxel(&["listen", "--seconds", "1"]);
    assert!(String::from_utf8_lossy(&o.stderr).contains("no source"), "{o:?}");
    let gms = d.join("broken.gms");
    std::fs::write(&gms, b"FORM\0\0\0\x04GMS ").unwrap();
    let o = phyxel(&["run", "--markers", gms.to_str().unwrap(), "--steps", "5", "--grid", "32x32"]);
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && e.contains("broken.gms: byte 12") && e.contains("SCEN"), "{e}");
}

#[test]
fn run_plays_a_gms_file_held_or_interpolated() {
    let d = tmp("run-gms");
    let file = d.join("circles.gms");
    write_gms(&file, &motion(30));
    for extra in [&[][..], &["--interpolate"][..]] {
        let out = d.join("out");
        let mut args =
            vec!["run", "--preset", "loose-soil-tracks", "--grid", "48x40", "--steps", "200", "--every", "100"];
        args.extend(["--markers", file.to_str().unwrap(), "--out", out.to_str().unwrap(), "--gif", "false"]);
        args.extend(extra);
        let o = phyxel(&args);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        assert!(out.join("frame_000200.png").exists());
    }
}

#[test]
fn an_upstream_scene_streams_into_listen() {
    let d = tmp("upstream");
    let o = phyxel(&["upstream"]);
    let t = String::from_utf8_lossy(&o.stdout);
    for s in ["smoke", "boats", "vehicles", "digger", "creature", "rain"] {
        assert!(t.lines().any(|l| l.starts_with(s)), "{t}");
    }
    let o = phyxel(&["upstream", "smoke", "--soak", "2000"]);
    assert!(o.status.success() && String::from_utf8_lossy(&o.stdout).contains("finite throughout"), "{o:?}");
    let stats = d.join("stats.json");
    let (child, addr, reader) = start_listening(&[
        "listen",
        "--udp",
        "127.0.0.1:0",
        "--preset",
        "smoke-coating",
        "--grid",
        "64x64",
        "--seconds",
        "3",
        "--stats-json",
        stats.to_str().unwrap(),
    ]);
    let up = Command::new(env!("CARGO_BIN_EXE_phyxel"))
        .args(["upstream", "boats", "--udp", &addr, "--seconds", "1.5", "--rate", "200"])
        .output()
        .unwrap();
    assert!(up.status.success(), "{}", String::from_utf8_lossy(&up.stderr));
    assert!(String::from_utf8_lossy(&up.stdout).contains("steps/s"), "{up:?}");
    let o = child.wait_with_output().unwrap();
    let log = reader.join().unwrap();
    assert!(o.status.success(), "{log}");
    let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&stats).unwrap()).unwrap();
    let src = &s["sources"][0];
    assert!(src["received"].as_u64().unwrap() > 150, "{s}");
    assert_eq!(src["markers"], 12, "three boats of four markers: {s}");
    assert_eq!(src["invalid"], 0, "{s}");
}

/// `listen --upstream`: the session's scene source on its real-time clock
/// (its own thread), its gesture port opened; a coupled scene is stepped
/// with the paced simulation instead, so that it feels the coat.
#[test]
fn listen_runs_an_upstream_scene_on_its_clock() {
    let d = tmp("listen-upstream");
    for (scene, said) in [("smoke", "on its own thread"), ("boats-afloat", "(coupled) stepped with the simulation")] {
        let stats = d.join(format!("{scene}.json"));
        let o = phyxel(&[
            "listen",
            "--upstream",
            scene,
            "--gesture-osc",
            "127.0.0.1:0",
            "--grid",
            "64x64",
            "--seconds",
            "1.5",
            "--backend",
            "cpu",
            "--stats-json",
            stats.to_str().unwrap(),
        ]);
        let t = String::from_utf8_lossy(&o.stdout);
        assert!(o.status.success(), "{t}{}", String::from_utf8_lossy(&o.stderr));
        assert!(t.contains(said), "{scene}: {t}");
        assert!(t.contains("gesture: osc on 127.0.0.1:"), "{scene}: the gesture's port: {t}");
        let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&stats).unwrap()).unwrap();
        let markers = s["ticks"].as_array().unwrap().last().unwrap()["markers"].as_u64().unwrap();
        assert!(markers > 0, "{scene}: the scene's markers reached the coat: {s}");
    }
}

#[test]
fn run_coats_an_upstream_scene_in_process() {
    let d = tmp("run-upstream");
    let o = phyxel(&[
        "run",
        "--upstream",
        "rain",
        "--grid",
        "64x64",
        "--steps",
        "300",
        "--every",
        "100",
        "--gif",
        "false",
        "--out",
        d.to_str().unwrap(),
    ]);
    let t = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(t.contains("ripples"), "the scene's pairing is the default preset: {t}");
    assert!(d.join("frame_000300.png").exists());
}

/// The two-way coupling across processes, as the paper's chain runs on two
/// machines: `phyxel upstream boats-afloat` sends its hulls to `phyxel
/// listen`, which sends what they feel back; the upstream takes every
/// feedback frame the coat sent, and its hulls float on the coat.
#[test]
fn the_feedback_loop_couples_two_processes_on_loopback() {
    // a free port for the feedback (the upstream binds it)
    let port = std::net::UdpSocket::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    let feedback = format!("127.0.0.1:{port}");
    let (mut listen, addr, out) = start_listening(&[
        "listen",
        "--udp",
        "127.0.0.1:0",
        "--preset",
        "boats-afloat",
        "--grid",
        "128x128",
        "--backend",
        "cpu",
        "--seconds",
        "4",
        "--feedback",
        &feedback,
    ]);
    let up = Command::new(env!("CARGO_BIN_EXE_phyxel"))
        .args(["upstream", "boats-afloat", "--udp", &addr, "--feedback-listen", &feedback, "--seconds", "5"])
        .output()
        .expect("run phyxel upstream");
    assert!(listen.wait().unwrap().success());
    let listened = out.join().unwrap();
    let upstream = String::from_utf8_lossy(&up.stdout);
    assert!(up.status.success(), "{upstream}\n{}", String::from_utf8_lossy(&up.stderr));
    let sent: u64 = listened
        .lines()
        .find_map(|l| l.strip_prefix("output: forces over UDP to ").and_then(|l| l.split(" — ").nth(1)))
        .and_then(|l| l.split(' ').next()?.parse().ok())
        .unwrap_or_else(|| panic!("no output line in:\n{listened}"));
    let taken: u64 = upstream
        .lines()
        .find_map(|l| l.strip_prefix("feedback: ").and_then(|l| l.split(' ').next()?.parse().ok()))
        .unwrap_or_else(|| panic!("no feedback line in:\n{upstream}"));
    eprintln!("feedback frames: {sent} sent, {taken} taken\n{upstream}");
    assert!(sent > 1000, "{sent} feedback frames sent in 4 s at 500 Hz");
    // loopback loses nothing once the upstream listens (it starts a moment after the coat)
    assert!(taken <= sent && taken + 100 >= sent, "{sent} sent, {taken} taken\n{listened}\n{upstream}");
    // the hulls float: their lowest mass stays above the plane, within a marker's radius
    let lowest: Vec<f64> = upstream
        .lines()
        .filter_map(|l| l.trim().strip_prefix("coupled: lowest mass at z = "))
        .filter_map(|l| l.split(' ').next()?.parse().ok())
        .collect();
    assert!(lowest.len() >= 2 && lowest.iter().all(|&z| z > 0.0 && z < 0.05), "{upstream}");
}

/// A volume driven live (docs/model.md#volumes-the-3d-dpcm): a tool's 3D
/// path in a CSV file, sent over UDP by `phyxel send --3d` into `phyxel
/// listen` on the clay block, carves it — the last `--format npy` frame
/// shows the clay pushed aside — and the stats count the frames.
#[test]
fn a_volume_listens_to_a_tool_sent_over_udp() {
    let d = tmp("volume-listen");
    let clay = concat!(env!("CARGO_MANIFEST_DIR"), "/../../data/volumes/clay-block.toml");
    // 1 s at 200 Hz: the tool 5 cm deep, across the block
    let mut csv = String::from("t,id,x,y,z\n");
    for f in 0..200 {
        csv += &format!("{},1,{},0.16,-0.05\n", f as f64 * 0.005, 0.05 + 0.3 * f as f64 / 200.0);
    }
    let file = d.join("tool.csv");
    std::fs::write(&file, csv).unwrap();
    let (out, stats) = (d.join("frames"), d.join("stats.json"));
    let (child, addr, reader) = start_listening(&[
        "listen",
        "--udp",
        "127.0.0.1:0",
        "--preset",
        clay,
        "--seconds",
        "4",
        "--out",
        out.to_str().unwrap(),
        "--format",
        "npy",
        "--every",
        "500",
        "--stats-json",
        stats.to_str().unwrap(),
    ]);
    let o = Command::new(env!("CARGO_BIN_EXE_phyxel"))
        .args(["send", file.to_str().unwrap(), "--udp", &addr, "--3d"])
        .output()
        .expect("run phyxel send");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = child.wait_with_output().unwrap();
    let log = reader.join().unwrap();
    assert!(o.status.success(), "{log}");
    assert!(log.contains("a volume of 48×32×16 phyxels"), "{log}");
    let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&stats).unwrap()).unwrap();
    let received = s["sources"][0]["received"].as_u64().unwrap();
    assert!(received >= 150, "{received} of 200 frames received\n{log}");
    assert_eq!(s["grid"], serde_json::json!([48, 32, 16]));
    let mut frames: Vec<PathBuf> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "npy"))
        .collect();
    frames.sort();
    assert!(frames.len() >= 3, "frames at 0 and every 500 steps: {frames:?}");
    let (shape, u) = phyxel::model::maps::load_npy(frames.last().unwrap()).unwrap();
    assert_eq!(shape, [16, 32, 48, 3]);
    let sideways = u.chunks(3).fold(0.0f32, |a, v| a.max(v[1].abs()));
    assert!(sideways > 1e-3, "the tool pushed the clay aside: {sideways} m\n{log}");
}

/// The network issue's finding, as a user met it: `phyxel listen --tcp`;
/// client A connects and sends nothing; client B sends 500 frames at
/// 250 Hz. Before, B sat in the accept backlog until A closed, and all but
/// its newest frame were superseded at once ("500 received, 2 taken").
#[test]
fn a_silent_tcp_client_does_not_hold_listen_s_port() {
    use std::io::Write;
    let d = tmp("tcp-silent");
    let stats = d.join("stats.json");
    let (child, addr, reader) = start_listening(&[
        "listen",
        "--tcp",
        "127.0.0.1:0",
        "--preset",
        "ripples",
        "--grid",
        "64x64",
        "--seconds",
        "5",
        "--stats-json",
        stats.to_str().unwrap(),
    ]);
    let a = std::net::TcpStream::connect(&addr).unwrap();
    std::thread::sleep(Duration::from_millis(200));
    let mut b = std::net::TcpStream::connect(&addr).unwrap();
    b.set_nodelay(true).unwrap();
    for n in 0..500u32 {
        let mut f = Vec::new();
        phyxel_io::wire::udp::encode(n, &[Marker::new_2d(1, 0.01 * (n % 100) as f32, 0.5)], false, false, &mut f);
        b.write_all(&f).unwrap();
        std::thread::sleep(Duration::from_millis(4));
    }
    drop(a);
    let o = child.wait_with_output().unwrap();
    let log = reader.join().unwrap();
    assert!(o.status.success(), "{log}");
    let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&stats).unwrap()).unwrap();
    let (received, taken) = (s["sources"][0]["received"].as_u64().unwrap(), s["sources"][0]["taken"].as_u64().unwrap());
    assert_eq!(received, 500, "{log}");
    assert!(taken >= 300, "B's frames taken as they came: {taken} of {received}\n{log}");
}

/// `--allow` and `--live-params` from the command line, on every kind of
/// source: a sender on 127.0.0.2 is counted and moves nothing; the start-up
/// lines say who may send and whether parameters are on.
#[test]
fn listen_s_allow_list_and_live_parameters() {
    use std::io::Write;
    let d = tmp("allow");
    let stats = d.join("stats.json");
    let (child, addrs, reader) = start_listening_n(
        &[
            "listen",
            "--udp",
            "127.0.0.1:0",
            "--osc",
            "127.0.0.1:0",
            "--tcp",
            "127.0.0.1:0",
            "--allow",
            "127.0.0.1",
            "--live-params",
            "--preset",
            "ripples",
            "--grid",
            "32x32",
            "--seconds",
            "3",
            "--stats-json",
            stats.to_str().unwrap(),
        ],
        3,
    );
    let (udp, osc, tcp) = (&addrs[0], &addrs[1], &addrs[2]);
    let change = rosc::encoder::encode(&rosc::OscPacket::Message(rosc::OscMessage {
        addr: "/phyxel/param/ground/viscosity".into(),
        args: vec![rosc::OscType::Float(0.5)],
    }))
    .unwrap();
    let one = [Marker::new_2d(9, 0.5, 0.5)];
    let mut paper = Vec::new();
    phyxel_io::wire::udp::encode(1, &one, false, false, &mut paper);
    let osc_frame = phyxel_io::wire::osc::encode_frame(1, &one, false);
    let stranger = std::net::UdpSocket::bind("127.0.0.2:0").unwrap();
    stranger.send_to(&paper, udp).unwrap();
    stranger.send_to(&osc_frame, osc).unwrap();
    stranger.send_to(&change, osc).unwrap();
    let tcp_from = |from: &str| {
        use socket2::{Domain, Socket, Type};
        let s = Socket::new(Domain::IPV4, Type::STREAM, None).unwrap();
        s.bind(&std::net::SocketAddr::new(from.parse().unwrap(), 0).into()).unwrap();
        s.connect(&tcp.parse::<std::net::SocketAddr>().unwrap().into()).unwrap();
        std::net::TcpStream::from(s)
    };
    let _ = tcp_from("127.0.0.2").write_all(&paper);
    let friend = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    friend.send_to(&change, osc).unwrap();
    friend.send_to(&paper, udp).unwrap();
    let mut friendly_tcp = tcp_from("127.0.0.1");
    friendly_tcp.write_all(&paper).unwrap();
    let o = child.wait_with_output().unwrap();
    let log = reader.join().unwrap();
    assert!(o.status.success(), "{log}");
    assert!(log.contains("this machine only") && log.contains("from 127.0.0.1; live parameters on"), "{log}");
    assert!(log.contains("from 127.0.0.1; no live parameters (OSC carries them)"), "{log}");
    assert!(log.contains("2 not allowed"), "the summary counts them: {log}");
    let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&stats).unwrap()).unwrap();
    let n = |k: usize, c: &str| s["sources"][k][c].as_u64().unwrap();
    assert_eq!([n(0, "not_allowed"), n(1, "not_allowed"), n(2, "not_allowed")], [1, 2, 1], "{s}");
    assert_eq!([n(0, "received"), n(1, "received"), n(2, "received")], [1, 0, 1], "the friends' frames: {s}");
    assert_eq!(n(1, "params_applied"), 1, "{s}");
    assert_eq!(s["parameters"]["ground.viscosity"].as_f64(), Some(0.5), "{s}");
}

#[test]
fn a_sources_file_of_thousands_of_sources_is_refused_before_any_port_opens() {
    let d = tmp("many-sources");
    let f = d.join("many.toml");
    let text: String = (0..3000)
        .map(|k| format!("[[source]]\ntransport = \"udp\"\naddress = \"127.0.0.1:{}\"\n", 20000 + k))
        .collect();
    std::fs::write(&f, text).unwrap();
    let o = phyxel(&["listen", "--sources", f.to_str().unwrap(), "--seconds", "1"]);
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && e.contains("3000 sources, more than the 255"), "{e}");
    let bad = d.join("bad-allow.toml");
    std::fs::write(&bad, "[[source]]\ntransport = \"udp\"\naddress = \"127.0.0.1:0\"\nallow = [\"10.0.0.0/99\"]\n")
        .unwrap();
    let o = phyxel(&["listen", "--sources", bad.to_str().unwrap(), "--seconds", "1"]);
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && e.contains("`10.0.0.0/99`"), "{e}");
}
