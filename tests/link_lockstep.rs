//! Two processes (`backstep plant` + `backstep autopilot`, HIL messages over
//! TCP in lockstep) fly the same trajectory as the in-process `backstep sitl`
//! for the same seed: both paths carry the same quantised message values.

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_backstep");
const DURATION_S: &str = "3";

/// Kills the child when dropped (a failing test leaves no process behind).
struct Proc(Child);

impl Drop for Proc {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn wait_exit(p: &mut Proc, timeout: Duration) -> std::process::ExitStatus {
    let deadline = Instant::now() + timeout;
    loop {
        if let Ok(Some(s)) = p.0.try_wait() {
            return s;
        }
        assert!(
            Instant::now() < deadline,
            "process did not finish within {timeout:?}"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn read_trace(p: &Path) -> Vec<String> {
    std::fs::read_to_string(p)
        .unwrap_or_else(|e| panic!("{}: {e}", p.display()))
        .lines()
        .map(str::to_owned)
        .collect()
}

#[test]
fn plant_and_autopilot_processes_match_the_in_process_run() {
    let dir = std::env::temp_dir().join(format!("backstep-lockstep-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let parm = dir.join("p.parm");
    let (two, one) = (dir.join("two.csv"), dir.join("one.csv"));
    let common = ["--params", parm.to_str().expect("utf8")];

    let mut plant = Proc(
        Command::new(BIN)
            .args([
                "plant",
                "--listen",
                "127.0.0.1:0",
                "--lockstep",
                "--seed",
                "3",
            ])
            .args([
                "--duration",
                DURATION_S,
                "--answer-timeout",
                "20",
                "--accept-timeout",
                "20",
            ])
            .args(common)
            .arg("--trace")
            .arg(&two)
            .stdout(Stdio::piped())
            .spawn()
            .expect("spawn plant"),
    );
    let stdout = plant.0.stdout.take().expect("stdout");
    let mut lines = BufReader::new(stdout).lines();
    let addr = lines
        .next()
        .and_then(Result::ok)
        .and_then(|l| l.strip_prefix("LISTENING plant=").map(str::to_owned))
        .expect("plant prints its address");
    let mut autopilot = Proc(
        Command::new(BIN)
            .args(["autopilot", "--plant", &addr, "--tcp-port", "0"])
            .args(["--udp-out", "127.0.0.1:9"])
            .args(common)
            .stdout(Stdio::null())
            .spawn()
            .expect("spawn autopilot"),
    );
    assert!(
        wait_exit(&mut plant, Duration::from_secs(120)).success(),
        "plant failed"
    );
    let summary: Vec<String> = lines.map_while(Result::ok).collect();
    println!("two-process lockstep: {}", summary.join(" | "));
    assert!(
        wait_exit(&mut autopilot, Duration::from_secs(20)).success(),
        "autopilot failed"
    );

    let mut sitl = Proc(
        Command::new(BIN)
            .args([
                "sitl",
                "--lockstep",
                "--seed",
                "3",
                "--duration",
                DURATION_S,
            ])
            .args(["--tcp-port", "0", "--udp-out", "127.0.0.1:9"])
            .args(common)
            .arg("--trace")
            .arg(&one)
            .stdout(Stdio::null())
            .spawn()
            .expect("spawn sitl"),
    );
    assert!(
        wait_exit(&mut sitl, Duration::from_secs(120)).success(),
        "sitl failed"
    );

    let (a, b) = (read_trace(&two), read_trace(&one));
    assert!(a.len() > 1000, "{} frames only", a.len());
    assert_eq!(a.len(), b.len(), "frame counts differ");
    for (i, (x, y)) in a.iter().zip(&b).enumerate() {
        assert_eq!(x, y, "trajectories part at frame {i}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
