//! Framing: `0x00 COBS(postcard(message) ‖ CRC-32 LE) 0x00`, and the streaming decoder.
//!
//! The leading delimiter ends whatever garbage preceded the frame on the line, so a
//! frame sent after noise is not lost with it; a receiver treats the empty frame
//! between two delimiters as a resync byte.
//!
//! Invariants of [`FrameDecoder`]: it never holds more than `N` bytes; every byte it is
//! given is consumed exactly once; after any error it is back at the start of a frame
//! boundary search, so the next `0x00` resynchronises it. Every dropped frame is
//! counted in its [`LinkCounters`] by kind.

use crate::error::FrameError;
pub use crate::error::LinkCounters;
use crate::message::{Request, RequestBody, Response, ResponseBody};
use postcard::experimental::max_size::MaxSize;
use postcard::ser_flavors::{Cobs, Slice, crc::CrcModifier};
use serde::{Deserialize, Serialize};

/// CRC-32/ISO-HDLC (the zlib / Ethernet CRC).
pub const CRC32: crc::Crc<u32> = crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC);

/// Bytes of the CRC trailer.
pub const CRC_LEN: usize = 4;

const fn max(a: usize, b: usize) -> usize {
    if a > b { a } else { b }
}

/// Largest postcard encoding of any message, either direction, bytes.
pub const MAX_PAYLOAD_LEN: usize = max(
    <Request<'static> as MaxSize>::POSTCARD_MAX_SIZE,
    <Response<crate::Features> as MaxSize>::POSTCARD_MAX_SIZE,
);

/// Largest decoded frame: payload plus CRC, bytes.
pub const MAX_FRAME_LEN: usize = MAX_PAYLOAD_LEN + CRC_LEN;

/// Largest frame on the wire: COBS overhead and both `0x00` delimiters included,
/// bytes. Receive and transmit buffers are this long.
pub const MAX_ENCODED_FRAME_LEN: usize = cobs::max_encoding_length(MAX_FRAME_LEN) + 2;

// A frame holds a full row segment, and the largest message (a Features reply with
// every line and tooth) stays within the 16 KiB the device budgets for each of its
// receive and reply buffers.
const _: () = assert!(MAX_PAYLOAD_LEN >= crate::message::MAX_ROW_SEGMENT_BYTES);
const _: () = assert!(MAX_ENCODED_FRAME_LEN <= 16 * 1024);
// A stripe page is never what sizes the buffers (features::STRIPE_PAGE_LEN).
const _: () = assert!(
    <crate::StripePage as MaxSize>::POSTCARD_MAX_SIZE
        <= <crate::Features as MaxSize>::POSTCARD_MAX_SIZE
);

/// The output buffer is too small for the message (cannot happen with a buffer of
/// [`MAX_ENCODED_FRAME_LEN`] bytes and a valid message).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BufferTooSmall;

impl core::fmt::Display for BufferTooSmall {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str("output buffer too small for the frame")
    }
}

impl core::error::Error for BufferTooSmall {}

fn encode<T: Serialize>(msg: &T, out: &mut [u8]) -> Result<usize, BufferTooSmall> {
    let (lead, body) = out.split_first_mut().ok_or(BufferTooSmall)?;
    *lead = 0;
    let cobs = Cobs::try_new(Slice::new(body)).map_err(|_| BufferTooSmall)?;
    let flavor = CrcModifier::new(cobs, CRC32.digest());
    postcard::serialize_with_flavor(msg, flavor)
        .map(|frame: &mut [u8]| frame.len().saturating_add(1))
        .map_err(|_| BufferTooSmall)
}

/// Encodes `req` as one complete frame, both delimiters included, into `out`; returns the
/// frame's length.
pub fn encode_request(req: &Request<'_>, out: &mut [u8]) -> Result<usize, BufferTooSmall> {
    encode(req, out)
}

/// Encodes `resp` as one complete frame, both delimiters included, into `out`; returns the
/// frame's length.
/// `resp` may hold its features by value or by reference (same bytes).
pub fn encode_response<F: Serialize, P: Serialize>(
    resp: &Response<F, P>,
    out: &mut [u8],
) -> Result<usize, BufferTooSmall> {
    encode(resp, out)
}

