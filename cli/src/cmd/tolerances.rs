//! `threadcam tolerances`: the built-in tolerance tables, one or all, as text, JSON
//! or a TOML file to start a user tolerance file from.

use super::print_json;
use crate::BadInput;
use threadcam_host::tolerance::{self, Tolerance};

/// Arguments of `threadcam tolerances`.
#[derive(clap::Args)]
pub struct Args {
    /// A table's name (all when omitted).
    name: Option<String>,
    /// Print the table as a TOML tolerance file (needs NAME).
    #[arg(long, requires = "name", conflicts_with = "json")]
    toml: bool,
    /// Print JSON.
    #[arg(long)]
    json: bool,
}

fn text(t: &Tolerance) -> String {
    let f = |x: Option<f64>| x.map_or("-".to_string(), |x| format!("{x:.4}"));
    let mut s = format!("{}\n  source: {}", t.name, t.source);
    for (p, l) in &t.limits {
        s.push_str(&format!(
            "\n  {:<22} min {:>9}  max {:>9}  nominal {:>9}  {}",
            p.key(),
            f(l.min),
            f(l.max),
            f(l.nominal),
            p.unit()
        ));
    }
    s
}

/// Runs `threadcam tolerances`.
pub fn run(args: &Args) -> anyhow::Result<()> {
    let tables: Vec<Tolerance> = match &args.name {
        Some(n) => vec![tolerance::builtin(n).map_err(|e| BadInput(e.to_string()))?],
        None => tolerance::builtin_names()
            .into_iter()
            .filter_map(|n| tolerance::builtin(n).ok())
            .collect(),
    };
    if args.toml {
        for t in &tables {
            out!("{}", t.to_toml());
        }
    } else if args.json {
        print_json(&tables)?;
    } else {
        for t in &tables {
            out!("{}\n", text(t));
        }
    }
    Ok(())
}
