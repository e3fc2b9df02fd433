//! The labeller against a flood fill (random, crafted and chunked images, classes,
//! capacities, invalid input) and the end trim against exact sums.

use super::*;
use std::vec::Vec;

/// Small deterministic PRNG (xorshift64*), so failures are reproducible.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }
    fn below(&mut self, n: u64) -> u64 {
        self.next() % n
    }
}

/// A test image: `pts[r][c]` is the point at (c, r), if any.
struct Img {
    w: usize,
    h: usize,
    pts: Vec<Vec<Option<EdgePoint>>>,
}

impl Img {
    fn from_mask(mask: &[Vec<bool>], rng: &mut Rng, weighted: bool) -> Img {
        let h = mask.len();
        let w = mask.first().map_or(0, |r| r.len());
        let pts = mask
            .iter()
            .enumerate()
            .map(|(r, row)| {
                row.iter()
                    .enumerate()
                    .map(|(c, &on)| {
                        on.then(|| EdgePoint {
                            col: c as u16,
                            // sub-pixel x anywhere in [c, c + 3) px
                            x_q8: c as u32 * 256 + rng.below(768) as u32,
                            y_q8: r as u32 * 256 + rng.below(256) as u32,
                            weight: if weighted {
                                1 + rng.below(65_535) as u16
                            } else {
                                1
                            },
                            class: 0,
                        })
                    })
                    .collect()
            })
            .collect();
        Img { w, h, pts }
    }

    fn row(&self, r: usize) -> Vec<EdgePoint> {
        self.pts[r].iter().flatten().copied().collect()
    }
}

/// Reference: iterative 8-connected flood fill over the whole image.
fn reference(img: &Img) -> Vec<Component> {
    let mut seen = vec![vec![false; img.w]; img.h];
    let mut out = Vec::new();
    for r0 in 0..img.h {
        for c0 in 0..img.w {
            if seen[r0][c0] || img.pts[r0][c0].is_none() {
                continue;
            }
            let mut comp = Component::EMPTY;
            let mut stack = vec![(r0, c0)];
            seen[r0][c0] = true;
            comp.class = img.pts[r0][c0].unwrap().class;
            while let Some((r, c)) = stack.pop() {
                let p = img.pts[r][c].unwrap();
                comp.min_row = comp.min_row.min(r as u16);
                comp.max_row = comp.max_row.max(r as u16);
                comp.min_col = comp.min_col.min(c as u16);
                comp.max_col = comp.max_col.max(c as u16);
                comp.moments.add_point(p.x_q8, p.y_q8, p.weight);
                for dr in -1i64..=1 {
                    for dc in -1i64..=1 {
                        let (rr, cc) = (r as i64 + dr, c as i64 + dc);
                        if rr < 0 || cc < 0 || rr >= img.h as i64 || cc >= img.w as i64 {
                            continue;
                        }
                        let (rr, cc) = (rr as usize, cc as usize);
                        if !seen[rr][cc] && img.pts[rr][cc].is_some_and(|q| q.class == p.class) {
                            seen[rr][cc] = true;
                            stack.push((rr, cc));
                        }
                    }
                }
            }
            out.push(comp);
        }
    }
    out.sort();
    out
}

/// Runs the labeller over the image's rows; returns the sorted components and
/// the frame's stats.
fn label<const O: usize, const R: usize>(
    l: &mut Labeller<O, R>,
    img: &Img,
    row_offset: u16,
) -> (Vec<Component>, Stats) {
    let mut out = Vec::new();
    let mut sink = |c: Component| out.push(c);
    for r in 0..img.h {
        l.push_row(r as u16 + row_offset, &img.row(r), &mut sink);
    }
    let st = l.finish(&mut sink);
    out.sort();
    (out, st)
}

