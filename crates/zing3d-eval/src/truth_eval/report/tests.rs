//! Tests of the truth report: its figures, text and JSON keys.

use super::*;
use crate::fixtures::{box_cloud, empty_graph, eval, exact_graph, kitchen, node_from, object, truth_of};
use nalgebra::Point3;
use zing3d_geometry::Aabb;
use zing3d_graph::{ObjectGeometry, ObjectNode};

#[test]
fn empty_graph_has_zero_recall_and_undefined_precision() {
    let truth = kitchen();
    let r = eval(&empty_graph(), &truth);
    assert_eq!((r.recall, r.node_precision, r.edge_precision), (Some(0.0), None, None));
    assert_eq!((r.centroid_error_median_m, r.box_iou_median, r.room_precision), (None, None, None));
    assert_eq!((r.missed, r.nodes), (4, 0));
    let json = serde_json::to_string(&r).expect("serializes");
    assert!(!json.contains("NaN") && json.contains(r#""node_precision":null"#), "{json}");
    let text = r.to_string();
    assert!(text.contains("missed truth objects, largest first (4)"), "{text}");
    // Largest first: the table, then the lamp.
    let table_at = text.find("\"dining table\"").expect("listed");
    let lamp_at = text.find("\"floor lamp\"").expect("listed");
    assert!(table_at < lamp_at);
}

#[test]
fn report_serializes_with_the_documented_keys_and_round_trips() {
    let truth = kitchen();
    let (g, _) = exact_graph(&truth);
    let mut r = eval(&g, &truth);
    r.sim_chunk_precision = Some(0.9);
    let json = serde_json::to_value(&r).expect("serializes");
    for key in [
        "node_precision",
        "recall",
        "duplicates",
        "duplicates_mislabelled",
        "wrong_merges",
        "object_count_ratio",
        "room_precision",
        "edge_precision",
        "edges_unjudged",
        "centroid_error_median_m",
        "centroid_error_p90_m",
        "box_iou_median",
        "nodes",
        "truth_objects",
        "truth_objects_seen",
        "matched",
        "missed",
        "spurious",
        "edges_judged",
        "edges_correct",
        "sim_chunk_precision",
        "node_details",
        "truth_details",
        "edge_details",
        "room_count",
        "truth_room_count",
        "rooms_matched",
        "room_iou_median",
        "room_type_precision",
        "object_in_room_accuracy",
        "doorway_count",
        "truth_doorway_count",
        "doorways_matched",
        "doorway_precision",
        "doorway_recall",
        "doorway_rooms_correct",
        "floors",
        "truth_floors",
        "stairs",
        "truth_stairs",
        "stairs_matched",
        "room_details",
    ] {
        assert!(json.get(key).is_some(), "missing {key}");
    }
    assert_eq!(json["node_details"][0]["verdict"], "correct");
    assert_eq!(json["node_details"][0]["label_fits"], true);
    assert!(json["node_details"][0]["box_extent_m"].is_array());
    for key in ["duplicates", "duplicates_mislabelled", "box_extent_m"] {
        assert!(json["truth_details"][0].get(key).is_some(), "truth_details lack {key}");
    }
    assert_eq!(json["room_details"][0]["truth"], 1);
    assert!(json["room_iou_median"].is_null(), "an exact object graph without rooms: {json}");
    let back: TruthReport = serde_json::from_value(json.clone()).expect("deserializes");
    assert_eq!(back, r);
    // A report written before the room layer still reads, its room keys at their defaults.
    let mut old = json;
    for key in ["room_count", "room_iou_median", "doorway_precision", "floors", "room_details"] {
        old.as_object_mut().expect("object").remove(key);
    }
    let back: TruthReport = serde_json::from_value(old).expect("deserializes without room keys");
    assert_eq!((back.room_count, back.room_iou_median, back.floors), (0, None, 0));
}

#[test]
fn table_has_paper_columns_and_a_mean_row() {
    let truth = kitchen();
    let (g, _) = exact_graph(&truth);
    let exact = eval(&g, &truth);
    let empty = eval(&empty_graph(), &truth);
    let table = truth_table(&[("seed 1".to_owned(), &exact), ("seed 2".to_owned(), &empty)]);
    let lines: Vec<&str> = table.lines().collect();
    assert_eq!(lines.len(), 5, "{table}");
    for col in ["Scene", "Nodes", "Node prec.", "Duplicates", "Edge prec.", "Recall", "Wrong merges"] {
        assert!(lines[0].contains(col), "{col}");
    }
    assert!(lines[1].starts_with("| ---"));
    assert!(lines[3].contains(" - "), "undefined precision shows as -: {}", lines[3]);
    // Mean recall over the two scenes: (1 + 0) / 2; node precision only where defined: 1.
    assert!(lines[4].starts_with("| mean") && lines[4].contains("0.500") && lines[4].contains("1.000"));
    assert!(lines.iter().all(|l| l.chars().count() == lines[0].chars().count()));
    let one = exact.to_string();
    assert!(one.contains("| seed 7") && one.contains("failures: none"), "{one}");
}

#[test]
fn worst_box_iou_lists_the_poorest_primary_boxes_with_their_extents() {
    let truth = kitchen();
    let (mut g, ids) = exact_graph(&truth);
    // The lamp (0.4 x 0.4 x 1.6 m) found as a box 1 m wide: IoU 0.4.
    g.remove_object(ids[3]);
    let lamp = g.insert_object(node_from("lamp", box_cloud([3.0, 3.0, 0.8], [0.5, 0.2, 0.8])));
    let r = eval(&g, &truth);
    assert_eq!(r.node(lamp).map(|d| (d.verdict, d.primary)), Some((NodeVerdict::Correct, true)), "{r}");
    let text = r.to_string();
    let line = format!(
        "truth 4 \"floor lamp\": node {} \"lamp\" box IoU 0.40, node 1.00 x 0.40 x 1.60 m vs truth \
         0.40 x 0.40 x 1.60 m\n",
        lamp.0
    );
    assert!(text.contains("worst box IoU, primary matches under 0.5 (1):") && text.contains(&line), "{text}");
    // The other three fit their boxes: not listed.
    assert_eq!(text.matches(" box IoU ").count(), 1, "{text}");
}

#[test]
fn worst_box_iou_shows_at_most_five_lowest_first() {
    // Seven cubes 0.4 m wide, each found as a box `k` times as long in x (k = 9, 3, 8, 4, 7, 5,
    // 6): IoU 1 / k. Nodes without clouds, so every box matches whatever its size.
    let ks = [9.0, 3.0, 8.0, 4.0, 7.0, 5.0, 6.0];
    let cubes: Vec<_> = (0..ks.len())
        .map(|i| object(i as u32 + 1, "box", &[], [5.0 * i as f64, 0.0, 0.2], [0.2, 0.2, 0.2]))
        .collect();
    let truth = truth_of(cubes, &[]);
    let mut g = empty_graph();
    let nodes: Vec<ObjectId> = ks
        .iter()
        .enumerate()
        .map(|(i, k)| {
            let x = 5.0 * i as f64;
            let b = Aabb::new(Point3::new(x - 0.2 * k, -0.2, 0.0), Point3::new(x + 0.2 * k, 0.2, 0.4));
            g.insert_object(ObjectNode::new("box", ObjectGeometry::from_aabb(b)))
        })
        .collect();
    let r = eval(&g, &truth);
    assert_eq!(r.matched, 7, "{r}");
    let text = r.to_string();
    assert!(text.contains("worst box IoU, primary matches under 0.5 (7):"), "{text}");
    let listed: Vec<&str> = text.lines().filter(|l| l.contains(" box IoU ")).collect();
    // Lowest first: k = 9, 8, 7, 6, 5; then the two others are counted, not shown.
    let expected: Vec<String> = [(0, 9.0), (2, 8.0), (4, 7.0), (6, 6.0), (5, 5.0)]
        .iter()
        .map(|(i, k)| {
            format!(
                "node {} \"box\" box IoU {:.2}, node {:.2} x 0.40 x 0.40 m",
                nodes[*i].0,
                1.0 / k,
                0.4 * k
            )
        })
        .collect();
    assert_eq!(listed.len(), 5, "{text}");
    for (line, want) in listed.iter().zip(&expected) {
        assert!(line.contains(want.as_str()), "{line} lacks {want}");
    }
    assert!(text.contains("    ... and 2 more\n"), "{text}");
}
