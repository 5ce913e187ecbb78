//! The rapier world and its tuning for 35 mm, 25 g blocks.
//!
//! The solver works in SI (m, kg, s); the API converts from mm. Rapier's tolerances are tuned for
//! metre-sized bodies, so they are scaled to the cell: `length_unit = 0.01` makes the slop
//! 0.05 mm, the penetration push-out at most 30 mm/s and the contact recycling 0.5 mm; the
//! speculative (predictive) contact distance is set to 2 mm, which covers the fastest link
//! (the cell's 4.5 rad/s at 0.4 m = 1.8 m/s, 1.8 mm per 1 ms step).

use rapier3d_f64::glamx::DVec3;
use rapier3d_f64::prelude::PhysicsWorld;

use crate::grip::GRAVITY_M_S2;

/// The rapier world.
pub(crate) type Physics = PhysicsWorld;

/// Solver length unit (m): rapier's normalised tolerances are multiplied by it.
const LENGTH_UNIT_M: f64 = 0.01;
/// Speculative contact distance, m.
const PREDICTION_M: f64 = 0.002;

/// Contact spring frequency between moving bodies, Hz.
const CONTACT_HZ: f64 = 250.0;
/// ... and against the board, Hz.
const STATIC_CONTACT_HZ: f64 = 250.0;

/// A world with gravity along -z and the cell's tolerances.
pub(crate) fn new_physics(solver_iterations: usize) -> Physics {
    let mut physics = PhysicsWorld::new();
    physics.gravity = DVec3::new(0.0, 0.0, -GRAVITY_M_S2);
    let p = &mut physics.integration_parameters;
    p.length_unit = LENGTH_UNIT_M;
    p.normalized_prediction_distance = PREDICTION_M / LENGTH_UNIT_M;
    p.num_solver_iterations = solver_iterations;
    p.dt = 1e-3;
    // Recycled contacts keep stale depths, and 35 mm stacks creep through them.
    p.contact_recycling = false;
    // Rapier's contact springs are tuned for 60 Hz steps (30 Hz, 60 Hz against fixed bodies):
    // at 1 kHz they let a stack of eight sink millimetres into itself. A quarter of the step
    // rate keeps the penetration of the bottom block of eight below 0.05 mm.
    p.contact_softness.natural_frequency = CONTACT_HZ;
    p.static_contact_softness.natural_frequency = STATIC_CONTACT_HZ;
    physics
}
