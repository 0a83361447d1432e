//! `tsloc completions SHELL` and `tsloc man`: shell completions (clap_complete) and man pages
//! (clap_mangen), both generated from the command line's own definitions, so they never drift
//! from it.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::Args;
use clap_complete::Shell;

/// `tsloc completions`' arguments.
#[derive(Debug, Args)]
pub struct CompletionsArgs {
    /// The shell: bash, zsh, fish, elvish or powershell.
    #[arg(value_enum)]
    pub shell: Shell,
}

/// `tsloc man`'s arguments.
#[derive(Debug, Args)]
pub struct ManArgs {
    /// Write `tsloc.1` and one page per command (`tsloc-localize.1`, `tsloc-sim-site.1`, …)
    /// into this directory instead of `tsloc.1` to standard output.
    #[arg(long)]
    pub dir: Option<PathBuf>,
}

/// Writes the completion script of `command` (the whole command line) for `args.shell` to
/// standard output.
pub fn completions(args: CompletionsArgs, mut command: clap::Command) -> Result<ExitCode> {
    let mut out = std::io::stdout().lock();
    clap_complete::generate(args.shell, &mut command, "tsloc", &mut out);
    out.flush()?;
    Ok(ExitCode::SUCCESS)
}

/// The man page of `command`, roff.
fn page(command: clap::Command) -> Result<Vec<u8>> {
    let mut roff = Vec::new();
    clap_mangen::Man::new(command).render(&mut roff)?;
    Ok(roff)
}

/// Writes the page of `command` (the whole command line, unbuilt) to standard output, or every
/// command's page into `args.dir`.
pub fn man(args: ManArgs, command: clap::Command) -> Result<ExitCode> {
    // A built command carries clap's `help` subcommand, whose copy of every page `generate_to`
    // would write too.
    let command = command.disable_help_subcommand(true);
    match &args.dir {
        None => std::io::stdout().lock().write_all(&page(command)?)?,
        Some(dir) => {
            std::fs::create_dir_all(dir).with_context(|| dir.display().to_string())?;
            // One page per command, named as `man` looks them up: tsloc-sim-site.1.
            clap_mangen::generate_to(command, dir).with_context(|| dir.display().to_string())?;
            let written = std::fs::read_dir(dir)?
                .filter_map(|e| e.ok())
                .filter(|e| e.path().extension().is_some_and(|x| x == "1"))
                .count();
            eprintln!("{written} man pages in {}", dir.display());
        }
    }
    Ok(ExitCode::SUCCESS)
}