fn check_exact(mask: &[Vec<bool>], seed: u64, weighted: bool) {
    let mut rng = Rng(seed | 1);
    let img = Img::from_mask(mask, &mut rng, weighted);
    let want = reference(&img);
    let mut l: Labeller<256, 64> = Labeller::new();
    let (got, st) = label(&mut l, &img, 0);
    assert!(!st.overflowed(), "{st:?}");
    assert_eq!(st.points_rejected, 0);
    assert_eq!(got.len(), want.len(), "component count, seed {seed}");
    assert_eq!(got, want, "seed {seed}");
    assert_eq!(st.closed as usize, want.len());
    assert_eq!(st.opened, st.closed + st.merged);
    // The labeller is reusable: a second frame gives the same result.
    let (again, _) = label(&mut l, &img, 0);
    assert_eq!(again, want);
}

#[test]
fn chunked_pieces_add_up_to_the_flood_fill_components() {
    let mut rng = Rng(0x5eed_c4c4);
    for _ in 0..400 {
        let w = 1 + rng.below(40) as usize;
        let h = 1 + rng.below(40) as usize;
        let density = 200 + rng.below(700);
        let mask = random_mask(&mut rng, w, h, density);
        let img = Img::from_mask(&mask, &mut rng, false);
        let want = reference(&img);
        let mut l: Labeller<256, 64> = Labeller::new();
        l.set_chunk_points(1 + rng.below(12) as u32);
        let (pieces, st) = label(&mut l, &img, 0);
        assert!(!st.overflowed());
        // Unsplit pieces are exactly components of the flood fill; all pieces
        // together carry exactly the points of all components.
        assert!(pieces.iter().all(|p| p.count() > 0));
        for p in pieces.iter().filter(|p| !p.split) {
            assert!(want.contains(p), "unsplit piece {p:?}");
        }
        let sums = pieces.iter().map(|p| p.moments).collect::<Vec<_>>();
        let sum_all = sums.iter().fold(Moments::default(), |mut a, m| {
            a.add(m);
            a
        });
        let want_all = want.iter().fold(Moments::default(), |mut a, c| {
            a.add(&c.moments);
            a
        });
        assert_eq!(sum_all, want_all);
    }
}

#[test]
fn classes_never_connect_and_match_a_class_aware_flood_fill() {
    let mut rng = Rng(0x5eed_0000_0c1a);
    for &density in &[300u64, 600, 900, 1000] {
        for _ in 0..300 {
            let w = 1 + rng.below(48) as usize;
            let h = 1 + rng.below(32) as usize;
            let mask = random_mask(&mut rng, w, h, density);
            let mut img = Img::from_mask(&mask, &mut rng, false);
            let classes = 1 + rng.below(4);
            for p in img.pts.iter_mut().flatten().flatten() {
                p.class = rng.below(classes) as u8;
            }
            let want = reference(&img);
            let mut l: Labeller<512, 64> = Labeller::new();
            let (got, st) = label(&mut l, &img, 0);
            assert!(!st.overflowed());
            assert_eq!(got, want);
        }
    }
    // Two touching lines of different classes stay two components.
    let mut l: Labeller<8, 8> = Labeller::new();
    let mut got = Vec::new();
    let a = |c, r, class| EdgePoint {
        class,
        ..EdgePoint::at_pixel(c, r)
    };
    l.push_row(0, &[a(0, 0, 1), a(1, 0, 2)], &mut |c| got.push(c));
    l.push_row(1, &[a(0, 1, 1), a(1, 1, 2)], &mut |c| got.push(c));
    l.finish(&mut |c| got.push(c));
    assert_eq!(got.len(), 2);
    assert!(got.iter().all(|c| c.count() == 2));
}

fn random_mask(rng: &mut Rng, w: usize, h: usize, density_per_mille: u64) -> Vec<Vec<bool>> {
    (0..h)
        .map(|_| {
            (0..w)
                .map(|_| rng.below(1000) < density_per_mille)
                .collect()
        })
        .collect()
}

