//! Tests of the graph's JSON file: round trips, the loader's checks, old files.

use super::*;
use crate::fixtures::tiny_graph;

/// One room, two box-only objects, one relation with an unknown closest distance.
fn snapshot_graph() -> SceneGraph {
    let mut g = SceneGraph::default();
    g.building_mut().name = "flat".into();
    let room = g.insert_room(RoomNode::new("kitchen").with_instance(1));
    let b = |min: [f64; 3], max: [f64; 3]| {
        ObjectGeometry::from_aabb(Aabb::new(Point3::from(min), Point3::from(max)))
    };
    let cup = g.insert_object(
        ObjectNode::new("cup", b([0.0, 0.0, 1.0], [0.1, 0.1, 1.1]))
            .with_category("tableware")
            .with_source(0, 3)
            .with_confidence(0.75),
    );
    let table =
        g.insert_object(ObjectNode::new("table", b([-0.5, -0.5, 0.0], [0.5, 0.5, 1.0])).with_source(0, 1));
    g.set_object_room(cup, Some(room)).expect("known");
    g.add_relation(cup, "on", table, 2).expect("known");
    g.set_relation_distances(cup, table, 0.6, f64::NAN).expect("known");
    g
}

/// The saved form of [`snapshot_graph`], pretty-printed (`src/snapshots/tiny_graph.json`).
const TINY_GRAPH_SNAPSHOT: &str = include_str!("../snapshots/tiny_graph.json");

/// Fails with the first lines where `actual` and `expected` differ, numbered, with context: a
/// snapshot mismatch reads as a diff, not as two long strings.
fn assert_same_lines(actual: &str, expected: &str) {
    let (a, e): (Vec<&str>, Vec<&str>) = (actual.lines().collect(), expected.lines().collect());
    let Some(first) = (0..a.len().max(e.len())).find(|&i| a.get(i) != e.get(i)) else { return };
    let mut diff = String::new();
    for i in first.saturating_sub(3)..(first + 4).min(a.len().max(e.len())) {
        match (e.get(i), a.get(i)) {
            (Some(x), Some(y)) if x == y => diff += &format!("  {:4} {x}\n", i + 1),
            (x, y) => {
                if let Some(x) = x {
                    diff += &format!("- {:4} {x}\n", i + 1);
                }
                if let Some(y) = y {
                    diff += &format!("+ {:4} {y}\n", i + 1);
                }
            }
        }
    }
    panic!("snapshot differs from line {} (- expected, + actual):\n{diff}", first + 1);
}

/// JSON text without the whitespace outside strings.
fn minified(json: &str) -> String {
    let (mut out, mut in_string, mut escaped) = (String::new(), false, false);
    for c in json.chars() {
        if in_string {
            in_string = escaped || c != '"';
            escaped = !escaped && c == '\\';
        } else if c.is_whitespace() {
            continue;
        } else {
            in_string = c == '"';
        }
        out.push(c);
    }
    out
}

#[test]
fn snapshot_of_a_tiny_graph() {
    let g = snapshot_graph();
    let pretty = g.to_json_string(&SaveOptions { pretty: true, ..Default::default() }).expect("serializes");
    assert_same_lines(&pretty, TINY_GRAPH_SNAPSHOT.trim_end());
    // The compact form is the same document.
    let compact = g.to_json_string(&SaveOptions::default()).expect("serializes");
    assert_eq!(compact, minified(TINY_GRAPH_SNAPSHOT));
}

#[test]
fn a_snapshot_mismatch_names_the_line() {
    let changed = TINY_GRAPH_SNAPSHOT.replacen("\"kitchen\"", "\"pantry\"", 1);
    let message = std::panic::catch_unwind(|| assert_same_lines(&changed, TINY_GRAPH_SNAPSHOT))
        .expect_err("differs")
        .downcast::<String>()
        .expect("a message");
    assert!(message.contains("- ") && message.contains("\"pantry\""), "{message}");
    assert!(message.contains("snapshot differs from line 24"), "{message}");
    assert_eq!(minified("{ \"a b\": [1, 2],\n \"c\\\" d\": \"e\" }"), "{\"a b\":[1,2],\"c\\\" d\":\"e\"}");
}

