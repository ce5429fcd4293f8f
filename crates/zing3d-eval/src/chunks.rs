//! Reading the reviewer's reference chunks (`chunk_NN.json`).

use std::path::Path;

use zing3d_scene2d::SceneGraph2d;

use crate::error::{EvalError, Result};

/// The chunk index of a file named `chunk_NN.json` (any number of digits).
fn chunk_index(file_name: &str) -> Option<usize> {
    let digits = file_name.strip_prefix("chunk_")?.strip_suffix(".json")?;
    if digits.is_empty() || !digits.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    digits.parse().ok()
}

/// Reads every `chunk_NN.json` in `dir`, in chunk-index order, as `(chunk index, 2D scene graph)`.
/// Other files (`inventory.json`, `NOTES.md`) are ignored.
///
/// # Errors
/// [`EvalError::Io`] when the directory or a file cannot be read, [`EvalError::Json`] when a chunk does
/// not parse, [`EvalError::NoChunks`] when there is none.
pub fn load_reference_chunks(dir: &Path) -> Result<Vec<(usize, SceneGraph2d)>> {
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source| EvalError::Io { path, source }
    };
    let mut files = Vec::new();
    for entry in std::fs::read_dir(dir).map_err(io(dir))? {
        let entry = entry.map_err(io(dir))?;
        if let Some(i) = entry.file_name().to_str().and_then(chunk_index) {
            files.push((i, entry.path()));
        }
    }
    if files.is_empty() {
        return Err(EvalError::NoChunks { dir: dir.to_path_buf() });
    }
    files.sort();
    files
        .into_iter()
        .map(|(i, path)| {
            let text = std::fs::read_to_string(&path).map_err(io(&path))?;
            let chunk = serde_json::from_str(&text).map_err(|source| EvalError::Json { path, source })?;
            Ok((i, chunk))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chunk_names() {
        assert_eq!(chunk_index("chunk_00.json"), Some(0));
        assert_eq!(chunk_index("chunk_12.json"), Some(12));
        assert_eq!(chunk_index("chunk_.json"), None);
        assert_eq!(chunk_index("chunk_0a.json"), None);
        assert_eq!(chunk_index("inventory.json"), None);
    }

    #[test]
    fn loads_in_index_order_and_reports_bad_files() {
        let dir = tempfile::tempdir().expect("tempdir");
        let chunk =
            |frame: &str| format!(r#"{{"frames": ["{frame}"], "room_type": "kitchen", "objects": []}}"#);
        std::fs::write(dir.path().join("chunk_10.json"), chunk("b")).expect("write");
        std::fs::write(dir.path().join("chunk_02.json"), chunk("a")).expect("write");
        std::fs::write(dir.path().join("inventory.json"), "{}").expect("write");
        let chunks = load_reference_chunks(dir.path()).expect("loads");
        let order: Vec<(usize, &str)> = chunks.iter().map(|(i, c)| (*i, c.frames[0].as_str())).collect();
        assert_eq!(order, [(2, "a"), (10, "b")]);

        std::fs::write(dir.path().join("chunk_03.json"), "{not json").expect("write");
        let err = load_reference_chunks(dir.path()).expect_err("bad chunk").to_string();
        assert!(err.contains("chunk_03.json"), "{err}");

        let empty = tempfile::tempdir().expect("tempdir");
        assert!(matches!(load_reference_chunks(empty.path()), Err(EvalError::NoChunks { .. })));
    }
}
