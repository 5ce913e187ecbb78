//! The fleet as the panel shows it: every cell whose gateway publishes under `rexarm/<cell>/`
//! on the zenoh router (`cell_gateway`'s keys), with its newest status, task and arm state,
//! whether its gateway is alive (its liveliness token) and how old its newest sample is. Pure:
//! keys, payloads and the time in; the page's JSON out.

use std::collections::BTreeMap;

use cell_gateway::core::command::FleetCommand;
use cell_gateway::core::keys::{CellId, ROOT};
use serde::Serialize;
use serde_json::Value;

/// A cell whose newest sample is older than this shows as silent, ns.
pub const SILENT_AFTER_NS: u64 = 2_000_000_000;
/// Cells kept at most (a router full of ids never grows the panel without bound).
pub const MAX_CELLS: usize = 64;

/// A sample the table could not take.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum FleetError {
    /// The key is not `rexarm/<cell>/<what>`, or the cell is not a valid id.
    #[error("fleet key {key:?}: not rexarm/<cell-id>/<what>")]
    Key {
        /// The key.
        key: String,
    },
    /// The payload is not the JSON object the gateway sends.
    #[error("fleet key {key}: the payload is not a JSON object: {why}")]
    Payload {
        /// The key.
        key: String,
        /// Why.
        why: String,
    },
    /// More cells than [`MAX_CELLS`].
    #[error("fleet key {key}: already {MAX_CELLS} cells, this one is left out")]
    Full {
        /// The key.
        key: String,
    },
    /// A command for a cell id or a command name that is not one.
    #[error("{0}")]
    Command(String),
}

/// `rexarm/<cell>/<rest>`: the cell and the rest.
pub fn split_key(key: &str) -> Option<(&str, &str)> {
    let rest = key.strip_prefix(ROOT)?.strip_prefix('/')?;
    let (cell, what) = rest.split_once('/')?;
    CellId::new(cell).ok()?;
    Some((cell, what))
}

/// The query key of `command` (`stop`, `estop`, `task/pause`, ...) for `cell`, both checked.
pub fn command_key(cell: &str, command: &str) -> Result<String, FleetError> {
    let id = CellId::new(cell).map_err(|e| FleetError::Command(e.to_string()))?;
    FleetCommand::parse(command).map_err(|e| FleetError::Command(e.to_string()))?;
    Ok(format!("{ROOT}/{id}/cmd/{command}"))
}

#[derive(Debug, Clone, Default)]
struct Cell {
    alive: bool,
    last_ns: Option<u64>,
    status: Option<Value>,
    task: Option<Value>,
    state: Option<Value>,
    blocks: Option<usize>,
    jpegs: u64,
}

/// One cell's line on the page.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CellLine {
    /// Its id.
    pub cell: String,
    /// Its gateway's liveliness token is on the router.
    pub alive: bool,
    /// Its newest sample is fresh (within [`SILENT_AFTER_NS`]).
    pub fresh: bool,
    /// Age of its newest sample, ms (`None` before the first).
    pub age_ms: Option<u64>,
    /// The servo loop's mode.
    pub mode: Option<String>,
    /// Its fault bits.
    pub faults: Option<u64>,
    /// Who holds the commander lease.
    pub lease_holder: Option<String>,
    /// The task.
    pub task: Option<String>,
    /// The planner's step.
    pub step: Option<String>,
    /// Blocks placed.
    pub blocks_placed: Option<u64>,
    /// The planner's message.
    pub message: Option<String>,
    /// The joints, deg.
    pub joints_deg: Option<Vec<f64>>,
    /// Blocks the detector sees.
    pub blocks_seen: Option<usize>,
    /// Camera JPEGs received.
    pub jpegs: u64,
}

/// The page's view of the fleet.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FleetView {
    /// The router's endpoint.
    pub router: String,
    /// The panel's session to it is open.
    pub connected: bool,
    /// Every cell seen, by id.
    pub cells: Vec<CellLine>,
}

/// Every cell seen on the router.
#[derive(Debug, Clone, Default)]
pub struct FleetTable {
    cells: BTreeMap<String, Cell>,
}

impl FleetTable {
    fn cell(&mut self, key: &str, cell: &str) -> Result<&mut Cell, FleetError> {
        if !self.cells.contains_key(cell) && self.cells.len() >= MAX_CELLS {
            return Err(FleetError::Full {
                key: key.to_owned(),
            });
        }
        Ok(self.cells.entry(cell.to_owned()).or_default())
    }

    /// Takes a sample of `key` received at `now_ns` (the panel's clock).
    pub fn ingest(&mut self, key: &str, payload: &[u8], now_ns: u64) -> Result<(), FleetError> {
        let (cell, what) = split_key(key).ok_or_else(|| FleetError::Key {
            key: key.to_owned(),
        })?;
        if what == "camera/jpeg" {
            let c = self.cell(key, cell)?;
            c.jpegs += 1;
            c.last_ns = Some(now_ns);
            return Ok(());
        }
        let value: Value = serde_json::from_slice(payload).map_err(|e| FleetError::Payload {
            key: key.to_owned(),
            why: e.to_string(),
        })?;
        if !value.is_object() {
            return Err(FleetError::Payload {
                key: key.to_owned(),
                why: "not an object".into(),
            });
        }
        let c = self.cell(key, cell)?;
        c.last_ns = Some(now_ns);
        match what {
            "arm/status" => c.status = Some(value),
            "task/status" => c.task = Some(value),
            "arm/state" => c.state = Some(value),
            "vision/blocks" => c.blocks = value["blocks"].as_array().map(Vec::len),
            // Another key of the cell (a later gateway's): counted as a sign of life only.
            _ => {}
        }
        Ok(())
    }