#[test]
fn round_trip_is_exact_including_nan() {
    let (mut g, t) = tiny_graph();
    g.set_relation_distances(t.sofa, t.table, f64::NAN, f64::INFINITY).expect("known");
    g.object_mut(t.lamp).expect("x").confidence = f64::NAN;
    let mut bytes = Vec::new();
    g.save_json(&mut bytes, &SaveOptions::default()).expect("saves");
    let back = SceneGraph::load_json(bytes.as_slice()).expect("loads");
    // Serializing the loaded graph gives the same bytes: every field survived.
    assert_eq!(back.to_json_string(&SaveOptions::default()).expect("x").as_bytes(), bytes.as_slice());
    assert!(back.pending_changes().is_empty());
    let r = back.relation(t.sofa, t.table).expect("edge");
    assert!(r.distance_m.is_nan() && r.closest_distance_m.is_nan(), "non-finite reads back as NaN");
    assert!(back.object(t.lamp).expect("x").confidence.is_nan());
    assert_eq!(back.object(t.lamp).expect("x").label(), "lamp \"A&B\" <tall>");
    for (id, n) in g.objects() {
        let m = back.object(id).expect("same ids");
        assert_eq!(m.cloud(), n.cloud());
        assert_eq!(m.geometry(), n.geometry());
        assert_eq!(m.observations, n.observations);
        assert_eq!(m.room(), n.room());
    }
    let preds = |g: &SceneGraph| g.relation(t.lamp, t.cup).map(|r| r.predicates.clone());
    assert_eq!(preds(&back), preds(&g));
    assert_eq!(back.room_adjacency(t.living, t.bedroom), Some(2));
    assert_eq!(back.room_objects(t.living).collect::<Vec<_>>(), [t.sofa, t.table, t.cup]);
    let cup_box = *back.object(t.cup).expect("x").bbox();
    assert_eq!(back.objects_near(&cup_box, 0.0), g.objects_near(&cup_box, 0.0), "index rebuilt");
    // Pretty output loads too.
    let pretty = g.to_json_string(&SaveOptions { pretty: true, ..Default::default() }).expect("x");
    assert!(pretty.starts_with("{\n  \"format\": \"zing3d-scene-graph\",\n  \"version\": 1,"));
    assert_eq!(SceneGraph::from_json_str(&pretty).expect("loads").num_objects(), 4);
}

#[test]
fn ids_are_not_reused_after_load() {
    let (mut g, t) = tiny_graph();
    g.remove_object(t.lamp);
    let back = SceneGraph::from_json_str(&g.to_json_string(&SaveOptions::default()).expect("x")).expect("x");
    let mut back = back;
    let id = back.insert_object(ObjectNode::new(
        "new",
        ObjectGeometry::from_aabb(*g.object(t.cup).expect("x").bbox()),
    ));
    assert_eq!(id, ObjectId(t.lamp.0 + 1));
    assert_eq!(back.insert_room(RoomNode::new("hall")), RoomId(2));
}

#[test]
fn clouds_can_be_left_out() {
    let (g, t) = tiny_graph();
    let json = g.to_json_string(&SaveOptions { include_clouds: false, pretty: false }).expect("x");
    assert!(json.contains("\"cloud\":null"));
    let back = SceneGraph::from_json_str(&json).expect("loads");
    assert!(back.object(t.sofa).expect("x").cloud().is_empty());
    assert_eq!(back.object(t.sofa).expect("x").bbox(), g.object(t.sofa).expect("x").bbox());
}

