//! `tsloc check --config SITE`: every problem of a site file at once, each with its line, and
//! nothing opened but the file. Exit 0 when `tsloc localize` would take it, 1 when it would not.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;
use clap::Args;
use serde_json::json;

/// `tsloc check`'s arguments.
#[derive(Debug, Args)]
pub struct CheckArgs {
    /// The site file.
    #[arg(long)]
    pub config: PathBuf,
    /// One JSON object: the file, whether it is fine, and every problem with its line.
    #[arg(long)]
    pub json: bool,
}

/// Runs `tsloc check`.
pub fn execute(args: CheckArgs) -> Result<ExitCode> {
    let text = crate::input::read_text(&args.config)?;
    let checked = tsloc::site_check::check_site_fully(&text);
    let problems = &checked.problems;
    let file = args.config.display().to_string();
    if args.json {
        println!(
            "{}",
            json!({
                "file": file,
                "ok": problems.is_empty(),
                "values_checked": checked.values_checked,
                "problems": problems,
            })
        );
    } else if problems.is_empty() {
        println!("{file}: no problem found");
    } else {
        for p in problems {
            match p.line {
                0 => println!("{file}: {}", p.message),
                line => println!("{file}:{line}:{}: {}", p.column, p.message),
            }
        }
        println!(
            "{} problem{} in {file}{}",
            problems.len(),
            if problems.len() == 1 { "" } else { "s" },
            if checked.values_checked {
                ""
            } else {
                " (the values' ranges, addresses and limits are checked once every field reads)"
            }
        );
    }
    Ok(if problems.is_empty() {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(crate::exit::CONTENT)
    })
}
