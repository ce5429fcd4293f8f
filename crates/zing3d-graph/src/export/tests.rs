//! Tests of the exports: each format parsed back by a reader of its own.

use serde_json::{Value, json};

use super::dot::{DOT_ELLIPSIS, MAX_DOT_STRING_BYTES, dot_escape};
use super::graphml::{GRAPHML_KEYS, xml_double, xml_escape};
use super::*;
use crate::fixtures::tiny_graph;
use crate::ids::{Layer, NodeId, RoomId};
use quick_xml::Reader;
use quick_xml::events::Event;

const LAMP: &str = "lamp \"A&B\" <tall>";

#[derive(Debug, Default)]
struct ParsedGraphml {
    nodes: Vec<String>,
    edges: Vec<(String, String)>,
    keys: Vec<(String, String)>,
    /// Text of every `<data>` element, entities resolved.
    data: Vec<(String, String)>,
    /// The same, with what it belongs to: a node's id, `"<source>-><target>"` for an edge, `""` for
    /// the graph.
    owned_data: Vec<(String, String, String)>,
}

impl ParsedGraphml {
    /// The value of `key` on `owner` (a node id, or `"<source>-><target>"`).
    fn value(&self, owner: &str, key: &str) -> Option<&str> {
        self.owned_data.iter().find(|(o, k, _)| o == owner && k == key).map(|(_, _, v)| v.as_str())
    }
}

fn attr(e: &quick_xml::events::BytesStart<'_>, name: &[u8]) -> Option<String> {
    e.attributes()
        .filter_map(|a| a.ok())
        .find(|a| a.key.as_ref() == name)
        .map(|a| a.unescape_value().expect("valid attribute").into_owned())
}

fn parse_graphml(xml: &str) -> ParsedGraphml {
    let mut reader = Reader::from_str(xml);
    let mut out = ParsedGraphml::default();
    let mut current_key: Option<String> = None;
    let mut owner = String::new();
    let mut text = String::new();
    loop {
        match reader.read_event().expect("well-formed XML") {
            Event::Start(e) | Event::Empty(e) if e.name().as_ref() == b"node" => {
                out.nodes.push(attr(&e, b"id").expect("node id"));
                owner = attr(&e, b"id").expect("node id");
            }
            Event::Start(e) | Event::Empty(e) if e.name().as_ref() == b"edge" => {
                let (source, target) =
                    (attr(&e, b"source").expect("source"), attr(&e, b"target").expect("target"));
                owner = format!("{source}->{target}");
                out.edges.push((source, target));
            }
            Event::Start(e) | Event::Empty(e) if e.name().as_ref() == b"key" => {
                out.keys.push((attr(&e, b"attr.name").expect("name"), attr(&e, b"attr.type").expect("type")));
            }
            Event::Start(e) if e.name().as_ref() == b"data" => {
                current_key = attr(&e, b"key");
                text.clear();
            }
            Event::Text(t) if current_key.is_some() => text.push_str(&t.decode().expect("utf-8")),
            Event::GeneralRef(r) if current_key.is_some() => {
                match r.resolve_char_ref().expect("valid char ref") {
                    Some(c) => text.push(c),
                    None => {
                        let name = r.decode().expect("utf-8");
                        let entity = format!("&{name};");
                        text.push_str(&quick_xml::escape::unescape(&entity).expect("predefined"));
                    }
                }
            }
            Event::End(e) if e.name().as_ref() == b"data" => {
                if let Some(k) = current_key.take() {
                    out.owned_data.push((owner.clone(), k.clone(), text.clone()));
                    out.data.push((k, std::mem::take(&mut text)));
                }
            }
            Event::Eof => break,
            _ => {}
        }
    }
    out
}

/// [`tiny_graph`] with the rooms' regions of floor (the living room an L, the bedroom a rectangle) and a
/// doorway 0.8 m wide between them, as the engine's room segmentation sets them.
fn tiny_graph_with_regions() -> (SceneGraph, crate::fixtures::TinyIds) {
    use crate::{Doorway, RoomRegion};
    use nalgebra::Point3;
    let (mut g, t) = tiny_graph();
    let outline = |pts: &[[f64; 2]]| pts.iter().map(|p| Point3::new(p[0], p[1], 0.0)).collect::<Vec<_>>();
    g.room_mut(t.living).expect("room").region = Some(RoomRegion {
        polygon_in_world: outline(&[[0.0, 0.0], [4.0, 0.0], [4.0, 2.0], [2.0, 2.0], [2.0, 4.0], [0.0, 4.0]]),
        area_m2: 12.0,
    });
    g.room_mut(t.bedroom).expect("room").region = Some(RoomRegion {
        polygon_in_world: outline(&[[4.0, 0.0], [7.0, 0.0], [7.0, 6.0], [4.0, 6.0]]),
        area_m2: 18.24,
    });
    let doorway = Doorway { position_in_world: Point3::new(4.0, 1.0, 0.0), width_m: 0.8 };
    g.set_room_edge(t.living, t.bedroom, 2, Some(doorway)).expect("known rooms");
    (g, t)
}