#[test]
fn load_checks_header_and_references() {
    let good: serde_json::Value =
        serde_json::from_str(&snapshot_graph().to_json_string(&SaveOptions::default()).expect("x"))
            .expect("x");
    let with = |f: &dyn Fn(&mut serde_json::Value)| {
        let mut v = good.clone();
        f(&mut v);
        SceneGraph::from_json_str(&v.to_string())
    };
    assert!(matches!(
        with(&|v| v["format"] = "something-else".into()),
        Err(GraphError::WrongFormat { found: Some(f) }) if f == "something-else"
    ));
    assert!(matches!(SceneGraph::from_json_str("[1, 2]"), Err(GraphError::WrongFormat { found: None })));
    let e = with(&|v| v["version"] = 2.into()).expect_err("future version");
    assert!(matches!(e, GraphError::UnsupportedVersion { found: Some(2), supported: 1 }));
    assert_eq!(e.to_string(), "unsupported zing3d scene graph version \"2\" (this build reads version 1)");
    assert!(matches!(
        with(&|v| {
            v.as_object_mut().map(|o| o.remove("version"));
        }),
        Err(GraphError::UnsupportedVersion { found: None, .. })
    ));
    assert!(matches!(with(&|v| v["edges"][0]["target"] = 7.into()), Err(GraphError::InvalidFile(_))));
    assert!(matches!(with(&|v| v["edges"][0]["target"] = 0.into()), Err(GraphError::InvalidFile(_))));
    assert!(matches!(with(&|v| v["objects"][1]["id"] = 0.into()), Err(GraphError::InvalidFile(_))));
    assert!(matches!(with(&|v| v["objects"][0]["room_id"] = 5.into()), Err(GraphError::InvalidFile(_))));
    assert!(matches!(
        with(&|v| v["objects"][0]["cloud"] =
            serde_json::json!({"num_points": 1, "points": [1.0, 2.0], "colors": []})),
        Err(GraphError::InvalidFile(_))
    ));
    assert!(matches!(with(&|v| v["objects"][0]["label"] = 3.into()), Err(GraphError::Json(_))));
    assert!(matches!(
        with(&|v| v["config"]["voxel_size_m"] = (-1.0).into()),
        Err(GraphError::InvalidConfig(_))
    ));
    assert!(matches!(SceneGraph::from_json_str("{not json"), Err(GraphError::Json(_))));
}

fn snapshot_value() -> serde_json::Value {
    serde_json::from_str(&snapshot_graph().to_json_string(&SaveOptions::default()).expect("x")).expect("x")
}

#[test]
fn next_object_id_at_u32_max_gives_ids_exhausted_instead_of_overflowing() {
    let mut v = snapshot_value();
    v["next_object_id"] = (u32::MAX - 1).into();
    v["next_room_id"] = u32::MAX.into();
    let mut g = SceneGraph::from_json_str(&v.to_string()).expect("ids 0 and 1 are below the counters");
    let node = || ObjectNode::new("late", small_box());
    // The last id is handed out; the one after cannot be.
    assert_eq!(g.try_insert_object(node()).expect("one id left"), ObjectId(u32::MAX - 1));
    g.drain_changes();
    let e = g.try_insert_object(node()).expect_err("no id left");
    assert!(matches!(e, GraphError::IdsExhausted { layer: "object" }), "{e:?}");
    assert_eq!(
        e.to_string(),
        "cannot add another object: every object id up to 4294967294 has been handed out and ids are \
         never reused"
    );
    assert_eq!(g.num_objects(), 3, "a failed insert changes nothing");
    assert!(g.pending_changes().is_empty());
    let e = g.try_insert_room(RoomNode::new("hall")).expect_err("no room id left");
    assert!(matches!(e, GraphError::IdsExhausted { layer: "room" }), "{e:?}");
    assert_eq!(g.num_rooms(), 1);
    // The exhausted counters save and load as they are.
    let back =
        SceneGraph::from_json_str(&g.to_json_string(&SaveOptions::default()).expect("x")).expect("loads");
    assert_eq!(back.next_ids(), (u32::MAX, u32::MAX));
}

fn small_box() -> ObjectGeometry {
    ObjectGeometry::from_aabb(Aabb::new(Point3::new(0.0, 0.0, 0.0), Point3::new(0.1, 0.1, 0.1)))
}

#[test]
#[should_panic(expected = "cannot add another object: every object id up to 4294967294")]
fn insert_object_with_exhausted_ids_panics_with_the_reason_in_every_build() {
    let mut v = snapshot_value();
    v["next_object_id"] = u32::MAX.into();
    let mut g = SceneGraph::from_json_str(&v.to_string()).expect("loads");
    g.insert_object(ObjectNode::new("late", small_box()));
}

