//! The camera's image as the detector receives it: one class label per
//! pixel (a segmentation network's output, with its mistakes), row-major,
//! row 0 at the top.

use alloc::vec;
use alloc::vec::Vec;

use quadftc_flight::emergency::GroundType;

/// The label of a pixel that does not see the ground (sky, or nothing).
pub const UNKNOWN_LABEL: u8 = 255;

/// A class-label image.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ClassImage {
    /// Width `[px]`.
    pub width_px: usize,
    /// Height `[px]`.
    pub height_px: usize,
    /// `GroundType` codes, or [`UNKNOWN_LABEL`], row-major.
    pub labels: Vec<u8>,
}

impl ClassImage {
    /// An image of one label.
    pub fn filled(width_px: usize, height_px: usize, label: u8) -> Self {
        ClassImage { width_px, height_px, labels: vec![label; width_px * height_px] }
    }

    /// The label at (`col`, `row`), [`UNKNOWN_LABEL`] outside the image.
    pub fn get(&self, col: usize, row: usize) -> u8 {
        if col < self.width_px && row < self.height_px {
            self.labels.get(row * self.width_px + col).copied().unwrap_or(UNKNOWN_LABEL)
        } else {
            UNKNOWN_LABEL
        }
    }

    /// Sets the label at (`col`, `row`); outside the image nothing happens.
    pub fn set(&mut self, col: usize, row: usize, label: u8) {
        if col < self.width_px
            && row < self.height_px
            && let Some(slot) = self.labels.get_mut(row * self.width_px + col)
        {
            *slot = label;
        }
    }

    /// The ground type at (`col`, `row`), if the label is one.
    pub fn ground(&self, col: usize, row: usize) -> Option<GroundType> {
        GroundType::from_code(self.get(col, row))
    }
}
