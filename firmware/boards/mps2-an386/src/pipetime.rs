//! The vision pipeline with a stopwatch, from outside the firmware crate.
//!
//! The `Device` reaches its pipeline only through `BorrowMut<DevicePipeline>`, right
//! before each `begin`, `push_row` and `finish`. [`TimedPipeline`] notes the time at
//! the end of each `borrow_mut` (just before the call) and [`crate::timed::TimedLink`]
//! at the start of the first `write` of the answer (just after the call, its answer
//! encoded). So, for the requests of an injection:
//!
//! ```text
//!  InjectRow (row done):  ..copy, statistics │borrow_mut│ push_row, RowAck encoded │write│
//!  InjectRow (last row):  ..copy, statistics │borrow_mut│ push_row, accumulator.finish
//!                                            │borrow_mut│ finish, Features encoded │write│
//! ```
//!
//! Each `InjectRow` interval is the pipeline's `push_row` plus a constant tail (the
//! return, the `RowAck` encoding, the call of `write`); the tail alone is what a
//! row outside the ROI costs (its `push_row` returns at once), the shortest interval
//! of a frame with such rows. The interval of the last row ends at the `finish`
//! borrow: `push_row` and the accumulator's `finish`, without an answer.
//!
//! Requests are told apart by their length (the link notes each request's length at
//! its delimiter, [`request`]): a borrow during a request longer than
//! [`ROW_REQUEST_MIN_BYTES`] is an `InjectRow`'s; the first borrow of a shorter
//! request (`InjectBegin`, `Capture`) starts a frame. Sensor rows are not timed.
//!
//! Single-core, and only the main loop (never an interrupt handler) calls in here:
//! the state is a `Cell` in a critical-section mutex, copied in and out.

use crate::clock;
use core::borrow::{Borrow, BorrowMut};
use core::cell::Cell;
use cortex_m::interrupt::{self, Mutex};
use threadcam_firmware::device::DevicePipeline;

/// Requests longer than this (frame bytes, without delimiters) are `InjectRow`s of a
/// row this wide or wider; shorter ones are `InjectBegin`, `Capture` and the like.
pub const ROW_REQUEST_MIN_BYTES: usize = 64;

/// The timed intervals of one injected frame, SysTick ticks.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct FrameTimes {
    /// Frames started (by a short request's borrow) since boot: tells reports apart.
    pub frame: u32,
    /// `InjectRow`s whose interval ended at the answer's `write` (every row but the
    /// last).
    pub rows: u32,
    /// Their intervals, summed.
    pub row_ticks: u64,
    /// The shortest and longest of them.
    pub min_row_ticks: u64,
    /// The longest.
    pub max_row_ticks: u64,
    /// The last row's interval (ends at the `finish` borrow: no answer in it).
    pub last_row_ticks: u64,
    /// `finish` and the encoding of the `Features` answer.
    pub finish_ticks: u64,
}

#[derive(Clone, Copy, Debug, Default)]
enum Open {
    #[default]
    None,
    Row(u64),
    Finish(u64),
}

#[derive(Clone, Copy, Debug, Default)]
struct State {
    request_len: usize,
    borrows: u32,
    open: Open,
    frame: FrameTimes,
    last: FrameTimes,
}

const ZERO: FrameTimes = FrameTimes {
    frame: 0,
    rows: 0,
    row_ticks: 0,
    min_row_ticks: 0,
    max_row_ticks: 0,
    last_row_ticks: 0,
    finish_ticks: 0,
};

static STATE: Mutex<Cell<State>> = Mutex::new(Cell::new(State {
    request_len: 0,
    borrows: 0,
    open: Open::None,
    frame: ZERO,
    last: ZERO,
}));

fn update(f: impl FnOnce(&mut State)) {
    interrupt::free(|cs| {
        let cell = STATE.borrow(cs);
        let mut s = cell.get();
        f(&mut s);
        cell.set(s);
    });
}

/// A request frame of `len` bytes has been received (called at its delimiter).
pub fn request(len: usize) {
    update(|s| {
        s.request_len = len;
        s.borrows = 0;
        s.open = Open::None;
    });
}

/// The first `write` of an answer: closes the open interval (called first thing).
pub fn reply() {
    let now = clock::now();
    update(|s| close(s, now, true));
}

fn close(s: &mut State, now: u64, answered: bool) {
    match core::mem::take(&mut s.open) {
        Open::None => {}
        Open::Row(t0) => {
            let d = now.saturating_sub(t0);
            let f = &mut s.frame;
            if answered {
                f.min_row_ticks = if f.rows == 0 {
                    d
                } else {
                    f.min_row_ticks.min(d)
                };
                f.max_row_ticks = f.max_row_ticks.max(d);
                f.rows = f.rows.saturating_add(1);
                f.row_ticks = f.row_ticks.saturating_add(d);
            } else {
                f.last_row_ticks = d;
            }
        }
        Open::Finish(t0) => {
            s.frame.finish_ticks = now.saturating_sub(t0);
            s.last = s.frame;
        }
    }
}

/// The intervals of the last frame injected to its end.
pub fn last_frame() -> FrameTimes {
    interrupt::free(|cs| STATE.borrow(cs).get().last)
}

/// The device's pipeline (in a `'static`), timed at every borrow.
pub struct TimedPipeline(&'static mut DevicePipeline);

impl TimedPipeline {
    /// Times `pipeline`.
    pub fn new(pipeline: &'static mut DevicePipeline) -> TimedPipeline {
        TimedPipeline(pipeline)
    }
}

impl Borrow<DevicePipeline> for TimedPipeline {
    fn borrow(&self) -> &DevicePipeline {
        self.0
    }
}

impl BorrowMut<DevicePipeline> for TimedPipeline {
    fn borrow_mut(&mut self) -> &mut DevicePipeline {
        // The interval starts here; the bookkeeping after it is the same for every
        // row, so it is part of the constant tail.
        let now = clock::now();
        update(|s| {
            close(s, now, false);
            s.borrows = s.borrows.saturating_add(1);
            if s.request_len > ROW_REQUEST_MIN_BYTES {
                s.open = match s.borrows {
                    1 => Open::Row(now),
                    2 => Open::Finish(now),
                    _ => Open::None,
                };
            } else if s.borrows == 1 {
                s.frame = FrameTimes {
                    frame: s.frame.frame.wrapping_add(1),
                    ..FrameTimes::default()
                };
            }
        });
        self.0
    }
}