#[test]
fn load_rejects_next_ids_not_above_every_id() {
    let with = |f: &dyn Fn(&mut serde_json::Value)| {
        let mut v = snapshot_value();
        f(&mut v);
        SceneGraph::from_json_str(&v.to_string())
    };
    let message = |r: Result<SceneGraph>| match r {
        Err(GraphError::InvalidFile(m)) => m,
        other => panic!("expected InvalidFile, got {other:?}"),
    };
    // Objects 0 and 1: next_object_id 1 would hand out 1 again.
    assert_eq!(
        message(with(&|v| v["next_object_id"] = 1.into())),
        "next_object_id is 1 but the file has object id 1: the next id must be above every object id, \
         or ids would be handed out twice"
    );
    assert!(message(with(&|v| v["next_room_id"] = 0.into())).contains("next_room_id is 0"));
    // An id the graph never assigns.
    let e = message(with(&|v| {
        v["objects"][1]["id"] = u32::MAX.into();
        v["edges"][0]["target"] = u32::MAX.into();
        v["next_object_id"] = u32::MAX.into();
    }));
    assert_eq!(e, "object id 4294967295 is out of range: the largest id a graph assigns is 4294967294");
    assert!(message(with(&|v| v["next_object_id"] = 0.into())).contains("object id 1"));
    // Counters above the ids are fine (removed objects leave gaps), and empty layers take any counter.
    assert!(with(&|v| v["next_object_id"] = 40.into()).is_ok());
    assert!(
        with(&|v| {
            v["rooms"] = serde_json::json!([]);
            v["objects"][0]["room_id"] = serde_json::Value::Null;
            v["next_room_id"] = 0.into();
        })
        .is_ok()
    );
}

#[test]
fn load_of_hostile_numbers_does_not_panic() {
    let mut v = snapshot_value();
    // Unknown (null = NaN) and extreme coordinates, a subnormal index cell, extreme counts.
    v["config"]["spatial_cell_m"] = 5e-324.into();
    v["config"]["max_points_per_object"] = 1.into();
    v["config"]["max_descriptions"] = 0.into();
    v["config"]["max_observations"] = 1.into();
    v["config"]["voxel_size_m"] = 1e-30.into();
    let huge = serde_json::json!([1e308, 1e308, 1e308]);
    let nan = serde_json::json!([null, null, null]);
    v["objects"][0]["centroid"] = nan.clone();
    v["objects"][0]["bbox"] = serde_json::json!({"min": [-1e308, -1e308, -1e308], "max": huge});
    v["objects"][0]["confidence"] = serde_json::Value::Null;
    v["objects"][0]["label_votes"] = serde_json::json!({"cup": u32::MAX, "mug": u32::MAX});
    v["objects"][0]["gravity_box"] = serde_json::json!({
        "center": nan, "half_extents": huge, "yaw_rad": null, "up": [0.0, 0.0, 1.0]});
    v["objects"][0]["cloud"] = serde_json::json!({
        "num_points": 3, "points": [null, 0.0, 0.0, 3e38, -3e38, 1.0, 0.0, 0.0, 0.0], "colors": []});
    v["objects"][1]["bbox"] = serde_json::json!({"min": nan, "max": [1.0, 1.0, 1.0]});
    v["objects"][1]["label_votes"] = serde_json::json!({"cup": u32::MAX});
    v["edges"][0]["predicate_details"][0]["support"] = u32::MAX.into();
    v["edges"][0]["distance_m"] = 1e308.into();
    v["rooms"][0]["extent"] = serde_json::json!({"min": huge, "max": nan});
    v["rooms"][0]["instance"] = u32::MAX.into();
    let mut g = SceneGraph::from_json_str(&v.to_string()).expect("loads");
    let (cup, table) = (ObjectId(0), ObjectId(1));
    assert!(g.object(cup).is_some_and(|n| n.cloud().len() <= 1), "capped at one point");
    let everywhere = Aabb::new(Point3::new(-1e300, -1e300, -1e300), Point3::new(1e300, 1e300, 1e300));
    assert_eq!(g.objects_near(&everywhere, 0.0), [cup], "a NaN box is never near");
    g.refresh_relation_distances(cup).expect("known");
    g.add_relation(cup, "on", table, u32::MAX).expect("saturates");
    assert_eq!(g.relation(cup, table).and_then(|r| r.predicate("on")).map(|p| p.support), Some(u32::MAX));
    g.fit_room_extent(RoomId(0)).expect("known");
    let options = crate::ExportOptions { include_contradicted: true };
    g.write_graphml(&mut Vec::new(), &options).expect("exports");
    g.write_dot(&mut Vec::new(), &options).expect("exports");
    g.write_node_link_json(&mut Vec::new(), &options).expect("exports");
    g.write_ply(&mut Vec::new(), &crate::PlyOptions::default()).expect("exports");
    g.merge_objects(table, cup).expect("merges");
    assert_eq!(g.object(table).map(|n| n.label_votes().count("cup")), Some(u32::MAX), "votes saturate");
    let id = g.try_insert_object(ObjectNode::new("x", small_box())).expect("x");
    assert_eq!(id, ObjectId(2));
    let text = g.to_json_string(&SaveOptions::default()).expect("saves");
    SceneGraph::from_json_str(&text).expect("loads back");
}

