//! The reviewer's inventory: which chunk objects are the same physical object.

use std::collections::BTreeMap;
use std::path::Path;

use serde::{Deserialize, Serialize};
use zing3d_graph::ChunkSource;

use crate::error::{EvalError, Result};

/// One physical (ground-truth) object: its gid, a label, and the chunk objects that show it.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct InventoryObject {
    /// Ground-truth id, unique in the inventory (e.g. `"G1"`).
    pub gid: String,
    /// The reviewer's label for the physical object.
    pub label: String,
    /// The chunk objects that show it, `[chunk index, object id in that chunk]`.
    pub members: Vec<ChunkSource>,
}

/// The ground truth of object identity across chunks (`inventory.json`).
///
/// Built through [`Inventory::new`] (or deserialization, which calls it), so it always holds unique,
/// non-empty gids and each `(chunk, id)` member in at most one entry.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "InventoryFile", into = "InventoryFile")]
pub struct Inventory {
    objects: Vec<InventoryObject>,
    /// Member -> index into `objects`.
    index: BTreeMap<ChunkSource, usize>,
}

/// The on-disk shape of `inventory.json`.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct InventoryFile {
    objects: Vec<InventoryObject>,
}

impl TryFrom<InventoryFile> for Inventory {
    type Error = EvalError;

    fn try_from(file: InventoryFile) -> Result<Self> {
        Inventory::new(file.objects)
    }
}

impl From<Inventory> for InventoryFile {
    fn from(inventory: Inventory) -> Self {
        InventoryFile { objects: inventory.objects }
    }
}

impl Inventory {
    /// An inventory of `objects`, validated.
    ///
    /// # Errors
    /// [`EvalError::InvalidInventory`] when a gid is empty or repeated, or a member appears twice
    /// (in one entry or in two).
    pub fn new(objects: Vec<InventoryObject>) -> Result<Self> {
        let mut index = BTreeMap::new();
        let mut gids = BTreeMap::new();
        for (i, object) in objects.iter().enumerate() {
            if object.gid.trim().is_empty() {
                return Err(EvalError::InvalidInventory(format!("entry {i} has an empty gid")));
            }
            if let Some(first) = gids.insert(object.gid.as_str(), i) {
                return Err(EvalError::InvalidInventory(format!(
                    "gid {} is used by entries {first} and {i}",
                    object.gid
                )));
            }
            for &member in &object.members {
                if let Some(first) = index.insert(member, i) {
                    return Err(EvalError::InvalidInventory(format!(
                        "member [{}, {}] is listed in {} and in {}",
                        member.chunk, member.chunk_object, objects[first].gid, object.gid
                    )));
                }
            }
        }
        Ok(Self { objects, index })
    }

    /// Parses and validates an inventory from JSON text.
    ///
    /// # Errors
    /// [`EvalError::Json`] for malformed JSON or an invalid inventory (the message says which rule).
    pub fn from_json_str(text: &str) -> Result<Self> {
        serde_json::from_str(text).map_err(|source| EvalError::Json { path: "<string>".into(), source })
    }

    /// Loads and validates `inventory.json`.
    ///
    /// # Errors
    /// [`EvalError::Io`] when the file cannot be read, [`EvalError::Json`] when it does not parse or
    /// breaks a rule.
    pub fn load(path: &Path) -> Result<Self> {
        let text =
            std::fs::read_to_string(path).map_err(|source| EvalError::Io { path: path.into(), source })?;
        serde_json::from_str(&text).map_err(|source| EvalError::Json { path: path.into(), source })
    }

    /// The objects, in file order.
    pub fn objects(&self) -> &[InventoryObject] {
        &self.objects
    }

    /// Number of ground-truth objects.
    pub fn num_objects(&self) -> usize {
        self.objects.len()
    }

    /// Number of chunk objects listed, over all entries.
    pub fn num_members(&self) -> usize {
        self.index.len()
    }

    /// The entry with this gid.
    pub fn object(&self, gid: &str) -> Option<&InventoryObject> {
        self.objects.iter().find(|o| o.gid == gid)
    }

    /// The gid of chunk object `id` of chunk `chunk`, if the inventory lists it.
    pub fn gid_of(&self, chunk: u32, id: u32) -> Option<&str> {
        self.entry_of(ChunkSource { chunk, chunk_object: id }).map(|i| self.objects[i].gid.as_str())
    }

    /// Index (into [`Inventory::objects`]) of the entry listing `member`.
    pub(crate) fn entry_of(&self, member: ChunkSource) -> Option<usize> {
        self.index.get(&member).copied()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const TWO: &str = r#"{"objects": [
        {"gid": "G1", "label": "chair", "members": [[0, 1], [1, 1]]},
        {"gid": "G2", "label": "table", "members": [[0, 2]]}
    ]}"#;

    #[test]
    fn parses_and_looks_up() {
        let inv = Inventory::from_json_str(TWO).expect("valid");
        assert_eq!(inv.num_objects(), 2);
        assert_eq!(inv.num_members(), 3);
        assert_eq!(inv.gid_of(1, 1), Some("G1"));
        assert_eq!(inv.gid_of(0, 2), Some("G2"));
        assert_eq!(inv.gid_of(1, 2), None);
        assert_eq!(inv.object("G2").map(|o| o.label.as_str()), Some("table"));
    }

    #[test]
    fn round_trips_through_json() {
        let inv = Inventory::from_json_str(TWO).expect("valid");
        let text = serde_json::to_string(&inv).expect("serializes");
        assert!(text.contains(r#""members":[[0,1],[1,1]]"#), "{text}");
        assert_eq!(Inventory::from_json_str(&text).expect("valid"), inv);
    }

    #[test]
    fn rejects_a_member_in_two_entries() {
        let bad = r#"{"objects": [
            {"gid": "G1", "label": "a", "members": [[0, 1]]},
            {"gid": "G2", "label": "b", "members": [[0, 1]]}
        ]}"#;
        let err = Inventory::from_json_str(bad).expect_err("must fail").to_string();
        assert!(err.contains("[0, 1]") && err.contains("G1") && err.contains("G2"), "{err}");
    }

    #[test]
    fn rejects_repeated_and_empty_gids() {
        let obj = |gid: &str, m: u32| InventoryObject {
            gid: gid.into(),
            label: "x".into(),
            members: vec![ChunkSource { chunk: 0, chunk_object: m }],
        };
        assert!(Inventory::new(vec![obj("G1", 1), obj("G1", 2)]).is_err());
        assert!(Inventory::new(vec![obj(" ", 1)]).is_err());
        let dup_in_one = InventoryObject { members: vec![(0, 1).into(), (0, 1).into()], ..obj("G1", 1) };
        assert!(Inventory::new(vec![dup_in_one]).is_err());
    }

    #[test]
    fn load_names_the_file() {
        let err = Inventory::load(Path::new("/nonexistent/inventory.json")).expect_err("missing");
        assert!(err.to_string().contains("/nonexistent/inventory.json"));
    }
}
