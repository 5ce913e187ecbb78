//! iceoryx2 housekeeping: stale resources of dead processes, and what our namespace leaves.
//!
//! iceoryx2 0.10 keeps a node's and a service's resources as files: shared memory in `/dev/shm`
//! (`rexarm_<hash>...`, the prefix of `config/iceoryx2.toml`) and the static configs and node
//! records under the config's root folder (`/tmp/rexarm/iceoryx2/services` and `.../nodes`). A process killed with SIGKILL leaves them; the next node created (or
//! [`cleanup_dead_nodes`]) finds the dead node (its process is gone) and removes them, and removes
//! the dead node from every service it was registered at.

use std::path::{Path, PathBuf};

use iceoryx2::prelude::*;

/// Where iceoryx2 keeps the cell's files: `/dev/shm` and the config's root folder.
pub fn roots() -> Vec<PathBuf> {
    let mut roots = vec![PathBuf::from("/dev/shm")];
    if let Ok((config, _)) = proc_shell::iceoryx2_config() {
        roots.push(proc_shell::iox::root_of(config));
    }
    roots
}

/// A service of our namespace as iceoryx2 lists it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ServiceInfo {
    /// Its full name (`NS/arm/state`).
    pub name: String,
    /// Its messaging pattern.
    pub pattern: MessagingPattern,
    /// Nodes registered at it whose process is alive.
    pub alive_nodes: usize,
    /// Other nodes registered at it (dead, inaccessible, undefined).
    pub other_nodes: usize,
    /// Tokens that appear in its files' names (service hash, unique service id).
    pub tokens: Vec<String>,
}

fn node() -> Result<Node<ipc::Service>, String> {
    // The supervisor owns SIGINT/SIGTERM (signal-hook); iceoryx2 must not replace that.
    proc_shell::node_with_signals(SignalHandlingMode::Disabled).map_err(|e| e.to_string())
}

/// Removes the resources of every dead iceoryx2 node (and our own node again). Returns
/// (cleaned, failed): nodes removed, nodes that could not be removed.
///
/// # Errors
///
/// The node could not be created (iceoryx2's reason).
pub fn cleanup_dead_nodes() -> Result<(u64, u64), String> {
    let node = node()?;
    let state = node.try_cleanup_dead_nodes();
    Ok((state.cleanups, state.failed_cleanups))
}

/// The services whose name is `namespace/...`.
///
/// # Errors
///
/// iceoryx2 could not list the services.
pub fn services_of(namespace: &str) -> Result<Vec<ServiceInfo>, String> {
    let prefix = format!("{namespace}/");
    let mut out = Vec::new();
    let (config, _) = proc_shell::iceoryx2_config().map_err(|e| e.to_string())?;
    ipc::Service::list(config, |s| {
        let name = s.static_details.name().as_str().to_owned();
        if name.starts_with(&prefix) {
            let (mut alive, mut other) = (0, 0);
            if let Some(d) = &s.dynamic_details {
                for n in &d.nodes {
                    match n {
                        NodeState::Alive(_) => alive += 1,
                        _ => other += 1,
                    }
                }
            }
            out.push(ServiceInfo {
                name,
                pattern: pattern_of(s.static_details.messaging_pattern()),
                alive_nodes: alive,
                other_nodes: other,
                tokens: vec![
                    s.static_details.service_hash().as_str().to_owned(),
                    s.static_details.unique_service_id().value().to_string(),
                ],
            });
        }
        CallbackProgression::Continue
    })
    .map_err(|e| format!("listing the iceoryx2 services: {e:?}"))?;
    out.sort_by(|a, b| a.name.cmp(&b.name));
    Ok(out)
}

/// The plain pattern of a service's static config.
fn pattern_of(
    p: &iceoryx2::service::static_config::messaging_pattern::MessagingPattern,
) -> MessagingPattern {
    use iceoryx2::service::static_config::messaging_pattern::MessagingPattern as Static;
    match p {
        Static::RequestResponse(_) => MessagingPattern::RequestResponse,
        Static::Event(_) => MessagingPattern::Event,
        Static::Blackboard(_) => MessagingPattern::Blackboard,
        Static::PublishSubscribe(_) => MessagingPattern::PublishSubscribe,
        // `non_exhaustive`: a pattern newer than 0.10; every service of ours is publish-subscribe.
        _ => MessagingPattern::PublishSubscribe,
    }
}

