//! kill -9 during a PARAM_SET storm (DESIGN.md §4 "Parameter files"): the
//! `.parm` file is always complete and loads, and the temporary files the
//! killed writers leave are removed at the next start.

mod link_support;

use std::io::{BufRead, BufReader};
use std::net::SocketAddr;
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use backstep::params::ParamSet;
use link_support::*;

/// Rounds of start, storm, kill -9.
const ROUNDS: u64 = 30;

/// `backstep sitl` on free ports writing `parm`; its UDP address.
fn start(parm: &Path, gcs: SocketAddr) -> (Child, SocketAddr) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_backstep"))
        .args(["sitl", "--params"])
        .arg(parm)
        .args(["--udp-bind", "127.0.0.1:0", "--udp-out"])
        .arg(gcs.to_string())
        .args(["--tcp-port", "0", "--tcp-host", "127.0.0.1"])
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("backstep starts");
    let stdout = child.stdout.take().expect("stdout");
    let mut lines = BufReader::new(stdout).lines();
    let deadline = Instant::now() + Duration::from_secs(30);
    while Instant::now() < deadline {
        let Some(Ok(line)) = lines.next() else { break };
        if let Some(rest) = line.strip_prefix("LISTENING ") {
            let udp = rest
                .split_whitespace()
                .find_map(|f| f.strip_prefix("udp="))
                .and_then(|a| a.parse().ok())
                .expect("udp= on the LISTENING line");
            // keep reading stdout so that the child never blocks on it
            std::thread::spawn(move || for _ in lines.by_ref() {});
            return (child, udp);
        }
    }
    let _ = child.kill();
    let _ = child.wait();
    panic!("no LISTENING line");
}

fn temporaries(dir: &Path) -> usize {
    std::fs::read_dir(dir)
        .map(|d| {
            d.flatten()
                .filter(|e| e.file_name().to_string_lossy().contains(".tmp"))
                .count()
        })
        .unwrap_or(0)
}

#[test]
fn kill_9_during_a_param_set_storm_never_leaves_a_broken_parm_file() {
    let dir = temp_dir("kill9");
    let parm = dir.join("p.parm");
    let mut gcs = Gcs::bind();
    let mut killed_with_temporaries = 0;
    for round in 0..ROUNDS {
        let (mut child, udp) = start(&parm, gcs.addr());
        gcs.vehicle = udp;
        assert_eq!(
            temporaries(&dir),
            0,
            "round {round}: stale temporaries at start"
        );
        // a storm of sets, then kill -9 at a moment that moves each round
        let kill_after = Duration::from_millis(30 + (round * 37) % 250);
        let t0 = Instant::now();
        let mut i = 0u32;
        while t0.elapsed() < kill_after {
            gcs.send(param_set("ALPHA_MAX", 10.0 + (i % 13) as f32));
            i += 1;
            if i.is_multiple_of(8) {
                std::thread::sleep(Duration::from_micros(200));
            }
        }
        child.kill().expect("kill -9"); // SIGKILL on Unix
        let _ = child.wait();
        if temporaries(&dir) > 0 {
            killed_with_temporaries += 1;
        }
        if parm.exists() {
            let p = ParamSet::load_parm(&parm)
                .unwrap_or_else(|e| panic!("round {round}: the .parm does not load: {e}"));
            let v = p.get("ALPHA_MAX").expect("ALPHA_MAX");
            assert!(v == ParamSet::defaults().req("ALPHA_MAX") || (10.0..23.0).contains(&v));
        }
    }
    // the next start removes what the last kill left
    let (mut child, _) = start(&parm, gcs.addr());
    assert_eq!(temporaries(&dir), 0);
    let _ = child.kill();
    let _ = child.wait();
    eprintln!("{ROUNDS} kills, {killed_with_temporaries} left a temporary file behind");
}