/// Reads the id and the variant tag in front of a message, so that a frame with an
/// unknown variant is told apart from a malformed one (and its id is known).
fn peek_id_and_tag(payload: &[u8]) -> Result<(u32, u32), FrameError> {
    let (id, rest) =
        postcard::take_from_bytes::<u32>(payload).map_err(|_| FrameError::Malformed)?;
    let (tag, _) = postcard::take_from_bytes::<u32>(rest).map_err(|_| FrameError::Malformed)?;
    Ok((id, tag))
}

fn decode_exact<'a, T: Deserialize<'a>>(payload: &'a [u8], variants: u32) -> Result<T, FrameError> {
    let (_, tag) = peek_id_and_tag(payload)?;
    if tag >= variants {
        return Err(FrameError::UnknownVariant { variant: tag });
    }
    match postcard::take_from_bytes::<T>(payload) {
        Ok((msg, [])) => Ok(msg),
        _ => Err(FrameError::Malformed),
    }
}

/// Decodes a request from a payload returned by [`FrameDecoder::feed`]. The request
/// borrows row pixels from `payload`.
pub fn decode_request(payload: &[u8]) -> Result<Request<'_>, FrameError> {
    decode_exact(payload, RequestBody::VARIANTS)
}

/// Decodes a response from a payload returned by [`FrameDecoder::feed`].
pub fn decode_response(payload: &[u8]) -> Result<Response, FrameError> {
    decode_exact(payload, ResponseBody::<crate::Features>::VARIANTS)
}

/// The request id of a payload whose message could not be decoded, when at least the
/// id is readable.
pub fn peek_id(payload: &[u8]) -> Option<u32> {
    postcard::take_from_bytes::<u32>(payload)
        .ok()
        .map(|(id, _)| id)
}

/// What one call of [`FrameDecoder::feed`] produced.
#[derive(Debug, PartialEq, Eq)]
pub enum FeedResult<'b> {
    /// All input consumed, no frame complete yet.
    Consumed,
    /// A frame completed and its CRC matched; [`FrameDecoder::payload`] holds it
    /// (CRC stripped) until the next call. `rest` is the unconsumed input.
    Frame {
        /// Input not yet consumed.
        rest: &'b [u8],
    },
    /// A frame was dropped (and counted). `rest` is the unconsumed input.
    Error {
        /// Why.
        error: FrameError,
        /// Input not yet consumed.
        rest: &'b [u8],
    },
}

/// Streaming frame decoder with an `N`-byte buffer (use [`MAX_ENCODED_FRAME_LEN`]).
/// Takes input in chunks of any size.
pub struct FrameDecoder<const N: usize> {
    buf: [u8; N],
    len: usize,
    /// Length of the payload of the last good frame (at the start of `buf`).
    payload_len: usize,
    /// Bytes seen since the buffer overflowed, until the next delimiter.
    overflow: Option<usize>,
    counters: LinkCounters,
}

impl<const N: usize> Default for FrameDecoder<N> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const N: usize> FrameDecoder<N> {
    /// An empty decoder.
    pub const fn new() -> Self {
        FrameDecoder {
            buf: [0; N],
            len: 0,
            payload_len: 0,
            overflow: None,
            counters: LinkCounters {
                frames_ok: 0,
                crc: 0,
                too_long: 0,
                cobs: 0,
                too_short: 0,
                malformed: 0,
                unknown_variant: 0,
            },
        }
    }

    /// Counters of frames accepted and dropped so far. Message-level errors found
    /// after [`FeedResult::Frame`] (malformed, unknown variant) are added with
    /// [`FrameDecoder::record`].
    pub fn counters(&self) -> &LinkCounters {
        &self.counters
    }

    /// Mutable counters (to reset them).
    pub fn counters_mut(&mut self) -> &mut LinkCounters {
        &mut self.counters
    }

