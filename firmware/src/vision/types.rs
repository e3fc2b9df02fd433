//! The types the pipeline's stages hand each other (DESIGN pipeline steps 4-6): the
//! edge point the edge stage makes and the labeller connects, the component the
//! labeller closes and the teeth stage filters and unites, and the class ids that
//! say which flank or flat a point belongs to. Upstream of every stage, so that no
//! stage takes its input type from the stage that consumes it.
//!
//! ```text
//! edges ──EdgePoint──► components ──Component (Moments)──► teeth
//! ```
//!
//! Units: `col`, rows and bounding boxes are integer pixels `< MAX_COORD`;
//! sub-pixel positions are 1/256 px (`_q8`) `< MAX_COORD_Q8`.

use super::moments::Moments;

/// Exclusive bound of columns and rows, px (2^13 = 8192, room for the 5480 x 3648
/// sensor). It bounds the accumulators (module docs).
pub const MAX_COORD: u16 = 1 << 13;

/// Exclusive bound of the sub-pixel coordinates, 1/256 px.
pub const MAX_COORD_Q8: u32 = (MAX_COORD as u32) << 8;

/// Classes per axis direction (four flanks, two flats; [`edges`](super::edges)
/// module docs, "Classes").
pub const KINDS: u8 = 6;

/// Kind of the flat (crest or root) of the upper profile.
pub const UPPER_FLAT: u8 = 4;

/// Kind of the flat (crest or root) of the lower profile.
pub const LOWER_FLAT: u8 = 5;

/// Class id of `kind` for axis `axis` (0 horizontal, 1 vertical).
pub const fn class_id(axis: u8, kind: u8) -> u8 {
    axis.wrapping_mul(KINDS).wrapping_add(kind)
}

/// One edge point, as produced by the edge detector for a row.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct EdgePoint {
    /// Integer column, px: connectivity and bounding box use it.
    pub col: u16,
    /// Sub-pixel x, 1/256 px (normally within a pixel of `col * 256 + 128`).
    pub x_q8: u32,
    /// Sub-pixel y, 1/256 px (normally within a pixel of `row * 256 + 128`).
    pub y_q8: u32,
    /// Weight of the point in the moments (1 for unweighted moments).
    pub weight: u16,
    /// Edge class (e.g. which flank direction): points of different classes are
    /// never connected, so one labeller serves every class.
    pub class: u8,
}

impl EdgePoint {
    /// An unweighted point of class 0 at the centre of pixel (`col`, `row`).
    pub fn at_pixel(col: u16, row: u16) -> Self {
        EdgePoint {
            col,
            x_q8: (u32::from(col) << 8) | 128,
            y_q8: (u32::from(row) << 8) | 128,
            weight: 1,
            class: 0,
        }
    }
}

/// A connected component of edge points.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Component {
    /// Smallest row, px.
    pub min_row: u16,
    /// Smallest column, px.
    pub min_col: u16,
    /// Largest row, px (inclusive).
    pub max_row: u16,
    /// Largest column, px (inclusive).
    pub max_col: u16,
    /// Exact moments of its points.
    pub moments: Moments,
    /// Set when a capacity overflow may have cut points off this component or split
    /// it (see the module docs); clear means exact.
    pub incomplete: bool,
    /// The class of its points.
    pub class: u8,
    /// This is one piece of a larger connected component, cut every
    /// `chunk_points` points (see [`Labeller::set_chunk_points`](super::components::Labeller::set_chunk_points)).
    pub split: bool,
}

impl Component {
    /// All zero bits: storage only (in a `static` it needs no flash image), not a
    /// valid empty component.
    pub const ZERO: Component = Component {
        min_row: 0,
        min_col: 0,
        max_row: 0,
        max_col: 0,
        moments: Moments::ZERO,
        incomplete: false,
        class: 0,
        split: false,
    };

    /// The empty component: the identity of [`Component::absorb`] (the bounding box
    /// inverted so that any point widens it).
    pub(super) const EMPTY: Component = Component {
        min_row: u16::MAX,
        min_col: u16::MAX,
        ..Component::ZERO
    };

    /// Union with another component: moments added, bounding boxes joined.
    pub fn absorb(&mut self, o: &Component) {
        self.min_row = self.min_row.min(o.min_row);
        self.min_col = self.min_col.min(o.min_col);
        self.max_row = self.max_row.max(o.max_row);
        self.max_col = self.max_col.max(o.max_col);
        self.moments.add(&o.moments);
        self.incomplete |= o.incomplete;
        self.split |= o.split;
    }

    /// Number of points (the seed's connected-domain area, in points).
    pub fn count(&self) -> u32 {
        self.moments.n
    }
}
