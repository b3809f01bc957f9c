//! Runs the fault matrix (`harness::faults`) and writes its table: `scripts/faults.sh`.

use std::path::PathBuf;

use anyhow::Context;
use clap::Parser;
use harness::faults;

/// Flies the real-drone path once per fault and tabulates the failsafes' figures.
#[derive(Debug, Parser)]
struct Cli {
    /// Mission of the real-drone path to fault.
    #[arg(long, default_value = "config/sim_rig.toml")]
    config: PathBuf,
    /// Directory for each scenario's mission, logs and stderr (kept for inspection).
    #[arg(long, default_value = "target/faults")]
    work_dir: PathBuf,
    /// Markdown file for the table.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Only the scenarios of these names (repeatable); `--list` shows them.
    #[arg(long)]
    only: Vec<String>,
    /// List the scenarios and exit.
    #[arg(long)]
    list: bool,
}

fn main() -> anyhow::Result<()> {
    let cli = Cli::parse();
    let all = faults::matrix();
    if cli.list {
        for s in &all {
            println!("{:30} {}", s.name, s.what);
        }
        return Ok(());
    }
    if let Some(unknown) = cli.only.iter().find(|n| !all.iter().any(|s| s.name == **n)) {
        anyhow::bail!("--only {unknown}: no such scenario (see --list)");
    }
    let chosen: Vec<_> = all
        .into_iter()
        .filter(|s| cli.only.is_empty() || cli.only.contains(&s.name))
        .collect();
    let config = cli
        .config
        .canonicalize()
        .with_context(|| format!("mission {}", cli.config.display()))?;
    let bin = faults::default_bin_dir();
    let mut rows = Vec::new();
    for (i, s) in chosen.iter().enumerate() {
        eprintln!("[{}/{}] {}: {}", i + 1, chosen.len(), s.name, s.what);
        let dir = cli.work_dir.join(&s.name);
        let o = faults::run(s, &config, &dir, &bin).with_context(|| s.name.clone())?;
        eprintln!(
            "    hover {:?} s, recovered {:?} s, landed {:?} s, commands {:?}, log lost {:.2} s, exits {:?}",
            o.to_hover_s, o.to_recover_s, o.landed_after_s, o.commands_during, o.log_lost_s, o.unexpected_exits
        );
        for n in &o.notes {
            eprintln!("    {n}");
        }
        rows.push((s.clone(), o));
    }
    let table = faults::table(&rows);
    println!("{table}");
    if let Some(out) = cli.out {
        std::fs::write(&out, &table).with_context(|| format!("writing {}", out.display()))?;
    }
    Ok(())
}
