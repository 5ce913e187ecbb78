//! The panel's commands: what each POST asks for, parsed and checked before anything is sent.
//!
//! Every rejected input gets an error that names the endpoint or the field, the value and the
//! rule it breaks, and nothing reaches the servo loop.

use serde::Deserialize;

/// One command from the operator, as the bridge thread takes it.
#[derive(Debug, Clone, PartialEq)]
pub enum Command {
    /// A smooth stop along the path being followed, then hold, torque on (from anyone).
    Stop,
    /// Torque off at once, latched (from anyone).
    Estop,
    /// The operator enables motion: the panel takes the lease on the arm and keeps it.
    EnableMotion,
    /// Motion off: the lease is given back.
    DisableMotion,
    /// The way back from an e-stop or torque off: take the lease, torque on holding the present
    /// pose (clears the e-stop).
    TorqueOn,
    /// Leave a fault hold once its cause has cleared.
    Resume,
    /// Move one joint by an angle.
    Jog(JogRequest),
    /// Move the cup along the world axes.
    Nudge(NudgeRequest),
    /// Set the speed scale of jogs and nudges.
    Speed(SpeedRequest),
    /// Switch the pump.
    Pump(PumpRequest),
    /// Torque off (limp, to move the arm by hand for teaching), under the lease.
    TorqueOff,
    /// Record the present pose (and the pump) as the next waypoint of the table.
    TeachRecord,
    /// Delete one row of the table.
    TeachDelete(TeachDeleteRequest),
    /// Empty the table.
    TeachClear,
    /// Play the table back: one plan from the present pose through every waypoint.
    Repeat,
    /// Start a task: the panel runs a task planner for it.
    TaskStart(crate::core::task::TaskLaunch),
    /// Pause, resume or cancel the running task (on `task/command`).
    Task(shared_types::TaskCommandKind),
}

/// `POST /api/teach-delete`: `{"index": I}`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TeachDeleteRequest {
    /// The row, from 0.
    pub index: usize,
}

/// `POST /api/jog`: `{"joint": 0..=5, "delta_deg": D}`.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JogRequest {
    /// Joint index, base first.
    pub joint: usize,
    /// How far, deg (sign: the motor frame's).
    pub delta_deg: f64,
}

/// `POST /api/nudge`: `{"dx_mm": X, "dy_mm": Y, "dz_mm": Z}` (missing axes are 0).
#[derive(Debug, Clone, Copy, PartialEq, Default, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NudgeRequest {
    /// Along world x, mm.
    pub dx_mm: f64,
    /// Along world y, mm.
    pub dy_mm: f64,
    /// Along world z, mm.
    pub dz_mm: f64,
}

/// `POST /api/speed`: `{"scale": S}`, S in (0, 1].
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpeedRequest {
    /// A fraction of each joint's speed limit.
    pub scale: f64,
}

/// `POST /api/pump`: `{"on": true|false}`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PumpRequest {
    /// Pump on or off.
    pub on: bool,
}

/// A request the panel refuses before sending anything.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RequestError {
    /// The body is no JSON of the endpoint's shape.
    #[error("{endpoint}: malformed JSON body: {reason}")]
    Malformed {
        /// The endpoint (`/api/jog`).
        endpoint: &'static str,
        /// serde's reason, with its line and column.
        reason: String,
    },
    /// No such endpoint takes a body of this kind.
    #[error("{endpoint}: no such command")]
    Unknown {
        /// What was asked.
        endpoint: String,
    },
    /// A field outside its range.
    #[error("{field} = {value}: {reason}")]
    OutOfRange {
        /// The field (`jog.delta_deg`).
        field: &'static str,
        /// Its value as given.
        value: String,
        /// The rule.
        reason: String,
    },
    /// The move would take a joint past its limit.
    #[error(
        "jog of joint {joint} ({name}) to {target_deg:.1} deg: beyond its limits \
         {min_deg:.1}..={max_deg:.1} deg"
    )]
    JointLimit {
        /// Joint index.
        joint: usize,
        /// Its name.
        name: &'static str,
        /// Where the move would take it, deg.
        target_deg: f64,
        /// Its lower limit, deg.
        min_deg: f64,
        /// Its upper limit, deg.
        max_deg: f64,
    },
    /// The nudged cup pose has no IK solution inside the limits.
    #[error("nudge to ({x_mm:.1}, {y_mm:.1}, {z_mm:.1}) mm: {reason}")]
    Unreachable {
        /// The target, world x, mm.
        x_mm: f64,
        /// World y, mm.
        y_mm: f64,
        /// World z, mm.
        z_mm: f64,
        /// The IK's reason.
        reason: String,
    },
    /// A place task's destination cannot be reached with the cup square to the board.
    #[error("place at ({x_mm:.1}, {y_mm:.1}) mm: out of reach: {reason}")]
    OutOfReach {
        /// World x, mm.
        x_mm: f64,
        /// World y, mm.
        y_mm: f64,
        /// The IK's reason.
        reason: String,
    },
    /// The trajectory library refused the move.
    #[error("cannot plan the move: {reason}")]
    Plan {
        /// Its reason.
        reason: String,
    },
}

