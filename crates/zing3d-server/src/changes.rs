//! The change log: a chunk's [`GraphChanges`] as store rows, rows composed back into the net
//! [`GraphChanges`] since a version, and the body a client receives (`GET .../changes`, the `change`
//! events).
//!
//! The store keeps rows of text (it knows no graph types): `kind` (`object`, `room`, `relation`,
//! `room_edge`, `building`), `item` (an id, or `subject-object` / `smaller-larger` for edges), `action`
//! (`added`, `updated`, `removed`, `merged` with its `target`). Composition keeps the rules of
//! [`zing3d_graph::ChangeSet`]: added then updated is added, added then removed is nothing, removed then
//! added again is updated; a merged object is also removed, and its target is followed to where it
//! ended. Items are sent as `graph.json` writes them, indexed once per published version ([`Items`]).
//!
//! Changes of the scene itself ([`zing3d_graph::SceneChanges`]: objects marked removed, present again,
//! moved, added between visits) are rows of kind `scene` with the action `removed`,
//! `present_again`, `moved` (its `target` the node at the new place) or `added`; removed then present
//! again within the composed versions is nothing.

use std::collections::BTreeMap;

use serde::Deserialize;
use serde_json::value::RawValue;
use zing3d_graph::{ChangeSet, GraphChanges, ObjectId, RoomId};
use zing3d_store::ChangeRow;

use crate::body::{ItemChanges, Merge, Move, NetChangeBody, ObjectChanges, SceneBody};

/// The kinds of log rows, as the store spells them.
const OBJECT: &str = "object";
const ROOM: &str = "room";
const RELATION: &str = "relation";
const ROOM_EDGE: &str = "room_edge";
const BUILDING: &str = "building";
const SCENE: &str = "scene";

/// What happened to an item, as the store spells it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Action {
    Added,
    Updated,
    Removed,
    Merged,
}

impl Action {
    const ALL: [Self; 4] = [Self::Added, Self::Updated, Self::Removed, Self::Merged];

    fn name(self) -> &'static str {
        match self {
            Self::Added => "added",
            Self::Updated => "updated",
            Self::Removed => "removed",
            Self::Merged => "merged",
        }
    }

    fn from_name(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|a| a.name() == s)
    }
}

/// A key of the change log: how an item is named in a row.
trait LogKey: Ord + Copy {
    fn item(self) -> String;
    fn parse(item: &str) -> Option<Self>;
}

impl LogKey for ObjectId {
    fn item(self) -> String {
        self.0.to_string()
    }
    fn parse(item: &str) -> Option<Self> {
        item.parse().ok().map(Self)
    }
}

impl LogKey for RoomId {
    fn item(self) -> String {
        self.0.to_string()
    }
    fn parse(item: &str) -> Option<Self> {
        item.parse().ok().map(Self)
    }
}

impl<K: LogKey> LogKey for (K, K) {
    fn item(self) -> String {
        format!("{}-{}", self.0.item(), self.1.item())
    }
    fn parse(item: &str) -> Option<Self> {
        let (a, b) = item.split_once('-')?;
        Some((K::parse(a)?, K::parse(b)?))
    }
}

fn row(kind: &str, item: String, action: Action, target: Option<String>) -> ChangeRow {
    ChangeRow { version: 0, kind: kind.into(), item, action: action.name().into(), target }
}

fn rows_of<K: LogKey>(kind: &str, set: &ChangeSet<K>, out: &mut Vec<ChangeRow>) {
    for (action, items) in
        [(Action::Added, &set.added), (Action::Updated, &set.updated), (Action::Removed, &set.removed)]
    {
        out.extend(items.iter().map(|k| row(kind, k.item(), action, None)));
    }
}

