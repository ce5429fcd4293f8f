//! The change log: a chunk's [`GraphChanges`] as store rows, rows composed into the net change since a
//! version, and the JSON a client receives (`GET .../changes`, the `change` events).
//!
//! Items are named as in `graph.json`: objects and rooms by id, relations by `subject-object`, room
//! adjacencies by `smaller-larger`. Composition keeps the rules of [`zing3d_graph::ChangeSet`]: added
//! then updated is added, added then removed is nothing, removed then added again is updated; a merged
//! object is also removed, and its target is followed to where it ended.

use std::collections::{BTreeMap, BTreeSet};

use serde_json::{Value, json};
use zing3d_graph::{ChangeSet, GraphChanges};
use zing3d_store::ChangeRow;

fn rows_of<K: Ord + Copy>(
    kind: &str,
    set: &ChangeSet<K>,
    name: impl Fn(K) -> String,
    out: &mut Vec<ChangeRow>,
) {
    for (action, items) in [("added", &set.added), ("updated", &set.updated), ("removed", &set.removed)] {
        for k in items {
            out.push(ChangeRow {
                version: 0,
                kind: kind.into(),
                item: name(*k),
                action: action.into(),
                target: None,
            });
        }
    }
}

/// The log rows of one chunk's changes (version left 0: the store sets it).
pub(crate) fn rows_from(changes: &GraphChanges) -> Vec<ChangeRow> {
    let mut out = Vec::new();
    rows_of("object", &changes.objects, |k| k.0.to_string(), &mut out);
    rows_of("room", &changes.rooms, |k| k.0.to_string(), &mut out);
    rows_of("relation", &changes.edges, |(s, o)| format!("{}-{}", s.0, o.0), &mut out);
    rows_of("room_edge", &changes.room_edges, |(a, b)| format!("{}-{}", a.0, b.0), &mut out);
    for (gone, into) in &changes.merged {
        out.push(ChangeRow {
            version: 0,
            kind: "object".into(),
            item: gone.0.to_string(),
            action: "merged".into(),
            target: Some(into.0.to_string()),
        });
    }
    if changes.building_updated {
        out.push(ChangeRow {
            version: 0,
            kind: "building".into(),
            item: "0".into(),
            action: "updated".into(),
            target: None,
        });
    }
    out
}

/// Added, updated and removed items of one kind.
pub(crate) type Sets = (BTreeSet<String>, BTreeSet<String>, BTreeSet<String>);

/// The net change of a run of log rows, per kind.
#[derive(Debug, Default, Clone, PartialEq, Eq)]
pub(crate) struct NetChange {
    /// kind -> (added, updated, removed).
    pub sets: BTreeMap<String, Sets>,
    /// Merged objects: absorbed -> kept.
    pub merged: BTreeMap<String, String>,
    /// Whether the building changed.
    pub building: bool,
}

impl NetChange {
    /// Composes rows in log order.
    pub(crate) fn compose<'a>(rows: impl IntoIterator<Item = &'a ChangeRow>) -> Self {
        let mut net = Self::default();
        for r in rows {
            if r.kind == "building" {
                net.building = true;
                continue;
            }
            if r.action == "merged" {
                let Some(target) = &r.target else { continue };
                for t in net.merged.values_mut() {
                    if t == &r.item {
                        t.clone_from(target);
                    }
                }
                net.merged.insert(r.item.clone(), target.clone());
                continue;
            }
            let (added, updated, removed) = net.sets.entry(r.kind.clone()).or_default();
            let k = r.item.clone();
            match r.action.as_str() {
                "added" => {
                    if removed.remove(&k) {
                        updated.insert(k);
                    } else {
                        added.insert(k);
                    }
                }
                "updated" if !added.contains(&k) => {
                    updated.insert(k);
                }
                "removed" => {
                    if added.remove(&k) {
                        // Added and removed within the run: the client never saw it.
                        net.merged.remove(&k);
                    } else {
                        updated.remove(&k);
                        removed.insert(k);
                    }
                }
                _ => {}
            }
        }
        // A merge whose absorbed object was added within the run was never seen either.
        let objects_removed = net.sets.get("object").map(|s| s.2.clone()).unwrap_or_default();
        net.merged.retain(|k, _| objects_removed.contains(k));
        net
    }
}

/// Items of the current graph by kind and name, as `graph.json` writes them (clouds left out).
#[derive(Debug, Default, Clone)]
pub(crate) struct Items {
    pub by_kind: BTreeMap<&'static str, BTreeMap<String, Value>>,
}

impl Items {
    /// Indexes a `graph.json` value.
    pub(crate) fn from_graph_json(v: &Value) -> Self {
        let mut by_kind: BTreeMap<&'static str, BTreeMap<String, Value>> = BTreeMap::new();
        let id = |x: &Value| x.get("id").and_then(Value::as_u64).map(|i| i.to_string());
        let pair = |x: &Value| {
            Some(format!(
                "{}-{}",
                x.get("source").and_then(Value::as_u64)?,
                x.get("target").and_then(Value::as_u64)?
            ))
        };
        for (kind, key, by_pair) in [
            ("object", "objects", false),
            ("room", "rooms", false),
            ("relation", "edges", true),
            ("room_edge", "room_edges", true),
        ] {
            let map = by_kind.entry(kind).or_default();
            for item in v.get(key).and_then(Value::as_array).into_iter().flatten() {
                let name = if by_pair { pair(item) } else { id(item) };
                if let Some(name) = name {
                    map.insert(name, item.clone());
                }
            }
        }
        Self { by_kind }
    }

