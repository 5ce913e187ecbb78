//! The rexarm supervisor: launches the process set in dependency order (each once the one before
//! has logged `ready:`), restarts a process that dies (bounded, with back-off), stops them in
//! reverse order (stop request, SIGTERM, SIGKILL) on Ctrl-C, SIGTERM or the end of the task, keeps
//! each process's log in the run directory, and exits with the task's result.
//!
//! The decisions are [`core::Core`]'s, a pure state machine on an injected clock
//! (`step(now_ns, events) -> actions`); `shell` and `children` do the OS work.

pub mod children;
pub mod cli;
pub mod core;
pub mod error;
pub mod iox;
pub mod report;
mod shell;

use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};

pub use cli::Args;
pub use error::{Error, RunError, SetupError};

/// Runs the set the flags describe; returns the supervisor's exit status (see
/// [`core::Outcome::code`]).
///
/// # Errors
///
/// [`SetupError`] (exit 1) for bad flags, config, namespace or missing binaries, before anything
/// starts; [`RunError`] (exit 2) when the run directory cannot be written.
pub fn run(args: &Args) -> Result<u8, Error> {
    let names =
        shared_types::services::ServiceNames::new(&args.namespace).map_err(SetupError::from)?;
    rt_config::CellConfig::load(&args.config).map_err(SetupError::from)?;
    let bin_dir = match &args.bin_dir {
        Some(d) => d.clone(),
        None => std::env::current_exe()
            .ok()
            .and_then(|p| p.parent().map(PathBuf::from))
            .ok_or_else(|| SetupError::BinDir("no path of the supervisor's own binary".into()))?,
    };
    let mut launches = args.launches(&bin_dir)?;
    // The panel is an aid: a build without it runs the set without it.
    launches.retain(|l| {
        let missing =
            l.spec.name == cli::OPERATOR_PANEL && check_binary(&l.spec.name, &l.program).is_err();
        if missing {
            tracing::warn!(
                "no {} binary at {}: the set runs without the operator panel \
                 (cargo build --release -p operator_panel)",
                cli::OPERATOR_PANEL,
                l.program.display()
            );
        }
        !missing
    });
    let preludes = args.preludes(&bin_dir);
    let programs = launches
        .iter()
        .map(|l| (l.spec.name.as_str(), &l.program))
        .chain(preludes.iter().map(|p| (cli::LAB, &p.program)));
    for (name, program) in programs {
        check_binary(name, program)?;
    }
    // Leftovers of a crashed earlier run must not stop this one; a live set on the same
    // namespace would fight over the services, so that is refused.
    match iox::cleanup_dead_nodes() {
        Ok((cleaned, failed)) if cleaned > 0 || failed > 0 => tracing::info!(
            "iceoryx2: removed {cleaned} dead node(s) a crashed run left ({failed} could not be \
             removed)"
        ),
        Ok(_) => {}
        Err(e) => tracing::warn!("iceoryx2 cleanup at start: {e}"),
    }
    match iox::remove_orphans(names.namespace()) {
        Ok(removed) if !removed.is_empty() => tracing::warn!(
            "iceoryx2: removed services a crashed run left: {}",
            removed.join(", ")
        ),
        Ok(_) => {}
        Err(e) => tracing::warn!("iceoryx2 check at start: {e}"),
    }
    if let Ok(live) = iox::services_of(names.namespace())
        && !live.is_empty()
    {
        return Err(SetupError::NamespaceInUse {
            namespace: names.namespace().to_owned(),
            services: live.into_iter().map(|s| s.name).collect(),
        }
        .into());
    }
    let logs = args.run_dir.join("logs");
    let io = |path: &std::path::Path| {
        let path = path.to_path_buf();
        move |source| RunError::Io { path, source }
    };
    std::fs::create_dir_all(&logs).map_err(io(&logs))?;
    if !preludes.is_empty() {
        // The lab's calibration is written into RUN/sim before virtual_cell makes it.
        let sim = args.run_dir.join("sim");
        std::fs::create_dir_all(&sim).map_err(io(&sim))?;
    }
    for prelude in &preludes {
        run_prelude(prelude, &logs)?;
    }
    tracing::info!(
        "supervising {} processes from {} on namespace `{}`; logs in {}",
        launches.len(),
        bin_dir.display(),
        names.namespace(),
        logs.display()
    );
    let shell = shell::Shell::new(
        launches,
        args.policy(),
        &logs,
        names.namespace(),
        args.verbose,
    )?;
    let (outcome, report) = shell.run();
    let json = args.run_dir.join("supervisor.json");
    report.write(&json).map_err(io(&json))?;
    let restarts: Vec<String> = report
        .processes
        .iter()
        .filter(|p| p.restarts > 0)
        .map(|p| format!("{} x{}", p.name, p.restarts))
        .collect();
    tracing::info!(
        "stopped: {} (exit {}), {:.1} s, restarts: {}; report {}",
        report.reason,
        outcome.code,
        report.duration_s,
        if restarts.is_empty() {
            "none".to_owned()
        } else {
            restarts.join(", ")
        },
        json.display()
    );
    Ok(outcome.code)
}

/// Fails unless `program` is an executable file.
fn check_binary(name: &str, program: &Path) -> Result<(), SetupError> {
    let meta = std::fs::metadata(program).map_err(|e| SetupError::Binary {
        name: name.to_owned(),
        path: program.to_path_buf(),
        reason: e.to_string(),
    })?;
    if !meta.is_file() || meta.permissions().mode() & 0o111 == 0 {
        return Err(SetupError::Binary {
            name: name.to_owned(),
            path: program.to_path_buf(),
            reason: "not an executable file".into(),
        });
    }
    Ok(())
}

/// Runs `prelude` to its end, its output into `logs/prelude.log`.
fn run_prelude(prelude: &cli::Prelude, logs: &Path) -> Result<(), Error> {
    let log = logs.join("prelude.log");
    tracing::info!("{}: {}", prelude.what, prelude.args.join(" "));
    let failed = |reason: String| SetupError::Prelude {
        what: prelude.what,
        program: prelude.program.clone(),
        args: prelude.args.join(" "),
        reason,
    };
    let out = std::process::Command::new(&prelude.program)
        .args(&prelude.args)
        .output()
        .map_err(|e| failed(e.to_string()))?;
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    std::fs::write(&log, &text).map_err(|source| RunError::Io {
        path: log.clone(),
        source,
    })?;
    if !out.status.success() {
        let tail: Vec<&str> = text.lines().rev().take(6).collect();
        let tail: Vec<&str> = tail.into_iter().rev().collect();
        return Err(failed(format!("{}: {}", out.status, tail.join(" | "))).into());
    }
    for line in text.lines() {
        tracing::info!("{line}");
    }
    Ok(())
}