/// The log rows of one chunk's changes (version left 0: the store sets it).
pub(crate) fn rows_from(changes: &GraphChanges) -> Vec<ChangeRow> {
    let mut out = Vec::new();
    rows_of(OBJECT, &changes.objects, &mut out);
    rows_of(ROOM, &changes.rooms, &mut out);
    rows_of(RELATION, &changes.edges, &mut out);
    rows_of(ROOM_EDGE, &changes.room_edges, &mut out);
    for (gone, into) in &changes.merged {
        out.push(row(OBJECT, gone.item(), Action::Merged, Some(into.item())));
    }
    if changes.building_updated {
        out.push(row(BUILDING, "0".into(), Action::Updated, None));
    }
    let scene = |item: &ObjectId, action: &str, target: Option<String>| ChangeRow {
        version: 0,
        kind: SCENE.into(),
        item: item.item(),
        action: action.into(),
        target,
    };
    let sc = &changes.scene;
    out.extend(sc.removed.iter().map(|id| scene(id, "removed", None)));
    out.extend(sc.present_again.iter().map(|id| scene(id, "present_again", None)));
    out.extend(sc.moved.iter().map(|(from, to)| scene(from, "moved", Some(to.item()))));
    out.extend(sc.added.iter().map(|id| scene(id, "added", None)));
    out.extend(sc.moves_undone.iter().map(|id| scene(id, "move_undone", None)));
    out.extend(sc.added_withdrawn.iter().map(|id| scene(id, "added_withdrawn", None)));
    out
}

/// Applies one `scene` row by [`zing3d_graph::SceneChanges`]' own rules (removed then present again
/// is nothing, an undoing cancels what the composed versions reported or is reported itself);
/// unreadable rows are skipped.
fn mark_scene(net: &mut zing3d_graph::SceneChanges, r: &ChangeRow) {
    let Some(id) = ObjectId::parse(&r.item) else { return };
    match r.action.as_str() {
        "removed" => net.mark_removed(id),
        "present_again" => {
            net.mark_present(id);
            // Back in place: it did not move.
            net.moved.remove(&id);
        }
        "moved" => {
            if let Some(to) = r.target.as_deref().and_then(ObjectId::parse) {
                net.mark_moved(id, to);
            }
        }
        "added" => net.mark_added(id, true),
        "move_undone" => net.mark_move_undone(id),
        "added_withdrawn" => net.mark_added(id, false),
        _ => {}
    }
}

/// Applies one row to a change set by [`ChangeSet`]'s rules (its own `mark_*` are private to the graph
/// crate). Returns whether an added item was removed again (the client never saw it).
fn mark<K: Ord + Copy>(set: &mut ChangeSet<K>, action: Action, k: K) -> bool {
    match action {
        Action::Added => {
            if set.removed.remove(&k) {
                set.updated.insert(k);
            } else {
                set.added.insert(k);
            }
        }
        Action::Updated => {
            if !set.added.contains(&k) {
                set.updated.insert(k);
            }
        }
        Action::Removed => {
            if set.added.remove(&k) {
                return true;
            }
            set.updated.remove(&k);
            set.removed.insert(k);
        }
        Action::Merged => {}
    }
    false
}

fn mark_row<K: LogKey>(set: &mut ChangeSet<K>, action: Action, item: &str) -> Option<K> {
    let k = K::parse(item)?;
    mark(set, action, k).then_some(k)
}

/// Composes log rows, in log order, into the net change they make. Rows this build cannot read (an
/// unknown kind or action, an item that is not a key) are skipped.
pub(crate) fn compose<'a>(rows: impl IntoIterator<Item = &'a ChangeRow>) -> GraphChanges {
    let mut net = GraphChanges::default();
    for r in rows {
        if r.kind == SCENE {
            mark_scene(&mut net.scene, r);
            continue;
        }
        let Some(action) = Action::from_name(&r.action) else { continue };
        if r.kind == BUILDING {
            net.building_updated = true;
            continue;
        }
        if action == Action::Merged {
            let (Some(gone), Some(into)) =
                (ObjectId::parse(&r.item), r.target.as_deref().and_then(ObjectId::parse))
            else {
                continue;
            };
            for t in net.merged.values_mut() {
                if *t == gone {
                    *t = into;
                }
            }
            net.merged.insert(gone, into);
            continue;
        }
        match r.kind.as_str() {
            OBJECT => {
                if let Some(gone) = mark_row(&mut net.objects, action, &r.item) {
                    net.merged.remove(&gone);
                }
            }
            ROOM => {
                mark_row(&mut net.rooms, action, &r.item);
            }
            RELATION => {
                mark_row(&mut net.edges, action, &r.item);
            }
            ROOM_EDGE => {
                mark_row(&mut net.room_edges, action, &r.item);
            }
            _ => {}
        }
    }
    // A merge whose absorbed object was added within the run was never seen either.
    let removed = &net.objects.removed;
    net.merged.retain(|k, _| removed.contains(k));
    // A scene change of a node merged since names the node it is part of now; nodes gone from the
    // graph otherwise take their scene changes with them.
    let follow = |id: ObjectId| net.merged.get(&id).copied().unwrap_or(id);
    let (sc, gone) = (&mut net.scene, &net.objects.removed);
    sc.moved = std::mem::take(&mut sc.moved)
        .into_iter()
        .map(|(a, b)| (follow(a), follow(b)))
        .filter(|(a, b)| a != b && !gone.contains(a) && !gone.contains(b))
        .collect();
    for set in
        [&mut sc.removed, &mut sc.present_again, &mut sc.added, &mut sc.moves_undone, &mut sc.added_withdrawn]
    {
        *set = std::mem::take(set).into_iter().map(follow).filter(|k| !gone.contains(k)).collect();
    }
    net
}

