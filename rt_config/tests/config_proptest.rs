//! Property: changing any one numeric key of the shipped config either still validates or yields
//! an `Invalid` error whose message names that key (possibly as the other side of a rule that ties
//! two keys together), and never panics.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::*;
use proptest::prelude::*;
use rt_config::ConfigError;

/// How a key's value is written.
#[derive(Debug, Clone, Copy)]
enum Kind {
    /// A TOML float (the field is `f64`: any float literal parses).
    Float,
    /// A TOML integer into an `i64` field.
    Signed,
    /// A TOML integer into a `u32` (or wider unsigned) field.
    Unsigned,
}

const KEYS: &[(&str, Kind)] = &[
    ("arm.reach_min_mm", Kind::Float),
    ("arm.reach_max_mm", Kind::Float),
    ("arm.joints[0].servo_id", Kind::Signed),
    ("arm.joints[4].servo_id", Kind::Signed),
    ("arm.joints[0].min_deg", Kind::Float),
    ("arm.joints[1].max_deg", Kind::Float),
    ("arm.joints[2].min_deg", Kind::Float),
    ("arm.joints[3].max_deg", Kind::Float),
    ("arm.joints[4].min_deg", Kind::Float),
    ("arm.joints[5].max_deg", Kind::Float),
    ("arm.joints[2].direction", Kind::Signed),
    ("arm.joints[1].zero_offset_deg", Kind::Float),
    ("arm.joints[4].zero_offset_deg", Kind::Float),
    ("arm.joints[0].max_speed_rad_s", Kind::Float),
    ("arm.joints[5].max_speed_rad_s", Kind::Float),
    ("arm.dh.bent[0].d_mm", Kind::Float),
    ("arm.dh.bent[1].a_mm", Kind::Float),
    ("arm.dh.bent[1].theta_offset_deg", Kind::Float),
    ("arm.dh.bent[2].alpha_deg", Kind::Float),
    ("arm.dh.bent[5].a_mm", Kind::Float),
    ("arm.dh.upright[3].d_mm", Kind::Float),
    ("arm.dh.upright[4].theta_offset_deg", Kind::Float),
    ("arm.dh.upright[5].d_mm", Kind::Float),
    ("motion.lookahead_ms", Kind::Unsigned),
    ("motion.min_speed_rad_s", Kind::Float),
    ("motion.min_segment_ms", Kind::Unsigned),
    ("motion.pump_dwell_ms", Kind::Unsigned),
    ("motion.release_dwell_ms", Kind::Unsigned),
    ("bus.baud", Kind::Unsigned),
    ("bus.protocol", Kind::Signed),
    ("bus.status_timeout_us", Kind::Unsigned),
    ("bus.silent_turns_to_fault", Kind::Unsigned),
    ("bus.return_delay_us", Kind::Unsigned),
    ("gripper.baud", Kind::Unsigned),
    ("gripper.ready_timeout_ms", Kind::Unsigned),
    ("gripper.answer_timeout_ms", Kind::Unsigned),
    ("gripper.release_delay_ms", Kind::Unsigned),
    ("camera.width", Kind::Unsigned),
    ("camera.height", Kind::Unsigned),
    ("camera.rate_hz", Kind::Unsigned),
    ("camera.height_above_board_mm", Kind::Float),
    ("camera.depth_lens_offset_mm", Kind::Float),
    ("camera.fx_px", Kind::Float),
    ("camera.fy_px", Kind::Float),
    ("camera.cx_px", Kind::Float),
    ("camera.cy_px", Kind::Float),
    ("camera.depth_a_m", Kind::Float),
    ("camera.depth_b_raw", Kind::Float),
    ("camera.depth_c_rad", Kind::Float),
    ("camera.no_data_raw", Kind::Unsigned),
    ("board.size_mm", Kind::Float),
    ("blocks.size_mm", Kind::Float),
    ("blocks.mass_g", Kind::Float),
    ("blocks.friction", Kind::Float),
    ("sort.warm_x_mm", Kind::Float),
    ("sort.warm_y_mm", Kind::Float),
    ("sort.cool_x_mm", Kind::Float),
    ("sort.cool_y_mm", Kind::Float),
    ("sort.columns", Kind::Unsigned),
    ("sort.rows", Kind::Unsigned),
    ("sort.spacing_mm", Kind::Float),
    ("task.stack_x_mm", Kind::Float),
    ("task.stack_y_mm", Kind::Float),
    ("task.lift_mm", Kind::Float),
    ("task.hold_x_mm", Kind::Float),
    ("task.hold_y_mm", Kind::Float),
    ("task.hold_z_mm", Kind::Float),
    ("task.top_place_layers", Kind::Unsigned),
    ("task.buffer_min_x_mm", Kind::Float),
    ("task.buffer_max_x_mm", Kind::Float),
    ("task.buffer_min_y_mm", Kind::Float),
    ("task.buffer_max_y_mm", Kind::Float),
    ("realtime.core", Kind::Unsigned),
    ("realtime.priority", Kind::Signed),
    ("realtime.period_us", Kind::Unsigned),
];

/// A new value near or far from `original`: small and large relative changes, sign flips,
/// arbitrary values and the special floats.
fn perturbed(original: f64) -> impl Strategy<Value = f64> {
    prop_oneof![
        (-1.0..1.0f64).prop_map(move |d| original + d),
        (-100.0..100.0f64).prop_map(move |d| original + d),
        (-3.0..3.0f64).prop_map(move |f| original * f),
        (-1e6..1e6f64),
        Just(0.0),
        Just(-original),
        Just(f64::NAN),
        Just(f64::INFINITY),
        Just(f64::NEG_INFINITY),
        Just(1e300),
    ]
}

/// The literal written for `v` in a key of `kind`.
fn written(kind: Kind, v: f64) -> String {
    match kind {
        Kind::Float => float_literal(v),
        // `as` saturates and maps NaN to 0: every integer literal produced fits the field.
        Kind::Signed => (v.round() as i64).to_string(),
        Kind::Unsigned => (v.round().clamp(0.0, f64::from(u32::MAX)) as u64).to_string(),
    }
}

fn case() -> impl Strategy<Value = (usize, f64)> {
    let text = shipped();
    (0..KEYS.len()).prop_flat_map(move |i| {
        let original: f64 = literal(&text, KEYS[i].0).parse().expect("a numeric key");
        (Just(i), perturbed(original))
    })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2_000, ..ProptestConfig::default() })]

    #[test]
    fn a_changed_numeric_key_validates_or_is_named((i, v) in case()) {
        let (key, kind) = KEYS[i];
        let text = set(&shipped(), key, &written(kind, v));
        match load(&text) {
            Ok(_) => {}
            Err(error @ ConfigError::Invalid { .. }) => {
                let message = error.to_string();
                prop_assert!(message.contains(key), "{key} = {v}: {message}");
                prop_assert!(message.starts_with(SHOWN), "{message}");
            }
            Err(other) => prop_assert!(false, "{key} = {v}: not an Invalid error: {other}"),
        }
    }
}

#[test]
fn every_listed_key_is_numeric_in_the_shipped_file() {
    let text = shipped();
    for (key, _) in KEYS {
        assert!(literal(&text, key).parse::<f64>().is_ok(), "{key}");
    }
}
