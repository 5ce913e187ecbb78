//! The shell of `rexarm eval merge`: the shards' files (`rexarm eval stack --shard K/N --out
//! FILE`) in, the whole run's report out: `--out FILE` byte for byte the file the run on one
//! machine writes, the table or `--json` on stdout (without wall-clock figures: the shards ran
//! on several machines).

use std::path::PathBuf;

use clap::Args;

use super::stack::shard::{MergeError, ShardFile, merge};
use super::stack_cmd::{text_report, write_json};
use crate::CliError;

/// Arguments of `rexarm eval merge`.
#[derive(Debug, Args)]
pub struct EvalMergeArgs {
    /// The shards' files, all N of one run, in any order.
    #[arg(required = true, value_name = "FILES")]
    pub files: Vec<PathBuf>,
    /// Write the run's report to this file (what `eval stack --out` writes without `--shard`).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Print the report as JSON.
    #[arg(long)]
    pub json: bool,
    /// Also a line per scene in the table.
    #[arg(long)]
    pub verbose: bool,
}

fn input(e: MergeError) -> CliError {
    CliError::Input(anyhow::Error::new(e))
}

/// `rexarm eval merge`.
pub fn eval_merge(a: &EvalMergeArgs) -> Result<String, CliError> {
    let mut shards = Vec::with_capacity(a.files.len());
    for path in &a.files {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| {
            input(MergeError::Read {
                file: file.clone(),
                reason: e.to_string(),
            })
        })?;
        let shard = ShardFile::parse(&file, &text).map_err(input)?;
        shards.push((file, shard));
    }
    let report = merge(&shards).map_err(input)?;
    if let Some(path) = &a.out {
        write_json(path, &report, true)?;
    }
    if a.json {
        return serde_json::to_string(&report)
            .map_err(|e| CliError::Input(anyhow::anyhow!("encoding the report: {e}")));
    }
    Ok(format!(
        "{} shards merged\n{}",
        shards.len(),
        text_report(&report, None, a.verbose)
    ))
}
