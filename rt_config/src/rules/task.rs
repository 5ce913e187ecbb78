//! Rules of the work: `[motion]`, `[board]`, `[blocks]`, `[task]`, `[realtime]`.

use kinematics::Arm;

use super::{Check, JointArray, quoted};
use crate::ConfigError;
use crate::arm::rpm_to_rad_s;
use crate::cell::CellFile;
use crate::sections::{
    BLOCK_COLORS, BlocksConfig, BoardConfig, GripperConfig, MotionConfig, RealtimeConfig,
    TaskConfig,
};

/// The most cores a Linux `cpu_set_t` holds.
const MAX_CORE: usize = 1_023;

/// `[motion]`: positive times, a lookahead of at least one cycle, and a least speed that the
/// servos do not round to "full speed".
pub(super) fn motion(
    c: &Check<'_>,
    m: &MotionConfig,
    joints: &JointArray,
    gripper: &GripperConfig,
    realtime: &RealtimeConfig,
) -> Result<(), ConfigError> {
    c.int_within("motion.lookahead_ms", m.lookahead_ms, 1, 1_000, "ms")?;
    let period_us = realtime.period_us;
    let leads = u64::from(m.lookahead_ms) * 1_000 >= u64::from(period_us);
    c.require(leads, "motion.lookahead_ms", m.lookahead_ms, || {
        format!(
            "shorter than one cycle (realtime.period_us = {period_us}): the setpoint would never \
             lead the servo"
        )
    })?;

    let coarsest_rpm = joints
        .iter()
        .map(|j| j.model.speed_unit_rpm())
        .fold(0.0, f64::max);
    let unit_rad_s = rpm_to_rad_s(coarsest_rpm);
    let min_speed = m.min_speed_rad_s;
    c.finite("motion.min_speed_rad_s", min_speed)?;
    c.require(min_speed >= unit_rad_s, "motion.min_speed_rad_s", min_speed, || {
        format!(
            "below one moving-speed unit ({coarsest_rpm} rpm = {unit_rad_s:.4} rad/s): it would be \
             sent as 0, which a Dynamixel reads as full speed"
        )
    })?;
    if let Some((i, j)) = joints
        .iter()
        .enumerate()
        .find(|(_, j)| min_speed > j.max_speed_rad_s)
    {
        return Err(c.invalid(
            "motion.min_speed_rad_s",
            min_speed,
            format!(
                "above arm.joints[{i}].max_speed_rad_s = {} ({})",
                j.max_speed_rad_s, j.name
            ),
        ));
    }
    c.int_within("motion.min_segment_ms", m.min_segment_ms, 1, 60_000, "ms")?;
    c.int_within("motion.pump_dwell_ms", m.pump_dwell_ms, 1, 10_000, "ms")?;
    c.int_within(
        "motion.release_dwell_ms",
        m.release_dwell_ms,
        1,
        10_000,
        "ms",
    )?;
    let accel = m.max_accel_rad_s2;
    c.require(
        accel.is_finite() && accel > 0.0,
        "motion.max_accel_rad_s2",
        accel,
        || "must be a finite number above 0",
    )?;
    let empty = m.max_accel_empty_rad_s2;
    c.require(
        empty.is_finite() && empty >= accel,
        "motion.max_accel_empty_rad_s2",
        empty,
        || format!("must be a finite number of at least motion.max_accel_rad_s2 = {accel}"),
    )?;
    let fall_ms = gripper.release_delay_ms;
    let dwell_ms = m.release_dwell_ms;
    c.require(dwell_ms >= fall_ms, "motion.release_dwell_ms", dwell_ms, || {
        format!(
            "below gripper.release_delay_ms = {fall_ms}: the arm would leave before the block falls"
        )
    })
}

