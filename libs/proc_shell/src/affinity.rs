//! Keeping a process off the servo loop's core.

use rt_config::CellConfig;

/// Pins the calling thread (and every thread it spawns from then on: they inherit the mask) to
/// the first allowed core that is not the servo loop's (`[realtime] core`), at normal priority;
/// the core taken, or `None` (logged) when there is no other core to run on. `who` names the
/// process in the log.
pub fn keep_off_the_servo_core(cell: &CellConfig, who: &str) -> Option<usize> {
    let rt_core = cell.realtime().core;
    let other = rt_config::realtime::allowed_cores()
        .into_iter()
        .find(|&c| c != rt_core);
    match other {
        Some(id) if core_affinity::set_for_current(core_affinity::CoreId { id }) => {
            tracing::info!(
                core = id,
                servo_core = rt_core,
                "{who}: pinned off the servo loop's core, normal priority"
            );
            Some(id)
        }
        _ => {
            tracing::warn!(
                servo_core = rt_core,
                "{who}: no other core to keep off the servo loop's"
            );
            None
        }
    }
}
