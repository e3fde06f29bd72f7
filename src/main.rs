//! `backstep`: the command line. Each subcommand's body lives in a module;
//! this file only parses and dispatches.

use clap::{Parser, Subcommand};

use backstep::autopilot::cli;

#[derive(Debug, Parser)]
#[command(
    name = "backstep",
    version,
    about = "Observer-backstepping inner-loop autopilot with a MAVLink interface and a built-in SITL plant"
)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Trim the built-in plant (Mach 0.5 / 1000 m), fly it with the autopilot
    /// in one process, and serve MAVLink (the default command).
    Sitl(cli::SitlArgs),
    /// The plant alone, serving HIL messages to one autopilot on TCP 4560.
    Plant(cli::PlantArgs),
    /// The autopilot alone, flying a plant on TCP 4560 and serving MAVLink.
    Autopilot(cli::AutopilotArgs),
    /// Fly maneuver scripts in lockstep, judge them, write logs and plots.
    Fly(backstep::fly::cli::FlyArgs),
    /// Fly a Monte Carlo campaign: many dispersed cases of maneuver scripts
    /// on every core, results as Parquet, a summary and plots.
    Campaign(backstep::campaign::cli::CampaignArgs),
    /// Fly every script with every law and compare them side by side.
    Compare(backstep::fly::compare::CompareArgs),
    /// Print the parameter table (Markdown) or every default as a .parm file.
    Params(backstep::params::cli::ParamsArgs),
    /// A maneuver script as a QGC WPL 110 mission (export), or such a
    /// mission checked and listed (import).
    Mission(backstep::link::mission::cli::MissionArgs),
}

fn main() -> std::process::ExitCode {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn")),
        )
        .with_writer(std::io::stderr)
        .init();
    let cli = Cli::parse();
    let result = match cli.command {
        Some(Command::Fly(a)) => return backstep::fly::cli::run(a),
        Some(Command::Compare(a)) => return backstep::fly::compare::run(&a),
        Some(Command::Campaign(a)) => return backstep::campaign::cli::run(&a),
        Some(Command::Sitl(a)) => cli::sitl(&a),
        Some(Command::Plant(a)) => cli::plant(&a),
        Some(Command::Autopilot(a)) => cli::autopilot(&a),
        Some(Command::Params(a)) => backstep::params::cli::run(&a),
        Some(Command::Mission(a)) => backstep::link::mission::cli::run(&a),
        None => match Cli::try_parse_from(["backstep", "sitl"]) {
            Ok(Cli {
                command: Some(Command::Sitl(a)),
            }) => cli::sitl(&a),
            _ => Err(anyhow::anyhow!("internal: default sitl arguments")),
        },
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("backstep: error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
