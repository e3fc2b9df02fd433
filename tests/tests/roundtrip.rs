//! Every message type, with random field values, survives encode -> frame -> decode in
//! random chunkings, and random bytes never panic the decoder.

use proptest::prelude::*;
use threadcam_protocol::config::{Param, VisionParams};
use threadcam_protocol::features::{FrameStats, HISTOGRAM_BINS};
use threadcam_protocol::frame::{FeedResult, FrameDecoder};
use threadcam_protocol::message::{
    Capacities, FirmwareVersion, Info, InjectHeader, PixelFormat, Pixels, Request, RequestBody,
    Response, ResponseBody, RowSegment, Stats,
};
use threadcam_protocol::*;

fn roi() -> impl Strategy<Value = Roi> {
    (any::<u16>(), any::<u16>(), any::<u16>(), any::<u16>()).prop_map(|(x, y, width, height)| Roi {
        x,
        y,
        width,
        height,
    })
}

fn config() -> impl Strategy<Value = Config> {
    (
        proptest::option::of(roi()),
        prop_oneof![
            Just(ThresholdMode::Otsu),
            Just(ThresholdMode::LocalMidpoint),
            any::<u8>().prop_map(|level| ThresholdMode::Fixed { level })
        ],
        prop_oneof![
            Just(AxisMode::Auto),
            Just(AxisMode::Horizontal),
            Just(AxisMode::Vertical)
        ],
        (
            any::<u32>(),
            any::<u16>(),
            any::<u16>(),
            any::<u16>(),
            any::<u16>(),
            any::<u32>(),
            any::<u16>(),
            any::<u32>(),
            any::<u8>(),
        ),
        any::<u32>(),
        prop_oneof![Just(Mode::Silhouette), Just(Mode::Stripe)],
        any::<[u8; 4]>(),
    )
        .prop_map(|(roi, threshold, axis, v, strobe_us, mode, st)| Config {
            roi,
            threshold,
            axis,
            vision: VisionParams {
                flank_angle_mdeg: v.0,
                dedo_thred1_q8: v.1,
                dedo_thred2_q8: v.2,
                edge_threshold: v.3,
                min_component_area: v.4,
                inclination_tolerance_mdeg: v.5,
                union_distance_q8: v.6,
                max_tilt_mdeg: v.7,
                flank_end_trim: v.8,
            },
            strobe_us,
            mode,
            stripe: StripeParams {
                threshold: st[0],
                min_peak: st[1],
                min_width: st[2],
                max_width: st[3],
            },
        })
}

fn stripe_summary() -> impl Strategy<Value = StripeSummary> {
    (any::<u16>(), any::<[u32; 6]>()).prop_map(|(points, c)| StripeSummary {
        points,
        runs: c[0],
        rejected_dim: c[1],
        rejected_narrow: c[2],
        rejected_wide: c[3],
        rejected_border: c[4],
        dropped: c[5],
    })
}

fn stripe_page() -> impl Strategy<Value = StripePage> {
    (
        any::<(u32, u16, u16)>(),
        prop_oneof![0usize..8, Just(features::STRIPE_PAGE_LEN)]
            .prop_flat_map(|n| proptest::collection::vec(any::<(u16, u32, u8, u8)>(), n)),
    )
        .prop_map(|((frame_id, first, total), pts)| StripePage {
            frame_id,
            first,
            total,
            points: pts
                .into_iter()
                .map(|(x, y_q8, peak, width)| StripePoint {
                    x,
                    y_q8,
                    peak,
                    width,
                })
                .collect(),
        })
}

fn frame_error() -> impl Strategy<Value = FrameError> {
    prop_oneof![
        (any::<u32>(), any::<u32>())
            .prop_map(|(received, computed)| FrameError::Crc { received, computed }),
        (any::<u32>(), any::<u32>()).prop_map(|(len, max)| FrameError::TooLong { len, max }),
        Just(FrameError::Cobs),
        any::<u32>().prop_map(|len| FrameError::TooShort { len }),
        Just(FrameError::Malformed),
        any::<u32>().prop_map(|variant| FrameError::UnknownVariant { variant }),
    ]
}