/// `[board]` and `[blocks]`: sane sizes, physical mass and friction, known colours.
pub(super) fn board_and_blocks(
    c: &Check<'_>,
    board: &BoardConfig,
    blocks: &BlocksConfig,
) -> Result<(), ConfigError> {
    c.within("board.size_mm", board.size_mm, 200.0, 2_000.0, "mm")?;
    c.within(
        "board.fiducial_diameter_mm",
        board.fiducial_diameter_mm,
        2.0,
        100.0,
        "mm",
    )?;
    let n = board.fiducials_mm.len();
    c.require(
        n >= 4,
        "board.fiducials_mm",
        n,
        || "needs at least four reference marks (solvePnP of the board)",
    )?;
    let half_mm = 0.5 * (board.size_mm - board.fiducial_diameter_mm);
    for (i, [x_mm, y_mm]) in board.fiducials_mm.iter().copied().enumerate() {
        for (axis, v) in [("x", x_mm), ("y", y_mm)] {
            let key = format!("board.fiducials_mm[{i}].{axis}");
            c.finite(&key, v)?;
            c.require(v.abs() <= half_mm, &key, v, || {
                format!(
                    "the mark is not wholly on the board of board.size_mm = {} \
                     (|{axis}| <= {half_mm} mm)",
                    board.size_mm
                )
            })?;
        }
    }
    c.within("blocks.size_mm", blocks.size_mm, 10.0, 100.0, "mm")?;
    c.positive_upto("blocks.mass_g", blocks.mass_g, 1_000.0, "g")?;
    c.positive_upto("blocks.friction", blocks.friction, 2.0, "")?;
    c.require(
        !blocks.colors.is_empty(),
        "blocks.colors",
        "[]",
        || "needs at least one colour",
    )?;
    for (i, color) in blocks.colors.iter().enumerate() {
        let key = format!("blocks.colors[{i}]");
        c.require(
            BLOCK_COLORS.contains(&color.as_str()),
            &key,
            quoted(color),
            || format!("not a known colour ({})", BLOCK_COLORS.join(", ")),
        )?;
        if let Some(first) = blocks.colors[..i].iter().position(|x| x == color) {
            return Err(c.invalid(
                key,
                quoted(color),
                format!("repeats blocks.colors[{first}]"),
            ));
        }
    }
    Ok(())
}

/// `[sort]`: known colours of the cell, each once; the grids' sizes and spacing; every spot on
/// the board and in the reach; the two zones apart.
pub(super) fn sort(c: &Check<'_>, file: &CellFile) -> Result<(), ConfigError> {
    let s = &file.sort;
    for (i, color) in s.warm_colors.iter().enumerate() {
        let key = format!("sort.warm_colors[{i}]");
        c.require(
            file.blocks.colors.contains(color),
            &key,
            quoted(color),
            || "not one of blocks.colors",
        )?;
        c.require(
            !s.warm_colors[..i].contains(color),
            &key,
            quoted(color),
            || "given twice",
        )?;
    }
    c.int_within("sort.columns", s.columns, 1, 6, "")?;
    c.int_within("sort.rows", s.rows, 1, 6, "")?;
    let block = file.blocks.size_mm;
    c.finite("sort.spacing_mm", s.spacing_mm)?;
    c.require(
        block + 5.0 <= s.spacing_mm && s.spacing_mm <= 150.0,
        "sort.spacing_mm",
        s.spacing_mm,
        || {
            format!(
                "outside {}..=150 mm: at least a block (blocks.size_mm = {block}) and 5 mm",
                block + 5.0
            )
        },
    )?;
    let (board, arm) = (file.board.size_mm, &file.arm);
    let edge = board / 2.0 - block / 2.0;
    for (warm, name) in [(true, "warm"), (false, "cool")] {
        let (kx, ky) = (format!("sort.{name}_x_mm"), format!("sort.{name}_y_mm"));
        let (cx, cy) = if warm {
            (s.warm_x_mm, s.warm_y_mm)
        } else {
            (s.cool_x_mm, s.cool_y_mm)
        };
        c.finite(&kx, cx)?;
        c.finite(&ky, cy)?;
        for [x, y] in s.spots_mm(warm) {
            let r = x.hypot(y);
            let fits = x.abs() <= edge && y.abs() <= edge;
            let reached = arm.reach_min_mm <= r && r <= arm.reach_max_mm;
            c.require(fits && reached, &kx, cx, || {
                format!(
                    "with {ky} = {cy}, sort.columns = {}, sort.rows = {} and sort.spacing_mm = {} \
                     a spot of the {name} zone is at ({x:.1}, {y:.1}) mm: {}",
                    s.columns,
                    s.rows,
                    s.spacing_mm,
                    if fits {
                        format!(
                            "{r:.1} mm from the base axis, outside the reach \
                             arm.reach_min_mm..arm.reach_max_mm = {}..{} mm",
                            arm.reach_min_mm, arm.reach_max_mm
                        )
                    } else {
                        format!(
                            "off the board (|x|, |y| <= {edge} mm with board.size_mm = {board}, \
                             blocks.size_mm = {block})"
                        )
                    }
                )
            })?;
        }
    }
    let apart = s.spots_mm(true).iter().all(|a| {
        s.spots_mm(false)
            .iter()
            .all(|b| (a[0] - b[0]).hypot(a[1] - b[1]) >= s.spacing_mm)
    });
    c.require(apart, "sort.cool_y_mm", s.cool_y_mm, || {
        format!(
            "the cool zone (sort.cool_x_mm = {}) overlaps the warm one (sort.warm_x_mm = {}, \
             sort.warm_y_mm = {}; sort.columns = {}, sort.rows = {}, sort.spacing_mm = {})",
            s.cool_x_mm, s.warm_x_mm, s.warm_y_mm, s.columns, s.rows, s.spacing_mm
        )
    })
}

