//! Tests of the teeth stage: union, matching, apex curve, crests and roots, on
//! synthetic components.

use super::*;
use crate::vision::types::class_id;
use std::vec::Vec as StdVec;

/// Twelve apexes of one profile on a lens-bowed line (8 px sagitta across
/// 2400 px, tilted), three of them displaced by films or particles (0.6, 1 and
/// 3 px across the axis): the quadratic apex curve keeps every bowed apex and
/// drops exactly the three displaced ones; a straight line would drop the bow.
#[test]
fn the_apex_curve_follows_a_lens_bow_and_still_drops_displaced_apexes() {
    let mut v = Vision::default();
    for k in 0..12i64 {
        let x = 100 + 212 * k;
        let c = (x - 1300) as f64;
        let mut y = 220.0 + 0.012 * c - 8.0 * (1.0 - (c / 1200.0).powi(2));
        y += match k {
            3 => 0.6,
            6 => -1.0,
            10 => 3.0,
            _ => 0.0,
        };
        let apex = Point {
            x_q8: (x * 256) as i32,
            y_q8: (y * 256.0).round() as i32,
        };
        v.teeth
            .push(Tooth {
                side: Side::Upper,
                left: 0,
                right: 0,
                apex,
                crest: None,
                root: None,
            })
            .unwrap();
    }
    drop_irregular(0, &mut v);
    assert_eq!(v.counters.irregular_teeth, 3);
    let kept: StdVec<i32> = v
        .teeth
        .iter()
        .map(|t| (t.apex.x_q8 / 256 - 100) / 212)
        .collect();
    assert_eq!(kept, [0, 1, 2, 4, 5, 7, 8, 9, 11]);
}

const TAN30: f64 = 0.577_350_269_189_625_8;

/// A component of one point per row `rows` on the line `x = x0 + slope (y - 100)`,
/// shifted by `offset` px along x.
fn piece(class: u8, x0: f64, slope: f64, rows: core::ops::Range<u16>, offset: f64) -> Component {
    let mut c = Component {
        min_row: u16::MAX,
        min_col: u16::MAX,
        class,
        ..EMPTY
    };
    for y in rows {
        let x = x0 + slope * (f64::from(y) - 100.0) + offset;
        c.moments
            .add_point((x * 256.0).round() as u32, u32::from(y) * 256, 1);
        c.min_row = c.min_row.min(y);
        c.max_row = c.max_row.max(y);
        c.min_col = c.min_col.min(x as u16);
        c.max_col = c.max_col.max(x as u16);
    }
    c
}

fn store() -> SegmentStore {
    let mut s = SegmentStore::new();
    s.begin(TeethParams {
        included_angle_mdeg: 60_000,
        axis: AxisMode::Horizontal,
        min_area: 10,
        inclination_tolerance_mdeg: 10_000,
        union_distance_q8: 128,
        roi: Roi {
            x: 0,
            y: 0,
            width: 1200,
            height: 400,
        },
    });
    s
}

/// Upper-profile teeth with apexes at (200 + 200 k, 100): the left flank of tooth
/// k is `x = apex - tan30 (y - 100)`, the right `x = apex + tan30 (y - 100)`,
/// rows 120..200.
fn flank(k: usize, right: bool, rows: core::ops::Range<u16>, offset: f64) -> Component {
    let apex = 200.0 + 200.0 * k as f64;
    if right {
        piece(class_id(0, 1), apex, TAN30, rows, offset)
    } else {
        piece(class_id(0, 0), apex, -TAN30, rows, offset)
    }
}

fn apexes(v: &Vision) -> StdVec<(f64, f64)> {
    v.teeth
        .iter()
        .map(|t| {
            (
                f64::from(t.apex.x_q8) / 256.0,
                f64::from(t.apex.y_q8) / 256.0,
            )
        })
        .collect()
}

#[test]
#[allow(clippy::single_range_in_vec_init)] // one-piece flanks among split ones
fn fourteen_fragments_unite_into_eight_lines_and_four_teeth() {
    // The seed's Figure 18 situation: dust breaks the flanks into 14 pieces.
    let splits: [&[core::ops::Range<u16>]; 8] = [
        &[120..150, 156..200],
        &[120..170, 173..200],
        &[120..140, 145..200],
        &[120..200],
        &[120..160, 166..200],
        &[120..130, 134..200],
        &[120..200],
        &[120..180, 184..200],
    ];
    let mut s = store();
    let mut counters = VisionCounters::default();
    let mut n = 0;
    for (i, rows) in splits.iter().enumerate() {
        for r in rows.iter() {
            s.offer(flank(i / 2, i % 2 == 1, r.clone(), 0.0), &mut counters);
            n += 1;
        }
    }
    assert_eq!(n, 14);
    let mut v = Vision::default();
    v.counters = counters;
    s.finish(&mut v);
    assert_eq!(v.lines.len(), 8, "{:?}", v.counters);
    assert_eq!(v.counters.united, 6);
    assert_eq!(v.teeth.len(), 4);
    for (k, (x, y)) in apexes(&v).into_iter().enumerate() {
        let want = 200.0 + 200.0 * k as f64;
        assert!(
            (x - want).abs() < 0.02 && (y - 100.0).abs() < 0.02,
            "tooth {k}: ({x}, {y})"
        );
    }
}