fn frame_size_problem() -> impl Strategy<Value = FrameSizeProblem> {
    prop_oneof![
        Just(FrameSizeProblem::Empty),
        (any::<u16>(), any::<u16>()).prop_map(|(max_width, max_height)| {
            FrameSizeProblem::TooLarge {
                max_width,
                max_height,
            }
        }),
        (any::<u16>(), any::<u16>(), any::<u16>(), any::<u16>()).prop_map(
            |(x, y, width, height)| FrameSizeProblem::RoiOutside(Roi {
                x,
                y,
                width,
                height
            })
        ),
    ]
}

fn device_error() -> impl Strategy<Value = DeviceError> {
    let config_error = prop_oneof![
        (any::<u16>(), any::<u16>()).prop_map(|(sensor_width, sensor_height)| {
            ConfigError::RoiOutOfSensor {
                sensor_width,
                sensor_height,
            }
        }),
        any::<u16>().prop_map(|min| ConfigError::RoiTooSmall { min }),
        (any::<u32>(), any::<u32>(), any::<u32>())
            .prop_map(|(value, min, max)| ConfigError::FlankAngleOutOfRange { value, min, max }),
        proptest::sample::select(Param::ALL.to_vec())
            .prop_map(|param| ConfigError::ParameterOutOfRange { param }),
        any::<u8>().prop_map(|level| ConfigError::ThresholdOutOfRange { level }),
        Just(ConfigError::StripeParamsInconsistent),
    ];
    prop_oneof![
        (any::<u16>(), any::<u16>())
            .prop_map(|(device, requested)| DeviceError::UnsupportedVersion { device, requested }),
        config_error.prop_map(DeviceError::InvalidConfig),
        Just(DeviceError::NotInjecting),
        (any::<u16>(), any::<u16>(), any::<u16>(), any::<u16>()).prop_map(|(a, b, c, d)| {
            DeviceError::RowOutOfOrder {
                expected_row: a,
                expected_offset: b,
                row: c,
                offset: d,
            }
        }),
        any::<u16>().prop_map(|row| DeviceError::RowSegmentInvalid { row }),
        (any::<u16>(), any::<u16>(), frame_size_problem()).prop_map(|(width, height, problem)| {
            DeviceError::FrameSizeInvalid {
                width,
                height,
                problem,
            }
        }),
        Just(DeviceError::SensorFault),
        Just(DeviceError::Busy),
        (any::<u32>(), any::<u32>())
            .prop_map(|(frame_id, last)| DeviceError::NoStripePoints { frame_id, last }),
        (any::<u32>(), any::<u32>())
            .prop_map(|(frame_id, last)| DeviceError::NoFeatures { frame_id, last }),
        (any::<u32>(), any::<u32>())
            .prop_map(|(request_id, last)| DeviceError::NoFeaturesFor { request_id, last }),
    ]
}

fn point() -> impl Strategy<Value = Point> {
    (any::<i32>(), any::<i32>()).prop_map(|(x_q8, y_q8)| Point { x_q8, y_q8 })
}

fn side() -> impl Strategy<Value = Side> {
    prop_oneof![Just(Side::Upper), Just(Side::Lower)]
}

fn line() -> impl Strategy<Value = FlankLine> {
    (
        side(),
        prop_oneof![Just(Hand::Left), Just(Hand::Right)],
        any::<u32>(),
        point(),
        (any::<i64>(), any::<i64>(), any::<i64>()),
        (point(), point()),
        any::<u16>(),
        any::<bool>(),
    )
        .prop_map(
            |(side, hand, points, centroid, s, ends, fragments, partial)| FlankLine {
                side,
                hand,
                points,
                centroid,
                sxx_q16: s.0,
                sxy_q16: s.1,
                syy_q16: s.2,
                ends: [ends.0, ends.1],
                fragments,
                partial,
            },
        )
}

