//! Errors found while decoding a sample received from shared memory.
//!
//! A sample is plain bytes written by another process, so every byte that carries meaning beyond
//! "a number" (an enum code, a bool, an element count, UTF-8 text) is checked on the way in. Each
//! variant names the field and carries the offending value, so a log line alone says which
//! process sent what.

/// A received sample holds a value its type does not allow.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum WireError {
    /// An enum field holds a code that names no variant.
    #[error("field `{field}` holds {value}, which is no {type_name}")]
    InvalidEnum {
        /// The field, as `Message.field` when decoded through a message accessor.
        field: &'static str,
        /// The Rust enum the field decodes to.
        type_name: &'static str,
        /// The code found on the wire.
        value: u32,
    },
    /// A `u8` carrying a bool holds something other than 0 or 1.
    #[error("field `{field}` holds {value}, but a wire bool is 0 or 1")]
    InvalidBool {
        /// The field, as `Message.field`.
        field: &'static str,
        /// The byte found on the wire.
        value: u8,
    },
    /// An element count exceeds the capacity of its fixed array.
    #[error("field `{field}` is {count}, but the array holds at most {capacity}")]
    CountOverCapacity {
        /// The count field, as `Message.field`.
        field: &'static str,
        /// The count found on the wire (or asked for by a setter).
        count: usize,
        /// The capacity of the array.
        capacity: usize,
    },
    /// A fixed text buffer does not hold UTF-8.
    #[error("text field `{field}` is not UTF-8 from byte {valid_up_to}")]
    InvalidUtf8 {
        /// The text field, as `Message.field`.
        field: &'static str,
        /// Length of the longest valid UTF-8 prefix.
        valid_up_to: usize,
    },
    /// A float that must be finite is NaN or infinite.
    #[error("field `{field}` element {index} is {value}, which is not finite")]
    NotFinite {
        /// The field, as `Message.field`.
        field: &'static str,
        /// Index of the element (knot, block, joint) within its array.
        index: usize,
        /// The value found.
        value: f64,
    },
    /// A number lies outside the range its field documents.
    #[error("field `{field}` element {index} is {value}, outside {min} ..= {max}")]
    OutOfRange {
        /// The field, as `Message.field`.
        field: &'static str,
        /// Index of the element within its array (0 for a scalar field).
        index: usize,
        /// The value found.
        value: f64,
        /// Smallest allowed value.
        min: f64,
        /// Largest allowed value.
        max: f64,
    },
    /// A bitmask has bits set that no flag defines.
    #[error("field `{field}` is {value:#010x}, with reserved bits {reserved:#010x} set")]
    ReservedBits {
        /// The field, as `Message.field`.
        field: &'static str,
        /// The whole value found.
        value: u32,
        /// The set bits that no flag defines.
        reserved: u32,
    },
    /// A trajectory carries the reserved plan id 0 ("no plan").
    #[error("`TrajectoryV2.plan_id` is 0, which is reserved for \"no plan\"")]
    ZeroPlanId,
    /// A command, plan or pump action names no commander (id 0).
    #[error("`{field}` is 0: every command names its commander")]
    ZeroCommander {
        /// The field.
        field: &'static str,
    },
    /// A trajectory has no knots.
    #[error("trajectory {plan_id} has no knots")]
    EmptyTrajectory {
        /// The plan's id.
        plan_id: u64,
    },
    /// Knot times do not strictly increase.
    #[error("trajectory {plan_id}: knot {index} at {t_ns} ns does not follow knot {prev} at {prev_t_ns} ns", prev = index - 1)]
    KnotTimeNotIncreasing {
        /// The plan's id.
        plan_id: u64,
        /// Index of the offending knot (at least 1).
        index: usize,
        /// Its time from plan start.
        t_ns: u64,
        /// The time of the knot before it.
        prev_t_ns: u64,
    },
    /// Camera frame dimensions differ from the fixed [`FRAME_WIDTH`](crate::FRAME_WIDTH) x
    /// [`FRAME_HEIGHT`](crate::FRAME_HEIGHT) layout.
    #[error(
        "camera frame is {width}x{height}, but the wire layout is {expected_width}x{expected_height}"
    )]
    FrameGeometry {
        /// Width found on the wire.
        width: u32,
        /// Height found on the wire.
        height: u32,
        /// The layout's width.
        expected_width: u32,
        /// The layout's height.
        expected_height: u32,
    },
}

/// Decodes a wire bool (0 or 1).
///
/// ```
/// use shared_types::{WireError, wire_bool};
/// assert_eq!(wire_bool(1, "GripperActionV2.pump_on"), Ok(true));
/// assert_eq!(
///     wire_bool(7, "GripperActionV2.pump_on"),
///     Err(WireError::InvalidBool { field: "GripperActionV2.pump_on", value: 7 })
/// );
/// ```
pub const fn wire_bool(value: u8, field: &'static str) -> Result<bool, WireError> {
    match value {
        0 => Ok(false),
        1 => Ok(true),
        value => Err(WireError::InvalidBool { field, value }),
    }
}

/// Checks an element count read off the wire against its array's capacity.
pub(crate) fn checked_count(
    count: u32,
    capacity: usize,
    field: &'static str,
) -> Result<usize, WireError> {
    match usize::try_from(count) {
        Ok(count) if count <= capacity => Ok(count),
        _ => Err(WireError::CountOverCapacity {
            field,
            count: usize::try_from(count).unwrap_or(usize::MAX),
            capacity,
        }),
    }
}

/// Checks that every element of `values` is finite.
pub(crate) fn check_finite(
    values: &[f64],
    field: &'static str,
    index: usize,
) -> Result<(), WireError> {
    match values.iter().find(|v| !v.is_finite()) {
        Some(&value) => Err(WireError::NotFinite {
            field,
            index,
            value,
        }),
        None => Ok(()),
    }
}
