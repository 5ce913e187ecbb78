//! The face the arm's end bears on, as a term of the joints' step ([`crate::drive`]).
//!
//! The world finds the face ([`world::World::support`]); here its push `F = f(d) n` (the lip, then
//! the rigid stop) on the bearing point `p` enters the joints as `tau = J^T F`, with
//! `J_j = n . dp/dq_j`. The push is stiff (hundreds of N/mm once the lip is flat), so it is taken
//! implicitly, like the damping in [`crate::drive::step`]: linearised about the step's start,
//! `F(q + dt qd') = F(q) - k J (dt qd')`, which adds `dt^2 k J J^T` to the mass matrix and
//! `dt k J (J . qd)` to the torques, so the step is stable for any stiffness and the joints come
//! to rest where the motors' torque balances the face's push.

use kinematics::dynamics::ArmInertia;
use kinematics::{JOINTS, Joints};
use nalgebra::Vector3;
use world::Support;

/// The step's terms with the face's push added: `mass` (kg m^2) and `external` (the torques the
/// joints must give, N m) of the arm at `(q, qd)`; returns the bearing point's depth past the
/// face, mm (negative: above it, and nothing is added).
pub fn bear(
    arm: &ArmInertia,
    support: &Support,
    q: &Joints,
    qd: &Joints,
    dt_s: f64,
    mass: &mut [[f64; JOINTS]; JOINTS],
    external: &mut Joints,
) -> f64 {
    let (p_m, columns) = arm.tool_point_jacobian(q, &Vector3::from(support.tool_point_mm));
    let normal = Vector3::from(support.normal);
    let depth_mm = (Vector3::from(support.face_point_mm) - p_m * 1e3).dot(&normal);
    let (force_n, k_n_m) = support.push_n(depth_mm);
    if force_n <= 0.0 {
        return depth_mm;
    }
    // How far the point moves along the normal per radian of each joint, m/rad.
    let jn: Joints = std::array::from_fn(|j| normal.dot(&columns[j]));
    let approach_m_s: f64 = (0..JOINTS).map(|j| jn[j] * qd[j]).sum();
    for r in 0..JOINTS {
        external[r] -= jn[r] * force_n;
        external[r] += dt_s * k_n_m * jn[r] * approach_m_s;
        for c in 0..JOINTS {
            mass[r][c] += dt_s * dt_s * k_n_m * jn[r] * jn[c];
        }
    }
    depth_mm
}