fn tooth() -> impl Strategy<Value = Tooth> {
    (
        side(),
        any::<u8>(),
        any::<u8>(),
        point(),
        proptest::option::of(point()),
        proptest::option::of(point()),
    )
        .prop_map(|(side, left, right, apex, crest, root)| Tooth {
            side,
            left,
            right,
            apex,
            crest,
            root,
        })
}

fn vision() -> impl Strategy<Value = Vision> {
    (
        proptest::option::of(prop_oneof![Just(Axis::Horizontal), Just(Axis::Vertical)]),
        any::<(u8, u8)>(),
        // Mostly short lists, sometimes full ones (the largest frame).
        prop_oneof![0usize..8, Just(features::MAX_LINES)]
            .prop_flat_map(|n| proptest::collection::vec(line(), n)),
        prop_oneof![0usize..8, Just(features::MAX_TEETH)]
            .prop_flat_map(|n| proptest::collection::vec(tooth(), n)),
        proptest::collection::vec(any::<u32>(), 23),
    )
        .prop_map(|(axis, (dark, bright), lines, teeth, c)| Vision {
            axis,
            dark,
            bright,
            lines: lines.into_iter().collect(),
            teeth: teeth.into_iter().collect(),
            counters: VisionCounters {
                candidates: c[0],
                rejected_contrast: c[1],
                rejected_crossing: c[2],
                rejected_direction: c[3],
                rejected_dedo: c[4],
                rejected_width: c[5],
                edge_points: c[6],
                points_overflow: c[7],
                components_opened: c[8],
                components_closed: c[9],
                components_merged: c[10],
                components_overflow: c[11],
                filtered_area: c[12],
                filtered_inclination: c[13],
                segments_overflow: c[14],
                united: c[15],
                rejected_fragments: c[16],
                lines_overflow: c[17],
                partial_teeth: c[18],
                short_flanks: c[19],
                unmatched_flanks: c[20],
                irregular_teeth: c[21],
                teeth_overflow: c[22],
            },
        })
}

fn features() -> impl Strategy<Value = Features> {
    (
        any::<u32>(),
        prop_oneof![
            Just(FrameSource::Sensor),
            Just(FrameSource::Trigger),
            Just(FrameSource::Injected)
        ],
        (any::<u16>(), any::<u16>()),
        roi(),
        (
            any::<u32>(),
            any::<u8>(),
            any::<u8>(),
            any::<u16>(),
            any::<u8>(),
        ),
        proptest::collection::vec(any::<u32>(), HISTOGRAM_BINS),
        any::<u8>(),
        (
            vision(),
            stripe_summary(),
            prop_oneof![Just(Mode::Silhouette), Just(Mode::Stripe)],
        ),
    )
        .prop_map(
            |(
                frame_id,
                source,
                (width, height),
                roi,
                s,
                hist,
                threshold,
                (vision, stripe, mode),
            )| {
                Features {
                    frame_id,
                    source,
                    width,
                    height,
                    roi,
                    stats: FrameStats {
                        pixels: s.0,
                        min: s.1,
                        max: s.2,
                        mean_q8: s.3,
                        otsu_threshold: s.4,
                        histogram: hist.try_into().unwrap(),
                    },
                    threshold,
                    mode,
                    vision,
                    stripe,
                }
            },
        )
}

fn stats() -> impl Strategy<Value = Stats> {
    proptest::collection::vec(any::<u32>(), 16).prop_map(|v| Stats {
        frames_processed: v[0],
        frames_from_sensor: v[1],
        frames_injected: v[2],
        injections_abandoned: v[3],
        requests: v[4],
        repeats: v[5],
        errors: v[6],
        configs_rejected: v[7],
        sensor_faults: v[8],
        link: LinkCounters {
            frames_ok: v[9],
            crc: v[10],
            too_long: v[11],
            cobs: v[12],
            too_short: v[13],
            malformed: v[14],
            unknown_variant: v[15],
        },
    })
}

