//! Command line of `supervisor` (what `scripts/rexarm-up` execs) and the launch plan it gives.

use std::path::{Path, PathBuf};

use clap::{Parser, ValueEnum};

use crate::core::{HeartbeatPolicy, Policy, ProcSpec, Role};
use crate::error::SetupError;

/// The names of the processes, in launch order.
pub const VIRTUAL_CELL: &str = "virtual_cell";
/// The servo loop.
pub const SERVO_LOOP: &str = "servo_loop";
/// The camera.
pub const CAMERA_INGEST: &str = "camera_ingest";
/// The detector.
pub const BLOCK_DETECTOR: &str = "block_detector";
/// The operator's web panel (optional: the set runs on without it).
pub const OPERATOR_PANEL: &str = "operator_panel";
/// The fleet gateway (optional, off by default: `--gateway`; not in [`ALL`]).
pub const CELL_GATEWAY: &str = "cell_gateway";
/// The live Foxglove server (`rexarm foxglove`; optional, off by default: `--foxglove`; not in
/// [`ALL`]). Its log is `logs/foxglove.log`.
pub const FOXGLOVE: &str = "foxglove";
/// The planner.
pub const TASK_PLANNER: &str = "task_planner";
/// The command that calibrates the virtual cell's camera before the set starts.
pub const LAB: &str = "rexarm";
/// Every name of the default set, in launch order (`cell_gateway`, when asked for, starts after
/// the operator panel).
pub const ALL: [&str; 6] = [
    VIRTUAL_CELL,
    SERVO_LOOP,
    CAMERA_INGEST,
    BLOCK_DETECTOR,
    OPERATOR_PANEL,
    TASK_PLANNER,
];

/// The sky's blocks beside the eight colours on the virtual cell.
pub const SKY_EXTRA_BLOCKS: usize = 4;

/// The task for the planner.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum TaskArg {
    /// Every colour in one stack, in order.
    Stack,
    /// Every colour in a line, in order.
    Line,
    /// Three colours (`--colors`) stacked.
    PickStack,
    /// "To the sky": one tower as high as the arm reaches, any colours; on the virtual cell a
    /// random scene of twelve blocks (the eight and four repeats; `--scene-seed`, default 1).
    Sky,
    /// "Pick 'n sort": every block to its colour's zone of `[sort]`; on the virtual cell the
    /// same twelve-block scene as the sky's.
    Sort,
}

impl TaskArg {
    /// The planner's spelling.
    pub const fn as_str(self) -> &'static str {
        match self {
            TaskArg::Stack => "stack",
            TaskArg::Line => "line",
            TaskArg::PickStack => "pick-stack",
            TaskArg::Sky => "sky",
            TaskArg::Sort => "sort",
        }
    }
}