#[test]
fn equals_flood_fill_on_random_images() {
    let mut rng = Rng(0x5eed_0000_0001);
    let mut n = 0;
    for &density in &[20u64, 100, 250, 400, 500, 600, 750, 900, 1000] {
        for _ in 0..400 {
            let w = 1 + rng.below(64) as usize;
            let h = 1 + rng.below(40) as usize;
            let mask = random_mask(&mut rng, w, h, density);
            let seed = rng.next();
            check_exact(&mask, seed, seed & 1 == 0);
            n += 1;
        }
    }
    assert_eq!(n, 3600);
}

fn parse(art: &[&str]) -> Vec<Vec<bool>> {
    art.iter()
        .map(|r| r.bytes().map(|b| b == b'#').collect())
        .collect()
}

/// A square spiral of 1-px wide arms, 2-px gaps.
fn spiral(size: usize) -> Vec<Vec<bool>> {
    let mut m = vec![vec![false; size]; size];
    let (mut top, mut left, mut bottom, mut right) = (0i64, 0i64, size as i64 - 1, size as i64 - 1);
    while top <= bottom && left <= right {
        for c in left..=right {
            m[top as usize][c as usize] = true;
        }
        for r in top..=bottom {
            m[r as usize][right as usize] = true;
        }
        if bottom - top >= 2 {
            for c in left..=right {
                m[bottom as usize][c as usize] = true;
            }
        }
        if right - left >= 2 {
            for r in (top + 2)..=bottom {
                m[r as usize][left as usize] = true;
            }
        }
        top += 2;
        left += 2;
        bottom -= 2;
        right -= 2;
        if top <= bottom {
            m[top as usize][(left - 1).max(0) as usize] = true;
        }
    }
    m
}

#[test]
fn crafted_worst_cases() {
    let cases: Vec<Vec<Vec<bool>>> = vec![
        // nested U shapes that merge only in their last rows
        parse(&[
            "#.....#.#...#.#.....#",
            "#.....#.#...#.#.....#",
            "#.#.#.#.#.#.#.#.#.#.#",
            "#.#.#.#.#.#.#.#.#.#.#",
            "#.#####.#####.#.#.#.#",
            "#.............#.###.#",
            "#####################",
        ]),
        // a comb: many teeth joined by the last row (chain of unions in one row)
        parse(&[
            "#.#.#.#.#.#.#.#.#.#.#.#",
            "#.#.#.#.#.#.#.#.#.#.#.#",
            "#######################",
        ]),
        // diagonal connections only (8- but not 4-connected)
        parse(&[
            "#...#...#",
            ".#.#.#.#.",
            "..#...#..",
            ".#.#.#.#.",
            "#...#...#",
        ]),
        // checkerboard: one component
        (0..20)
            .map(|r| (0..31).map(|c| (r + c) % 2 == 0).collect())
            .collect(),
        // isolated single pixels
        (0..15)
            .map(|r| (0..30).map(|c| r % 2 == 0 && c % 2 == 0).collect())
            .collect(),
        // full rows, full image, empty rows between
        (0..12).map(|r| vec![r % 3 != 1; 40]).collect(),
        vec![vec![true; 64]; 30],
        vec![vec![false; 10]; 5],
        vec![vec![true; 1]; 1],
        // staircase falling left: each row joins the previous diagonally
        (0..30)
            .map(|r| (0..30).map(|c| c == 29 - r).collect())
            .collect(),
        // a V whose arms meet at the bottom: merge in the last row
        (0..20)
            .map(|r| (0..41).map(|c| c == r || c == 40 - r).collect())
            .collect(),
        // inverted V: a split (one component becomes two runs)
        (0..20)
            .map(|r| (0..41).map(|c| c == 20 + r || c == 20 - r).collect())
            .collect(),
        spiral(41),
        spiral(40),
        spiral(7),
    ];
    for (i, m) in cases.iter().enumerate() {
        check_exact(m, i as u64 + 17, i % 2 == 0);
    }
    // the spiral really is one component
    let mut rng = Rng(3);
    assert_eq!(
        reference(&Img::from_mask(&spiral(41), &mut rng, false)).len(),
        1
    );
}