fn response_body() -> impl Strategy<Value = ResponseBody> {
    prop_oneof![
        (
            any::<u16>(),
            any::<[u8; 3]>(),
            any::<[u8; 24]>(),
            any::<(u16, u16, u32, u16, u16, u16)>()
        )
            .prop_map(|(protocol_version, v, board, c)| ResponseBody::Info(Info {
                protocol_version,
                firmware_version: FirmwareVersion {
                    major: v[0],
                    minor: v[1],
                    patch: v[2]
                },
                board,
                sensor_width: c.0,
                sensor_height: c.1,
                capacities: Capacities {
                    max_frame_len: c.2,
                    max_row_segment: c.3,
                    max_width: c.4,
                    max_height: c.5
                },
            })),
        config().prop_map(ResponseBody::Config),
        features().prop_map(ResponseBody::Features),
        any::<u32>().prop_map(|frame_id| ResponseBody::InjectReady { frame_id }),
        (any::<u16>(), any::<u16>()).prop_map(|(next_row, next_offset)| ResponseBody::RowAck {
            next_row,
            next_offset
        }),
        stats().prop_map(ResponseBody::Stats),
        Just(ResponseBody::Ack),
        device_error().prop_map(ResponseBody::Error),
        frame_error().prop_map(ResponseBody::LinkError),
        stripe_page().prop_map(ResponseBody::StripePoints),
    ]
}

/// Requests own their row bytes here; `as_request` borrows them.
#[derive(Debug, Clone)]
enum OwnedRequest {
    Plain(RequestBody<'static>),
    Row {
        row: u16,
        offset: u16,
        pixels: Vec<u8>,
    },
}

fn request_body() -> impl Strategy<Value = OwnedRequest> {
    prop_oneof![
        any::<u16>().prop_map(|protocol_version| OwnedRequest::Plain(RequestBody::Hello {
            protocol_version
        })),
        Just(OwnedRequest::Plain(RequestBody::GetConfig)),
        config().prop_map(|c| OwnedRequest::Plain(RequestBody::SetConfig(c))),
        Just(OwnedRequest::Plain(RequestBody::Capture)),
        (
            any::<u16>(),
            any::<u16>(),
            prop_oneof![Just(PixelFormat::Grey8), Just(PixelFormat::Rgb8)]
        )
            .prop_map(|(width, height, format)| OwnedRequest::Plain(
                RequestBody::InjectBegin(InjectHeader {
                    width,
                    height,
                    format
                })
            )),
        (
            any::<u16>(),
            any::<u16>(),
            proptest::collection::vec(any::<u8>(), 0..=message::MAX_ROW_SEGMENT_BYTES)
        )
            .prop_map(|(row, offset, pixels)| OwnedRequest::Row {
                row,
                offset,
                pixels
            }),
        Just(OwnedRequest::Plain(RequestBody::InjectAbort)),
        Just(OwnedRequest::Plain(RequestBody::GetStats)),
        Just(OwnedRequest::Plain(RequestBody::ResetStats)),
        (any::<u32>(), any::<u16>()).prop_map(|(frame_id, first)| OwnedRequest::Plain(
            RequestBody::GetStripePoints { frame_id, first }
        )),
        config().prop_map(|c| OwnedRequest::Plain(RequestBody::CaptureWith(c))),
        (
            any::<u16>(),
            any::<u16>(),
            prop_oneof![Just(PixelFormat::Grey8), Just(PixelFormat::Rgb8)],
            config()
        )
            .prop_map(|(width, height, format, c)| OwnedRequest::Plain(
                RequestBody::InjectBeginWith(
                    InjectHeader {
                        width,
                        height,
                        format
                    },
                    c
                )
            )),
        any::<u32>()
            .prop_map(|frame_id| OwnedRequest::Plain(RequestBody::GetFeatures { frame_id })),
        any::<u32>()
            .prop_map(|request_id| OwnedRequest::Plain(RequestBody::GetFeaturesFor { request_id })),
    ]
}

impl OwnedRequest {
    fn body(&self) -> RequestBody<'_> {
        match self {
            OwnedRequest::Plain(b) => *b,
            OwnedRequest::Row {
                row,
                offset,
                pixels,
            } => RequestBody::InjectRow(RowSegment {
                row: *row,
                offset: *offset,
                pixels: Pixels(pixels),
            }),
        }
    }
}