/// The rexarm supervisor: starts virtual_cell (unless --real), servo_loop, camera_ingest,
/// block_detector, operator_panel (unless --no-panel), cell_gateway (with --gateway) and task_planner
/// in that order, each once the one before has logged `ready:`;
/// restarts a process that dies (bounded, with back-off); stops all in reverse order on Ctrl-C,
/// SIGTERM or the end of the task; exits with the task's result.
#[derive(Debug, Clone, Parser)]
#[command(name = "supervisor", version)]
pub struct Args {
    /// The real cell: no virtual_cell, servo_loop on the config's ports, the config's camera.
    #[arg(long)]
    pub real: bool,
    /// The cell file, handed to every process.
    #[arg(long, env = "REXARM_CONFIG", default_value = rt_config::DEFAULT_CELL_PATH)]
    pub config: PathBuf,
    /// Where the logs (`logs/NAME.log`), the cell's ports (`sim/`) and `supervisor.json` go.
    #[arg(long, default_value = "runs/latest")]
    pub run_dir: PathBuf,
    /// iceoryx2 service namespace of the whole set.
    #[arg(long, env = "REXARM_NAMESPACE", default_value = "rexarm")]
    pub namespace: String,
    /// Directory holding the binaries (default: the supervisor's own directory;
    /// scripts/rexarm-up passes `${CARGO_TARGET_DIR:-target}/release`).
    #[arg(long)]
    pub bin_dir: Option<PathBuf>,
    /// The planner's task.
    #[arg(long, value_enum, default_value_t = TaskArg::Stack)]
    pub task: TaskArg,
    /// The planner's colours (pick-stack: three, bottom first).
    #[arg(long, value_delimiter = ',')]
    pub colors: Vec<String>,
    /// The virtual cell's random scene (`virtual_cell --scene-seed`).
    #[arg(long)]
    pub scene_seed: Option<u64>,
    /// block_detector's calibration file. Without it, on the virtual cell the lab's calibration
    /// of its camera is made first (`rexarm calibrate lab`, into RUN/sim/calibration.toml); on
    /// the real cell block_detector calibrates itself from the first frame (`--auto-calibrate`).
    #[arg(long)]
    pub calib: Option<PathBuf>,
    /// On the virtual cell without `--calib`: block_detector calibrates itself from the first
    /// frame (nominal intrinsics) instead of using the lab's calibration.
    #[arg(long, conflicts_with = "calib")]
    pub auto_calibrate: bool,
    /// The arm calibration for the planner, the servo loop and the detector (`--arm-calib`).
    /// Without it, on the virtual cell with `--hidden-arm` the lab's calibration of its arm is
    /// made first (`rexarm calibrate arm`, into RUN/sim/arm_calibration.toml); otherwise the
    /// nominal arm is used.
    #[arg(long, value_name = "FILE")]
    pub arm_calib: Option<PathBuf>,
    /// The virtual cell's arm with a hidden error (`virtual_cell --hidden-arm`), which the lab
    /// calibrates before the set starts unless `--arm-calib` is given.
    #[arg(long, conflicts_with = "real")]
    pub hidden_arm: bool,
    /// The virtual cell's seed (`virtual_cell --seed`: its camera's hidden rig, its arm's
    /// hidden error, the fault injector, the room's light); the lab calibrates that camera
    /// and that arm.
    #[arg(long, default_value_t = 1)]
    pub cell_seed: u64,
    /// No planner: keep the set up until Ctrl-C or SIGTERM.
    #[arg(long)]
    pub no_planner: bool,
    /// Leave the operator panel out of the set.
    #[arg(long)]
    pub no_panel: bool,
    /// Where the operator panel listens (`operator_panel --listen`; default its `[panel]
    /// listen`, 127.0.0.1:8550; port 0: a free one, named in its `ready:` line). Off loopback it
    /// needs REXARM_PANEL_TOKEN in the environment, which it inherits.
    #[arg(long, value_name = "IP:PORT", conflicts_with = "no_panel")]
    pub panel_listen: Option<std::net::SocketAddr>,
    /// Serve the cell live to the Foxglove app: start `rexarm foxglove --bind HOST:PORT`
    /// (default 127.0.0.1:8765; loopback only) with the set, an optional member like the panel.
    #[arg(long, value_name = "HOST:PORT", num_args = 0..=1, default_missing_value = "127.0.0.1:8765")]
    pub foxglove: Option<std::net::SocketAddr>,
    /// Put the cell on the fleet's zenoh network: start `cell_gateway` (an optional member, like
    /// the panel) with the set's namespace and the `--gateway-*` flags below.
    #[arg(long, requires_all = ["gateway_cell_id", "gateway_auth", "gateway_ca"])]
    pub gateway: bool,
    /// The router the gateway connects to (`cell_gateway --connect`, default its
    /// tls/127.0.0.1:7447).
    #[arg(long, value_name = "tls/HOST:PORT", requires = "gateway")]
    pub gateway_connect: Option<String>,
    /// This cell's id on the fleet (`cell_gateway --cell-id`).
    #[arg(long, value_name = "ID", requires = "gateway")]
    pub gateway_cell_id: Option<String>,
    /// The gateway's `user:password` file (`cell_gateway --auth`).
    #[arg(long, value_name = "FILE", requires = "gateway")]
    pub gateway_auth: Option<PathBuf>,
    /// The CA certificate the router's is checked against (`cell_gateway --ca`).
    #[arg(long, value_name = "FILE", requires = "gateway")]
    pub gateway_ca: Option<PathBuf>,
    /// Restarts allowed per process per run.
    #[arg(long, default_value_t = 5)]
    pub max_restarts: u32,
    /// How long a process may take to log `ready:`, ms.
    #[arg(long, default_value_t = 60_000)]
    pub ready_timeout_ms: u64,
    /// How long each stop stage (stop request, SIGTERM, SIGKILL) waits, ms.
    #[arg(long, default_value_t = 3_000)]
    pub grace_ms: u64,
    /// A ready process whose main loop sends no heartbeat for this long is hung: killed
    /// (SIGKILL) and restarted like a dead one, ms; 0 turns the watch off.
    #[arg(long, default_value_t = 2_000)]
    pub heartbeat_timeout_ms: u64,
    /// The silence allowed after a process's `ready:` line before its first beats, ms.
    #[arg(long, default_value_t = 10_000)]
    pub heartbeat_grace_ms: u64,
    /// Extra arguments for one process: `NAME=ARGS` (ARGS split on whitespace), repeatable, e.g.
    /// `--extra "virtual_cell=--status-corrupt 0.01"`.
    #[arg(long = "extra", value_name = "NAME=ARGS")]
    pub extra: Vec<String>,
    /// Echo every process's log lines, not only the planner's and the `ready:` / error lines.
    #[arg(long)]
    pub verbose: bool,
}

