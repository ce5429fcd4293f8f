//! Small helpers of the text-based layouts: listing a folder, reading text, numbers, matrices and poses.

use std::path::{Path, PathBuf};

use zing3d_geometry::Pose;

use crate::error::{Result, io_err};

/// Lists the files of a directory whose names satisfy `keep`, sorted by name.
pub(crate) fn list_files(dir: &Path, keep: impl Fn(&str) -> bool) -> Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    for entry in crate::confine::read_dir(dir)? {
        let entry = entry.map_err(io_err(dir))?;
        let name = entry.file_name();
        let Some(name) = name.to_str() else { continue };
        if keep(name) && entry.path().is_file() {
            out.push(entry.path());
        }
    }
    out.sort();
    Ok(out)
}

/// Reads a whole text file.
pub(crate) fn read_text(path: &Path) -> Result<String> {
    std::fs::read_to_string(crate::confine::checked(path)?).map_err(io_err(path))
}

/// Parses whitespace-separated floats of a line.
pub(crate) fn parse_floats(path: &Path, line_no: usize, line: &str) -> Result<Vec<f64>> {
    line.split_whitespace()
        .map(|t| {
            t.parse::<f64>()
                .map_err(|_| crate::error::parse_err(path, Some(line_no), format!("not a number: {t:?}")))
        })
        .collect()
}

/// Reads a 3x3 (or 4x4, upper-left used) matrix of numbers from a text file.
pub(crate) fn read_k_matrix(path: &Path) -> Result<zing3d_geometry::nalgebra::Matrix3<f64>> {
    let text = read_text(path)?;
    let mut values = Vec::new();
    let mut rows = 0usize;
    for (i, line) in text.lines().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let v = parse_floats(path, i + 1, line)?;
        if v.len() != 3 && v.len() != 4 {
            return Err(crate::error::parse_err(path, Some(i + 1), "expected 3 or 4 numbers per row"));
        }
        values.extend_from_slice(&v[..3]);
        rows += 1;
        if rows == 3 {
            break;
        }
    }
    if rows < 3 {
        return Err(crate::error::parse_err(path, None, "expected a 3x3 or 4x4 matrix"));
    }
    Ok(zing3d_geometry::nalgebra::Matrix3::from_row_slice(&values))
}

/// Reads a 4x4 pose matrix (row-major, one row per line) from a text file.
pub(crate) fn read_pose_file(path: &Path) -> std::result::Result<Pose, String> {
    let text = read_text(path).map_err(|e| e.to_string())?;
    let values: Vec<f64> = text
        .split_whitespace()
        .map(|t| match t.to_ascii_lowercase().as_str() {
            "-inf" | "-infinity" => Ok(f64::NEG_INFINITY),
            "inf" | "infinity" => Ok(f64::INFINITY),
            "nan" | "-nan" => Ok(f64::NAN),
            _ => t.parse::<f64>().map_err(|_| format!("not a number: {t:?}")),
        })
        .collect::<std::result::Result<_, _>>()?;
    zing3d_geometry::pose_from_row_major(&values).map_err(|e| e.to_string())
}