#[test]
fn late_merge_of_many_open_components() {
    // 30 teeth open for 50 rows, then one row joins them all.
    let mut m: Vec<Vec<bool>> = (0..50)
        .map(|_| (0..60).map(|c| c % 2 == 0).collect())
        .collect();
    m.push(vec![true; 60]);
    check_exact(&m, 99, true);
}

#[test]
fn row_gaps_and_offsets_close_components() {
    // Rows pushed with gaps: a gap separates components as an empty row would.
    let mut rng = Rng(5);
    let m = random_mask(&mut rng, 30, 20, 500);
    let img = Img::from_mask(&m, &mut rng, true);
    let mut l: Labeller<128, 32> = Labeller::new();
    let mut got = Vec::new();
    let mut sink = |c: Component| got.push(c);
    // rows 0..10 at y 0..10, rows 10..20 at y 11..21 (gap at y 10)
    for r in 0..20 {
        let y = if r < 10 { r } else { r + 1 } as u16;
        let pts: Vec<EdgePoint> = img.row(r);
        l.push_row(y, &pts, &mut sink);
    }
    l.finish(&mut sink);
    got.sort();
    // reference: same image with an empty row inserted at 10 (and bboxes shifted)
    let mut pts2 = img.pts.clone();
    pts2.insert(10, vec![None; 30]);
    let img2 = Img {
        w: 30,
        h: 21,
        pts: pts2,
    };
    assert_eq!(got, reference(&img2));
}

#[test]
fn invalid_input_is_counted_not_panicking() {
    let mut l: Labeller<8, 4> = Labeller::new();
    let mut n = 0;
    let mut sink = |_c: Component| n += 1;
    let p = EdgePoint::at_pixel(5, 0);
    // unsorted and duplicate columns
    l.push_row(
        0,
        &[p, EdgePoint::at_pixel(3, 0), p, EdgePoint::at_pixel(6, 0)],
        &mut sink,
    );
    assert_eq!(l.stats().points, 2);
    assert_eq!(l.stats().points_rejected, 2);
    // out-of-range coordinates
    let bad = EdgePoint {
        x_q8: u32::MAX,
        ..EdgePoint::at_pixel(9, 1)
    };
    let bad_col = EdgePoint::at_pixel(MAX_COORD, 1);
    l.push_row(1, &[bad, bad_col], &mut sink);
    assert_eq!(l.stats().points_rejected, 4);
    // row not increasing, row out of range
    l.push_row(1, &[p], &mut sink);
    l.push_row(0, &[p], &mut sink);
    l.push_row(MAX_COORD, &[p], &mut sink);
    l.push_row(u16::MAX, &[p], &mut sink);
    assert_eq!(l.stats().rows_rejected, 4);
    let st = l.finish(&mut sink);
    assert_eq!(st.rows, 2);
    assert_eq!(n, 1);
    // extreme but valid values: largest coordinates and weights
    let mut l: Labeller<4, 4> = Labeller::new();
    let top = EdgePoint {
        col: MAX_COORD - 1,
        x_q8: MAX_COORD_Q8 - 1,
        y_q8: MAX_COORD_Q8 - 1,
        weight: u16::MAX,
        class: 0,
    };
    let mut got = Vec::new();
    l.push_row(MAX_COORD - 1, &[top], &mut |c| got.push(c));
    l.finish(&mut |c| got.push(c));
    let m = got[0].moments;
    let x = u128::from(MAX_COORD_Q8 - 1);
    assert_eq!(m.sum_xx, 65_535 * x * x);
}