    fn get(&self, kind: &str, name: &str) -> Option<&Value> {
        self.by_kind.get(kind).and_then(|m| m.get(name))
    }
}

fn item_ref(kind: &str, name: &str) -> Value {
    if kind == "relation" || kind == "room_edge" {
        let mut it = name.splitn(2, '-').map(|s| s.parse::<u64>().unwrap_or(0));
        json!([it.next().unwrap_or(0), it.next().unwrap_or(0)])
    } else {
        json!(name.parse::<u64>().unwrap_or(0))
    }
}

/// The JSON of a net change: per kind `added` and `updated` with the items as in `graph.json` (from
/// `items`, the graph at the change's last version), `removed` as ids (pairs for edges), and
/// `objects.merged` as `{"from": id, "into": id}`.
pub(crate) fn net_json(net: &NetChange, items: &Items) -> Value {
    let mut out = serde_json::Map::new();
    for (kind, key) in
        [("object", "objects"), ("room", "rooms"), ("relation", "relations"), ("room_edge", "room_edges")]
    {
        let empty = (BTreeSet::new(), BTreeSet::new(), BTreeSet::new());
        let (added, updated, removed) = net.sets.get(kind).unwrap_or(&empty);
        let full = |names: &BTreeSet<String>| {
            names.iter().filter_map(|n| items.get(kind, n).cloned()).collect::<Vec<_>>()
        };
        let mut section = json!({
            "added": full(added),
            "updated": full(updated),
            "removed": removed.iter().map(|n| item_ref(kind, n)).collect::<Vec<_>>(),
        });
        if kind == "object" {
            section["merged"] = net
                .merged
                .iter()
                .map(|(from, into)| json!({"from": item_ref(kind, from), "into": item_ref(kind, into)}))
                .collect::<Vec<_>>()
                .into();
        }
        out.insert(key.into(), section);
    }
    out.insert("building_updated".into(), net.building.into());
    Value::Object(out)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    fn row(version: u64, kind: &str, item: &str, action: &str, target: Option<&str>) -> ChangeRow {
        ChangeRow {
            version,
            kind: kind.into(),
            item: item.into(),
            action: action.into(),
            target: target.map(Into::into),
        }
    }

    #[test]
    fn composition_follows_the_change_set_rules() {
        let rows = vec![
            row(1, "object", "1", "added", None),
            row(1, "object", "2", "added", None),
            row(1, "object", "5", "updated", None),
            row(2, "object", "1", "updated", None),
            row(2, "object", "2", "removed", None),
            row(2, "object", "5", "removed", None),
            row(2, "object", "5", "merged", Some("1")),
            row(3, "relation", "1-3", "removed", None),
            row(3, "relation", "1-3", "added", None),
        ];
        let net = NetChange::compose(&rows);
        let (a, u, r) = &net.sets["object"];
        assert_eq!(a, &BTreeSet::from(["1".to_string()]));
        assert!(u.is_empty());
        assert_eq!(r, &BTreeSet::from(["5".to_string()]));
        assert_eq!(net.merged, BTreeMap::from([("5".to_string(), "1".to_string())]));
        let (a, u, r) = &net.sets["relation"];
        assert!(a.is_empty() && r.is_empty());
        assert_eq!(u, &BTreeSet::from(["1-3".to_string()]));
    }

    #[test]
    fn merge_chains_end_at_the_last_target() {
        let rows = vec![
            row(1, "object", "3", "removed", None),
            row(1, "object", "3", "merged", Some("2")),
            row(2, "object", "2", "removed", None),
            row(2, "object", "2", "merged", Some("1")),
        ];
        let net = NetChange::compose(&rows);
        assert_eq!(net.merged["3"], "1");
        assert_eq!(net.merged["2"], "1");
    }

    #[test]
    fn the_json_carries_current_items_and_ids_of_removed_ones() {
        let graph = json!({"objects": [{"id": 1, "label": "sofa"}], "edges": [{"source": 1, "target": 4, "predicates": ["next to"]}]});
        let items = Items::from_graph_json(&graph);
        let rows = vec![
            row(1, "object", "1", "added", None),
            row(1, "object", "9", "removed", None),
            row(1, "relation", "1-4", "updated", None),
            row(1, "relation", "4-9", "removed", None),
        ];
        let v = net_json(&NetChange::compose(&rows), &items);
        assert_eq!(v["objects"]["added"][0]["label"], "sofa");
        assert_eq!(v["objects"]["removed"], json!([9]));
        assert_eq!(v["relations"]["updated"][0]["predicates"][0], "next to");
        assert_eq!(v["relations"]["removed"], json!([[4, 9]]));
    }
}
