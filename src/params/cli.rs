//! `backstep params`: the parameter table for people and files.

use std::path::PathBuf;

use super::ParamSet;

#[derive(Debug, clap::Args)]
pub struct ParamsArgs {
    /// What to print.
    #[arg(value_enum, default_value_t = ParamsFormat::Markdown)]
    pub format: ParamsFormat,
    /// Start from this .parm file instead of the defaults (`parm` format).
    #[arg(long)]
    pub from: Option<PathBuf>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ParamsFormat {
    /// The README's table: name, default, range, units, description.
    Markdown,
    /// Every value as a .parm file (loadable by MAVProxy `param load`).
    Parm,
}

/// # Errors
/// A bad `--from` file (with its line number).
pub fn run(args: &ParamsArgs) -> anyhow::Result<()> {
    match args.format {
        ParamsFormat::Markdown => print!("{}", super::markdown_table()),
        ParamsFormat::Parm => {
            let set = match &args.from {
                Some(p) => ParamSet::load_parm(p)?,
                None => ParamSet::defaults(),
            };
            print!("{}", set.to_parm_text());
        }
    }
    Ok(())
}