#[test]
fn capacity_overflow_is_counted_and_flagged() {
    let mut rng = Rng(0xdead_beef);
    let mut total_overflows = 0u32;
    for i in 0..600 {
        let w = 1 + rng.below(48) as usize;
        let h = 1 + rng.below(30) as usize;
        let density = [150u64, 300, 500, 800][i % 4];
        let m = random_mask(&mut rng, w, h, density);
        let img = Img::from_mask(&m, &mut rng, i % 2 == 0);
        let want = reference(&img);
        let mut l: Labeller<3, 4> = Labeller::new();
        let (got, st) = label(&mut l, &img, 0);
        total_overflows += st.slot_overflows + st.run_overflows;
        // Every point is either in an emitted component or counted as dropped.
        let emitted: u32 = got.iter().map(|c| c.count()).sum();
        assert_eq!(emitted + st.points_dropped, st.points, "case {i}: {st:?}");
        // Every component not flagged incomplete is exact.
        for c in got.iter().filter(|c| !c.incomplete) {
            assert!(
                want.contains(c),
                "case {i}: unflagged component {c:?} is not exact"
            );
        }
        if !st.overflowed() {
            assert_eq!(got, want);
        }
        assert_eq!(st.opened, st.closed + st.merged);
    }
    assert!(
        total_overflows > 1000,
        "overflow path exercised: {total_overflows}"
    );
}

/// Labels `rows` (each a row's points, in order) with an end trim of `trim`
/// points on class 0 and pieces of `chunk` points (0: none).
fn label_trimmed(rows: &[Vec<EdgePoint>], trim: u8, chunk: u32) -> Vec<Component> {
    label_trimmed_as(rows, trim, chunk, 0)
}

/// [`label_trimmed`] with the classes of `reversed_mask` taken right to left.
fn label_trimmed_as(
    rows: &[Vec<EdgePoint>],
    trim: u8,
    chunk: u32,
    reversed_mask: u32,
) -> Vec<Component> {
    let mut l: Box<Labeller<16, 16>> = Box::default();
    l.set_end_trim(trim, 1, reversed_mask);
    l.set_chunk_points(chunk);
    let mut out = Vec::new();
    let mut sink = |c: Component| out.push(c);
    for (y, r) in rows.iter().enumerate() {
        l.push_row(y as u16, r, &mut sink);
    }
    l.finish(&mut sink);
    out
}

/// Moments of points, in the order given.
fn moments_of<'a>(pts: impl IntoIterator<Item = &'a EdgePoint>) -> Moments {
    let mut m = Moments::default();
    for p in pts {
        m.add_point(p.x_q8, p.y_q8, p.weight);
    }
    m
}

fn point(col: u16, row: u16, class: u8, sub: u32) -> EdgePoint {
    EdgePoint {
        col,
        x_q8: (u32::from(col) << 8) | sub,
        y_q8: (u32::from(row) << 8) | (sub / 2),
        weight: 1,
        class,
    }
}

#[test]
fn end_trim_leaves_out_the_first_and_last_points_in_row_order() {
    // A steep line, one point per row, and a shallow one, runs of 1-3 points per
    // row (points of one row in column order): each loses exactly its first two
    // and last two points in row order; class 1 (not in the mask) loses none.
    let steep: Vec<Vec<EdgePoint>> = (0..30u16)
        .map(|y| vec![point(10 + y / 2, y, 0, (u32::from(y) * 37) % 256)])
        .collect();
    let shallow: Vec<Vec<EdgePoint>> = (0..12u16)
        .map(|y| {
            let w = 1 + y % 3;
            (0..w)
                .map(|k| point(40 + y + k, y, 0, (u32::from(y + k) * 53) % 256))
                .collect()
        })
        .collect();
    for rows in [&steep, &shallow] {
        let all: Vec<EdgePoint> = rows.iter().flatten().copied().collect();
        let n = all.len();
        let got = label_trimmed(rows, 2, 0);
        assert_eq!(got.len(), 1);
        assert_eq!(got[0].moments, moments_of(&all[2..n - 2]));
        // The bounding box still covers every point.
        assert_eq!(got[0].min_row, 0);
        assert_eq!(usize::from(got[0].max_row), rows.len() - 1);
        let other: Vec<Vec<EdgePoint>> = rows
            .iter()
            .map(|r| r.iter().map(|p| EdgePoint { class: 1, ..*p }).collect())
            .collect();
        assert_eq!(label_trimmed(&other, 2, 0)[0].moments, moments_of(&all));
        // One point trimmed, and pieces: the pieces add up to the trimmed whole.
        assert_eq!(
            label_trimmed(rows, 1, 0)[0].moments,
            moments_of(&all[1..n - 1])
        );
        let mut pieces = Moments::default();
        for c in label_trimmed(rows, 2, 5) {
            pieces.add(&c.moments);
        }
        assert_eq!(pieces, moments_of(&all[2..n - 2]));
    }
}