/// A command run to its end before the set starts.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Prelude {
    /// What it is, for the logs.
    pub what: &'static str,
    /// The executable.
    pub program: PathBuf,
    /// Its arguments.
    pub args: Vec<String>,
}

/// One process to launch: its spec for the core and how to start it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Launch {
    /// Name, timeout, role.
    pub spec: ProcSpec,
    /// The executable.
    pub program: PathBuf,
    /// Its arguments.
    pub args: Vec<String>,
}

impl Args {
    /// The policy the flags give.
    pub fn policy(&self) -> Policy {
        Policy {
            max_restarts: self.max_restarts,
            grace_ns: self.grace_ms.saturating_mul(1_000_000),
            heartbeat: (self.heartbeat_timeout_ms > 0).then(|| HeartbeatPolicy {
                timeout_ns: self.heartbeat_timeout_ms.saturating_mul(1_000_000),
                grace_ns: self.heartbeat_grace_ms.saturating_mul(1_000_000),
            }),
            ..Policy::default()
        }
    }

    /// Where the lab's calibration of the virtual camera goes, when the run makes one.
    fn lab_calibration_file(&self) -> Option<PathBuf> {
        (!self.real && self.calib.is_none() && !self.auto_calibrate)
            .then(|| self.run_dir.join("sim").join("calibration.toml"))
    }

    /// Where the lab's calibration of the virtual arm goes, when the run makes one.
    fn lab_arm_file(&self) -> Option<PathBuf> {
        (!self.real && self.arm_calib.is_none() && self.hidden_arm)
            .then(|| self.run_dir.join("sim").join("arm_calibration.toml"))
    }