/// Items of one published graph by key, as `graph.json` writes them (clouds left out).
#[derive(Debug, Default)]
pub(crate) struct Items {
    objects: BTreeMap<ObjectId, Box<RawValue>>,
    rooms: BTreeMap<RoomId, Box<RawValue>>,
    edges: BTreeMap<(ObjectId, ObjectId), Box<RawValue>>,
    room_edges: BTreeMap<(RoomId, RoomId), Box<RawValue>>,
}

/// The item lists of `graph.json`, each item left as written.
#[derive(Deserialize)]
struct GraphLists<'a> {
    #[serde(borrow)]
    objects: Vec<&'a RawValue>,
    #[serde(borrow)]
    rooms: Vec<&'a RawValue>,
    #[serde(borrow)]
    edges: Vec<&'a RawValue>,
    #[serde(borrow)]
    room_edges: Vec<&'a RawValue>,
}

/// A node's key in `graph.json`.
#[derive(Deserialize)]
struct NodeKey<K> {
    id: K,
}

/// An edge's key in `graph.json`.
#[derive(Deserialize)]
struct EdgeKey<K> {
    source: K,
    target: K,
}

fn node_key<K: serde::de::DeserializeOwned>(item: &str) -> serde_json::Result<K> {
    serde_json::from_str::<NodeKey<K>>(item).map(|k| k.id)
}

fn edge_key<K: serde::de::DeserializeOwned>(item: &str) -> serde_json::Result<(K, K)> {
    serde_json::from_str::<EdgeKey<K>>(item).map(|k| (k.source, k.target))
}

fn index<K: Ord>(
    items: &[&RawValue],
    key: impl Fn(&str) -> serde_json::Result<K>,
) -> serde_json::Result<BTreeMap<K, Box<RawValue>>> {
    items.iter().map(|item| Ok((key(item.get())?, (*item).to_owned()))).collect()
}

impl Items {
    /// Indexes `graph.json` text.
    pub(crate) fn from_graph_json(text: &str) -> serde_json::Result<Self> {
        let lists: GraphLists<'_> = serde_json::from_str(text)?;
        Ok(Self {
            objects: index(&lists.objects, node_key)?,
            rooms: index(&lists.rooms, node_key)?,
            edges: index(&lists.edges, edge_key)?,
            room_edges: index(&lists.room_edges, edge_key)?,
        })
    }
}

fn full<K: Ord>(
    keys: &std::collections::BTreeSet<K>,
    items: &BTreeMap<K, Box<RawValue>>,
) -> Vec<Box<RawValue>> {
    keys.iter().filter_map(|k| items.get(k).cloned()).collect()
}

fn section<K: Ord + Copy>(set: &ChangeSet<K>, items: &BTreeMap<K, Box<RawValue>>) -> ItemChanges<K> {
    ItemChanges {
        added: full(&set.added, items),
        updated: full(&set.updated, items),
        removed: set.removed.iter().copied().collect(),
    }
}