#[test]
fn end_trim_takes_a_right_to_left_component_right_to_left() {
    // A shallow line running right to left as the rows go down, runs of 1-3 points
    // a row (points of a row in column order, as they come): with class 0 reversed
    // it loses its two outermost points at each end, the rightmost of its first row
    // and the leftmost of its last; in plain row order it would lose the leftmost
    // of the first row and the rightmost of the last, which lie inside the line.
    let rows: Vec<Vec<EdgePoint>> = (0..12u16)
        .map(|y| {
            let w = 1 + (y + 1) % 3;
            let right = 80 - y;
            (0..w)
                .map(|k| point(right + 1 - w + k, y, 0, (u32::from(y + k) * 53) % 256))
                .collect()
        })
        .collect();
    // Along the line: row by row, right to left.
    let along: Vec<EdgePoint> = rows.iter().flat_map(|r| r.iter().rev().copied()).collect();
    let in_rows: Vec<EdgePoint> = rows.iter().flatten().copied().collect();
    let n = along.len();
    for trim in [1u8, 2] {
        let t = usize::from(trim);
        let got = label_trimmed_as(&rows, trim, 0, 1);
        assert_eq!(got.len(), 1);
        assert_eq!(got[0].moments, moments_of(&along[t..n - t]), "trim {trim}");
        // Not reversed: row order, which here differs.
        let plain = label_trimmed_as(&rows, trim, 0, 0);
        assert_eq!(plain[0].moments, moments_of(&in_rows[t..n - t]));
        assert_ne!(plain[0].moments, got[0].moments);
        // Pieces add up to the trimmed whole.
        let mut pieces = Moments::default();
        for c in label_trimmed_as(&rows, trim, 5, 1) {
            pieces.add(&c.moments);
        }
        assert_eq!(pieces, moments_of(&along[t..n - t]));
    }
    // One point a row: the order within a row does not arise.
    let steep: Vec<Vec<EdgePoint>> = (0..30u16)
        .map(|y| vec![point(60 - y / 2, y, 0, (u32::from(y) * 37) % 256)])
        .collect();
    assert_eq!(
        label_trimmed_as(&steep, 2, 0, 1)[0].moments,
        label_trimmed_as(&steep, 2, 0, 0)[0].moments
    );
}

#[test]
fn end_trim_of_random_chains_is_exact() {
    // One 8-connected chain a frame, runs of 1-4 points a row, wandering columns,
    // edge points up to 3 px off their row either way (the edge stage's
    // crossings along a column), some rows with a rejected point inside the run
    // (a repeated column), weight 1 (every edge point's): the trimmed moments are
    // those of every accepted point but the first and last `trim` in row order.
    let mut rng = Rng(0x7e1d_00d5);
    for case in 0..400 {
        let rows_n = 1 + rng.below(40) as u16;
        let trim = 1 + (case % 2) as u8;
        let mut col = 20 + rng.below(10) as u16;
        let mut rows: Vec<Vec<EdgePoint>> = vec![];
        let mut accepted: Vec<EdgePoint> = vec![];
        for y in 0..rows_n {
            let n = 1 + rng.below(4) as u16;
            let mut r = vec![];
            for k in 0..n {
                let c = col + k;
                let off = rng.below(1537) as i64 - 768;
                let p = EdgePoint {
                    col: c,
                    x_q8: (u32::from(c) << 8) + rng.below(256) as u32,
                    y_q8: (i64::from(y) * 256 + off).max(0) as u32,
                    weight: 1,
                    class: 0,
                };
                r.push(p);
                accepted.push(p);
                if k == 0 && n > 1 && rng.below(8) == 0 {
                    // Rejected: not right of the previous point.
                    r.push(EdgePoint { x_q8: 0, ..p });
                }
            }
            rows.push(r);
            // The next run overlaps this one (8-connected).
            col = (col + rng.below(3) as u16 + n)
                .saturating_sub(2)
                .max(col.saturating_sub(1));
        }
        let t = usize::from(trim);
        let got = label_trimmed(&rows, trim, 0);
        if accepted.len() <= 2 * t {
            let total: u32 = got.iter().map(|c| c.moments.n).sum();
            assert_eq!(total, 0, "case {case}");
            continue;
        }
        assert_eq!(got.len(), 1, "case {case}");
        let want = moments_of(&accepted[t..accepted.len() - t]);
        assert_eq!(got[0].moments, want, "case {case}: {rows:?}");
        // Cut into pieces: they add up to the same.
        let chunk = 2 + (case % 7) as u32;
        let mut pieces = Moments::default();
        for c in label_trimmed(&rows, trim, chunk) {
            pieces.add(&c.moments);
        }
        assert_eq!(pieces, want, "case {case}, pieces of {chunk}: {rows:?}");
    }
}