/// A crest or root fragment of the upper profile: one point per column `cols`
/// on row `y`.
fn flat(cols: core::ops::Range<u16>, y: f64) -> Component {
    let mut c = Component {
        min_row: y as u16,
        max_row: y as u16,
        min_col: cols.start,
        max_col: cols.end - 1,
        class: class_id(0, UPPER_FLAT),
        ..EMPTY
    };
    for x in cols {
        c.moments
            .add_point(u32::from(x) * 256, (y * 256.0).round() as u32, 1);
    }
    c
}

#[test]
fn a_narrow_root_uses_two_point_fragments_only_where_it_has_no_full_one() {
    // Roots between teeth k and k + 1 lie around x = 300 + 200 k, below the
    // flanks' lower ends (row 200). Root 0 has only a 2-point fragment (a fine
    // thread's narrow root); root 1 a full 3-point fragment at row 204 and a
    // deeper 2-point one at row 206 (a stray piece); root 2 none.
    let mut s = store();
    let mut c = VisionCounters::default();
    for k in 0..4 {
        s.offer(flank(k, false, 120..200, 0.0), &mut c);
        s.offer(flank(k, true, 120..200, 0.0), &mut c);
    }
    s.offer(flat(299..301, 205.0), &mut c);
    s.offer(flat(499..502, 204.0), &mut c);
    s.offer(flat(520..522, 206.0), &mut c);
    let mut v = Vision::default();
    s.finish(&mut v);
    assert_eq!(v.teeth.len(), 4, "{:?}", v.counters);
    let root = |k: usize| {
        v.teeth[k]
            .root
            .map(|p| (f64::from(p.x_q8) / 256.0, f64::from(p.y_q8) / 256.0))
    };
    assert_eq!(root(0), Some((299.5, 205.0)), "the narrow root is found");
    assert_eq!(root(1), Some((500.0, 204.0)), "the full fragment wins");
    assert_eq!(root(2), None);
}

#[test]
fn a_parallel_fragment_outside_the_flank_is_left_out() {
    // A particle's outline parallel to the left flank of tooth 1, 2 px outside it
    // (towards -x, the background side of a left flank), as long as the flank.
    let mut s = store();
    let mut c = VisionCounters::default();
    for k in 0..3 {
        s.offer(flank(k, false, 120..200, 0.0), &mut c);
        s.offer(flank(k, true, 120..200, 0.0), &mut c);
    }
    s.offer(flank(1, false, 125..200, -2.0), &mut c);
    let mut v = Vision::default();
    s.finish(&mut v);
    assert_eq!(v.counters.rejected_fragments, 1);
    assert_eq!(v.teeth.len(), 3);
    let (x, y) = apexes(&v)[1];
    assert!(
        (x - 400.0).abs() < 0.02 && (y - 100.0).abs() < 0.02,
        "({x}, {y})"
    );
}

#[test]
fn unequal_left_and_right_counts_pair_only_true_neighbours() {
    // Four left flanks, three right ones (tooth 2's right flank is missing): the
    // left flank of tooth 2 must not be paired with the right flank of tooth 3.
    let mut s = store();
    let mut c = VisionCounters::default();
    for k in 0..4 {
        s.offer(flank(k, false, 120..200, 0.0), &mut c);
        if k != 2 {
            s.offer(flank(k, true, 120..200, 0.0), &mut c);
        }
    }
    let mut v = Vision::default();
    s.finish(&mut v);
    assert_eq!(v.lines.len(), 7);
    let got = apexes(&v);
    assert_eq!(got.len(), 3, "{got:?} {:?}", v.counters);
    for (x, y) in got {
        let k = ((x - 200.0) / 200.0).round();
        assert!(k != 2.0, "no tooth 2");
        assert!((x - (200.0 + 200.0 * k)).abs() < 0.02 && (y - 100.0).abs() < 0.02);
    }
    assert!(v.counters.unmatched_flanks >= 1);
}

#[test]
fn a_flank_at_the_roi_border_makes_its_tooth_partial() {
    let mut s = store();
    let mut c = VisionCounters::default();
    // Tooth 0's left flank reaches x < 6 (the border margin) when shifted.
    s.offer(piece(class_id(0, 0), 60.0, -TAN30, 120..200, 0.0), &mut c);
    s.offer(piece(class_id(0, 1), 60.0, TAN30, 120..200, 0.0), &mut c);
    for k in 1..3 {
        s.offer(flank(k, false, 120..200, 0.0), &mut c);
        s.offer(flank(k, true, 120..200, 0.0), &mut c);
    }
    let mut v = Vision::default();
    s.finish(&mut v);
    assert_eq!(v.counters.partial_teeth, 1);
    assert_eq!(v.teeth.len(), 2);
}

#[test]
fn reversed_flanks_are_those_whose_normal_has_opposite_x_and_y() {
    // FLANK_REVERSED_MASK against the classes' nominal normals for every half angle:
    // a flank runs right to left as the rows go down (y down) exactly when its
    // outward normal (y up) has x and y components of opposite signs.
    for half_deg in 1..90i64 {
        for axis in 0..2u8 {
            for kind in 0..crate::vision::types::UPPER_FLAT {
                let deg = crate::vision::edges::kind_normal_mdeg(
                    kind,
                    i64::from(axis) * 90_000,
                    half_deg * 1000,
                ) as f64
                    / 1000.0;
                let (s, c) = deg.to_radians().sin_cos();
                let class = crate::vision::types::class_id(axis, kind);
                assert_eq!(
                    FLANK_REVERSED_MASK & (1 << class) != 0,
                    s * c < 0.0,
                    "axis {axis}, kind {kind}, half angle {half_deg} deg: normal {deg} deg"
                );
                assert!(FLANK_CLASS_MASK & (1 << class) != 0);
            }
        }
    }
}
