//! `rexarm bound stack`: the least time any planner could take for one scene under the cell's
//! motor model (`task_planner::bound`): each transfer a time-optimal move along the straight
//! joint path, the seal's and the release's dwells kept, vision and collisions left out.

use std::fmt::Write as _;
use std::path::Path;

use clap::{Args, Subcommand};
use task_planner::{PlannerConfig, Tuning};

use crate::eval::stack::bound::scene_bound;
use crate::eval::stack::run::{SceneSpec, world_scene};
use crate::eval::stack::{StackEvalOptions, TaskChoice};
use crate::{CliError, load_config};

/// Arguments of `rexarm bound`.
#[derive(Debug, Args)]
pub struct BoundArgs {
    /// What to bound.
    #[command(subcommand)]
    pub what: BoundWhat,
}

/// What `rexarm bound` bounds.
#[derive(Debug, Subcommand)]
pub enum BoundWhat {
    /// A task's time on one scene of `rexarm eval stack` (its `seed` and `pre_stacked` in the
    /// report's `per_scene`).
    Stack(BoundStackArgs),
}

impl BoundWhat {
    /// Whether JSON was asked for.
    pub fn json(&self) -> bool {
        match self {
            Self::Stack(a) => a.json,
        }
    }
}

/// Arguments of `rexarm bound stack`.
#[derive(Debug, Args)]
pub struct BoundStackArgs {
    /// Seed of the world scene (`rexarm eval stack --seed S` runs scenes `S*1000+i`).
    #[arg(long)]
    pub scene_seed: u64,
    /// The scene starts with some blocks stacked (as its `pre_stacked` in the report).
    #[arg(long)]
    pub pre_stacked: bool,
    /// The task.
    #[arg(long, value_enum, default_value_t = TaskChoice::Stack)]
    pub task: TaskChoice,
    /// pick-stack: the three colours, bottom first (default: the first three of [blocks] colors).
    #[arg(long, value_delimiter = ',')]
    pub colors: Vec<String>,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

/// `rexarm bound`.
pub fn bound(config: &Path, args: &BoundArgs) -> Result<String, CliError> {
    match &args.what {
        BoundWhat::Stack(a) => bound_stack(config, a),
    }
}

fn bound_stack(config: &Path, a: &BoundStackArgs) -> Result<String, CliError> {
    let input = |e: anyhow::Error| CliError::Input(e);
    let cell = load_config(config)?;
    let cfg = PlannerConfig::from_cell(&cell, Tuning::default())
        .map_err(|e| input(anyhow::Error::new(e).context("the planner")))?;
    let mut options = StackEvalOptions::new(1, 0, a.task);
    options.colors.clone_from(&a.colors);
    options.check().map_err(|e| input(anyhow::Error::new(e)))?;
    let task = options
        .planner_task(&cfg)
        .map_err(|e| input(anyhow::Error::new(e)))?;
    let spec = SceneSpec {
        index: 0,
        seed: a.scene_seed,
        pre_stacked: a.pre_stacked,
        extra_blocks: options.extra_blocks,
    };
    let scene = world_scene(&cell, &spec).map_err(|e| input(anyhow::Error::new(e)))?;
    let b = scene_bound(&cfg, task, &scene)
        .map_err(|e| input(anyhow::Error::new(e).context(format!("scene {}", a.scene_seed))))?;
    if a.json {
        let value = serde_json::json!({
            "scene_seed": a.scene_seed,
            "pre_stacked": a.pre_stacked,
            "task": a.task,
            "bound_s": b.total_s,
            "moving_s": b.moving_s,
            "dwell_s": b.dwell_s,
            "transfers": b.transfers,
        });
        return Ok(value.to_string());
    }
    let mut out = String::new();
    let _ = writeln!(
        out,
        "scene {}{}: no planner can {} in under {:.2} s ({:.2} s moving, {:.2} s of seal and \
         release dwells, {} transfers)",
        a.scene_seed,
        if a.pre_stacked { " (pre-stacked)" } else { "" },
        match a.task {
            TaskChoice::Line => "line the blocks up",
            _ => "stack the blocks",
        },
        b.total_s,
        b.moving_s,
        b.dwell_s,
        b.transfers
    );
    Ok(out)
}