    /// What runs before the set: on the virtual cell without `--calib`, the lab's calibration
    /// of its camera (`rexarm calibrate lab`, a second or so), and without `--arm-calib` the
    /// lab's calibration of its arm (`rexarm calibrate arm`, some seconds).
    pub fn preludes(&self, bin_dir: &Path) -> Vec<Prelude> {
        let lab = |what: &'static str, step: &str, out: PathBuf| Prelude {
            what,
            program: bin_dir.join(LAB),
            args: [
                "--config",
                &path_arg(&self.config),
                "calibrate",
                step,
                "--seed",
                &self.cell_seed.to_string(),
                "--out",
                &path_arg(&out),
            ]
            .map(str::to_owned)
            .to_vec(),
        };
        let camera = self
            .lab_calibration_file()
            .map(|out| lab("the lab's calibration of the virtual camera", "lab", out));
        let arm = self
            .lab_arm_file()
            .map(|out| lab("the lab's calibration of the virtual arm", "arm", out));
        camera.into_iter().chain(arm).collect()
    }

    /// The processes to start, in launch order, with their arguments.
    ///
    /// # Errors
    ///
    /// [`SetupError::Extra`] for an `--extra` that is not `NAME=ARGS` of a process of the set.
    pub fn launches(&self, bin_dir: &Path) -> Result<Vec<Launch>, SetupError> {
        let c = path_arg(&self.config);
        let ns = self.namespace.clone();
        let sim = self.run_dir.join("sim");
        let mut out = Vec::new();
        let mut push = |name: &str, role: Role, args: Vec<String>| {
            out.push(Launch {
                spec: ProcSpec {
                    name: name.to_owned(),
                    ready_timeout_ns: self.ready_timeout_ms.saturating_mul(1_000_000),
                    role,
                },
                // `rexarm foxglove` is a subcommand of the CLI, not a binary of its own.
                program: bin_dir.join(if name == FOXGLOVE { LAB } else { name }),
                args,
            });
        };
        let base = |more: &[&str]| -> Vec<String> {
            let mut v = vec![
                "--config".to_owned(),
                c.clone(),
                "--namespace".into(),
                ns.clone(),
            ];
            v.extend(more.iter().map(|s| (*s).to_owned()));
            v
        };
        if !self.real {
            let seed = self.cell_seed.to_string();
            let mut a = base(&["--run-dir", &path_arg(&sim), "--seed", &seed]);
            let twelve = matches!(self.task, TaskArg::Sky | TaskArg::Sort);
            let scene_seed = match self.scene_seed {
                None if twelve => Some(1),
                seed => seed,
            };
            if let Some(seed) = scene_seed {
                a.extend(["--scene-seed".to_owned(), seed.to_string()]);
            }
            if twelve {
                // Twelve blocks: "given 12 or more".
                a.extend(["--distractors".to_owned(), SKY_EXTRA_BLOCKS.to_string()]);
            }
            if self.hidden_arm {
                a.push("--hidden-arm".to_owned());
            }
            push(VIRTUAL_CELL, Role::Service, a);
        }
        let ports = path_arg(&sim.join("ports.toml"));
        // The arm calibration: the planner plans with it, the servo loop checks plans on it,
        // the detector masks the arm where it is.
        let arm: Vec<String> = self
            .arm_calib
            .clone()
            .or_else(|| self.lab_arm_file())
            .map(|f| vec!["--arm-calib".to_owned(), path_arg(&f)])
            .unwrap_or_default();
        let mut servo = if self.real {
            base(&[])
        } else {
            base(&["--ports", &ports])
        };
        servo.extend(arm.iter().cloned());
        push(SERVO_LOOP, Role::Service, servo);
        push(
            CAMERA_INGEST,
            Role::Service,
            if self.real {
                base(&[])
            } else {
                base(&["--source", "virtual"])
            },
        );
        let calib = self
            .calib
            .clone()
            .or_else(|| self.lab_calibration_file())
            .map(|p| path_arg(&p));
        let mut detector = match &calib {
            Some(f) => base(&["--calib", f]),
            None => base(&["--auto-calibrate"]),
        };
        detector.extend(arm.iter().cloned());
        push(BLOCK_DETECTOR, Role::Service, detector);
        if !self.no_panel {
            let mut panel = base(&[]);
            if let Some(a) = self.panel_listen {
                panel.extend(["--listen".to_owned(), a.to_string()]);
            }
            if let Some(f) = &calib {
                panel.extend(["--calib".to_owned(), f.clone()]);
            }
            panel.extend(arm.iter().cloned());
            push(OPERATOR_PANEL, Role::Optional, panel);
        }
        if let Some(bind) = self.foxglove {
            let bind = bind.to_string();
            let mut a = vec!["--config".to_owned(), c.clone(), "foxglove".into()];
            a.extend(["--namespace", &ns, "--bind", &bind, "--heartbeat"].map(str::to_owned));
            push(FOXGLOVE, Role::Optional, a);
        }
        if self.gateway {
            let mut gateway = base(&[]);
            let flags = [
                ("--cell-id", self.gateway_cell_id.clone()),
                ("--connect", self.gateway_connect.clone()),
                ("--auth", self.gateway_auth.as_deref().map(path_arg)),
                ("--ca", self.gateway_ca.as_deref().map(path_arg)),
            ];
            for (flag, value) in flags {
                if let Some(v) = value {
                    gateway.extend([flag.to_owned(), v]);
                }
            }
            push(CELL_GATEWAY, Role::Optional, gateway);
        }
        if !self.no_planner {
            let summary = path_arg(&self.run_dir.join("summary.json"));
            let mut a = base(&["--task", self.task.as_str(), "--summary", &summary]);
            if !self.colors.is_empty() {
                a.extend(["--colors".to_owned(), self.colors.join(",")]);
            }
            a.extend(arm.iter().cloned());
            push(TASK_PLANNER, Role::Task, a);
        }
        for e in &self.extra {
            let Some((name, args)) = e.split_once('=') else {
                return Err(SetupError::Extra {
                    given: e.clone(),
                    reason: "expected NAME=ARGS".into(),
                });
            };
            let Some(l) = out.iter_mut().find(|l| l.spec.name == name.trim()) else {
                return Err(SetupError::Extra {
                    given: e.clone(),
                    reason: format!(
                        "`{}` is not a process of this run ({})",
                        name.trim(),
                        ALL.join(", ")
                    ),
                });
            };
            l.args.extend(args.split_whitespace().map(str::to_owned));
        }
        Ok(out)
    }
}

