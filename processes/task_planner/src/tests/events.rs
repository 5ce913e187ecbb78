//! Unit tests of the events whose slots are bound to what the camera sees: the sky's layers
//! and the sort's spots, and the sort's zones checked at start.

use super::units::{scene, seen};
use super::*;

#[test]
fn sky_slots_bind_the_nearest_loose_blocks_above_the_standing_layers() {
    let cfg = cfg();
    let [sx, sy] = cfg.stack_xy_mm;
    let s = cfg.block_size_mm;
    let sc = scene(vec![
        // The tower's top (layer 1), then loose blocks at 60, 120, 90 and 150 mm from it.
        seen(BlockColor::Red, sx, sy, s),
        seen(BlockColor::Blue, sx + 60.0, sy, s),
        seen(BlockColor::Blue, sx + 120.0, sy, s),
        seen(BlockColor::Pink, sx, sy + 90.0, s),
        seen(BlockColor::Green, sx, sy - 150.0, s),
    ]);
    let standing = crate::sky_slots(&[], &sc, &cfg, 8, &[]);
    let colors: Vec<BlockColor> = standing.iter().map(|s| s.color).collect();
    // The block at the site is not loose; the rest nearest first, repeats kept.
    assert_eq!(
        colors,
        [
            BlockColor::Blue,
            BlockColor::Pink,
            BlockColor::Blue,
            BlockColor::Green
        ]
    );
    assert!(
        standing
            .iter()
            .enumerate()
            .all(|(k, s)| s.layer == k as u32 + 1)
    );
    // Standing layers are kept; the reach caps the count; a skipped block is left out.
    let kept = [standing[0]];
    let more = crate::sky_slots(&kept, &sc, &cfg, 3, &[[sx, sy + 90.0]]);
    let colors: Vec<BlockColor> = more.iter().map(|s| s.color).collect();
    assert_eq!(
        colors,
        [BlockColor::Blue, BlockColor::Blue, BlockColor::Blue]
    );
    assert_eq!(more.len(), 3);
}

#[test]
fn a_sort_spot_the_arm_cannot_place_on_is_refused_naming_it() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../config/cell.toml");
    let text = std::fs::read_to_string(path).unwrap();
    // 60 mm apart around y = +-170: the far corners (+-90, +-200) are 219 mm out, past the
    // top-down reach (the cell rules only know the reach's radii, 60..300 mm).
    let text = text
        .replace("spacing_mm = 50.0", "spacing_mm = 60.0")
        .replace("warm_y_mm = 175.0", "warm_y_mm = 170.0");
    let cell = rt_config::CellConfig::from_toml_str(&text, path).expect("the rules pass it");
    let e = PlannerConfig::from_cell(&cell, crate::Tuning::default()).unwrap_err();
    let message = e.to_string();
    assert!(
        message
            .starts_with("[sort]: the warm zone's spot at (-90.0, 200.0) mm cannot be placed on"),
        "{message}"
    );
}

#[test]
fn sort_slots_bind_the_nearest_free_spot_and_another_after_a_failed_move() {
    let cfg = cfg();
    let s = cfg.block_size_mm;
    let warm = cfg.sort.warm_spots_mm.clone();
    let cool = cfg.sort.cool_spots_mm.clone();
    let sc = scene(vec![
        // A red already on a warm spot, square: kept.
        seen(BlockColor::Red, warm[0][0], warm[0][1], s),
        // A red near the next warm spot; a blue (cool) near the warm zone too.
        seen(BlockColor::Red, warm[1][0] + 20.0, warm[1][1] - 60.0, s),
        seen(BlockColor::Blue, 150.0, 0.0, s),
    ]);
    let (slots, left) = crate::sort_slots(&sc, &cfg, &[], &[]);
    assert_eq!(left, 0);
    let spot_of = |slots: &[crate::task::Slot], c: BlockColor, k: usize| {
        slots
            .iter()
            .filter(|x| x.color == c)
            .nth(k)
            .map(|x| x.xy_mm)
    };
    assert_eq!(spot_of(&slots, BlockColor::Red, 0), Some(warm[0]));
    assert_eq!(spot_of(&slots, BlockColor::Red, 1), Some(warm[1]));
    assert!(cool.contains(&spot_of(&slots, BlockColor::Blue, 0).unwrap()));
    // The second red's move to its spot failed: another warm spot, not that one.
    let red = [warm[1][0] + 20.0, warm[1][1] - 60.0];
    let (again, left) = crate::sort_slots(&sc, &cfg, &[], &[(red, warm[1])]);
    assert_eq!(left, 0);
    let other = spot_of(&again, BlockColor::Red, 1).unwrap();
    assert!(other != warm[1] && warm.contains(&other), "{other:?}");
    // Skipped altogether: left out, and counted.
    let (_, left) = crate::sort_slots(&sc, &cfg, &[red], &[]);
    assert_eq!(left, 1);
}