    /// Counts a message-level error of a frame this decoder passed on as good: the
    /// frame moves from `frames_ok` to the error's kind.
    pub fn record(&mut self, e: &FrameError) {
        self.counters.frames_ok = self.counters.frames_ok.saturating_sub(1);
        self.counters.record(e);
    }

    /// The payload of the frame the last [`FeedResult::Frame`] announced (empty
    /// otherwise). Borrowing it shared leaves [`FrameDecoder::counters`] readable.
    pub fn payload(&self) -> &[u8] {
        self.buf.get(..self.payload_len).unwrap_or(&[])
    }

    /// Whether part of a frame is buffered (bytes since the last delimiter).
    pub fn in_frame(&self) -> bool {
        self.len > 0 || self.overflow.is_some()
    }

    /// Drops any partial frame (e.g. after a link reset); not counted as an error.
    pub fn reset(&mut self) {
        self.len = 0;
        self.overflow = None;
    }

    /// Consumes input up to and including the next delimiter that ends a non-empty
    /// frame (or all of it). Empty frames (consecutive delimiters) are resync bytes,
    /// skipped without a count.
    pub fn feed<'b>(&mut self, mut input: &'b [u8]) -> FeedResult<'b> {
        loop {
            let Some(pos) = input.iter().position(|&b| b == 0) else {
                self.take(input);
                return FeedResult::Consumed;
            };
            let (body, rest) = input.split_at(pos);
            self.take(body);
            input = rest.get(1..).unwrap_or(&[]);
            match self.finish() {
                Ok(None) => continue,
                Ok(Some(len)) => {
                    self.payload_len = len;
                    return FeedResult::Frame { rest: input };
                }
                Err(error) => {
                    self.counters.record(&error);
                    return FeedResult::Error { error, rest: input };
                }
            }
        }
    }

    fn take(&mut self, bytes: &[u8]) {
        if let Some(seen) = &mut self.overflow {
            *seen = seen.saturating_add(bytes.len());
            return;
        }
        let end = self.len.saturating_add(bytes.len());
        match self.buf.get_mut(self.len..end) {
            Some(dst) => {
                dst.copy_from_slice(bytes);
                self.len = end;
            }
            None => {
                self.overflow = Some(end);
                self.len = 0;
            }
        }
    }

    /// Closes the current frame at a delimiter: `Ok(None)` for an empty one,
    /// `Ok(Some(payload_len))` for a good one (payload at the start of `buf`).
    fn finish(&mut self) -> Result<Option<usize>, FrameError> {
        let len = core::mem::take(&mut self.len);
        self.payload_len = 0;
        if let Some(seen) = self.overflow.take() {
            return Err(FrameError::TooLong {
                len: u32::try_from(seen).unwrap_or(u32::MAX),
                max: u32::try_from(N).unwrap_or(u32::MAX),
            });
        }
        if len == 0 {
            return Ok(None);
        }
        let raw = self.buf.get_mut(..len).ok_or(FrameError::Cobs)?;
        let decoded = cobs::decode_in_place(raw).map_err(|_| FrameError::Cobs)?;
        let Some(payload_len) = decoded.checked_sub(CRC_LEN).filter(|&n| n > 0) else {
            return Err(FrameError::TooShort {
                len: u32::try_from(decoded).unwrap_or(u32::MAX),
            });
        };
        let (payload, crc) = self
            .buf
            .get(..decoded)
            .ok_or(FrameError::Cobs)?
            .split_at(payload_len);
        let mut received = [0u8; CRC_LEN];
        received.copy_from_slice(crc);
        let received = u32::from_le_bytes(received);
        let computed = CRC32.checksum(payload);
        if received != computed {
            return Err(FrameError::Crc { received, computed });
        }
        self.counters.record_ok();
        Ok(Some(payload_len))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;
    use crate::message::{Pixels, RowSegment};

    type Dec = FrameDecoder<MAX_ENCODED_FRAME_LEN>;

    fn frame(req: &Request<'_>) -> Vec<u8> {
        let mut out = vec![0u8; MAX_ENCODED_FRAME_LEN];
        let n = encode_request(req, &mut out).unwrap();
        out.truncate(n);
        out
    }

    /// Feeds `input` in chunks of `chunk` bytes; collects decoded requests' ids and
    /// errors.
    fn run(dec: &mut Dec, input: &[u8], chunk: usize) -> (Vec<u32>, Vec<FrameError>) {
        let (mut ids, mut errs) = (vec![], vec![]);
        for piece in input.chunks(chunk.max(1)) {
            let mut rest = piece;
            loop {
                match dec.feed(rest) {
                    FeedResult::Consumed => break,
                    FeedResult::Frame { rest: r } => {
                        let decoded = decode_request(dec.payload()).map(|req| req.id);
                        rest = r;
                        match decoded {
                            Ok(id) => ids.push(id),
                            Err(e) => {
                                dec.record(&e);
                                errs.push(e);
                            }
                        }
                    }
                    FeedResult::Error { error, rest: r } => {
                        errs.push(error);
                        rest = r;
                    }
                }
            }
        }
        (ids, errs)
    }

    #[test]
    fn max_sizes_are_consistent() {
        let px = [0u8; crate::message::MAX_ROW_SEGMENT_BYTES];
        let req = Request {
            id: u32::MAX,
            body: RequestBody::InjectRow(RowSegment {
                row: u16::MAX,
                offset: u16::MAX,
                pixels: Pixels(&px),
            }),
        };
        let f = frame(&req);
        assert!(f.len() <= MAX_ENCODED_FRAME_LEN);
    }

    #[test]
    fn frame_has_no_zero_but_the_delimiter() {
        let cfg = Config::default();
        let f = frame(&Request {
            id: 0x100,
            body: RequestBody::SetConfig(cfg),
        });
        assert_eq!(f.first(), Some(&0));
        assert_eq!(f.last(), Some(&0));
        assert!(!f[1..f.len() - 1].contains(&0));
    }

    #[test]
    fn resynchronises_after_garbage_in_any_chunking() {
        let mut input = vec![0x55, 0x13, 0xff, 0x00, 0x01];
        input.extend(frame(&Request {
            id: 7,
            body: RequestBody::GetStats,
        }));
        input.extend([0xde, 0xad]);
        input.extend(frame(&Request {
            id: 8,
            body: RequestBody::Capture,
        }));
        for chunk in [1, 2, 3, 7, 64, 10_000] {
            let mut dec = Dec::new();
            let (ids, errs) = run(&mut dec, &input, chunk);
            // [55 13 ff], [01] and [de ad] are bad frames; the leading delimiter of
            // each real frame cuts the garbage off, so both real frames survive.
            assert_eq!(ids, vec![7, 8], "chunk {chunk}");
            assert_eq!(errs.len(), 3, "chunk {chunk}: {errs:?}");
            assert_eq!(dec.counters().frames_ok, 2);
            assert_eq!(dec.counters().errors(), 3);
        }
    }

    #[test]
    fn bad_crc_is_reported_with_both_values() {
        let req = Request {
            id: 3,
            body: RequestBody::GetConfig,
        };
        let mut payload = postcard::to_slice(&req, &mut [0u8; 64]).unwrap().to_vec();
        let good = CRC32.checksum(&payload);
        payload.extend((good ^ 1).to_le_bytes());
        let mut enc = vec![0u8; 80];
        let n = cobs::encode(&payload, &mut enc);
        enc.truncate(n);
        enc.push(0);
        let mut dec = Dec::new();
        let (ids, errs) = run(&mut dec, &enc, 5);
        assert!(ids.is_empty());
        assert_eq!(
            errs,
            vec![FrameError::Crc {
                received: good ^ 1,
                computed: good
            }]
        );
        assert_eq!(dec.counters().crc, 1);
    }

    #[test]
    fn oversize_frame_is_dropped_and_the_next_one_decodes() {
        let mut input = vec![0x42; MAX_ENCODED_FRAME_LEN + 10];
        input.push(0);
        input.extend(frame(&Request {
            id: 9,
            body: RequestBody::GetStats,
        }));
        let mut dec = Dec::new();
        let (ids, errs) = run(&mut dec, &input, 1000);
        assert_eq!(ids, vec![9]);
        assert_eq!(
            errs,
            vec![FrameError::TooLong {
                len: (MAX_ENCODED_FRAME_LEN + 10) as u32,
                max: MAX_ENCODED_FRAME_LEN as u32
            }]
        );
        assert_eq!(dec.counters().too_long, 1);
    }

    fn frame_of_payload(payload: &[u8]) -> Vec<u8> {
        let mut p = payload.to_vec();
        p.extend(CRC32.checksum(payload).to_le_bytes());
        let mut enc = vec![0u8; p.len() + 8];
        let n = cobs::encode(&p, &mut enc);
        enc.truncate(n);
        enc.push(0);
        enc
    }

    #[test]
    fn unknown_variant_malformed_and_short_frames_are_told_apart() {
        let mut dec = Dec::new();
        // id 5, tag 200: a newer peer's request.
        let (_, errs) = run(&mut dec, &frame_of_payload(&[5, 200, 1]), 4);
        assert_eq!(errs, vec![FrameError::UnknownVariant { variant: 200 }]);
        // id 5, SetConfig with its body cut off.
        let (_, errs) = run(&mut dec, &frame_of_payload(&[5, 2, 1]), 4);
        assert_eq!(errs, vec![FrameError::Malformed]);
        // Trailing bytes after a complete GetStats.
        let (_, errs) = run(&mut dec, &frame_of_payload(&[5, 7, 9]), 4);
        assert_eq!(errs, vec![FrameError::Malformed]);
        // Two bytes: shorter than a CRC.
        let (_, errs) = run(&mut dec, &[0x03, 0x11, 0x22, 0x00], 4);
        assert_eq!(errs, vec![FrameError::TooShort { len: 2 }]);
        let c = dec.counters();
        assert_eq!(
            (c.unknown_variant, c.malformed, c.too_short, c.frames_ok),
            (1, 2, 1, 0)
        );
    }

    #[test]
    fn features_by_reference_encode_like_features_by_value() {
        let f = crate::Features {
            stripe: crate::StripeSummary::ZERO,
            mode: crate::Mode::Stripe,
            frame_id: 7,
            source: crate::FrameSource::Injected,
            width: 10,
            height: 20,
            roi: crate::Roi {
                x: 1,
                y: 2,
                width: 3,
                height: 4,
            },
            stats: crate::FrameStats {
                pixels: 12,
                min: 1,
                max: 200,
                mean_q8: 300,
                otsu_threshold: 99,
                histogram: [5; crate::features::HISTOGRAM_BINS],
            },
            threshold: 99,
            vision: crate::Vision::default(),
        };
        let (mut a, mut b) = (
            vec![0u8; MAX_ENCODED_FRAME_LEN],
            vec![0u8; MAX_ENCODED_FRAME_LEN],
        );
        let by_value: Response = Response {
            id: 9,
            body: ResponseBody::Features(f.clone()),
        };
        let by_ref: Response<&crate::Features> = Response {
            id: 9,
            body: ResponseBody::Features(&f),
        };
        let na = encode_response(&by_value, &mut a).unwrap();
        let nb = encode_response(&by_ref, &mut b).unwrap();
        assert_eq!(a[..na], b[..nb]);
    }

    #[test]
    fn variant_counts_match_the_enums() {
        // The last variant's tag is VARIANTS - 1.
        let mut buf = [0u8; 16];
        let last = RequestBody::GetFeaturesFor { request_id: 1 };
        let p = postcard::to_slice(&last, &mut buf).unwrap();
        assert_eq!(u32::from(p[0]) + 1, RequestBody::VARIANTS);
        let p = postcard::to_slice(
            &ResponseBody::<crate::Features>::StripePoints(crate::StripePage {
                frame_id: 1,
                first: 0,
                total: 0,
                points: heapless::Vec::new(),
            }),
            &mut buf,
        )
        .unwrap();
        assert_eq!(
            u32::from(p[0]) + 1,
            ResponseBody::<crate::Features>::VARIANTS
        );
    }
}
