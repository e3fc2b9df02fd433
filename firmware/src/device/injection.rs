//! Injected frames: `InjectBegin`, the `InjectRow` segments checked whole before a
//! byte is written, and the abandonment of a frame its host left (a `Hello`, or
//! [`INJECT_IDLE_TIMEOUT_MS`] without a request for it).

use super::*;

/// An injected frame being received.
#[derive(Clone, Copy, Debug)]
pub(super) struct Injection {
    pub(super) header: InjectHeader,
    pub(super) frame_id: u32,
    /// The id of the `InjectBegin` / `InjectBeginWith` that opened the frame.
    pub(super) request_id: u32,
    pub(super) next_row: u16,
    pub(super) next_offset: u16,
    /// [`Clock::now_ms`] when the host last sent a request for this frame.
    pub(super) touched_ms: u32,
}

impl<P: BorrowMut<DevicePipeline>> Core<P> {
    /// Abandons the open injected frame if the host has been silent about it for
    /// [`INJECT_IDLE_TIMEOUT_MS`].
    pub(super) fn expire_injection(&mut self) {
        if let Some(inj) = self.injection
            && self.now_ms.wrapping_sub(inj.touched_ms) > INJECT_IDLE_TIMEOUT_MS
        {
            self.abandon_injection();
        }
    }

    /// Drops the open injected frame, if any, and counts it.
    pub(super) fn abandon_injection(&mut self) {
        if self.injection.take().is_some() {
            self.count_abandoned();
        }
    }

    pub(super) fn count_abandoned(&mut self) {
        self.stats.injections_abandoned = self.stats.injections_abandoned.saturating_add(1);
    }

    pub(super) fn inject_begin(
        &mut self,
        request_id: u32,
        header: InjectHeader,
        config: Config,
    ) -> Answer {
        let InjectHeader { width, height, .. } = header;
        let refuse = |problem| {
            ResponseBody::Error(DeviceError::FrameSizeInvalid {
                width,
                height,
                problem,
            })
        };
        if width == 0 || height == 0 {
            return refuse(FrameSizeProblem::Empty);
        }
        if usize::from(width) > MAX_FRAME_WIDTH || usize::from(height) > MAX_FRAME_HEIGHT {
            return refuse(FrameSizeProblem::TooLarge {
                max_width: u16::try_from(MAX_FRAME_WIDTH).unwrap_or(u16::MAX),
                max_height: u16::try_from(MAX_FRAME_HEIGHT).unwrap_or(u16::MAX),
            });
        }
        let roi = match (Self::roi_for(&config, width, height), config.roi) {
            (Some(roi), _) => roi,
            (None, Some(wanted)) => return refuse(FrameSizeProblem::RoiOutside(wanted)),
            // `roi_for` gives the whole frame when no ROI is set.
            (None, None) => return refuse(FrameSizeProblem::Empty),
        };
        self.abandon_injection();
        let frame_id = self.next_frame_id();
        // The id is taken now: abandoned, it is not given to another frame.
        self.frame_counter = frame_id;
        self.start_frame(roi, config);
        self.injection = Some(Injection {
            header,
            frame_id,
            request_id,
            next_row: 0,
            next_offset: 0,
            touched_ms: self.now_ms,
        });
        ResponseBody::InjectReady { frame_id }
    }

    pub(super) fn inject_row(&mut self, segment: RowSegment<'_>) -> Answer {
        let Some(mut inj) = self.injection else {
            return ResponseBody::Error(DeviceError::NotInjecting);
        };
        let RowSegment {
            row,
            offset,
            pixels,
        } = segment;
        if row != inj.next_row || offset != inj.next_offset {
            return ResponseBody::Error(DeviceError::RowOutOfOrder {
                expected_row: inj.next_row,
                expected_offset: inj.next_offset,
                row,
                offset,
            });
        }
        let bpp = inj.header.format.bytes_per_pixel();
        let bytes = pixels.0;
        let npx = bytes.len().checked_div(bpp).unwrap_or(0);
        let start = usize::from(offset);
        let end = start.saturating_add(npx);
        let valid = !bytes.is_empty()
            && bytes.len() <= MAX_ROW_SEGMENT_BYTES
            && bytes.len().checked_rem(bpp) == Some(0)
            && end <= usize::from(inj.header.width);
        let dst = match self.row.get_mut(start..end) {
            Some(dst) if valid => dst,
            _ => return ResponseBody::Error(DeviceError::RowSegmentInvalid { row }),
        };
        match inj.header.format {
            PixelFormat::Grey8 => dst.copy_from_slice(bytes),
            PixelFormat::Rgb8 => {
                for (g, rgb) in dst.iter_mut().zip(bytes.chunks_exact(3)) {
                    *g = crate::vision::grey::rgb_to_grey(rgb);
                }
            }
        }
        if end < usize::from(inj.header.width) {
            // `end < width <= u16::MAX`.
            inj.next_offset = u16::try_from(end).unwrap_or(u16::MAX);
            self.injection = Some(inj);
            return ResponseBody::RowAck {
                next_row: inj.next_row,
                next_offset: inj.next_offset,
            };
        }
        let full_row = self.row.get(..usize::from(inj.header.width)).unwrap_or(&[]);
        self.accumulator.push_row(row, full_row);
        self.pipeline.borrow_mut().push_row(row, full_row);
        inj.next_row = row.saturating_add(1);
        inj.next_offset = 0;
        if inj.next_row < inj.header.height {
            self.injection = Some(inj);
            return ResponseBody::RowAck {
                next_row: inj.next_row,
                next_offset: 0,
            };
        }
        self.injection = None;
        self.stats.frames_injected = self.stats.frames_injected.saturating_add(1);
        // The id announced in InjectReady; a sensor capture cannot intervene.
        self.frame_counter = inj.frame_id.wrapping_sub(1);
        self.finish_frame(
            Source::Injected,
            inj.header.width,
            inj.header.height,
            Some(inj.request_id),
        )
    }
}