/// [`tiny_graph`] on two storeys, as the engine's floor layer sets them: the living room on floor 0
/// (at 0 m, ceiling 2.6 m, its map named), the bedroom on floor 1 (at 2.8 m, nothing else known), a
/// hallway (room 2) on neither, and stairs climbed three times from (1, 5, 0) to (1, 1, 2.8).
fn tiny_graph_with_floors() -> (SceneGraph, crate::fixtures::TinyIds, RoomId) {
    use crate::{FloorNode, RoomNode, Stair};
    use nalgebra::Point3;
    let (mut g, t) = tiny_graph();
    let hallway = g.insert_room(RoomNode::new("hallway"));
    let floors = vec![
        FloorNode { index: 0, height_m: 0.0, ceiling_m: Some(2.6), map: Some("map_0.yaml".into()) },
        FloorNode { index: 1, height_m: 2.8, ceiling_m: None, map: None },
    ];
    let stair = Stair {
        lower: 0,
        upper: 1,
        bottom_in_world: Point3::new(1.0, 5.0, 0.0),
        top_in_world: Point3::new(1.0, 1.0, 2.8),
        traversals: 3,
    };
    g.set_floor_layer(floors, vec![stair]).expect("a valid floor layer");
    g.room_mut(t.living).expect("room").floor = Some(0);
    g.room_mut(t.bedroom).expect("room").floor = Some(1);
    (g, t, hallway)
}

fn graphml(g: &SceneGraph, options: &ExportOptions) -> String {
    let mut buf = Vec::new();
    g.write_graphml(&mut buf, options).expect("writes");
    String::from_utf8(buf).expect("utf-8")
}

#[test]
fn graphml_parses_with_the_right_counts_and_escaping() {
    let (g, t) = tiny_graph();
    let p = parse_graphml(&graphml(&g, &ExportOptions::default()));
    assert_eq!(p.nodes.len(), 1 + 2 + 4);
    assert_eq!(p.nodes[..3], ["building", "room:0", "room:1"]);
    // 2 building->room, 4 room->object, 2 live relations (lamp->cup is only contradicted), 1 adjacency.
    assert_eq!(p.edges.len(), 2 + 4 + 2 + 1);
    assert!(!p.edges.contains(&(format!("{}", t.lamp), format!("{}", t.cup))));
    assert!(p.edges.contains(&("object:2".into(), "object:1".into())));
    assert!(p.keys.contains(&("confidence".into(), "double".into())));
    assert!(p.data.contains(&("n_label".into(), LAMP.into())), "{:?}", p.data);
    assert!(p.data.contains(&("n_description".into(), "it's <b>bright</b> & \"tall\"".into())));
    let predicates: Vec<&str> =
        p.data.iter().filter(|(k, _)| k == "e_predicates").map(|(_, v)| v.as_str()).collect();
    assert_eq!(predicates, ["next to", "on"], "contradicted 'inside' is left out");
    let all = parse_graphml(&graphml(&g, &ExportOptions { include_contradicted: true }));
    assert_eq!(all.edges.len(), 10);
    let predicates: Vec<&str> =
        all.data.iter().filter(|(k, _)| k == "e_predicates").map(|(_, v)| v.as_str()).collect();
    assert_eq!(predicates, ["next to", "inside; on", "on"]);
}

#[test]
fn graphml_carries_room_regions_and_doorways() {
    let (g, _) = tiny_graph_with_regions();
    let p = parse_graphml(&graphml(&g, &ExportOptions::default()));
    for (name, ty) in [("area_m2", "double"), ("polygon", "string"), ("doorway_width_m", "double")] {
        assert!(p.keys.contains(&(name.into(), ty.into())), "key {name}: {:?}", p.keys);
    }
    let values = |key: &str| -> Vec<&str> {
        p.data.iter().filter(|(k, _)| k == key).map(|(_, v)| v.as_str()).collect()
    };
    assert_eq!(values("n_area_m2"), ["12", "18.24"]);
    let polygons: Vec<Vec<[f64; 3]>> = values("n_polygon")
        .iter()
        .map(|t| serde_json::from_str(t).expect("a JSON array of points"))
        .collect();
    assert_eq!(polygons.len(), 2);
    assert_eq!(polygons[0].len(), 6);
    assert_eq!(polygons[0][2], [4.0, 2.0, 0.0]);
    assert_eq!(polygons[1], [[4.0, 0.0, 0.0], [7.0, 0.0, 0.0], [7.0, 6.0, 0.0], [4.0, 6.0, 0.0]]);
    assert_eq!(values("e_doorway_x"), ["4"]);
    assert_eq!(values("e_doorway_y"), ["1"]);
    assert_eq!(values("e_doorway_z"), ["0"]);
    assert_eq!(values("e_doorway_width_m"), ["0.8"]);
    // A graph without regions or doorways writes neither (the keys are declared all the same).
    let (plain, _) = tiny_graph();
    let p = parse_graphml(&graphml(&plain, &ExportOptions::default()));
    assert!(
        !p.data.iter().any(|(k, _)| k.contains("polygon") || k.contains("area") || k.contains("doorway"))
    );
}

#[test]
fn node_link_json_carries_room_regions_and_doorways() {
    let (g, t) = tiny_graph_with_regions();
    let v = g.node_link_json(&ExportOptions::default());
    let node =
        |id: String| v["nodes"].as_array().expect("nodes").iter().find(|n| n["id"] == id).expect("node");
    let living = node(format!("{}", NodeId::Room(t.living)));
    assert_eq!(living["area_m2"], 12.0);
    assert_eq!(living["polygon"].as_array().map(Vec::len), Some(6));
    assert_eq!(living["polygon"][3], json!([2.0, 2.0, 0.0]));
    assert_eq!(node(format!("{}", NodeId::Room(t.bedroom)))["area_m2"], 18.24);
    let adjacent: Vec<&Value> =
        v["links"].as_array().expect("links").iter().filter(|l| l["kind"] == "adjacent").collect();
    assert_eq!(adjacent.len(), 1);
    assert_eq!(adjacent[0]["traversals"], 2);
    assert_eq!(adjacent[0]["doorway_position"], json!([4.0, 1.0, 0.0]));
    assert_eq!(adjacent[0]["doorway_width_m"], 0.8);
    // Without them: null, as other missing room attributes are.
    let (plain, t) = tiny_graph();
    let v = plain.node_link_json(&ExportOptions::default());
    let living = v["nodes"]
        .as_array()
        .expect("nodes")
        .iter()
        .find(|n| n["id"] == format!("{}", NodeId::Room(t.living)));
    let living = living.expect("living room");
    assert!(living["area_m2"].is_null() && living["polygon"].is_null());
    let link =
        v["links"].as_array().expect("links").iter().find(|l| l["kind"] == "adjacent").expect("adjacency");
    assert!(link["doorway_position"].is_null() && link["doorway_width_m"].is_null());
}