/// `[task]`: places on the board and inside the reach asked of the arm.
pub(super) fn task(c: &Check<'_>, file: &CellFile, arm: &Arm) -> Result<(), ConfigError> {
    let t = &file.task;
    let place = Place { c, file };
    place.on_board("task.stack_x_mm", t.stack_x_mm)?;
    place.on_board("task.stack_y_mm", t.stack_y_mm)?;
    place.in_reach(
        ("task.stack_x_mm", t.stack_x_mm),
        ("task.stack_y_mm", t.stack_y_mm),
        "the stack",
    )?;
    c.positive_upto("task.lift_mm", t.lift_mm, 200.0, "mm")?;

    c.finite("task.hold_x_mm", t.hold_x_mm)?;
    c.finite("task.hold_y_mm", t.hold_y_mm)?;
    place.in_reach(
        ("task.hold_x_mm", t.hold_x_mm),
        ("task.hold_y_mm", t.hold_y_mm),
        "the holding pose",
    )?;
    let l = arm.links();
    let top_mm = l.l01_mm + l.l2_mm + l.l34_mm + l.d56_mm;
    c.finite("task.hold_z_mm", t.hold_z_mm)?;
    let z = t.hold_z_mm;
    c.require(0.0 < z && z < top_mm, "task.hold_z_mm", z, || {
        format!(
            "must be above the board (0) and below the upright arm's cup \
             (l01 + l2 + l34 + d56 = {top_mm:.2} mm)"
        )
    })?;
    c.int_within("task.top_place_layers", t.top_place_layers, 1, 8, "")?;
    buffer(&place)
}

