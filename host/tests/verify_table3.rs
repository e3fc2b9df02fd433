//! Seed 000 Table 3 reproduced from its own numbers (issue 5 item 6).
//!
//! Reading of the table (its text extraction is messy): 15 rows, one per image, in
//! columns 5 mm, 8 mm, 20 mm, 45 deg, 60 deg, 75 deg; the position labels fall on
//! irregular rows in the extraction, so we assume three consecutive rows per position
//! (rows 1-3 position 1, ..., 13-15 position 5); the statistics do not depend on it.
use threadcam_host::gauge::verify::{MpeeBasis, block_stats, mpee, parse_csv};

const TABLE3: &str = "\
5.016 8.085 20.016 44.985 60.003 75.018
5.024 8.043 20.013 44.995 60.003 74.904
5.019 8.016 20.012 45.002 60.004 75.006
5.017 8.009 20.076 44.988 60.054 75.001
4.994 8.037 20.026 44.983 60.018 74.998
5.025 8.016 20.051 44.996 59.995 75.004
4.982 8.014 20.028 45.012 59.98 74.992
5.235 8.016 20.066 45.008 60.02 75.015
5.019 8.089 20.072 45.007 59.998 75.011
5.022 8.014 20.011 44.994 60.028 75.049
5.001 8.005 19.981 44.995 59.992 75.006
5.015 8.067 20.048 45.034 59.995 75
5.022 8.017 20.017 45.066 60.006 75.001
5.02 8.013 20.021 45.004 59.995 75.009
5.017 8.011 20.031 45.045 59.992 75.011";

fn csv() -> String {
    let blocks = [
        ("length", 5.0),
        ("length", 8.0),
        ("length", 20.0),
        ("angle", 45.0),
        ("angle", 60.0),
        ("angle", 75.0),
    ];
    let mut s = String::from("kind,nominal,measured,position\n");
    for (r, line) in TABLE3.lines().enumerate() {
        for (c, v) in line.split_whitespace().enumerate() {
            let (k, n) = blocks[c];
            s.push_str(&format!("{k},{n},{v},{}\n", r / 3 + 1));
        }
    }
    s
}

fn r3(x: f64) -> f64 {
    (x * 1000.0).round() / 1000.0
}

#[test]
fn table3_mean_and_sigma_match_the_printed_digits() {
    let blocks = block_stats(&parse_csv(&csv()).unwrap());
    let mean = [5.029, 8.030, 20.031, 45.008, 60.006, 75.002];
    let sigma = [0.058, 0.028, 0.026, 0.023, 0.018, 0.030];
    for (i, b) in blocks.iter().enumerate() {
        assert_eq!(b.n, 15);
        assert_eq!(r3(b.mean), mean[i], "mean of block {}", b.nominal);
        assert_eq!(
            r3(b.sigma.unwrap()),
            sigma[i],
            "sigma of block {}",
            b.nominal
        );
        assert_eq!(b.positions.len(), 5);
    }
}

/// The printed u_A row (0.018, 0.008, 0.008, 0.007, 0.005, 0.009) is NOT sigma/sqrt(15)
/// (0.015, 0.007, 0.007, 0.006, 0.005, 0.008, what we report, as the issue defines
/// u_A); every printed value equals sigma/sqrt(11) at three decimals. We cannot tell
/// why; the test pins both facts.
#[test]
fn table3_u_a_is_sigma_over_sqrt_n_and_the_printed_row_is_sigma_over_sqrt_11() {
    let blocks = block_stats(&parse_csv(&csv()).unwrap());
    let ours = [0.015, 0.007, 0.007, 0.006, 0.005, 0.008];
    let printed = [0.018, 0.008, 0.008, 0.007, 0.005, 0.009];
    for (i, b) in blocks.iter().enumerate() {
        assert_eq!(r3(b.u_a.unwrap()), ours[i]);
        assert_eq!(r3(b.sigma.unwrap() / 11f64.sqrt()), printed[i]);
    }
}

/// The seed's statement (30 + L/10) um bounds the blocks' mean deviations (28.5, 30.1,
/// 31.3 um) but not single readings (5.235 mm is 235 um off); its 60'' bounds the angle
/// means (27, 20, 6''). Our rule gives its own (tighter) line.
#[test]
fn table3_mpee_statement() {
    let blocks = block_stats(&parse_csv(&csv()).unwrap());
    for b in &blocks {
        let e = b.mean_deviation.abs();
        match b.kind {
            threadcam_host::gauge::verify::Kind::Length => {
                assert!(e * 1000.0 <= 30.0 + b.nominal / 10.0)
            }
            threadcam_host::gauge::verify::Kind::Angle => assert!(e * 3600.0 <= 60.0),
        }
    }
    let m = mpee(&blocks, MpeeBasis::Mean);
    assert_eq!(m.length.as_deref(), Some("(29 + L/6) um"));
    assert_eq!(m.angle.as_deref(), Some("28''"));
    let mx = mpee(&blocks, MpeeBasis::Max);
    assert!(mx.length_a_um.unwrap() >= 200.0);
}

#[test]
fn verify_csv_errors_are_typed() {
    assert!(parse_csv("").is_err());
    assert!(parse_csv("length,5,abc\n").is_err());
    assert!(parse_csv("length,5,5.01\nfoo,1,2\n").is_err());
    assert_eq!(
        parse_csv("kind,nominal,measured\nangle,45,45.01\n")
            .unwrap()
            .len(),
        1
    );
}

/// Issue 18 messages: one row has no sigma (JSON null, not 0), absurd values are
/// refused, and a decimal comma is not read as an integer and a position.
#[test]
fn verify_refuses_what_is_not_a_measurement() {
    let one = parse_csv("length,20,20.001,1\n").unwrap();
    let b = serde_json::to_value(&block_stats(&one)[0]).unwrap();
    assert!(b["sigma"].is_null(), "sigma of one row: {}", b["sigma"]);
    assert!(b["u_a"].is_null(), "u_A of one row: {}", b["u_a"]);
    for bad in [
        "length,20,1e308\n",
        "length,20,-1e308\n",
        "length,1e308,20\n",
        "angle,45,1e300\n",
        "length,20,20,0001\n",
    ] {
        assert!(parse_csv(bad).is_err(), "accepted {bad:?}");
    }
    // Integers with a position stay what they are.
    assert_eq!(parse_csv("angle,75,75,4\n").unwrap()[0].measured, 75.0);
}

/// 20 000 rows with distinct positions in one block, kept once each in order (the
/// grouping of issue 18 item 14; not timed: the 10^6-row release figure is in README).
#[test]
fn many_distinct_positions_are_kept_in_order() {
    let mut s = String::new();
    for i in 0..20_000 {
        s.push_str(&format!("length,20,20.001,p{i}\n"));
    }
    let rows = parse_csv(&s).unwrap();
    let b = block_stats(&rows);
    assert_eq!(b.len(), 1);
    assert_eq!(b[0].positions.len(), 20_000);
    assert_eq!(b[0].positions[19_999], "p19999");
}