fn body<'a, T: Deserialize<'a>>(
    endpoint: &'static str,
    bytes: &'a [u8],
) -> Result<T, RequestError> {
    serde_json::from_slice(bytes).map_err(|e| RequestError::Malformed {
        endpoint,
        reason: e.to_string(),
    })
}

fn finite(field: &'static str, v: f64) -> Result<(), RequestError> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(RequestError::OutOfRange {
            field,
            value: v.to_string(),
            reason: "not a finite number".into(),
        })
    }
}

/// Parses the command of `POST /api/NAME` with `bytes` as its body (ignored by the commands
/// that take none) and checks every field that needs no arm state: `max_jog_deg` and
/// `max_nudge_mm` bound one request.
///
/// # Errors
///
/// [`RequestError`] naming the endpoint or field.
pub fn parse(
    name: &str,
    bytes: &[u8],
    max_jog_deg: f64,
    max_nudge_mm: f64,
) -> Result<Command, RequestError> {
    let command = match name {
        "stop" => Command::Stop,
        "estop" => Command::Estop,
        "enable-motion" => Command::EnableMotion,
        "disable-motion" => Command::DisableMotion,
        "torque-on" => Command::TorqueOn,
        "resume" => Command::Resume,
        "jog" => {
            let j: JogRequest = body("/api/jog", bytes)?;
            if j.joint >= shared_types::JOINT_COUNT {
                return Err(RequestError::OutOfRange {
                    field: "jog.joint",
                    value: j.joint.to_string(),
                    reason: format!(
                        "no such joint (0..={}: {})",
                        shared_types::JOINT_COUNT - 1,
                        kinematics::JOINT_NAMES.join(", ")
                    ),
                });
            }
            finite("jog.delta_deg", j.delta_deg)?;
            if j.delta_deg.abs() > max_jog_deg {
                return Err(RequestError::OutOfRange {
                    field: "jog.delta_deg",
                    value: j.delta_deg.to_string(),
                    reason: format!(
                        "outside -{max_jog_deg}..={max_jog_deg} deg (panel.max_jog_deg)"
                    ),
                });
            }
            Command::Jog(j)
        }
        "nudge" => {
            let n: NudgeRequest = body("/api/nudge", bytes)?;
            for (field, v) in [
                ("nudge.dx_mm", n.dx_mm),
                ("nudge.dy_mm", n.dy_mm),
                ("nudge.dz_mm", n.dz_mm),
            ] {
                finite(field, v)?;
                if v.abs() > max_nudge_mm {
                    return Err(RequestError::OutOfRange {
                        field,
                        value: v.to_string(),
                        reason: format!(
                            "outside -{max_nudge_mm}..={max_nudge_mm} mm (panel.max_nudge_mm)"
                        ),
                    });
                }
            }
            Command::Nudge(n)
        }
        "speed" => {
            let s: SpeedRequest = body("/api/speed", bytes)?;
            check_speed_scale(s.scale)?;
            Command::Speed(s)
        }
        "pump" => Command::Pump(body("/api/pump", bytes)?),
        "torque-off" => Command::TorqueOff,
        "teach-record" => Command::TeachRecord,
        "teach-delete" => Command::TeachDelete(body("/api/teach-delete", bytes)?),
        "teach-clear" => Command::TeachClear,
        "repeat" => Command::Repeat,
        "task-start" => {
            let r: crate::core::task::TaskStartRequest = body("/api/task-start", bytes)?;
            Command::TaskStart(r.check()?)
        }
        "task-pause" => Command::Task(shared_types::TaskCommandKind::Pause),
        "task-resume" => Command::Task(shared_types::TaskCommandKind::Resume),
        "task-cancel" => Command::Task(shared_types::TaskCommandKind::Cancel),
        other => {
            return Err(RequestError::Unknown {
                endpoint: format!("/api/{other}"),
            });
        }
    };
    Ok(command)
}

