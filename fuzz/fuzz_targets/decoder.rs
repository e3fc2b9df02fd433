//! The streaming frame decoder and both message decoders on arbitrary bytes, fed in
//! chunks whose sizes come from the input too. Invariants checked: no panic; every
//! frame the decoder reports is counted exactly once; a decoded request or response
//! re-encodes to a frame that decodes to the same message.
#![no_main]

use libfuzzer_sys::fuzz_target;
use threadcam_protocol::frame::{FeedResult, FrameDecoder};
use threadcam_protocol::message::{Request, Response};
use threadcam_protocol::{
    MAX_ENCODED_FRAME_LEN, decode_request, decode_response, encode_request, encode_response,
};

fn reencode_request(req: &Request<'_>) {
    let mut buf = vec![0u8; MAX_ENCODED_FRAME_LEN];
    let n = encode_request(req, &mut buf).expect("a decoded request fits a frame");
    let mut dec = Box::new(FrameDecoder::<MAX_ENCODED_FRAME_LEN>::new());
    assert!(matches!(dec.feed(&buf[..n]), FeedResult::Frame { .. }));
    assert_eq!(decode_request(dec.payload()).as_ref(), Ok(req));
}

fn reencode_response(resp: &Response) {
    let mut buf = vec![0u8; MAX_ENCODED_FRAME_LEN];
    let n = encode_response(resp, &mut buf).expect("a decoded response fits a frame");
    let mut dec = Box::new(FrameDecoder::<MAX_ENCODED_FRAME_LEN>::new());
    assert!(matches!(dec.feed(&buf[..n]), FeedResult::Frame { .. }));
    assert_eq!(decode_response(dec.payload()).as_ref(), Ok(resp));
}

fuzz_target!(|data: &[u8]| {
    let Some((&chunk, data)) = data.split_first() else {
        return;
    };
    let chunk = usize::from(chunk).max(1);
    let mut dec = Box::new(FrameDecoder::<MAX_ENCODED_FRAME_LEN>::new());
    let mut frames = 0u32;
    for piece in data.chunks(chunk) {
        let mut input = piece;
        loop {
            match dec.feed(input) {
                FeedResult::Consumed => break,
                FeedResult::Error { rest, .. } => {
                    frames += 1;
                    input = rest;
                }
                FeedResult::Frame { rest } => {
                    frames += 1;
                    input = rest;
                    let payload = dec.payload().to_vec();
                    match decode_request(&payload) {
                        Ok(req) => reencode_request(&req),
                        Err(e) => dec.record(&e),
                    }
                    if let Ok(resp) = decode_response(&payload) {
                        reencode_response(&resp);
                    }
                }
            }
        }
    }
    let c = dec.counters();
    assert_eq!(c.frames_ok + c.errors(), frames);
});