#[test]
fn dot_labels_doorways_and_room_areas() {
    let (g, _) = tiny_graph_with_regions();
    let dot = dot(&g);
    assert!(
        dot.contains(r#""room:0" -> "room:1" [dir=none, style=dashed, label="2, doorway 0.8 m"];"#),
        "{dot}"
    );
    assert!(dot.contains(r#""room:0" [label="living room\n12 m²", shape=folder];"#), "{dot}");
    assert!(dot.contains(r#""room:1" [label="bedroom #2\n18.2 m²", shape=folder];"#), "{dot}");
    assert_eq!(super::dot::short_number(0.80, 2), "0.8");
    assert_eq!(super::dot::short_number(2.0, 2), "2");
    assert_eq!(super::dot::short_number(0.866, 2), "0.87");
    assert_eq!(super::dot::short_number(12.0, 0), "12");
}

#[test]
fn graphml_hangs_rooms_under_their_floors_and_carries_the_stairs() {
    let (g, t, hallway) = tiny_graph_with_floors();
    let p = parse_graphml(&graphml(&g, &ExportOptions::default()));
    assert_eq!(p.nodes[..5], ["building", "floor:0", "floor:1", "room:0", "room:1"]);
    for (name, ty) in
        [("height_m", "double"), ("ceiling_m", "double"), ("bottom_z", "double"), ("top_x", "double")]
    {
        assert!(p.keys.contains(&(name.into(), ty.into())), "key {name}: {:?}", p.keys);
    }
    assert_eq!(p.keys.iter().filter(|(n, _)| n == "traversals").count(), 1, "one traversals key, a long");
    assert_eq!(p.value("floor:0", "n_layer"), Some("floor"));
    assert_eq!(p.value("floor:0", "n_label"), Some("floor 0"));
    assert_eq!(p.value("floor:0", "n_height_m"), Some("0"));
    assert_eq!(p.value("floor:0", "n_ceiling_m"), Some("2.6"));
    assert_eq!(p.value("floor:0", "n_map"), Some("map_0.yaml"));
    assert_eq!(p.value("floor:1", "n_index"), Some("1"));
    assert_eq!(p.value("floor:1", "n_height_m"), Some("2.8"));
    assert_eq!((p.value("floor:1", "n_ceiling_m"), p.value("floor:1", "n_map")), (None, None));
    // building -> floor -> room; the hallway, on no storey, stays under the building.
    let contains = |a: String, b: String| p.value(&format!("{a}->{b}"), "e_kind") == Some("contains");
    let (living, bedroom) = (NodeId::Room(t.living).to_string(), NodeId::Room(t.bedroom).to_string());
    assert!(contains("building".into(), "floor:0".into()) && contains("building".into(), "floor:1".into()));
    assert!(contains("floor:0".into(), living.clone()) && contains("floor:1".into(), bedroom.clone()));
    assert!(contains("building".into(), NodeId::Room(hallway).to_string()));
    assert!(
        !p.edges.contains(&("building".into(), living)) && !p.edges.contains(&("building".into(), bedroom))
    );
    // 2 building->floor, 3 ->room, 4 room->object, 2 relations, 1 adjacency, 1 stairs.
    assert_eq!(p.edges.len(), 2 + 3 + 4 + 2 + 1 + 1);
    let stairs = "floor:0->floor:1";
    assert_eq!(p.value(stairs, "e_kind"), Some("stairs"));
    assert_eq!(p.value(stairs, "e_traversals"), Some("3"));
    let ends: Vec<Option<&str>> = ["bottom_x", "bottom_y", "bottom_z", "top_x", "top_y", "top_z"]
        .iter()
        .map(|k| p.value(stairs, &format!("e_{k}")))
        .collect();
    assert_eq!(ends, [Some("1"), Some("5"), Some("0"), Some("1"), Some("1"), Some("2.8")]);
}

#[test]
fn node_link_json_hangs_rooms_under_their_floors_and_carries_the_stairs() {
    let (g, t, hallway) = tiny_graph_with_floors();
    let v = g.node_link_json(&ExportOptions::default());
    let nodes = v["nodes"].as_array().expect("nodes");
    let node = |id: &str| nodes.iter().find(|n| n["id"] == id).unwrap_or_else(|| panic!("node {id}"));
    assert_eq!(
        node("floor:0").clone(),
        json!({"id": "floor:0", "layer": "floor", "label": "floor 0", "index": 0, "height_m": 0.0,
               "ceiling_m": 2.6, "map": "map_0.yaml"})
    );
    assert_eq!(node("floor:1")["height_m"], 2.8);
    assert!(node("floor:1")["ceiling_m"].is_null() && node("floor:1")["map"].is_null());
    let links = v["links"].as_array().expect("links");
    let parents = |id: RoomId| -> Vec<&Value> {
        let id = NodeId::Room(id).to_string();
        links.iter().filter(|l| l["kind"] == "contains" && l["target"] == id).map(|l| &l["source"]).collect()
    };
    assert_eq!(parents(t.living), [&json!("floor:0")]);
    assert_eq!(parents(t.bedroom), [&json!("floor:1")]);
    assert_eq!(parents(hallway), [&json!("building")]);
    let floor_parents: Vec<&Value> =
        links.iter().filter(|l| l["target"].as_str().is_some_and(|s| s.starts_with("floor:"))).collect();
    assert_eq!(floor_parents.len(), 3, "two contains links and the stairs: {floor_parents:?}");
    let stairs: Vec<&Value> = links.iter().filter(|l| l["kind"] == "stairs").collect();
    assert_eq!(
        stairs,
        [&json!({"source": "floor:0", "target": "floor:1", "kind": "stairs", "bottom": [1.0, 5.0, 0.0],
                 "top": [1.0, 1.0, 2.8], "traversals": 3})]
    );
}

#[test]
fn dot_clusters_rooms_in_their_floors_and_labels_the_stairs() {
    let (g, _, _) = tiny_graph_with_floors();
    let dot = dot(&g);
    // The storey's cluster, up to its closing line, holds its node and its room's cluster.
    let cluster = |k: u32| -> &str {
        let start = dot.find(&format!("  subgraph \"cluster_floor_{k}\" {{\n")).expect("floor cluster");
        let len = dot[start..].find("\n  }\n").expect("cluster closed");
        &dot[start..start + len]
    };
    let (floor0, floor1) = (cluster(0), cluster(1));
    assert!(floor0.contains("    \"floor:0\" [label=\"floor 0\\n0 to 2.6 m\", shape=tab];"), "{dot}");
    assert!(floor0.contains("    subgraph \"cluster_room_0\" {\n      label=\"living room\";"), "{dot}");
    assert!(floor0.contains("      \"object:0\" [label=\"sofa\"];"), "{dot}");
    assert!(!floor0.contains("cluster_room_1") && !floor0.contains("cluster_room_2"), "{dot}");
    assert!(floor1.contains("    \"floor:1\" [label=\"floor 1\\n2.8 m\", shape=tab];"), "{dot}");
    assert!(floor1.contains("    subgraph \"cluster_room_1\" {"), "{dot}");
    assert!(
        dot.contains("\n  subgraph \"cluster_room_2\" {\n    label=\"hallway\";"),
        "hallway at the top: {dot}"
    );
    for edge in [
        r#""building" -> "floor:0" [style=dotted];"#,
        r#""building" -> "floor:1" [style=dotted];"#,
        r#""floor:0" -> "room:0" [style=dotted];"#,
        r#""floor:1" -> "room:1" [style=dotted];"#,
        r#""building" -> "room:2" [style=dotted];"#,
        r#""floor:0" -> "floor:1" [style=bold, label="stairs, 3 traversals"];"#,
    ] {
        assert!(dot.contains(&format!("\n  {edge}\n")), "{edge}: {dot}");
    }
    assert!(!dot.contains(r#""building" -> "room:0""#), "{dot}");
    assert_eq!(dot.matches('{').count(), dot.matches('}').count());
    assert_eq!(super::dot::counted(1, "traversal"), "1 traversal");
}

#[test]
fn a_graph_without_floors_exports_no_floor_nodes_keys_or_stairs() {
    let (g, _) = tiny_graph_with_regions();
    let options = ExportOptions::default();
    let xml = graphml(&g, &options);
    let p = parse_graphml(&xml);
    assert_eq!(
        p.keys.len(),
        2 + GRAPHML_KEYS.len(),
        "graph keys and the keys declared before floors: {:?}",
        p.keys
    );
    assert!(
        !p.keys
            .iter()
            .any(|(n, _)| ["height_m", "ceiling_m", "map", "bottom_x", "top_z"].contains(&n.as_str()))
    );
    assert!(p.nodes.iter().all(|n| !n.starts_with("floor:")), "{:?}", p.nodes);
    assert_eq!(p.edges.iter().filter(|(a, _)| a == "building").count(), 2, "the building holds the rooms");
    let v = g.node_link_json(&options);
    assert!(v["nodes"].as_array().expect("nodes").iter().all(|n| n["layer"] != "floor"));
    assert!(v["links"].as_array().expect("links").iter().all(|l| l["kind"] != "stairs"));
    let dot = dot(&g);
    assert!(!dot.contains("floor") && !dot.contains("stairs"), "{dot}");
    assert!(dot.contains("\n  \"building\" -> \"room:0\" [style=dotted];\n"), "{dot}");
    // The ids and layer the exports use for storeys.
    assert_eq!(NodeId::Floor(2).to_string(), "floor:2");
    assert_eq!(NodeId::Floor(0).layer(), Layer::Floor);
    assert!(Layer::Building < Layer::Floor && Layer::Floor < Layer::Room);
}

#[test]
fn relation_counts_agree_between_the_summary_and_every_export() {
    // Issue 22, item 5: build printed "16 relations" where the GraphML and the viewer had 15 (a
    // relation whose only predicate was contradicted is kept in graph.json, left out of exports).
    let (g, _) = tiny_graph();
    assert_eq!((g.num_relations(), g.num_live_relations()), (3, 2));
    let object_edges = |p: &ParsedGraphml| {
        p.edges.iter().filter(|(a, b)| a.starts_with("object:") && b.starts_with("object:")).count()
    };
    assert_eq!(object_edges(&parse_graphml(&graphml(&g, &ExportOptions::default()))), g.num_live_relations());
    let all = ExportOptions { include_contradicted: true };
    assert_eq!(object_edges(&parse_graphml(&graphml(&g, &all))), g.num_relations());
    let links = g.node_link_json(&ExportOptions::default());
    let objects = |v: &serde_json::Value| v.as_str().is_some_and(|s| s.starts_with("object:"));
    let live_links = links["links"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|l| objects(&l["source"]) && objects(&l["target"]))
        .count();
    assert_eq!(live_links, g.num_live_relations());
}

#[test]
fn xml_escaping_handles_control_characters() {
    assert_eq!(xml_escape("a\u{1}b\nc<&>\"'"), "a\u{FFFD}b&#10;c&lt;&amp;&gt;&quot;&apos;");
    assert_eq!(xml_double(f64::NAN), "NaN");
    assert_eq!(xml_double(f64::NEG_INFINITY), "-INF");
    assert_eq!(xml_double(0.5), "0.5");
}

#[test]
fn node_link_json_parses_and_filters() {
    let (g, t) = tiny_graph();
    let mut buf = Vec::new();
    g.write_node_link_json(&mut buf, &ExportOptions::default()).expect("writes");
    let v: Value = serde_json::from_slice(&buf).expect("valid JSON");
    assert_eq!(v["directed"], true);
    assert_eq!(v["multigraph"], false);
    assert_eq!(v["graph"]["format"], NODE_LINK_FORMAT);
    let nodes = v["nodes"].as_array().expect("nodes");
    let links = v["links"].as_array().expect("links");
    assert_eq!(nodes.len(), 7);
    assert_eq!(links.len(), 9);
    let lamp = nodes.iter().find(|n| n["id"] == format!("{}", t.lamp)).expect("lamp node");
    assert_eq!(lamp["label"], LAMP);
    assert_eq!(lamp["room"], "room:1");
    let on =
        links.iter().find(|l| l["source"] == "object:2" && l["target"] == "object:1").expect("cup -> table");
    assert_eq!(on["predicates"], serde_json::json!(["on"]));
    assert_eq!(on["predicate_details"][0]["status"], "consistent");
    assert!(on["distance_m"].is_f64());
    let all = g.node_link_json(&ExportOptions { include_contradicted: true });
    assert_eq!(all["links"].as_array().map(Vec::len), Some(10));
}

#[test]
fn dot_has_clusters_and_escaped_labels() {
    let (g, _) = tiny_graph();
    let mut buf = Vec::new();
    g.write_dot(&mut buf, &ExportOptions::default()).expect("writes");
    let dot = String::from_utf8(buf).expect("utf-8");
    assert!(dot.starts_with("digraph \"test flat\" {"));
    assert_eq!(dot.matches("subgraph \"cluster_room_").count(), 2);
    assert!(dot.contains(r#""object:3" [label="lamp \"A&B\" <tall>"];"#), "{dot}");
    assert!(dot.contains(r#""object:2" -> "object:1" [label="on"];"#));
    assert!(!dot.contains(r#""object:3" -> "object:2""#), "contradicted-only relation left out");
    assert!(dot.contains(r#""room:0" -> "room:1" [dir=none, style=dashed, label="2"];"#));
    assert_eq!(dot.matches('{').count(), dot.matches('}').count());
    assert_eq!(dot_escape("a\\b\"c\nd"), "a\\\\b\\\"c\\nd");
}

fn ply_header(bytes: &[u8]) -> (String, usize) {
    let end = bytes.windows(11).position(|w| w == b"end_header\n").expect("header end") + 11;
    (String::from_utf8(bytes[..end].to_vec()).expect("ascii header"), end)
}

fn element_count(header: &str, name: &str) -> usize {
    header
        .lines()
        .find_map(|l| l.strip_prefix(&format!("element {name} ")))
        .map(|n| n.parse().expect("count"))
        .unwrap_or(0)
}

#[test]
fn ply_sizes_match_the_header() {
    let (g, _) = tiny_graph();
    let points: usize = g.objects().map(|(_, n)| n.cloud().len()).sum();
    let mut bin = Vec::new();
    g.write_ply(&mut bin, &PlyOptions::default()).expect("writes");
    let (header, len) = ply_header(&bin);
    assert!(header.starts_with("ply\nformat binary_little_endian 1.0\n"));
    let (v, e) = (element_count(&header, "vertex"), element_count(&header, "edge"));
    assert_eq!(v, points + 8 * 4);
    assert_eq!(e, 12 * 4);
    assert_eq!(bin.len(), len + v * (12 + 3 + 4) + e * 8);
    // First vertex: the sofa's first point in the sofa's colour.
    let x = f32::from_le_bytes(bin[len..len + 4].try_into().expect("4 bytes"));
    assert!((x - 0.01).abs() < 1e-4, "{x}");
    assert_eq!(bin[len + 12..len + 15], object_color(ObjectId(0)));

    let mut ascii = Vec::new();
    let opts =
        PlyOptions { color_mode: PlyColorMode::Original, include_boxes: false, encoding: PlyEncoding::Ascii };
    g.write_ply(&mut ascii, &opts).expect("writes");
    let text = String::from_utf8(ascii).expect("ascii");
    let (header, len) = ply_header(text.as_bytes());
    assert!(!header.contains("element edge"));
    let body: Vec<&str> = text[len..].lines().collect();
    assert_eq!(body.len(), points);
    assert!(body[0].ends_with(" 200 30 30 0"), "{}", body[0]);
}

#[test]
fn object_colors_are_distinct() {
    let colors: std::collections::BTreeSet<[u8; 3]> = (0..50).map(|i| object_color(ObjectId(i))).collect();
    assert_eq!(colors.len(), 50);
}

/// Text with what DOT and XML choke on: NUL, BEL, an ANSI escape, tab, CR LF, DEL, NEL (U+0085),
/// quotes, a backslash and the non-character U+FFFE.
const NASTY: &str = "a\u{0}b\u{7}c\u{1b}[31md\te\r\nf\u{7f}g\u{85}h \"q\" \\ \u{FFFE}";

/// The tiny graph with [`NASTY`] as building name, room type, lamp label and description, and as a
/// predicate of sofa -> table.
fn nasty_graph() -> SceneGraph {
    let (mut g, t) = tiny_graph();
    g.building_mut().name = NASTY.into();
    g.room_mut(t.bedroom).expect("room").room_type = NASTY.into();
    let lamp = g.object_mut(t.lamp).expect("lamp");
    lamp.vote_label(NASTY, 10);
    lamp.descriptions.insert(0, NASTY.into());
    g.add_relation(t.sofa, NASTY, t.table, 1).expect("known objects");
    g
}

fn dot(g: &SceneGraph) -> String {
    let mut buf = Vec::new();
    g.write_dot(&mut buf, &ExportOptions::default()).expect("writes");
    String::from_utf8(buf).expect("utf-8")
}

/// The bodies of every double-quoted string of a DOT text, escapes kept, as Graphviz's scanner reads
/// them; panics on a string left open at the end of a line.
fn dot_strings(dot: &str) -> Vec<&str> {
    let mut out = Vec::new();
    for line in dot.lines() {
        let mut rest = line;
        while let Some(open) = rest.find('"') {
            let body = &rest[open + 1..];
            let mut end = None;
            let mut chars = body.char_indices();
            while let Some((i, c)) = chars.next() {
                match c {
                    '\\' => {
                        chars.next();
                    }
                    '"' => {
                        end = Some(i);
                        break;
                    }
                    _ => {}
                }
            }
            let end = end.unwrap_or_else(|| panic!("string left open on line {line:?}"));
            out.push(&body[..end]);
            rest = &body[end + 1..];
        }
    }
    out
}

#[test]
fn dot_escapes_control_characters_in_labels() {
    let g = nasty_graph();
    let dot = dot(&g);
    assert!(dot.chars().all(|c| c == '\n' || !c.is_control()), "raw control character in {dot:?}");
    assert!(!dot.contains('\u{FFFE}'), "non-character written raw");
    let escaped = "a\u{FFFD}b\u{FFFD}c\u{FFFD}[31md e\\nf\u{FFFD}g\u{FFFD}h \\\"q\\\" \\\\ \u{FFFD}";
    assert_eq!(dot_escape(NASTY), escaped);
    assert!(dot.starts_with(&format!("digraph \"{escaped}\" {{\n")), "{dot}");
    assert!(dot.contains(&format!("\"object:3\" [label=\"{escaped}\"];")), "{dot}");
    assert!(dot.contains(&format!("label=\"{escaped} #2\";")), "room cluster label: {dot}");
    // The predicate was normalised (whitespace runs become one space, lower case) before escaping.
    let predicate = zing3d_vocab::normalize_predicate(NASTY);
    assert!(dot.contains(&format!("[label=\"{}, next to\"];", dot_escape(&predicate))), "{dot}");
    // Every statement is on its line: no string runs over a line end.
    let strings = dot_strings(&dot);
    assert!(strings.contains(&escaped));
    for line in dot.lines() {
        assert!(line.ends_with(';') || line.ends_with('{') || line.trim() == "}", "{line:?}");
    }
}

#[test]
fn dot_truncates_over_long_predicates_on_a_char_boundary() {
    let (mut g, t) = tiny_graph();
    // 900 KB of three-byte characters: far over Graphviz's 16,384-character limit on a string.
    let long = "猫".repeat(300_000);
    g.add_relation(t.sofa, &long, t.table, 1).expect("known objects");
    g.object_mut(t.lamp).expect("lamp").vote_label(&"\"".repeat(20_000), 10);
    let dot = dot(&g);
    assert!(dot.len() < 20_000, "{} bytes", dot.len());
    for s in dot_strings(&dot) {
        assert!(s.len() <= MAX_DOT_STRING_BYTES, "{} bytes", s.len());
        assert!(s.chars().count() < 16_384);
    }
    // Predicates in order ("next to" first), joined, then cut after the last whole character that
    // leaves room for the ellipsis.
    let kept = (MAX_DOT_STRING_BYTES - DOT_ELLIPSIS.len() - "next to, ".len()) / "猫".len();
    let label = format!("next to, {}{DOT_ELLIPSIS}", "猫".repeat(kept));
    assert!(dot.contains(&format!("\"object:0\" -> \"object:1\" [label=\"{label}\"];")), "{dot}");
    // A cut never splits an escape: what precedes the ellipsis is whole `\"` pairs.
    let quotes = dot_escape(&"\"".repeat(20_000));
    let kept = quotes.strip_suffix(DOT_ELLIPSIS).expect("cut");
    assert_eq!(kept.len(), (MAX_DOT_STRING_BYTES - DOT_ELLIPSIS.len()) / 2 * 2);
    assert_eq!(kept, "\\\"".repeat(kept.len() / 2));
    assert!(dot.contains(&format!("\"object:3\" [label=\"{quotes}\"];")));
    // Text that fits is not cut, whatever its length up to the limit.
    let fits = "x".repeat(MAX_DOT_STRING_BYTES);
    assert_eq!(dot_escape(&fits), fits);
    let over = dot_escape(&format!("{fits}x"));
    assert_eq!(over.len(), MAX_DOT_STRING_BYTES);
    assert!(over.ends_with(DOT_ELLIPSIS));
}

#[test]
fn graphml_and_node_link_keep_control_characters_out_of_the_markup() {
    let g = nasty_graph();
    let xml = graphml(&g, &ExportOptions::default());
    // Only characters XML 1.0 allows, and no raw tab or CR (they would be normalised on reading).
    let xml_char = |c: char| c == '\n' || (c >= ' ' && c != '\u{FFFE}' && c != '\u{FFFF}');
    assert!(xml.chars().all(xml_char), "a character XML 1.0 forbids");
    let p = parse_graphml(&xml);
    let replaced = "a\u{FFFD}b\u{FFFD}c\u{FFFD}[31md\te\r\nf\u{7f}g\u{85}h \"q\" \\ \u{FFFD}";
    for key in ["n_label", "n_description", "n_room_type"] {
        assert!(p.data.contains(&(key.into(), replaced.into())), "{key}: {:?}", p.data);
    }
    let json = serde_json::to_string(&g.node_link_json(&ExportOptions::default())).expect("x");
    assert!(json.chars().all(|c| c >= ' '), "JSON escapes the control characters it must");
    let v: Value = serde_json::from_str(&json).expect("valid JSON");
    assert_eq!(v["nodes"][0]["label"], NASTY, "node-link JSON keeps the text exactly");
}

#[test]
fn ply_export_refuses_object_ids_beyond_int_instead_of_wrapping() {
    let (g, _) = tiny_graph();
    let mut v: Value = serde_json::from_str(&g.to_json_string(&Default::default()).expect("x")).expect("x");
    v["objects"][3]["id"] = 3_000_000_000u32.into();
    for e in v["edges"].as_array_mut().expect("edges") {
        for end in ["source", "target"] {
            if e[end] == 3 {
                e[end] = 3_000_000_000u32.into();
            }
        }
    }
    v["next_object_id"] = 3_000_000_001u32.into();
    let big = SceneGraph::from_json_str(&v.to_string()).expect("loads");
    let mut buf = Vec::new();
    let e = big.write_ply(&mut buf, &PlyOptions::default()).expect_err("id over i32::MAX");
    assert!(e.to_string().contains("object id 3000000000 does not fit"), "{e}");
    assert!(buf.is_empty(), "nothing written");
}

/// Panics, saying how to install them, unless python3 and networkx can be run.
fn require_networkx() {
    let probe = std::process::Command::new("python3")
        .args(["-c", "import networkx; print(networkx.__version__)"])
        .output()
        .unwrap_or_else(|e| {
            panic!(
                "the networkx cross-check needs python3, which could not be run ({e}): install python3 \
                 and then networkx (`python3 -m pip install networkx`)"
            )
        });
    assert!(
        probe.status.success(),
        "the networkx cross-check needs networkx, which python3 could not import: install it with \
         `python3 -m pip install networkx`\n{}",
        String::from_utf8_lossy(&probe.stderr)
    );
}

/// Cross-check with networkx. Needs python3 with networkx (`python3 -m pip install networkx`) and
/// fails, saying so, without them.
#[test]
fn networkx_reads_the_exports() {
    require_networkx();
    let (mut g, _) = tiny_graph_with_regions();
    g.building_mut().name = NASTY.into();
    let dir = tempfile::tempdir().expect("temp dir");
    let (gml, nl) = (dir.path().join("g.graphml"), dir.path().join("g.json"));
    let expected = dir.path().join("expected.json");
    let opts = ExportOptions::default();
    g.write_graphml(std::fs::File::create(&gml).expect("create"), &opts).expect("writes");
    g.write_node_link_json(std::fs::File::create(&nl).expect("create"), &opts).expect("writes");
    let graphml_name = "a\u{FFFD}b\u{FFFD}c\u{FFFD}[31md\te\r\nf\u{7f}g\u{85}h \"q\" \\ \u{FFFD}";
    let names = json!({"graphml": graphml_name, "node_link": NASTY});
    std::fs::write(&expected, names.to_string()).expect("writes");
    let script = r#"
import json, sys, networkx as nx
names = json.load(open(sys.argv[3]))
g = nx.read_graphml(sys.argv[1])
assert g.is_directed()
assert (g.number_of_nodes(), g.number_of_edges()) == (7, 9), (g.number_of_nodes(), g.number_of_edges())
assert g.nodes["object:3"]["label"] == 'lamp "A&B" <tall>', g.nodes["object:3"]
assert g.nodes["building"]["label"] == names["graphml"], repr(g.nodes["building"]["label"])
assert isinstance(g.nodes["object:0"]["confidence"], float)
assert g.edges["object:2", "object:1"]["predicates"] == "on"
assert g.edges["room:0", "room:1"]["traversals"] == 2
assert g.edges["room:0", "room:1"]["doorway_width_m"] == 0.8
assert g.nodes["room:1"]["area_m2"] == 18.24
assert json.loads(g.nodes["room:0"]["polygon"])[2] == [4.0, 2.0, 0.0]
data = json.load(open(sys.argv[2]))
try:
    h = nx.node_link_graph(data, edges="links")
except TypeError:
    h = nx.node_link_graph(data)
assert (h.number_of_nodes(), h.number_of_edges()) == (7, 9)
assert h.nodes["object:3"]["label"] == 'lamp "A&B" <tall>'
assert h.nodes["building"]["label"] == names["node_link"], repr(h.nodes["building"]["label"])
assert h.nodes["room:0"]["polygon"][2] == [4.0, 2.0, 0.0]
assert h.edges["room:0", "room:1"]["doorway_position"] == [4.0, 1.0, 0.0]
print("ok")
"#;
    let out = std::process::Command::new("python3")
        .args(["-c", script])
        .arg(&gml)
        .arg(&nl)
        .arg(&expected)
        .output()
        .expect("runs python3");
    assert!(out.status.success(), "networkx check failed: {}", String::from_utf8_lossy(&out.stderr));
}

#[test]
fn every_export_format_is_named_once_and_writes_what_its_writer_writes() {
    let (g, _) = tiny_graph();
    let (options, ply) = (ExportOptions::default(), PlyOptions::default());
    for format in ExportFormat::ALL {
        assert_eq!(ExportFormat::from_name(format.name()), Some(format));
        let mut via_export = Vec::new();
        g.export(format, &mut via_export, &options, &ply).expect("exports");
        let mut direct = Vec::new();
        match format {
            ExportFormat::Json => g
                .save_json(&mut direct, &crate::SaveOptions { include_clouds: true, pretty: true })
                .expect("saves"),
            ExportFormat::Graphml => g.write_graphml(&mut direct, &options).expect("writes"),
            ExportFormat::NodeLink => g.write_node_link_json(&mut direct, &options).expect("writes"),
            ExportFormat::Dot => g.write_dot(&mut direct, &options).expect("writes"),
            ExportFormat::Ply => g.write_ply(&mut direct, &ply).expect("writes"),
        }
        assert!(!via_export.is_empty() && via_export == direct, "{}", format.name());
    }
    assert_eq!(ExportFormat::from_name("svg"), None);
    assert_eq!(ExportFormat::Graphml.content_type(), "application/graphml+xml");
}

/// Cross-check of the floor layer with networkx (as [`networkx_reads_the_exports`], python3 and
/// networkx needed): storeys and stairs read back with their types.
#[test]
fn networkx_reads_the_floors_and_stairs() {
    require_networkx();
    let (g, _, _) = tiny_graph_with_floors();
    let dir = tempfile::tempdir().expect("temp dir");
    let (gml, nl) = (dir.path().join("g.graphml"), dir.path().join("g.json"));
    let opts = ExportOptions::default();
    g.write_graphml(std::fs::File::create(&gml).expect("create"), &opts).expect("writes");
    g.write_node_link_json(std::fs::File::create(&nl).expect("create"), &opts).expect("writes");
    let script = r#"
import json, sys, networkx as nx
g = nx.read_graphml(sys.argv[1])
data = json.load(open(sys.argv[2]))
try:
    h = nx.node_link_graph(data, edges="links")
except TypeError:
    h = nx.node_link_graph(data)
for x in (g, h):
    assert (x.number_of_nodes(), x.number_of_edges()) == (10, 13), (x.number_of_nodes(), x.number_of_edges())
    assert x.nodes["floor:1"]["layer"] == "floor" and x.nodes["floor:1"]["height_m"] == 2.8
    assert x.nodes["floor:0"]["ceiling_m"] == 2.6 and x.nodes["floor:0"]["map"] == "map_0.yaml"
    parents = lambda n: [p for p in x.predecessors(n) if x.edges[p, n]["kind"] == "contains"]
    assert (parents("room:0"), parents("room:1"), parents("room:2")) == (["floor:0"], ["floor:1"], ["building"])
    assert x.edges["floor:0", "floor:1"]["kind"] == "stairs"
    assert x.edges["floor:0", "floor:1"]["traversals"] == 3
e = g.edges["floor:0", "floor:1"]
assert isinstance(e["traversals"], int) and isinstance(e["top_z"], float)
assert [e[k] for k in ("bottom_x", "bottom_y", "bottom_z", "top_x", "top_y", "top_z")] == [1, 5, 0, 1, 1, 2.8]
assert h.edges["floor:0", "floor:1"]["bottom"] == [1.0, 5.0, 0.0]
assert h.edges["floor:0", "floor:1"]["top"] == [1.0, 1.0, 2.8]
print("ok")
"#;
    let out = std::process::Command::new("python3")
        .args(["-c", script])
        .arg(&gml)
        .arg(&nl)
        .output()
        .expect("runs python3");
    assert!(out.status.success(), "networkx check failed: {}", String::from_utf8_lossy(&out.stderr));
}

#[test]
fn exports_carry_moves_and_states_only_when_the_graph_has_a_history() {
    let (mut g, t) = tiny_graph();
    let plain_graphml = graphml(&g, &ExportOptions::default());
    assert!(!plain_graphml.contains("moved_to") && !plain_graphml.contains("n_state"));
    let plain = g.node_link_json(&ExportOptions::default());
    assert!(plain["nodes"].as_array().expect("nodes").iter().all(|n| n.get("identity").is_none()));
    let at = crate::Sighting { visit: 2, frame_index: 3, timestamp_s: None };
    g.link_move(t.cup, t.lamp, at).expect("linked");
    g.set_added(t.sofa, Some(at)).expect("known");
    let (cup, lamp, sofa) = (
        NodeId::Object(t.cup).to_string(),
        NodeId::Object(t.lamp).to_string(),
        NodeId::Object(t.sofa).to_string(),
    );
    let v = g.node_link_json(&ExportOptions::default());
    let moves: Vec<&Value> =
        v["links"].as_array().expect("links").iter().filter(|l| l["kind"] == "moved_to").collect();
    assert_eq!(moves, [&json!({"source": cup, "target": lamp, "kind": "moved_to"})]);
    let node = |id: &str| {
        v["nodes"].as_array().expect("nodes").iter().find(|n| n["id"] == id).cloned().expect("node")
    };
    assert_eq!(node(&cup)["removed"], json!({"visit": 2, "frame_index": 3}));
    assert_eq!(node(&lamp)["identity"], json!(cup));
    assert_eq!(node(&sofa)["added"]["visit"], 2);
    let p = parse_graphml(&graphml(&g, &ExportOptions::default()));
    assert!(
        p.keys.contains(&("state".into(), "string".into()))
            && p.keys.contains(&("identity".into(), "string".into()))
    );
    assert_eq!(p.value(&cup, "n_state"), Some("removed"));
    assert_eq!(p.value(&sofa, "n_state"), Some("added"));
    assert_eq!(p.value(&lamp, "n_identity"), Some(cup.as_str()));
    assert_eq!(p.value(&format!("{cup}->{lamp}"), "e_kind"), Some("moved_to"));
}