/// The body of a net change: added and updated items as in `graph.json` (from `items`, the graph at the
/// change's last version), removed ones by key, and the merges.
pub(crate) fn net_body(net: &GraphChanges, items: &Items) -> NetChangeBody {
    NetChangeBody {
        objects: ObjectChanges {
            added: full(&net.objects.added, &items.objects),
            updated: full(&net.objects.updated, &items.objects),
            removed: net.objects.removed.iter().copied().collect(),
            merged: net.merged.iter().map(|(&from, &into)| Merge { from, into }).collect(),
        },
        relations: section(&net.edges, &items.edges),
        rooms: section(&net.rooms, &items.rooms),
        room_edges: section(&net.room_edges, &items.room_edges),
        building_updated: net.building_updated,
        scene: SceneBody {
            removed: net.scene.removed.iter().copied().collect(),
            present_again: net.scene.present_again.iter().copied().collect(),
            moved: net.scene.moved.iter().map(|(&from, &to)| Move { from, to }).collect(),
            added: net.scene.added.iter().copied().collect(),
            moves_undone: net.scene.moves_undone.iter().copied().collect(),
            added_withdrawn: net.scene.added_withdrawn.iter().copied().collect(),
        },
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use std::collections::BTreeSet;

    use serde_json::{Value, json};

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

    fn ids(v: &[u32]) -> BTreeSet<ObjectId> {
        v.iter().copied().map(ObjectId).collect()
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
        let net = compose(&rows);
        assert_eq!(net.objects.added, ids(&[1]));
        assert!(net.objects.updated.is_empty());
        assert_eq!(net.objects.removed, ids(&[5]));
        assert_eq!(net.merged, BTreeMap::from([(ObjectId(5), ObjectId(1))]));
        assert!(net.edges.added.is_empty() && net.edges.removed.is_empty());
        assert_eq!(net.edges.updated, BTreeSet::from([(ObjectId(1), ObjectId(3))]));
    }

    #[test]
    fn merge_chains_end_at_the_last_target() {
        let rows = vec![
            row(1, "object", "3", "removed", None),
            row(1, "object", "3", "merged", Some("2")),
            row(2, "object", "2", "removed", None),
            row(2, "object", "2", "merged", Some("1")),
        ];
        let net = compose(&rows);
        assert_eq!(net.merged[&ObjectId(3)], ObjectId(1));
        assert_eq!(net.merged[&ObjectId(2)], ObjectId(1));
    }

    #[test]
    fn rows_and_composition_round_trip_a_chunks_changes() {
        let mut changes = GraphChanges::default();
        changes.objects.added.insert(ObjectId(4));
        changes.objects.removed.insert(ObjectId(2));
        changes.merged.insert(ObjectId(2), ObjectId(1));
        changes.rooms.updated.insert(RoomId(1));
        changes.edges.added.insert((ObjectId(4), ObjectId(1)));
        changes.room_edges.removed.insert((RoomId(1), RoomId(2)));
        changes.building_updated = true;
        changes.scene.removed.insert(ObjectId(1));
        changes.scene.moved.insert(ObjectId(1), ObjectId(4));
        changes.scene.added.insert(ObjectId(5));
        let rows = rows_from(&changes);
        assert!(
            rows.iter().any(|r| r.kind == "scene" && r.action == "moved" && r.target.as_deref() == Some("4"))
        );
        assert!(rows.iter().any(|r| r.kind == "relation" && r.item == "4-1" && r.action == "added"));
        assert!(rows.iter().any(|r| r.action == "merged" && r.target.as_deref() == Some("1")));
        assert_eq!(compose(&rows), changes);
    }

    #[test]
    fn the_body_carries_current_items_and_keys_of_removed_ones() {
        let graph = json!({"objects": [{"id": 1, "label": "sofa"}], "rooms": [],
            "edges": [{"source": 1, "target": 4, "predicates": ["next to"]}], "room_edges": []})
        .to_string();
        let items = Items::from_graph_json(&graph).unwrap();
        let rows = vec![
            row(1, "object", "1", "added", None),
            row(1, "object", "9", "removed", None),
            row(1, "relation", "1-4", "updated", None),
            row(1, "relation", "4-9", "removed", None),
        ];
        let v: Value = serde_json::to_value(net_body(&compose(&rows), &items)).unwrap();
        assert_eq!(v["objects"]["added"][0]["label"], "sofa");
        assert_eq!(v["objects"]["removed"], json!([9]));
        assert_eq!(v["objects"]["merged"], json!([]));
        assert_eq!(v["relations"]["updated"][0]["predicates"][0], "next to");
        assert_eq!(v["relations"]["removed"], json!([[4, 9]]));
        assert_eq!(v["rooms"], json!({"added": [], "updated": [], "removed": []}));
        assert_eq!(v["building_updated"], false);
    }

    #[test]
    fn scene_changes_compose_removed_then_back_as_nothing_and_reach_the_body() {
        let rows = vec![
            row(1, "scene", "3", "removed", None),
            row(1, "object", "3", "updated", None),
            row(2, "scene", "7", "removed", None),
            row(2, "scene", "7", "moved", Some("12")),
            row(2, "object", "12", "added", None),
            row(3, "scene", "3", "present_again", None),
            row(3, "scene", "13", "added", None),
            row(3, "scene", "x", "removed", None),
        ];
        let net = compose(&rows);
        assert!(!net.scene.removed.contains(&ObjectId(3)) && net.scene.present_again.is_empty());
        assert_eq!(net.scene.removed, BTreeSet::from([ObjectId(7)]));
        let graph = json!({"objects": [], "rooms": [], "edges": [], "room_edges": []}).to_string();
        let v: Value =
            serde_json::to_value(net_body(&net, &Items::from_graph_json(&graph).unwrap())).unwrap();
        assert_eq!(v["scene"]["moved"], json!([{"from": 7, "to": 12}]));
        assert_eq!((v["scene"]["removed"].clone(), v["scene"]["added"].clone()), (json!([7]), json!([13])));
        // Seen again in place since version 1: back, and not moved.
        let later = compose(
            &[row(4, "scene", "7", "present_again", None)]
                .iter()
                .chain(&rows[2..5])
                .cloned()
                .collect::<Vec<_>>(),
        );
        assert!(later.scene.moved.contains_key(&ObjectId(7)), "log order: the move came after");
        let back = compose(rows[2..5].iter().chain(&[row(4, "scene", "7", "present_again", None)]));
        assert!(back.scene.moved.is_empty() && back.scene.removed.is_empty());
    }

    #[test]
    fn an_undone_move_or_addition_cancels_it_or_is_reported_when_it_came_before() {
        let rows = vec![
            row(1, "scene", "7", "moved", Some("12")),
            row(1, "scene", "13", "added", None),
            row(2, "scene", "7", "move_undone", None),
            row(2, "scene", "13", "added_withdrawn", None),
            row(3, "scene", "7", "moved", Some("14")),
        ];
        // Over all three versions: the move to 14 stands, the addition is nothing.
        let all = compose(&rows);
        assert_eq!(all.scene.moved.get(&ObjectId(7)), Some(&ObjectId(14)));
        assert!(all.scene.added.is_empty() && all.scene.moves_undone.is_empty());
        assert!(all.scene.added_withdrawn.is_empty());
        // Since version 1 (the client has the move to 12 and the addition): both undone, then a move.
        let since_one = compose(&rows[2..4]);
        assert!(since_one.scene.moves_undone.contains(&ObjectId(7)));
        assert!(since_one.scene.added_withdrawn.contains(&ObjectId(13)));
        let graph = json!({"objects": [], "rooms": [], "edges": [], "room_edges": []}).to_string();
        let v: Value =
            serde_json::to_value(net_body(&since_one, &Items::from_graph_json(&graph).unwrap())).unwrap();
        assert_eq!(
            (v["scene"]["moves_undone"].clone(), v["scene"]["added_withdrawn"].clone()),
            (json!([7]), json!([13]))
        );
        let relinked = compose(&rows[2..]);
        assert_eq!(relinked.scene.moved.get(&ObjectId(7)), Some(&ObjectId(14)));
        assert!(relinked.scene.moves_undone.is_empty(), "linked again: a move");
        // The rows of a chunk's changes carry them.
        let mut changes = GraphChanges::default();
        changes.scene.moves_undone.insert(ObjectId(7));
        changes.scene.added_withdrawn.insert(ObjectId(13));
        let back = compose(&rows_from(&changes));
        assert_eq!(back.scene, changes.scene);
    }
}