/// Feeds `wire` in chunks of `chunk` bytes; returns every payload decoded.
fn payloads(wire: &[u8], chunk: usize) -> Vec<Vec<u8>> {
    let mut dec = Box::new(FrameDecoder::<MAX_ENCODED_FRAME_LEN>::new());
    let mut out = vec![];
    for piece in wire.chunks(chunk) {
        let mut input = piece;
        loop {
            match dec.feed(input) {
                FeedResult::Consumed => break,
                FeedResult::Frame { rest } => {
                    out.push(dec.payload().to_vec());
                    input = rest;
                }
                FeedResult::Error { error, .. } => panic!("{error}"),
            }
        }
    }
    out
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 400, ..ProptestConfig::default() })]

    #[test]
    fn requests_round_trip(reqs in proptest::collection::vec((any::<u32>(), request_body()), 1..4), chunk in 1usize..600) {
        let mut wire = vec![];
        let mut buf = vec![0u8; MAX_ENCODED_FRAME_LEN];
        for (id, r) in &reqs {
            let n = encode_request(&Request { id: *id, body: r.body() }, &mut buf).unwrap();
            prop_assert!(n <= MAX_ENCODED_FRAME_LEN);
            wire.extend_from_slice(&buf[..n]);
        }
        let got = payloads(&wire, chunk);
        prop_assert_eq!(got.len(), reqs.len());
        for ((id, r), p) in reqs.iter().zip(&got) {
            let decoded = decode_request(p).unwrap();
            prop_assert_eq!(decoded, Request { id: *id, body: r.body() });
        }
    }

    #[test]
    fn responses_round_trip(resps in proptest::collection::vec((any::<u32>(), response_body()), 1..4), chunk in 1usize..600) {
        let mut wire = vec![];
        let mut buf = vec![0u8; MAX_ENCODED_FRAME_LEN];
        for (id, body) in &resps {
            let n = encode_response(&Response { id: *id, body: body.clone() }, &mut buf).unwrap();
            prop_assert!(n <= MAX_ENCODED_FRAME_LEN);
            wire.extend_from_slice(&buf[..n]);
        }
        let got = payloads(&wire, chunk);
        prop_assert_eq!(got.len(), resps.len());
        for ((id, body), p) in resps.iter().zip(&got) {
            prop_assert_eq!(decode_response(p).unwrap(), Response { id: *id, body: body.clone() });
        }
    }

    #[test]
    fn random_bytes_never_panic_and_every_byte_is_accounted(bytes in proptest::collection::vec(any::<u8>(), 0..20_000), chunk in 1usize..5000) {
        let mut dec = Box::new(FrameDecoder::<MAX_ENCODED_FRAME_LEN>::new());
        let mut frames = 0u32;
        for piece in bytes.chunks(chunk) {
            let mut input = piece;
            loop {
                match dec.feed(input) {
                    FeedResult::Consumed => break,
                    FeedResult::Frame { rest } => {
                        if let Err(e) = decode_request(dec.payload()) {
                            dec.record(&e);
                        }
                        let _ = decode_response(dec.payload());
                        frames += 1;
                        input = rest;
                    }
                    FeedResult::Error { rest, .. } => { frames += 1; input = rest; }
                }
            }
        }
        let c = dec.counters();
        prop_assert_eq!(c.frames_ok + c.errors(), frames);
        // Non-empty frames are at most the number of delimiters.
        prop_assert!(frames as usize <= bytes.iter().filter(|&&b| b == 0).count());
    }
}
