//! The checked-in seed corpus of the decoder fuzz target (`fuzz/corpus/decoder`):
//! one valid frame of every request and response kind plus classic bad frames, each
//! file prefixed with the chunk-size byte the fuzz target reads first.
//! `REGENERATE=1 cargo test -p threadcam-tests --test fuzz_corpus` rewrites it; without
//! it the test checks the files are current.

use std::path::PathBuf;
use threadcam_protocol::message::*;
use threadcam_protocol::*;

fn seeds() -> Vec<(&'static str, Vec<u8>)> {
    let mut buf = vec![0u8; MAX_ENCODED_FRAME_LEN];
    let mut req = |body: RequestBody<'_>| {
        let n = encode_request(&Request { id: 42, body }, &mut buf).unwrap();
        buf[..n].to_vec()
    };
    let row = [7u8; 300];
    let mut out = vec![
        (
            "req_hello",
            req(RequestBody::Hello {
                protocol_version: PROTOCOL_VERSION,
            }),
        ),
        ("req_get_config", req(RequestBody::GetConfig)),
        (
            "req_set_config",
            req(RequestBody::SetConfig(Config::default())),
        ),
        ("req_capture", req(RequestBody::Capture)),
        (
            "req_inject_begin",
            req(RequestBody::InjectBegin(InjectHeader {
                width: 640,
                height: 480,
                format: PixelFormat::Rgb8,
            })),
        ),
        (
            "req_inject_row",
            req(RequestBody::InjectRow(RowSegment {
                row: 3,
                offset: 100,
                pixels: Pixels(&row),
            })),
        ),
        ("req_inject_abort", req(RequestBody::InjectAbort)),
        ("req_get_stats", req(RequestBody::GetStats)),
        ("req_reset_stats", req(RequestBody::ResetStats)),
        (
            "req_set_config_stripe",
            req(RequestBody::SetConfig(Config {
                mode: threadcam_protocol::Mode::Stripe,
                ..Config::default()
            })),
        ),
        (
            "req_get_stripe_points",
            req(RequestBody::GetStripePoints {
                frame_id: 3,
                first: 1024,
            }),
        ),
        (
            "req_capture_with",
            req(RequestBody::CaptureWith(Config {
                mode: threadcam_protocol::Mode::Stripe,
                ..Config::default()
            })),
        ),
        (
            "req_inject_begin_with",
            req(RequestBody::InjectBeginWith(
                InjectHeader {
                    width: 640,
                    height: 480,
                    format: PixelFormat::Grey8,
                },
                Config::default(),
            )),
        ),
        (
            "req_get_features",
            req(RequestBody::GetFeatures { frame_id: 7 }),
        ),
        (
            "req_get_features_for",
            req(RequestBody::GetFeaturesFor { request_id: 9 }),
        ),
    ];
    let mut resp = |body: ResponseBody| {
        let n = encode_response(&Response { id: 42, body }, &mut buf).unwrap();
        buf[..n].to_vec()
    };
    out.push(("resp_config", resp(ResponseBody::Config(Config::default()))));
    out.push(("resp_stats", resp(ResponseBody::Stats(Stats::default()))));
    out.push((
        "resp_error",
        resp(ResponseBody::Error(DeviceError::RowOutOfOrder {
            expected_row: 1,
            expected_offset: 2,
            row: 3,
            offset: 4,
        })),
    ));
    out.push((
        "resp_link_error",
        resp(ResponseBody::LinkError(FrameError::Crc {
            received: 1,
            computed: 2,
        })),
    ));
    out.push(("resp_ack", resp(ResponseBody::Ack)));
    out.push((
        "resp_error_frame_size",
        resp(ResponseBody::Error(DeviceError::FrameSizeInvalid {
            width: 640,
            height: 480,
            problem: FrameSizeProblem::RoiOutside(Roi {
                x: 10,
                y: 20,
                width: 800,
                height: 600,
            }),
        })),
    ));
    out.push((
        "resp_stripe_points",
        resp(ResponseBody::StripePoints(threadcam_protocol::StripePage {
            frame_id: 3,
            first: 0,
            total: 2,
            points: [(17, 70_000), (18, 70_100)]
                .iter()
                .map(|&(x, y_q8)| threadcam_protocol::StripePoint {
                    x,
                    y_q8,
                    peak: 200,
                    width: 6,
                })
                .collect(),
        })),
    ));
    let good = out[1].1.clone();
    let mut bad_crc = good.clone();
    let k = bad_crc.len() - 2;
    bad_crc[k] ^= 0x10;
    out.push(("bad_crc", bad_crc));
    out.push(("truncated", good[..good.len() / 2].to_vec()));
    out.push((
        "garbage_then_frame",
        [&[0x31u8, 0x32, 0xff][..], &good].concat(),
    ));
    out.push(("empty_frames", vec![0, 0, 0, 0]));
    // Every seed gets a chunk-size prefix; vary it.
    out.into_iter()
        .enumerate()
        .map(|(i, (name, bytes))| (name, [&[[1u8, 7, 64, 255][i % 4]][..], &bytes].concat()))
        .collect()
}

#[test]
fn seed_corpus_is_current() {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../fuzz/corpus/decoder");
    let regenerate = std::env::var_os("REGENERATE").is_some();
    if regenerate {
        std::fs::create_dir_all(&dir).unwrap();
    }
    for (name, bytes) in seeds() {
        let path = dir.join(name);
        if regenerate {
            std::fs::write(&path, &bytes).unwrap();
        } else {
            let on_disk = std::fs::read(&path)
                .unwrap_or_else(|e| panic!("{}: {e} (REGENERATE=1 writes it)", path.display()));
            assert_eq!(
                on_disk, bytes,
                "{name} is stale: REGENERATE=1 rewrites the corpus"
            );
        }
    }
}
