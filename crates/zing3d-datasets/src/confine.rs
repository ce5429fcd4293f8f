//! Every file a dataset reads, kept inside one folder when [`crate::ReadOptions::confine_to`] names
//! one (as `zing3d serve --datasets ROOT` does): a path is resolved (links followed, `..` removed)
//! and read only when it lies inside the folder, so neither a manifest naming `../../elsewhere` nor
//! a link pointing out of the folder reaches a file beyond it.
//!
//! The confinement is scoped to a thread while the dataset is detected and indexed
//! ([`crate::open_as`]) and while a frame loads ([`crate::Dataset::load`]); every read of this crate
//! asks [`checked`] for the path to open. Without a confinement paths are read as given.

use std::cell::RefCell;
use std::path::{Path, PathBuf};

use crate::error::{DatasetError, Result, io_err};

thread_local! {
    /// The canonical folder reads are confined to on this thread, if any.
    static ROOT: RefCell<Option<PathBuf>> = const { RefCell::new(None) };
}

/// Restores the confinement that was in force before [`within`], on every exit.
struct Restore(Option<PathBuf>);

impl Drop for Restore {
    fn drop(&mut self) {
        let previous = self.0.take();
        ROOT.with(|r| *r.borrow_mut() = previous);
    }
}

/// Runs `f` with this thread's reads confined to `root` (already canonical), or unconfined for
/// `None`; the confinement in force before is restored afterwards.
pub(crate) fn within<T>(root: Option<&Path>, f: impl FnOnce() -> T) -> T {
    let _restore = Restore(ROOT.with(|r| r.replace(root.map(Path::to_path_buf))));
    f()
}

/// The folder reads are confined to, resolved once: it must exist.
pub(crate) fn canonical_root(root: &Path) -> Result<PathBuf> {
    root.canonicalize().map_err(io_err(root))
}

/// The path to open for `path`: `path` itself when reads are not confined or it does not exist (its
/// read then fails as a missing file does); otherwise its resolved form, which must lie inside the
/// folder ([`DatasetError::Outside`] if not).
pub(crate) fn checked(path: &Path) -> Result<PathBuf> {
    let Some(root) = ROOT.with(|r| r.borrow().clone()) else {
        return Ok(path.to_path_buf());
    };
    inside(&root, path)
}

/// `path` resolved, which must lie inside the canonical folder `root`; a path that does not exist is
/// returned as given.
pub(crate) fn inside(root: &Path, path: &Path) -> Result<PathBuf> {
    match path.canonicalize() {
        Ok(resolved) if resolved.starts_with(root) => Ok(resolved),
        Ok(_) => Err(DatasetError::Outside { path: path.to_path_buf(), root: root.to_path_buf() }),
        Err(_) => Ok(path.to_path_buf()),
    }
}

/// The width and height of an image file, from its header, read through [`checked`].
pub(crate) fn image_dimensions(path: &Path) -> Result<(u32, u32)> {
    image::image_dimensions(checked(path)?)
        .map_err(|e| DatasetError::Image { path: path.to_path_buf(), message: e.to_string() })
}

/// A folder's entries, read through [`checked`].
pub(crate) fn read_dir(dir: &Path) -> Result<std::fs::ReadDir> {
    std::fs::read_dir(checked(dir)?).map_err(io_err(dir))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_link_out_of_the_folder_is_refused_and_the_confinement_ends_with_its_scope() {
        let outer = tempfile::tempdir().expect("a temporary folder");
        let root = outer.path().join("root");
        std::fs::create_dir(&root).expect("root");
        std::fs::write(outer.path().join("secret.txt"), "x").expect("secret");
        std::fs::write(root.join("inside.txt"), "y").expect("inside");
        let root = canonical_root(&root).expect("canonical");
        within(Some(&root), || {
            assert!(checked(&root.join("inside.txt")).is_ok());
            let escape = root.join("../secret.txt");
            assert!(matches!(checked(&escape), Err(DatasetError::Outside { .. })));
            // Nested scopes restore the outer one.
            within(None, || assert!(checked(&escape).is_ok()));
            assert!(checked(&escape).is_err());
        });
        assert!(checked(&root.join("../secret.txt")).is_ok());
    }
}
