//! A process's iceoryx2 setup does not depend on its working directory: a `config/iceoryx2.toml`
//! there (which iceoryx2's own search would read first) changes nothing, and iceoryx2 prints no
//! "No config file was loaded" warning.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test helpers may panic: that is how a test fails

use std::process::Command;

use proc_shell::{CONFIG_ENV, iox};

const HELPER: &str = "PROC_SHELL_HELPER";

/// Not a test on its own: run as a child by the tests below, it does what a process does at
/// start (logging, node, a heartbeat service) and prints where iceoryx2 put its files.
#[test]
fn helper_starts_like_a_process() {
    if std::env::var_os(HELPER).is_none() {
        return;
    }
    proc_shell::init_logging();
    let names = shared_types::services::ServiceNames::isolated("proc-shell-cwd").unwrap();
    let node = proc_shell::node().unwrap();
    let hb = proc_shell::Heartbeat::open(&node, &names, shared_types::ProcessKind::Test).unwrap();
    assert!(hb.beat(0));
    let (config, source) = proc_shell::iceoryx2_config().unwrap();
    println!(
        "HELPER root={} prefix={} source={source}",
        config.global.root_path(),
        config.global.prefix
    );
}

fn run_helper_in(dir: &std::path::Path, env: Option<&std::path::Path>) -> (String, String) {
    let mut cmd = Command::new(std::env::current_exe().unwrap());
    cmd.args(["--exact", "helper_starts_like_a_process", "--nocapture"])
        .current_dir(dir)
        .env(HELPER, "1")
        .env_remove("IOX2_LOG_LEVEL")
        .env_remove(CONFIG_ENV);
    if let Some(p) = env {
        cmd.env(CONFIG_ENV, p);
    }
    let out = cmd.output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(out.status.success(), "{stdout}\n{stderr}");
    (stdout, stderr)
}

fn assert_quiet(stdout: &str, stderr: &str) {
    for text in [stdout, stderr] {
        assert!(!text.contains("No config file was loaded"), "{text}");
        assert!(!text.contains("Config file found"), "{text}");
        assert!(!text.contains("WARN"), "{text}");
        assert!(!text.contains("[W]"), "{text}");
    }
}

#[test]
fn a_bogus_config_in_the_working_directory_is_ignored() {
    let embedded = iox::parse(iox::EMBEDDED, "embedded").unwrap();
    for bogus in [
        "this is [not toml".to_owned(),
        // Valid, and pointing elsewhere: iceoryx2's search would have used it.
        "[global]\nroot-path = \"/tmp/somebody-else/\"\nprefix = \"bogus_\"\n".to_owned(),
    ] {
        let dir = tempfile::tempdir().unwrap();
        std::fs::create_dir(dir.path().join("config")).unwrap();
        std::fs::write(dir.path().join("config/iceoryx2.toml"), &bogus).unwrap();
        let (stdout, stderr) = run_helper_in(dir.path(), None);
        assert!(
            stdout.contains(&format!(
                "root={} prefix={} source=the embedded",
                embedded.global.root_path(),
                embedded.global.prefix
            )),
            "{stdout}"
        );
        assert_quiet(&stdout, &stderr);
    }
    assert!(!std::path::Path::new("/tmp/somebody-else").exists());
}

#[test]
fn the_environment_variable_names_another_config() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().join("iox-root");
    let file = dir.path().join("lab-iceoryx2.toml");
    std::fs::write(
        &file,
        format!(
            "[global]\nroot-path = \"{}/\"\nprefix = \"labtest_\"\n",
            root.display()
        ),
    )
    .unwrap();
    let (stdout, stderr) = run_helper_in(dir.path(), Some(&file));
    assert!(stdout.contains("prefix=labtest_"), "{stdout}");
    assert_quiet(&stdout, &stderr);
    // The node's and the service's files went to the configured root.
    let entries: Vec<_> = std::fs::read_dir(&root).unwrap().flatten().collect();
    assert!(!entries.is_empty(), "nothing under {}", root.display());
}
