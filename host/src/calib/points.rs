//! Point correspondences in the format of Zhang's published data (Model.txt,
//! dataN.txt): whitespace-separated numbers read as "x y" pairs, any number of pairs
//! per line; the model file gives the target points (Z = 0, in the target's unit),
//! each image file the pixel coordinates of the same points in the same order.

use std::path::{Path, PathBuf};

/// Points (x, y): target units for a model, pixels for an image.
pub type Points = Vec<(f64, f64)>;

/// Why a points file was rejected (bad input, exit code 2).
#[derive(Debug, thiserror::Error)]
pub enum PointsError {
    /// The file cannot be read.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// A token is not a finite number.
    #[error("{path}: line {line}: `{token}` is not a finite number")]
    NotANumber {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: usize,
        /// The token.
        token: String,
    },
    /// The file holds an odd count of numbers (not whole x y pairs).
    #[error("{path}: {count} numbers, not whole \"x y\" pairs")]
    OddCount {
        /// The file.
        path: PathBuf,
        /// Numbers read.
        count: usize,
    },
    /// An image file's point count differs from the model's.
    #[error("{path}: {got} points, the model has {expected}")]
    CountMismatch {
        /// The file.
        path: PathBuf,
        /// Points in this file.
        got: usize,
        /// Points in the model.
        expected: usize,
    },
}

/// Parses the text of a points file (`path` only names it in errors).
pub fn parse_points(text: &str, path: &Path) -> Result<Vec<(f64, f64)>, PointsError> {
    let mut nums = Vec::new();
    for (i, line) in text.lines().enumerate() {
        for token in line.split_whitespace() {
            match token.parse::<f64>() {
                Ok(x) if x.is_finite() => nums.push(x),
                _ => {
                    return Err(PointsError::NotANumber {
                        path: path.to_path_buf(),
                        line: i + 1,
                        token: token.chars().take(40).collect(),
                    });
                }
            }
        }
    }
    if nums.len() % 2 != 0 {
        return Err(PointsError::OddCount {
            path: path.to_path_buf(),
            count: nums.len(),
        });
    }
    Ok(nums.chunks_exact(2).map(|c| (c[0], c[1])).collect())
}

/// Reads a points file.
pub fn read_points(path: &Path) -> Result<Vec<(f64, f64)>, PointsError> {
    let text = std::fs::read_to_string(path).map_err(|source| PointsError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    parse_points(&text, path)
}

/// Reads a model file and image files, checking that every image has the model's
/// point count. Returns (model, images).
pub fn read_correspondences(
    model: &Path,
    images: &[PathBuf],
) -> Result<(Points, Vec<Points>), PointsError> {
    let m = read_points(model)?;
    let mut views = Vec::with_capacity(images.len());
    for p in images {
        let v = read_points(p)?;
        if v.len() != m.len() {
            return Err(PointsError::CountMismatch {
                path: p.clone(),
                got: v.len(),
                expected: m.len(),
            });
        }
        views.push(v);
    }
    Ok((m, views))
}
