//! `analyze`: post-flight figures of one or more logs — tracking error against the waypoints
//! (whole path and per quarter), failures (never started or finished, payload out of frame),
//! latent estimate against the truth and its convergence time, missed deadlines, plan times;
//! optionally the flight's PNG plots and one JSON line per log for scripts. A what-if log
//! (`replay --out`) also gets the replay's figures beside the recorded flight's.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;

mod flight;
mod plots;
mod whatif;

#[derive(Debug, Parser)]
#[command(about = "Analyse latent-flight logs")]
struct Cli {
    /// Log files.
    #[arg(required = true)]
    logs: Vec<PathBuf>,
    /// Write each log's plots (path, latent, plan time) into this directory.
    #[arg(long)]
    plots: Option<PathBuf>,
    /// Print one JSON object per log instead of the text summary.
    #[arg(long)]
    json: bool,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    runtime::process_main(|| -> anyhow::Result<ExitCode> {
        for log in &cli.logs {
            let f = flight::Flight::from_log(log)?;
            let s = flight::FlightSummary::of(&f);
            let whatif = if f.whatif {
                let w = flight::Flight::from_log_view(log, flight::View::WhatIf)?;
                Some(whatif::WhatIf::of(&f, &w))
            } else {
                None
            };
            if cli.json {
                match &whatif {
                    None => println!("{}", s.to_json(log)),
                    Some(w) => {
                        let mut v: serde_json::Value = serde_json::from_str(&s.to_json(log))?;
                        if let Some(o) = v.as_object_mut() {
                            o.insert("whatif".into(), w.to_json(log));
                        }
                        println!("{v}");
                    }
                }
            } else {
                println!("{}:", log.display());
                print!("{s}");
                if let Some(w) = &whatif {
                    print!("{w}");
                }
            }
            if let Some(dir) = &cli.plots {
                let stem = log
                    .file_stem()
                    .map_or("flight".into(), |s| s.to_string_lossy().into_owned());
                for p in plots::write(&f, dir, &stem)? {
                    if !cli.json {
                        println!("plot:             {}", p.display());
                    }
                }
            }
        }
        Ok(ExitCode::SUCCESS)
    })
}
