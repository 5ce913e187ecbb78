//! The teach-and-repeat table: poses recorded from the arm (jogged there, or moved by hand with
//! the torque off), then played back as one plan through them.

use kinematics::Joints;
use serde::Serialize;
use trajectory::Waypoint;

use super::command::RequestError;

/// Waypoints the table holds (one plan of 64 knots, with room for the pump's dwells).
pub const MAX_TAUGHT: usize = 32;

/// One row of the table, for people.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TaughtView {
    /// Joints, deg.
    pub joints_deg: [f64; 6],
    /// Pump on from this waypoint on.
    pub pump_on: bool,
}

/// The recorded waypoints, in order.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Taught {
    points: Vec<Waypoint>,
}

impl Taught {
    /// Records `q_rad` with the pump `pump_on`; returns how many the table holds.
    ///
    /// # Errors
    ///
    /// [`RequestError::OutOfRange`] when it is full.
    pub fn record(&mut self, q_rad: Joints, pump_on: bool) -> Result<usize, RequestError> {
        if self.points.len() >= MAX_TAUGHT {
            return Err(RequestError::OutOfRange {
                field: "teach",
                value: self.points.len().to_string(),
                reason: format!("the table holds {MAX_TAUGHT} waypoints; clear it or delete some"),
            });
        }
        self.points.push(Waypoint { q_rad, pump_on });
        Ok(self.points.len())
    }

    /// Deletes row `index`.
    ///
    /// # Errors
    ///
    /// [`RequestError::OutOfRange`] naming the index and the rows there are.
    pub fn delete(&mut self, index: usize) -> Result<(), RequestError> {
        if index >= self.points.len() {
            return Err(RequestError::OutOfRange {
                field: "teach-delete.index",
                value: index.to_string(),
                reason: format!(
                    "the table has {} rows (0..{})",
                    self.points.len(),
                    self.points.len()
                ),
            });
        }
        self.points.remove(index);
        Ok(())
    }

    /// Empties the table.
    pub fn clear(&mut self) {
        self.points.clear();
    }

    /// The waypoints.
    pub fn points(&self) -> &[Waypoint] {
        &self.points
    }

    /// The table for people.
    pub fn view(&self) -> Vec<TaughtView> {
        self.points
            .iter()
            .map(|w| TaughtView {
                joints_deg: w.q_rad.map(f64::to_degrees),
                pump_on: w.pump_on,
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_table_records_deletes_and_fills_up() {
        let mut t = Taught::default();
        assert_eq!(t.record([0.1; 6], false), Ok(1));
        assert_eq!(t.record([0.2; 6], true), Ok(2));
        assert!(t.view()[1].pump_on);
        assert!((t.view()[0].joints_deg[0] - 0.1f64.to_degrees()).abs() < 1e-12);
        let e = t.delete(5).unwrap_err();
        assert_eq!(
            e.to_string(),
            "teach-delete.index = 5: the table has 2 rows (0..2)"
        );
        t.delete(0).unwrap();
        assert_eq!(t.points()[0].q_rad, [0.2; 6]);
        t.clear();
        for _ in 0..MAX_TAUGHT {
            t.record([0.0; 6], false).unwrap();
        }
        assert!(
            t.record([0.0; 6], false)
                .unwrap_err()
                .to_string()
                .contains("holds 32")
        );
    }
}
