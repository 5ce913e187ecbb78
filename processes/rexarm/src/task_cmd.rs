//! `rexarm task pause|resume|cancel|status`: the operator's word to the running task planner on
//! `task/command`, answered when its `task/status` shows it (as the panel's buttons are).

use std::time::{Duration, Instant};

use anyhow::{anyhow, bail};
use clap::{Args, Subcommand};
use shared_types::services::{self, ServiceNames};
use shared_types::{ArmCommandV2, TaskCommandKind, TaskCommandV1, TaskStatusV2, TaskStep};

use crate::CliError;
use crate::arm_link::now_ns;
use crate::teach_cmd::NamespaceArg;

/// How long the planner has to show a command, and how long a status may be old.
const ANSWER_TIMEOUT: Duration = Duration::from_secs(3);

/// `rexarm task`.
#[derive(Debug, Clone, Args)]
pub struct TaskArgs {
    /// What to ask of the running task.
    #[command(subcommand)]
    pub action: TaskAction,
    #[command(flatten)]
    pub link: NamespaceArg,
}

/// What to ask.
#[derive(Debug, Clone, Copy, Subcommand)]
pub enum TaskAction {
    /// Print the task, its step and the planner's message.
    Status,
    /// Stop the arm smoothly and hold; the task waits (the planner keeps the arm).
    Pause,
    /// Go on (the planner looks again before it moves).
    Resume,
    /// Stop the arm, give the lease back and end the task (the planner exits with 3).
    Cancel,
}

fn describe(s: &TaskStatusV2) -> String {
    let task = s.task().ok().flatten().map_or("none", |t| t.name());
    let step = s.step().map_or("?", TaskStep::name);
    format!(
        "{task} {step}, {} placed, {:.1} s: {}",
        s.blocks_placed,
        s.elapsed_ns as f64 / 1e9,
        s.message().unwrap_or("?")
    )
}

/// `rexarm task ...`: exit 1 when no planner answers or it does not show the command.
pub fn task(args: &TaskArgs) -> Result<String, CliError> {
    ask(args).map_err(CliError::from)
}

fn ask(args: &TaskArgs) -> anyhow::Result<String> {
    let names = ServiceNames::new(&args.link.namespace).map_err(|e| anyhow!("--namespace: {e}"))?;
    let node = proc_shell::node().map_err(|e| anyhow!("{e}"))?;
    let open = |e: &dyn core::fmt::Debug| anyhow!("task services: {e:?}");
    let status_service = services::TASK_STATUS_QOS
        .apply(
            node.service_builder(names.task_status())
                .publish_subscribe::<TaskStatusV2>(),
        )
        .open_or_create()
        .map_err(|e| open(&e))?;
    let status_sub = services::TASK_STATUS_QOS
        .apply_subscriber(status_service.subscriber_builder())
        .create()
        .map_err(|e| open(&e))?;
    let newest = |slot: &mut Option<TaskStatusV2>| {
        while let Ok(Some(s)) = status_sub.receive() {
            if s.payload().validate().is_ok() {
                *slot = Some(*s.payload());
            }
        }
    };
    // The planner republishes every 0.5 s: wait for one.
    let mut status = None;
    let start = Instant::now();
    while status.is_none() && start.elapsed() < ANSWER_TIMEOUT {
        newest(&mut status);
        if node.wait(Duration::from_millis(10)).is_err() {
            bail!("interrupted");
        }
    }
    let Some(first) = status else {
        bail!(
            "no task/status on namespace {:?} within {ANSWER_TIMEOUT:?}: is a task planner running?",
            names.namespace()
        );
    };
    let kind = match args.action {
        TaskAction::Status => return Ok(describe(&first)),
        TaskAction::Pause => TaskCommandKind::Pause,
        TaskAction::Resume => TaskCommandKind::Resume,
        TaskAction::Cancel => TaskCommandKind::Cancel,
    };
    let command_service = services::TASK_COMMAND_QOS
        .apply(
            node.service_builder(names.task_command())
                .publish_subscribe::<TaskCommandV1>(),
        )
        .open_or_create()
        .map_err(|e| open(&e))?;
    let publisher = services::TASK_COMMAND_QOS
        .apply_publisher(command_service.publisher_builder())
        .create()
        .map_err(|e| open(&e))?;
    let sent_ns = now_ns();
    let id = ArmCommandV2::commander_id_for(std::process::id(), 1);
    let command = TaskCommandV1::new(1, sent_ns, (id, "rexarm task"), kind);
    publisher
        .loan_uninit()
        .map_err(|e| open(&e))?
        .write_payload(command)
        .send()
        .map_err(|e| open(&e))?;
    let start = Instant::now();
    while start.elapsed() < ANSWER_TIMEOUT {
        newest(&mut status);
        if let Some(s) = status.filter(|s| s.stamp_ns >= sent_ns) {
            let step = s.step().map_err(|e| anyhow!("{e}"))?;
            let shown = match kind {
                TaskCommandKind::Pause => step == TaskStep::Paused,
                TaskCommandKind::Resume => step != TaskStep::Paused,
                TaskCommandKind::Cancel => step == TaskStep::Cancelled,
            };
            if shown {
                return Ok(describe(&s));
            }
        }
        if node.wait(Duration::from_millis(5)).is_err() {
            bail!("interrupted");
        }
    }
    let now = status.as_ref().map_or_else(|| describe(&first), describe);
    bail!("{kind}: the planner did not show it within {ANSWER_TIMEOUT:?} (now: {now})")
}