#[test]
fn end_trim_keeps_a_junction_and_trims_every_start() {
    // A V opening upwards: two arms start in row 0 and meet in row 6, one stem
    // goes on to row 12. Both arms' first two points and the stem's last two are
    // left out; the points at the junction stay.
    let mut rows: Vec<Vec<EdgePoint>> = vec![];
    for y in 0..13u16 {
        let r = if y < 6 {
            vec![point(20 + y, y, 0, 100), point(32 - y, y, 0, 50)]
        } else {
            vec![point(26, y, 0, 10)]
        };
        rows.push(r);
    }
    let got = label_trimmed(&rows, 2, 0);
    assert_eq!(got.len(), 1);
    let all: Vec<EdgePoint> = rows.iter().flatten().copied().collect();
    let left_out = [
        all[0],
        all[1],
        all[2],
        all[3],
        all[all.len() - 2],
        all[all.len() - 1],
    ];
    let mut want = moments_of(&all);
    want.remove(&moments_of(&left_out));
    assert_eq!(got[0].moments, want);
    // A component shorter than both trims gives nothing.
    let short: Vec<Vec<EdgePoint>> = (0..3u16).map(|y| vec![point(5, y, 0, 0)]).collect();
    assert!(label_trimmed(&short, 2, 0).is_empty());
}

#[test]
fn of_point_is_add_point_on_zero() {
    let mut rng = Rng(0x0f_9017);
    for _ in 0..2000 {
        let x = rng.below(u64::from(MAX_COORD_Q8)) as u32;
        let y = rng.below(u64::from(MAX_COORD_Q8)) as u32;
        let w = rng.below(1 << 16) as u16;
        let mut m = Moments::ZERO;
        m.add_point(x, y, w);
        assert_eq!(Moments::of_point(x, y, w), m);
    }
    let mut m = Moments::ZERO;
    m.add_point(u32::MAX, u32::MAX, u16::MAX);
    assert_eq!(Moments::of_point(u32::MAX, u32::MAX, u16::MAX), m);
}

#[test]
fn ram_cost() {
    // Printed for the capacity table (x86-64 layout; thumbv7em aligns u128 to 8).
    println!(
        "Labeller<128, 256>: {} B; per slot {} B; per run {} B",
        Labeller::<128, 256>::RAM_BYTES,
        core::mem::size_of::<Slot>(),
        core::mem::size_of::<Run>()
    );
    const { assert!(Labeller::<128, 256>::RAM_BYTES < 24 * 1024) };
}

proptest::proptest! {
    #[test]
    fn prop_equals_flood_fill(
        w in 1usize..40, h in 1usize..24, density in 0u64..=1000, seed in proptest::prelude::any::<u64>()
    ) {
        let mut rng = Rng(seed | 1);
        let m = random_mask(&mut rng, w, h, density);
        check_exact(&m, seed, seed & 2 == 0);
    }
}