/// A speed scale in (0, 1].
///
/// # Errors
///
/// [`RequestError::OutOfRange`] naming `speed.scale`.
pub fn check_speed_scale(scale: f64) -> Result<(), RequestError> {
    if scale > 0.0 && scale <= 1.0 {
        Ok(())
    } else {
        Err(RequestError::OutOfRange {
            field: "speed.scale",
            value: scale.to_string(),
            reason: "must be above 0 and at most 1 (a fraction of each joint's speed limit)".into(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p(name: &str, body: &str) -> Result<Command, RequestError> {
        parse(name, body.as_bytes(), 30.0, 50.0)
    }

    #[test]
    fn commands_without_a_body_ignore_it() {
        assert_eq!(p("stop", ""), Ok(Command::Stop));
        assert_eq!(p("estop", "garbage"), Ok(Command::Estop));
        assert_eq!(p("torque-on", ""), Ok(Command::TorqueOn));
        let e = p("launch", "").unwrap_err();
        assert_eq!(e.to_string(), "/api/launch: no such command");
    }

    #[test]
    fn a_jog_is_checked_field_by_field() {
        assert_eq!(
            p("jog", r#"{"joint": 2, "delta_deg": -5}"#),
            Ok(Command::Jog(JogRequest {
                joint: 2,
                delta_deg: -5.0
            }))
        );
        let e = p("jog", r#"{"joint": 2, "delta_deg": 45}"#).unwrap_err();
        assert_eq!(
            e.to_string(),
            "jog.delta_deg = 45: outside -30..=30 deg (panel.max_jog_deg)"
        );
        let e = p("jog", r#"{"joint": 6, "delta_deg": 1}"#).unwrap_err();
        assert!(
            e.to_string()
                .starts_with("jog.joint = 6: no such joint (0..=5: base"),
            "{e}"
        );
        let e = p("jog", r#"{"joint": 1, "delta": 1}"#).unwrap_err();
        assert!(
            matches!(&e, RequestError::Malformed { endpoint: "/api/jog", reason } if reason.contains("unknown field `delta`")),
            "{e}"
        );
        let e = p("jog", "{\"joint\": 1,").unwrap_err();
        assert!(
            e.to_string().starts_with("/api/jog: malformed JSON body: "),
            "{e}"
        );
        let e = p("jog", r#"{"joint": -1, "delta_deg": 1}"#).unwrap_err();
        assert!(matches!(e, RequestError::Malformed { .. }), "{e}");
    }

    #[test]
    fn nudges_speeds_and_pumps() {
        assert_eq!(
            p("nudge", r#"{"dz_mm": 10}"#),
            Ok(Command::Nudge(NudgeRequest {
                dz_mm: 10.0,
                ..NudgeRequest::default()
            }))
        );
        let e = p("nudge", r#"{"dy_mm": -51}"#).unwrap_err();
        assert!(
            e.to_string().starts_with("nudge.dy_mm = -51: outside"),
            "{e}"
        );
        let e = p("speed", r#"{"scale": 1.5}"#).unwrap_err();
        assert!(
            e.to_string()
                .starts_with("speed.scale = 1.5: must be above 0"),
            "{e}"
        );
        assert!(p("speed", r#"{"scale": 0}"#).is_err());
        assert_eq!(
            p("speed", r#"{"scale": 0.25}"#),
            Ok(Command::Speed(SpeedRequest { scale: 0.25 }))
        );
        assert_eq!(
            p("pump", r#"{"on": true}"#),
            Ok(Command::Pump(PumpRequest { on: true }))
        );
        assert!(p("pump", r#"{"on": 1}"#).is_err());
    }
}
