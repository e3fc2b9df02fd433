//! Sending: a response encoded into the reply buffer (kept for a retry of the same
//! request id) and written to the link; a link error answered from its own small
//! buffer.

use super::*;

/// Largest encoded `LinkError` response: id, tag and error (postcard `MaxSize`), CRC,
/// COBS overhead and both delimiters.
pub(super) const LINK_ERROR_FRAME_LEN: usize = cobs_len(
    <u32 as MaxSize>::POSTCARD_MAX_SIZE + 1 + <FrameError as MaxSize>::POSTCARD_MAX_SIZE + CRC_LEN,
);

// Compile-time only: constant operands, overflow would fail the build.
#[allow(clippy::arithmetic_side_effects)]
pub(super) const fn cobs_len(n: usize) -> usize {
    // One overhead byte per 254 bytes started, plus the two delimiters.
    n + n / 254 + 1 + 2
}

impl<P: BorrowMut<DevicePipeline>> Core<P> {
    /// Encodes `body` under `id` into the reply buffer and sends it; features are
    /// encoded straight from `self.features`.
    pub(super) fn send<L: Write>(
        &mut self,
        id: u32,
        body: Answer,
        link: &mut L,
    ) -> Result<(), LinkFault<L::Error>> {
        let Core {
            features,
            tx,
            tx_len,
            pipeline,
            ..
        } = self;
        let frame_id = features.frame_id;
        let points = (*pipeline).borrow().stripe_points();
        let body = body.map(
            |FeaturesReady| &*features,
            |PageReady { first }| {
                let start = usize::from(first).min(points.len());
                let end = start.saturating_add(STRIPE_PAGE_LEN).min(points.len());
                StripePageRef {
                    frame_id,
                    first: u16::try_from(start).unwrap_or(u16::MAX),
                    total: u16::try_from(points.len()).unwrap_or(u16::MAX),
                    points: points.get(start..end).unwrap_or(&[]),
                }
            },
        );
        // Cannot fail: the buffer holds the largest response (MaxSize).
        *tx_len = encode_response(&Response { id, body }, tx).unwrap_or(0);
        self.flush(link)
    }

    pub(super) fn flush<L: Write>(&mut self, link: &mut L) -> Result<(), LinkFault<L::Error>> {
        let frame = self.tx.get(..self.tx_len).unwrap_or(&[]);
        link.write_all(frame).map_err(LinkFault)?;
        link.flush().map_err(LinkFault)
    }

    /// Sends a link error from its own small buffer, so that the stored reply survives
    /// and a retry of the last request still gets it instead of executing twice.
    pub(super) fn send_link_error<L: Write>(
        &mut self,
        id: u32,
        e: FrameError,
        link: &mut L,
    ) -> Result<(), LinkFault<L::Error>> {
        let mut buf = [0u8; LINK_ERROR_FRAME_LEN];
        let resp = Response {
            id,
            // `P` borrowed: the default `StripePage` would put an 8 KiB enum on the stack.
            body: ResponseBody::<&Features, StripePageRef<'_>>::LinkError(e),
        };
        let n = encode_response(&resp, &mut buf).unwrap_or(0);
        link.write_all(buf.get(..n).unwrap_or(&[]))
            .map_err(LinkFault)?;
        link.flush().map_err(LinkFault)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn link_error_buffer_holds_the_largest_link_error() {
        let worst = Response {
            id: u32::MAX,
            body: ResponseBody::<Features>::LinkError(FrameError::Crc {
                received: u32::MAX,
                computed: u32::MAX,
            }),
        };
        let mut buf = [0u8; LINK_ERROR_FRAME_LEN];
        assert!(encode_response(&worst, &mut buf).is_ok());
    }
}