/// The unstacking buffer: a rectangle on the board, inside the reach, clear of the stack.
fn buffer(place: &Place<'_, '_>) -> Result<(), ConfigError> {
    let (c, t, block) = (place.c, &place.file.task, place.file.blocks.size_mm);
    let x = [
        ("task.buffer_min_x_mm", t.buffer_min_x_mm),
        ("task.buffer_max_x_mm", t.buffer_max_x_mm),
    ];
    let y = [
        ("task.buffer_min_y_mm", t.buffer_min_y_mm),
        ("task.buffer_max_y_mm", t.buffer_max_y_mm),
    ];
    for [(lo_key, lo), (hi_key, hi)] in [x, y] {
        place.on_board(lo_key, lo)?;
        place.on_board(hi_key, hi)?;
        c.require(hi - lo >= block, hi_key, hi, || {
            format!("must be at least one block (blocks.size_mm = {block}) above {lo_key} = {lo}")
        })?;
    }
    // The corner farthest from the base axis, and the point nearest to it.
    let far = |[a, b]: [(&'static str, f64); 2]| if a.1.abs() >= b.1.abs() { a } else { b };
    place.in_reach(far(x), far(y), "the buffer's farthest corner")?;
    // The interval's point nearest 0 (written out: `f64::clamp` panics on a reversed interval).
    let nearest = |[(_, lo), (_, hi)]: [(&str, f64); 2]| {
        if hi < 0.0 {
            hi
        } else if lo > 0.0 {
            lo
        } else {
            0.0
        }
    };
    let d = nearest(x).hypot(nearest(y));
    let reach_min = place.file.arm.reach_min_mm;
    let bounds = [x[0], x[1], y[0], y[1]];
    let closest = bounds
        .iter()
        .fold(bounds[0], |a, b| if b.1.abs() < a.1.abs() { *b } else { a });
    c.require(d >= reach_min, closest.0, closest.1, || {
        format!(
            "brings the buffer within {d:.1} mm of the base axis, inside arm.reach_min_mm = \
             {reach_min} ({})",
            describe_buffer(t)
        )
    })?;

    let inside = |v: f64, [(_, lo), (_, hi)]: [(&str, f64); 2]| lo - block < v && v < hi + block;
    let clear = !(inside(t.stack_x_mm, x) && inside(t.stack_y_mm, y));
    c.require(clear, "task.stack_x_mm", t.stack_x_mm, || {
        format!(
            "with task.stack_y_mm = {} the stack lies within one block (blocks.size_mm = {block}) \
             of the buffer ({})",
            t.stack_y_mm,
            describe_buffer(t)
        )
    })
}

/// The buffer's bounds, keys and values, for messages.
fn describe_buffer(t: &TaskConfig) -> String {
    format!(
        "task.buffer_min_x_mm..task.buffer_max_x_mm = {}..{}, \
         task.buffer_min_y_mm..task.buffer_max_y_mm = {}..{}",
        t.buffer_min_x_mm, t.buffer_max_x_mm, t.buffer_min_y_mm, t.buffer_max_y_mm
    )
}

/// Checks of places on the board.
struct Place<'c, 'f> {
    c: &'c Check<'c>,
    file: &'f CellFile,
}

impl Place<'_, '_> {
    /// A coordinate where a block centred on it lies wholly on the board.
    fn on_board(&self, key: &str, v: f64) -> Result<(), ConfigError> {
        let (board, block) = (self.file.board.size_mm, self.file.blocks.size_mm);
        let edge = board / 2.0 - block / 2.0;
        self.c.finite(key, v)?;
        self.c.require(-edge <= v && v <= edge, key, v, || {
            format!(
                "off the board: a block centred here overhangs the edge (|v| <= {edge} mm with \
                 board.size_mm = {board}, blocks.size_mm = {block})"
            )
        })
    }

    /// A point whose distance from the base axis lies in the reach asked of the arm. The error
    /// names the coordinate of larger magnitude and quotes the other.
    fn in_reach(&self, x: (&str, f64), y: (&str, f64), what: &str) -> Result<(), ConfigError> {
        let arm = &self.file.arm;
        let r = x.1.hypot(y.1);
        let (key, value) = if x.1.abs() >= y.1.abs() { x } else { y };
        self.c.require(arm.reach_min_mm <= r && r <= arm.reach_max_mm, key, value, || {
            format!(
                "puts {what} {r:.1} mm from the base axis ({} = {}, {} = {}), outside the reach \
                 arm.reach_min_mm..arm.reach_max_mm = {}..{} mm",
                x.0, x.1, y.0, y.1, arm.reach_min_mm, arm.reach_max_mm
            )
        })
    }
}

/// `[realtime]`: a core a cpu set can name, a priority the policy takes, a sane period.
pub(super) fn realtime(c: &Check<'_>, rt: &RealtimeConfig) -> Result<(), ConfigError> {
    c.int_within("realtime.core", rt.core, 0, MAX_CORE, "(a Linux cpu_set_t)")?;
    let policy = rt.policy;
    if policy.is_realtime() {
        c.require(
            (1..=99).contains(&rt.priority),
            "realtime.priority",
            rt.priority,
            || format!("outside 1..=99, the priorities of realtime.policy = \"{policy}\""),
        )?;
    } else {
        c.require(rt.priority == 0, "realtime.priority", rt.priority, || {
            format!("must be 0 for realtime.policy = \"{policy}\"")
        })?;
    }
    c.int_within("realtime.period_us", rt.period_us, 100, 100_000, "us")
}