#[test]
fn storeys_stairs_and_rooms_on_them_round_trip_and_bad_ones_are_refused() {
    let (mut g, t) = tiny_graph();
    let floors = vec![
        FloorNode { index: 0, height_m: 0.0, ceiling_m: Some(2.6), map: Some("map_0.yaml".into()) },
        FloorNode { index: 1, height_m: 2.8, ceiling_m: None, map: None },
    ];
    let stair = Stair {
        lower: 0,
        upper: 1,
        bottom_in_world: Point3::new(1.0, 5.0, 0.0),
        top_in_world: Point3::new(1.0, 1.0, 2.8),
        traversals: 1,
    };
    g.set_floor_layer(floors.clone(), vec![stair]).expect("valid");
    g.room_mut(t.living).expect("x").floor = Some(0);
    g.room_mut(t.bedroom).expect("x").floor = Some(1);
    let json = g.to_json_string(&SaveOptions::default()).expect("saves");
    let back = SceneGraph::from_json_str(&json).expect("loads");
    assert_eq!(back.floors(), floors.as_slice());
    assert_eq!(back.stairs(), &[stair]);
    assert_eq!(back.room_floor(t.bedroom).map(|f| f.index), Some(1));
    assert!((back.stairs()[0].length_m() - (16.0f64 + 2.8 * 2.8).sqrt()).abs() < 1e-12);
    let v: serde_json::Value = serde_json::from_str(&json).expect("json");
    assert_eq!(v["floors"][1]["name"], "floor 1");
    assert_eq!(v["floors"][1]["rooms"], serde_json::json!([t.bedroom.0]));
    assert_eq!(v["stairs"][0]["floors"], serde_json::json!([0, 1]));
    // A graph without storeys writes neither key, and an older file without them loads with none.
    let (plain, _) = tiny_graph();
    let plain_json = plain.to_json_string(&SaveOptions::default()).expect("saves");
    assert!(!plain_json.contains("\"floors\"") && !plain_json.contains("\"stairs\""));
    assert!(SceneGraph::from_json_str(&plain_json).expect("loads").floors().is_empty());
    // Bad layers are refused, in memory and on load.
    let mut bad = floors.clone();
    bad[1].height_m = -1.0;
    assert!(g.clone().set_floor_layer(bad, Vec::new()).is_err(), "heights must rise");
    let up_to_two = Stair { upper: 2, ..stair };
    assert!(g.clone().set_floor_layer(floors.clone(), vec![up_to_two]).is_err(), "unknown storey");
    for (from, to) in [
        ("\"index\":1", "\"index\":3"),
        ("\"floors\":[0,1]", "\"floors\":[1,0]"),
        ("\"floor\":1", "\"floor\":7"),
    ] {
        assert!(json.contains(from), "{from}");
        let err = SceneGraph::from_json_str(&json.replacen(from, to, 1)).expect_err(to);
        assert!(matches!(err, GraphError::InvalidFile(_)), "{to}: {err}");
    }
    // Dropping the upper storey clears the floor of the room on it.
    g.set_floor_layer(floors[..1].to_vec(), Vec::new()).expect("valid");
    assert_eq!(g.room(t.bedroom).expect("x").floor, None);
    assert_eq!(g.room(t.living).expect("x").floor, Some(0));
}

