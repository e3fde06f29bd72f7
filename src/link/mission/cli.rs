//! `backstep mission`: a maneuver script's timeline as a QGC WPL 110 file
//! of BACKSTEP_CMD_SEGMENT items (for MAVProxy's `wp load`, QGroundControl
//! or a pymavlink script), and such a file checked and shown.

use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::Context as _;

use super::segment::segment_of;
use super::{items_of, plan_of, wpl, MissionItem};
use crate::fly::timeline::{Shape, Target};

#[derive(Debug, clap::Args)]
pub struct MissionArgs {
    #[command(subcommand)]
    pub command: MissionCommand,
}

#[derive(Debug, clap::Subcommand)]
pub enum MissionCommand {
    /// Write the segments of a maneuver script as a QGC WPL 110 mission.
    Export {
        /// The maneuver script (TOML).
        script: PathBuf,
        /// Output file; standard output when absent.
        #[arg(short, long)]
        output: Option<PathBuf>,
    },
    /// Check a QGC WPL 110 mission as the vehicle would and list its segments.
    Import {
        /// The mission file.
        file: PathBuf,
    },
}

/// # Errors
/// A script or mission file that cannot be read or is invalid (the
/// message says where), or an output file that cannot be written.
pub fn run(args: &MissionArgs) -> anyhow::Result<()> {
    match &args.command {
        MissionCommand::Export { script, output } => {
            let text = std::fs::read_to_string(script)
                .with_context(|| format!("cannot read {}", script.display()))?;
            let s = crate::fly::script::parse(&text, &script.display().to_string())?;
            let out = wpl::write(&items_of(&s.timeline));
            match output {
                Some(path) => std::fs::write(path, out)
                    .with_context(|| format!("cannot write {}", path.display()))?,
                None => print!("{out}"),
            }
        }
        MissionCommand::Import { file } => {
            let text = std::fs::read_to_string(file)
                .with_context(|| format!("cannot read {}", file.display()))?;
            let items = wpl::read(&text).map_err(|e| anyhow::anyhow!("{}: {e}", file.display()))?;
            print!(
                "{}",
                describe(&items).map_err(|e| anyhow::anyhow!("{}: {e}", file.display()))?
            );
        }
    }
    Ok(())
}

/// The segments of `items`, one line each, and when the mission ends.
///
/// # Errors
/// The first item the vehicle would refuse, with its MISSION_ACK code.
pub fn describe(items: &[MissionItem]) -> Result<String, String> {
    let plan =
        plan_of(items).map_err(|(seq, r)| format!("item {seq}: {:?}: {}", r.result, r.reason))?;
    let mut out = String::new();
    for it in items {
        let seg = segment_of(it).map_err(|r| format!("item {}: {}", it.seq, r.reason))?;
        let unit = if seg.signal.name().ends_with("dps") {
            "deg/s"
        } else {
            "deg"
        };
        let what = match seg.shape {
            Shape::Step(t) => format!("step {}", target(t, unit)),
            Shape::Ramp(t, d) => format!("ramp {} over {d} s", target(t, unit)),
            Shape::SmoothStep(t, d) => format!("smooth step {} over {d} s", target(t, unit)),
            Shape::Doublet {
                amplitude,
                duration_s,
            } => format!("doublet ±{amplitude} {unit} over {duration_s} s"),
            Shape::Hold(d) => format!("hold {d} s"),
        };
        let _ = writeln!(
            out,
            "{:>3}  {:>7} s  {:<9}  {what}",
            it.seq,
            seg.at_s.unwrap_or(0.0),
            seg.signal.name()
        );
    }
    let _ = writeln!(
        out,
        "{} segments, {} s; then AERO holds the last references",
        items.len(),
        plan.end_s()
    );
    Ok(out)
}

fn target(t: Target, unit: &str) -> String {
    match t {
        Target::To(v) => format!("to {v} {unit}"),
        Target::By(v) => format!("by {v:+} {unit}"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_maneuver_script_exports_to_a_mission_the_vehicle_accepts() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/maneuvers");
        let mut n = 0;
        for entry in std::fs::read_dir(&dir).expect("tests/maneuvers") {
            let path = entry.expect("entry").path();
            if path.extension().is_none_or(|e| e != "toml") {
                continue;
            }
            let text = std::fs::read_to_string(&path).expect("readable");
            let script = crate::fly::script::parse(&text, "t.toml").expect("a valid script");
            let file = wpl::write(&items_of(&script.timeline));
            let items = wpl::read(&file).expect("reads back");
            let plan = plan_of(&items).unwrap_or_else(|e| panic!("{}: {e:?}", path.display()));
            assert_eq!(plan.timeline, script.timeline, "{}", path.display());
            assert!(describe(&items).is_ok());
            n += 1;
        }
        assert!(n >= 5, "the maneuver scripts were found");
    }
}