fn path_arg(p: &Path) -> String {
    p.display().to_string()
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::CommandFactory;

    fn parse(extra: &[&str]) -> Args {
        let mut v = vec!["supervisor", "--config", "c.toml"];
        v.extend_from_slice(extra);
        Args::try_parse_from(v).unwrap()
    }

    #[test]
    fn command_is_well_formed() {
        Args::command().debug_assert();
    }

    #[test]
    fn virtual_set_in_order_with_its_arguments() {
        let a = parse(&[
            "--run-dir",
            "R",
            "--namespace",
            "ns1",
            "--scene-seed",
            "7",
            "--hidden-arm",
            "--task",
            "pick-stack",
            "--colors",
            "red,green,blue",
        ]);
        let l = a.launches(Path::new("/b")).unwrap();
        let names: Vec<_> = l.iter().map(|l| l.spec.name.as_str()).collect();
        assert_eq!(names, ALL);
        assert_eq!(l[0].program, PathBuf::from("/b/virtual_cell"));
        let args = |i: usize| l[i].args.join(" ");
        assert_eq!(
            args(0),
            "--config c.toml --namespace ns1 --run-dir R/sim --seed 1 --scene-seed 7 --hidden-arm"
        );
        assert_eq!(
            args(1),
            "--config c.toml --namespace ns1 --ports R/sim/ports.toml --arm-calib R/sim/arm_calibration.toml"
        );
        assert_eq!(args(2), "--config c.toml --namespace ns1 --source virtual");
        assert_eq!(
            args(3),
            "--config c.toml --namespace ns1 --calib R/sim/calibration.toml --arm-calib R/sim/arm_calibration.toml"
        );
        // The lab calibrates the virtual camera and the virtual arm into those files first.
        let pre = a.preludes(Path::new("/b"));
        assert_eq!(pre.len(), 2);
        assert_eq!(pre[0].program, PathBuf::from("/b/rexarm"));
        assert_eq!(
            pre[0].args.join(" "),
            "--config c.toml calibrate lab --seed 1 --out R/sim/calibration.toml"
        );
        assert_eq!(
            pre[1].args.join(" "),
            "--config c.toml calibrate arm --seed 1 --out R/sim/arm_calibration.toml"
        );
        assert_eq!(
            args(4),
            "--config c.toml --namespace ns1 --calib R/sim/calibration.toml --arm-calib R/sim/arm_calibration.toml"
        );
        assert_eq!(l[4].spec.role, Role::Optional);
        assert_eq!(
            args(5),
            "--config c.toml --namespace ns1 --task pick-stack --summary R/summary.json --colors red,green,blue --arm-calib R/sim/arm_calibration.toml"
        );
        assert_eq!(l[5].spec.role, Role::Task);
        assert!(l[..4].iter().all(|l| l.spec.role == Role::Service));
    }

    #[test]
    fn real_set_has_no_cell_and_no_virtual_ports() {
        let a = parse(&["--real", "--no-planner", "--calib", "cal.toml"]);
        assert!(a.preludes(Path::new("/b")).is_empty());
        let l = a.launches(Path::new("/b")).unwrap();
        let names: Vec<_> = l.iter().map(|l| l.spec.name.as_str()).collect();
        assert_eq!(
            names,
            [SERVO_LOOP, CAMERA_INGEST, BLOCK_DETECTOR, OPERATOR_PANEL]
        );
        assert!(!l[0].args.contains(&"--ports".to_owned()));
        assert!(!l[1].args.contains(&"--source".to_owned()));
        assert!(
            l[2].args
                .ends_with(&["--calib".to_owned(), "cal.toml".to_owned()])
        );
    }

    #[test]
    fn foxglove_is_off_by_default_and_is_the_cli_s_subcommand_when_asked() {
        let l = parse(&[]).launches(Path::new("/b")).unwrap();
        assert!(l.iter().all(|l| l.spec.name != FOXGLOVE));
        let l = parse(&["--namespace", "ns1", "--foxglove"])
            .launches(Path::new("/b"))
            .unwrap();
        let f = l.iter().find(|l| l.spec.name == FOXGLOVE).unwrap();
        assert_eq!(f.program, PathBuf::from("/b/rexarm"));
        assert_eq!(
            f.args.join(" "),
            "--config c.toml foxglove --namespace ns1 --bind 127.0.0.1:8765 --heartbeat"
        );
        assert_eq!(f.spec.role, Role::Optional);
        let l = parse(&["--foxglove", "127.0.0.1:9000"])
            .launches(Path::new("/b"))
            .unwrap();
        assert!(
            l.iter()
                .any(|l| l.args.join(" ").contains("--bind 127.0.0.1:9000"))
        );
    }

    #[test]
    fn the_gateway_is_off_by_default_and_starts_before_the_planner_when_asked() {
        let l = parse(&[]).launches(Path::new("/b")).unwrap();
        assert!(l.iter().all(|l| l.spec.name != CELL_GATEWAY));
        let a = parse(&[
            "--namespace",
            "ns1",
            "--gateway",
            "--gateway-cell-id",
            "A",
            "--gateway-connect",
            "tls/10.0.0.2:7447",
            "--gateway-auth",
            "a.txt",
            "--gateway-ca",
            "ca.pem",
        ]);
        let l = a.launches(Path::new("/b")).unwrap();
        let names: Vec<_> = l.iter().map(|l| l.spec.name.as_str()).collect();
        assert_eq!(names[4..], [OPERATOR_PANEL, CELL_GATEWAY, TASK_PLANNER]);
        assert_eq!(
            l[5].args.join(" "),
            "--config c.toml --namespace ns1 --cell-id A --connect tls/10.0.0.2:7447 \
             --auth a.txt --ca ca.pem"
        );
        assert_eq!(l[5].spec.role, Role::Optional);
        // The cell id, the credentials and the CA are required with --gateway, and the
        // gateway's flags need --gateway.
        assert!(Args::try_parse_from(["supervisor", "--gateway"]).is_err());
        assert!(Args::try_parse_from(["supervisor", "--gateway-cell-id", "A"]).is_err());
    }

    #[test]
    fn extra_arguments_go_to_the_named_process() {
        let a = parse(&["--extra", "virtual_cell=--status-corrupt 0.01  --no-camera"]);
        let l = a.launches(Path::new("/b")).unwrap();
        assert!(
            l[0].args
                .ends_with(&["--status-corrupt", "0.01", "--no-camera"].map(String::from))
        );
        let bad = parse(&["--no-planner", "--extra", "task_planner=--x"]);
        let e = bad.launches(Path::new("/b")).unwrap_err().to_string();
        assert!(
            e.contains("task_planner") && e.contains("not a process"),
            "{e}"
        );
        let bad = parse(&["--extra", "virtual_cell"]);
        assert!(
            bad.launches(Path::new("/b"))
                .unwrap_err()
                .to_string()
                .contains("NAME=ARGS")
        );
    }

    #[test]
    fn the_virtual_camera_may_calibrate_itself_or_load_a_file() {
        let a = parse(&["--auto-calibrate", "--cell-seed", "4"]);
        assert!(a.preludes(Path::new("/b")).is_empty());
        let l = a.launches(Path::new("/b")).unwrap();
        assert!(l[0].args.ends_with(&["--seed".to_owned(), "4".to_owned()]));
        assert!(
            l.iter()
                .all(|l| !l.args.contains(&"--arm-calib".to_owned()))
        );
        assert!(l[3].args.ends_with(&["--auto-calibrate".to_owned()]));
        let a = parse(&["--calib", "cal.toml", "--arm-calib", "arm.toml"]);
        assert!(a.preludes(Path::new("/b")).is_empty());
        assert!(
            a.launches(Path::new("/b")).unwrap()[5]
                .args
                .ends_with(&["--arm-calib".to_owned(), "arm.toml".to_owned()])
        );
        let l = a.launches(Path::new("/b")).unwrap();
        assert!(
            l[3].args
                .join(" ")
                .ends_with("--calib cal.toml --arm-calib arm.toml")
        );
        assert!(Args::try_parse_from(["supervisor", "--calib", "c", "--auto-calibrate"]).is_err());
    }

    #[test]
    fn the_panel_may_be_left_out_or_told_where_to_listen() {
        let a = parse(&["--no-planner", "--no-panel"]);
        let l = a.launches(Path::new("/b")).unwrap();
        assert!(l.iter().all(|l| l.spec.name != OPERATOR_PANEL));
        let a = parse(&["--no-planner", "--panel-listen", "127.0.0.1:0"]);
        let l = a.launches(Path::new("/b")).unwrap();
        let panel = l.iter().find(|l| l.spec.name == OPERATOR_PANEL).unwrap();
        assert!(
            panel.args.join(" ").contains("--listen 127.0.0.1:0"),
            "{:?}",
            panel.args
        );
        assert!(
            Args::try_parse_from(["supervisor", "--no-panel", "--panel-listen", "127.0.0.1:1"])
                .is_err()
        );
    }

    #[test]
    fn policy_from_flags() {
        let p = parse(&["--max-restarts", "2", "--grace-ms", "500"]).policy();
        assert_eq!(p.max_restarts, 2);
        assert_eq!(p.grace_ns, 500_000_000);
        assert_eq!(
            p.heartbeat,
            Some(HeartbeatPolicy {
                timeout_ns: 2_000_000_000,
                grace_ns: 10_000_000_000
            })
        );
        let p = parse(&["--heartbeat-timeout-ms", "0"]).policy();
        assert_eq!(p.heartbeat, None);
    }
}