#[test]
fn sightings_round_trip_and_a_merge_keeps_the_first_and_the_last() {
    let mut g = snapshot_graph();
    let ids: Vec<ObjectId> = g.objects().map(|(id, _)| id).collect();
    let s = |visit, frame_index, timestamp_s| Sighting { visit, frame_index, timestamp_s };
    g.object_mut(ids[0]).expect("x").note_seen(s(1, 40, Some(4.0)));
    g.object_mut(ids[0]).expect("x").note_seen(s(1, 10, Some(1.0)));
    g.object_mut(ids[0]).expect("x").note_seen(s(1, 20, Some(2.0)));
    g.object_mut(ids[1]).expect("x").note_seen(s(2, 3, None));
    let o = g.object(ids[0]).expect("x").clone();
    assert_eq!((o.first_seen, o.last_seen), (Some(s(1, 10, Some(1.0))), Some(s(1, 40, Some(4.0)))));
    let text = g.to_json_string(&SaveOptions::default()).expect("saved");
    let back = SceneGraph::from_json_str(&text).expect("loaded");
    let b = back.object(ids[0]).expect("x");
    assert_eq!((b.first_seen, b.last_seen), (o.first_seen, o.last_seen));
    assert_eq!(back.object(ids[1]).expect("x").first_seen, Some(s(2, 3, None)));
    // A later visit's frame 3 comes after the first visit's frame 40.
    g.merge_objects(ids[0], ids[1]).expect("merged");
    let m = g.object(ids[0]).expect("x");
    assert_eq!((m.first_seen, m.last_seen), (Some(s(1, 10, Some(1.0))), Some(s(2, 3, None))));
    // Files written before sightings load without them, and a node never seen writes none.
    let old = SceneGraph::from_json_str(TINY_GRAPH_SNAPSHOT).expect("old file");
    assert!(old.objects().all(|(_, o)| o.first_seen.is_none() && o.last_seen.is_none()));
    assert!(!snapshot_graph().to_json_string(&SaveOptions::default()).expect("saved").contains("first_seen"));
}

#[test]
fn moves_and_added_objects_round_trip_and_a_one_way_link_is_refused() {
    let mut g = snapshot_graph();
    let ids: Vec<ObjectId> = g.objects().map(|(id, _)| id).collect();
    let at = Sighting { visit: 2, frame_index: 5, timestamp_s: Some(0.5) };
    g.link_move(ids[0], ids[1], at).expect("linked");
    let third = g.insert_object(ObjectNode::new(
        "box",
        ObjectGeometry::from_aabb(Aabb::new(Point3::new(2.0, 0.0, 0.0), Point3::new(2.4, 0.4, 0.4))),
    ));
    g.set_added(third, Some(at)).expect("added");
    let text = g.to_json_string(&SaveOptions::default()).expect("saved");
    let v: serde_json::Value = serde_json::from_str(&text).expect("json");
    let node = |i: usize| &v["objects"][i];
    let (a, b) = (u64::from(ids[0].0), u64::from(ids[1].0));
    assert_eq!((node(0)["moved_to"].as_u64(), node(1)["moved_from"].as_u64()), (Some(b), Some(a)));
    assert_eq!(node(1)["identity"].as_u64(), Some(a), "one identity across the move");
    assert!(node(2).get("identity").is_none() && node(2)["added"]["visit"] == 2);
    let back = SceneGraph::from_json_str(&text).expect("loaded");
    assert_eq!(back.moves().collect::<Vec<_>>(), vec![(ids[0], ids[1])]);
    assert_eq!(back.object(ids[0]).expect("x").removed, Some(at));
    assert_eq!(back.object(third).expect("x").added, Some(at));
    // A link the other end does not name is a corrupt file.
    let broken = text.replacen(&format!("\"moved_from\":{a}"), &format!("\"moved_from\":{}", third.0), 1);
    assert_ne!(broken, text);
    let err = SceneGraph::from_json_str(&broken).expect_err("refused").to_string();
    assert!(err.contains("moved"), "{err}");
}