/// Removes by force every service of `namespace` that no live node uses (a crash left it: its
/// nodes are dead and, after [`cleanup_dead_nodes`], gone). Returns the names removed.
///
/// # Errors
///
/// iceoryx2 could not list or remove them.
pub fn remove_orphans(namespace: &str) -> Result<Vec<String>, String> {
    let node = node()?;
    let mut removed = Vec::new();
    for s in services_of(namespace)? {
        if s.alive_nodes > 0 {
            continue;
        }
        let name = ServiceName::new(&s.name).map_err(|e| format!("{}: {e:?}", s.name))?;
        // SAFETY: no live node is registered at the service, and the supervisor has stopped every
        // process of the namespace, so nothing uses it.
        let gone = unsafe { node.force_remove_service(&name, s.pattern) }
            .map_err(|e| format!("removing {}: {e:?}", s.name))?;
        if gone {
            removed.push(s.name);
        }
    }
    Ok(removed)
}

/// Files under [`ROOTS`] whose name contains one of `tokens`.
pub fn files_with(tokens: &[String]) -> Vec<PathBuf> {
    let mut files = Vec::new();
    for r in roots() {
        walk(&r, &mut files);
    }
    files
        .into_iter()
        .filter(|p| {
            let name = p
                .file_name()
                .map(|n| n.to_string_lossy())
                .unwrap_or_default();
            tokens
                .iter()
                .any(|t| !t.is_empty() && name.contains(t.as_str()))
        })
        .collect()
}

fn walk(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let p = e.path();
        if e.file_type().is_ok_and(|t| t.is_dir()) {
            walk(&p, out);
        }
        out.push(p);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use shared_types::services::{self, ServiceNames};
    use std::time::{Duration, Instant};

    const HELPER: &str = "SUPERVISOR_IOX_HELPER_NS";

    /// Not a test on its own: run as a child by `a_killed_process_leaves_nothing_after_cleanup`,
    /// it opens a service of the namespace and waits to be killed.
    #[test]
    fn helper_holds_a_service() {
        let Ok(ns) = std::env::var(HELPER) else {
            return;
        };
        let names = ServiceNames::new(&ns).unwrap();
        let node = proc_shell::node_with_signals(SignalHandlingMode::Disabled).unwrap();
        let q = services::ARM_STATE_QOS;
        let svc = q
            .apply(
                node.service_builder(names.arm_state())
                    .publish_subscribe::<shared_types::ArmStateV1>(),
            )
            .open_or_create()
            .unwrap();
        let _p = q.apply_publisher(svc.publisher_builder()).create().unwrap();
        println!("HELPER-READY");
        std::thread::sleep(Duration::from_secs(60));
    }

    #[test]
    fn a_killed_process_leaves_nothing_after_cleanup() {
        use std::io::BufRead;
        let names = ServiceNames::isolated("supervisor-iox").unwrap();
        let ns = names.namespace().to_owned();
        let mut child = std::process::Command::new(std::env::current_exe().unwrap())
            .args([
                "--exact",
                "iox::tests::helper_holds_a_service",
                "--nocapture",
            ])
            .env(HELPER, &ns)
            .stdout(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        let mut out = std::io::BufReader::new(child.stdout.take().unwrap());
        let mut line = String::new();
        while !line.contains("HELPER-READY") {
            line.clear();
            assert!(out.read_line(&mut line).unwrap() > 0, "the helper ended");
        }
        let live = services_of(&ns).unwrap();
        assert_eq!(live.len(), 1, "{live:?}");
        assert_eq!(live[0].name, format!("{ns}/arm/state"));
        assert_eq!(live[0].alive_nodes, 1);
        assert!(!files_with(&live[0].tokens).is_empty());
        // A live service is never removed.
        assert!(remove_orphans(&ns).unwrap().is_empty());

        child.kill().unwrap();
        child.wait().unwrap();
        // The crash left the files.
        assert!(!files_with(&live[0].tokens).is_empty());
        // (Another process creating a node may clean the dead one first, so the count is not
        // checked; what is left afterwards is.)
        cleanup_dead_nodes().unwrap();
        let deadline = Instant::now() + Duration::from_secs(5);
        loop {
            // Another test may have cleaned it first; either way nothing may be left.
            let left = services_of(&ns).unwrap();
            let removed = remove_orphans(&ns).unwrap();
            if left.is_empty() || !removed.is_empty() {
                break;
            }
            assert!(Instant::now() < deadline, "{left:?}");
            std::thread::sleep(Duration::from_millis(50));
        }
        assert!(services_of(&ns).unwrap().is_empty());
        let files = files_with(&live[0].tokens);
        assert!(files.is_empty(), "left behind: {files:?}");
    }
}