    /// The gateway of `cell` came (`true`) or went.
    pub fn liveliness(&mut self, key: &str, alive: bool) -> Result<(), FleetError> {
        let (cell, _) = split_key(key).ok_or_else(|| FleetError::Key {
            key: key.to_owned(),
        })?;
        self.cell(key, cell)?.alive = alive;
        Ok(())
    }

    /// The view at `now_ns`.
    pub fn view(&self, router: &str, connected: bool, now_ns: u64) -> FleetView {
        let text =
            |v: &Option<Value>, k: &str| v.as_ref().and_then(|v| v[k].as_str()).map(str::to_owned);
        let cells = self
            .cells
            .iter()
            .map(|(id, c)| {
                let age_ns = c.last_ns.map(|t| now_ns.saturating_sub(t));
                CellLine {
                    cell: id.clone(),
                    alive: c.alive,
                    fresh: age_ns.is_some_and(|a| a <= SILENT_AFTER_NS),
                    age_ms: age_ns.map(|a| a / 1_000_000),
                    mode: text(&c.status, "mode").or_else(|| text(&c.state, "mode")),
                    faults: c.status.as_ref().and_then(|s| s["faults"].as_u64()),
                    lease_holder: text(&c.status, "lease_holder"),
                    task: text(&c.task, "task"),
                    step: text(&c.task, "step"),
                    blocks_placed: c.task.as_ref().and_then(|t| t["blocks_placed"].as_u64()),
                    message: text(&c.task, "message"),
                    joints_deg: c.state.as_ref().and_then(|s| {
                        s["position_rad"].as_array().map(|a| {
                            a.iter()
                                .filter_map(Value::as_f64)
                                .map(f64::to_degrees)
                                .collect()
                        })
                    }),
                    blocks_seen: c.blocks,
                    jpegs: c.jpegs,
                }
            })
            .collect();
        FleetView {
            router: router.to_owned(),
            connected,
            cells,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const S: u64 = 1_000_000_000;

    #[test]
    fn cells_are_listed_with_their_newest_samples() {
        let mut t = FleetTable::default();
        t.liveliness("rexarm/A/gateway", true).unwrap();
        t.ingest(
            "rexarm/A/arm/status",
            br#"{"mode":"holding","faults":0,"lease_holder":null}"#,
            S,
        )
        .unwrap();
        t.ingest(
            "rexarm/A/arm/state",
            br#"{"mode":"holding","position_rad":[0.0,1.5707963267948966,0,0,0,0]}"#,
            S,
        )
        .unwrap();
        t.ingest(
            "rexarm/B/task/status",
            br#"{"task":"stack","step":"picking","blocks_placed":3,"message":"pick red"}"#,
            2 * S,
        )
        .unwrap();
        t.ingest("rexarm/B/camera/jpeg", &[0xFF, 0xD8], 2 * S)
            .unwrap();
        let v = t.view("tls/127.0.0.1:7447", true, 4 * S);
        assert_eq!(v.cells.len(), 2);
        let a = &v.cells[0];
        assert_eq!((a.cell.as_str(), a.alive, a.fresh), ("A", true, false));
        assert_eq!(a.age_ms, Some(3000));
        assert_eq!(a.mode.as_deref(), Some("holding"));
        assert!((a.joints_deg.as_ref().unwrap()[1] - 90.0).abs() < 1e-9);
        let b = &v.cells[1];
        assert_eq!((b.alive, b.fresh, b.jpegs), (false, true, 1));
        assert_eq!(b.step.as_deref(), Some("picking"));
        assert_eq!(b.blocks_placed, Some(3));
        t.liveliness("rexarm/A/gateway", false).unwrap();
        assert!(!t.view("r", true, 4 * S).cells[0].alive);
    }

    #[test]
    fn bad_keys_and_payloads_are_refused_by_name() {
        let mut t = FleetTable::default();
        for key in [
            "other/A/arm/state",
            "rexarm/A",
            "rexarm/a*b/arm/state",
            "rexarm//x",
        ] {
            let e = t.ingest(key, b"{}", 0).unwrap_err().to_string();
            assert!(e.contains(key), "{e}");
        }
        let e = t
            .ingest("rexarm/A/arm/status", b"[1]", 0)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("rexarm/A/arm/status") && e.contains("object"),
            "{e}"
        );
        assert!(t.view("r", false, 0).cells.is_empty());
    }

    #[test]
    fn the_table_keeps_at_most_its_cells() {
        let mut t = FleetTable::default();
        for i in 0..MAX_CELLS {
            t.ingest(&format!("rexarm/c{i}/arm/state"), b"{}", 0)
                .unwrap();
        }
        let e = t.ingest("rexarm/extra/arm/state", b"{}", 0).unwrap_err();
        assert!(matches!(e, FleetError::Full { .. }));
        // A cell already in keeps being updated.
        t.ingest("rexarm/c0/arm/state", b"{}", 5).unwrap();
    }

    #[test]
    fn commands_are_checked_before_they_become_keys() {
        assert_eq!(command_key("A", "stop").unwrap(), "rexarm/A/cmd/stop");
        assert_eq!(
            command_key("cell-2", "task/pause").unwrap(),
            "rexarm/cell-2/cmd/task/pause"
        );
        assert!(command_key("*", "stop").is_err());
        assert!(command_key("A", "dance").is_err());
        assert!(command_key("A/B", "stop").is_err());
    }
}
