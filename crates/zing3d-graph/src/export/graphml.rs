//! GraphML (networkx's `read_graphml`, yEd, Gephi).

use std::fmt::Write as _;
use std::io::Write;

use super::{ExportOptions, NODE_LINK_FORMAT};
use crate::error::{GraphError, Result};
use crate::graph::SceneGraph;
use crate::ids::NodeId;

/// Escapes text for XML content and attribute values; characters XML 1.0 forbids become U+FFFD.
pub(super) fn xml_escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            '\n' => out.push_str("&#10;"),
            '\r' => out.push_str("&#13;"),
            '\t' => out.push_str("&#9;"),
            c if (c as u32) < 0x20 || c == '\u{FFFE}' || c == '\u{FFFF}' => out.push('\u{FFFD}'),
            c => out.push(c),
        }
    }
    out
}

/// A float as XML Schema writes doubles (`NaN`, `INF`, `-INF`), which Python's `float()` also reads.
pub(super) fn xml_double(v: f64) -> String {
    if v.is_nan() {
        "NaN".into()
    } else if v.is_infinite() {
        if v > 0.0 { "INF".into() } else { "-INF".into() }
    } else {
        format!("{v}")
    }
}

pub(super) const GRAPHML_KEYS: &[(&str, &str, &str)] = &[
    // (for, attr.name, attr.type); the key id is the attr.name prefixed with "n_" or "e_".
    ("node", "layer", "string"),
    ("node", "label", "string"),
    ("node", "category", "string"),
    ("node", "description", "string"),
    ("node", "confidence", "double"),
    ("node", "x", "double"),
    ("node", "y", "double"),
    ("node", "z", "double"),
    ("node", "size_x", "double"),
    ("node", "size_y", "double"),
    ("node", "size_z", "double"),
    ("node", "num_points", "long"),
    ("node", "room_type", "string"),
    ("node", "instance", "long"),
    ("node", "area_m2", "double"),
    ("node", "polygon", "string"),
    ("edge", "kind", "string"),
    ("edge", "predicates", "string"),
    ("edge", "support", "long"),
    ("edge", "distance_m", "double"),
    ("edge", "closest_distance_m", "double"),
    ("edge", "traversals", "long"),
    ("edge", "doorway_x", "double"),
    ("edge", "doorway_y", "double"),
    ("edge", "doorway_z", "double"),
    ("edge", "doorway_width_m", "double"),
];

/// Keys of the scene's history (an object's `state`, `removed` or `added`, and its `identity` across
/// moves), declared only when the graph has any.
const GRAPHML_HISTORY_KEYS: &[(&str, &str, &str)] =
    &[("node", "state", "string"), ("node", "identity", "string")];

/// Keys of the floor layer, declared after [`GRAPHML_KEYS`] only when the graph has storeys (so that a
/// graph without them writes what it wrote before the floor layer). A stairs edge's traversals use the
/// `traversals` key of the adjacencies.
const GRAPHML_FLOOR_KEYS: &[(&str, &str, &str)] = &[
    ("node", "index", "long"),
    ("node", "height_m", "double"),
    ("node", "ceiling_m", "double"),
    ("node", "map", "string"),
    ("edge", "bottom_x", "double"),
    ("edge", "bottom_y", "double"),
    ("edge", "bottom_z", "double"),
    ("edge", "top_x", "double"),
    ("edge", "top_y", "double"),
    ("edge", "top_z", "double"),
];

fn data(out: &mut String, key: &str, value: &str) {
    let _ = write!(out, "<data key=\"{key}\">{}</data>", xml_escape(value));
}

/// A node's position and size as GraphML data (`n_x` .. `n_size_z`).
fn position_data(out: &mut String, center: &nalgebra::Point3<f64>, size: &nalgebra::Vector3<f64>) {
    for (k, v) in [
        ("x", center.x),
        ("y", center.y),
        ("z", center.z),
        ("size_x", size.x),
        ("size_y", size.y),
        ("size_z", size.z),
    ] {
        data(out, &format!("n_{k}"), &xml_double(v));
    }
}

/// A room's outline as the text of a JSON array of `[x, y, z]` points (non-finite numbers `null`), so
/// that `json.loads` reads it back.
fn polygon_json(polygon: &[nalgebra::Point3<f64>]) -> String {
    let points: Vec<[f64; 3]> = polygon.iter().map(|p| [p.x, p.y, p.z]).collect();
    serde_json::to_string(&points).unwrap_or_else(|_| "[]".into())
}

impl SceneGraph {
    /// Writes the graph as GraphML (directed; keys declared with `attr.type`; networkx's `read_graphml`
    /// reads it). Predicates of a relation are joined with `"; "`; `support` is their total. A room with a
    /// region carries `area_m2` and `polygon` (its outline as a JSON array of `[x, y, z]`, world frame);
    /// an adjacency with a doorway carries `doorway_x`, `doorway_y`, `doorway_z` and `doorway_width_m`.
    ///
    /// With a floor layer, storeys are nodes `floor:<index>` (layer `floor`, with `index`, `height_m`,
    /// and `ceiling_m` and `map` when known) between the building and their rooms, and each flight of
    /// stairs is an edge of kind `stairs` from the lower storey to the upper one with `bottom_x` ..
    /// `bottom_z`, `top_x` .. `top_z` (world frame, metres) and `traversals`; those keys are declared
    /// only then.
    ///
    /// With a history (revisits), an object marked removed or added has `state` `removed` / `added`,
    /// a moved one its `identity` (the first node of its moves), and each move is an edge of kind
    /// `moved_to` from the old place's node to the new one's; those keys are declared only then.
    pub fn write_graphml<W: Write>(&self, mut writer: W, options: &ExportOptions) -> Result<()> {
        let mut s = String::new();
        s.push_str("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
        s.push_str(
            "<graphml xmlns=\"http://graphml.graphdrawing.org/xmlns\" \
             xmlns:xsi=\"http://www.w3.org/2001/XMLSchema-instance\" \
             xsi:schemaLocation=\"http://graphml.graphdrawing.org/xmlns \
             http://graphml.graphdrawing.org/xmlns/1.0/graphml.xsd\">\n",
        );
        s.push_str("<key id=\"g_format\" for=\"graph\" attr.name=\"format\" attr.type=\"string\"/>\n");
        s.push_str("<key id=\"g_version\" for=\"graph\" attr.name=\"version\" attr.type=\"long\"/>\n");
        let floor_keys = if self.floors().is_empty() { &[][..] } else { GRAPHML_FLOOR_KEYS };
        let history = self.objects().any(|(_, n)| {
            n.removed.is_some() || n.added.is_some() || n.moved_from.is_some() || n.moved_to.is_some()
        });
        let history_keys = if history { GRAPHML_HISTORY_KEYS } else { &[][..] };
        for (domain, name, ty) in GRAPHML_KEYS.iter().chain(floor_keys).chain(history_keys) {
            let prefix = if *domain == "node" { "n" } else { "e" };
            let _ = writeln!(
                s,
                "<key id=\"{prefix}_{name}\" for=\"{domain}\" attr.name=\"{name}\" attr.type=\"{ty}\"/>"
            );
        }
        s.push_str("<graph id=\"G\" edgedefault=\"directed\">\n");
        data(&mut s, "g_format", NODE_LINK_FORMAT.trim_end_matches("-node-link"));
        data(&mut s, "g_version", "1");
        s.push('\n');
        let _ = write!(s, "<node id=\"{}\">", NodeId::Building);
        data(&mut s, "n_layer", "building");
        data(&mut s, "n_label", &self.building().name);
        s.push_str("</node>\n");
        for f in self.floors() {
            let _ = write!(s, "<node id=\"{}\">", NodeId::Floor(f.index));
            data(&mut s, "n_layer", "floor");
            data(&mut s, "n_label", &f.name());
            data(&mut s, "n_index", &f.index.to_string());
            data(&mut s, "n_height_m", &xml_double(f.height_m));
            if let Some(c) = f.ceiling_m {
                data(&mut s, "n_ceiling_m", &xml_double(c));
            }
            if let Some(m) = &f.map {
                data(&mut s, "n_map", m);
            }
            s.push_str("</node>\n");
        }
        for (id, r) in self.rooms() {
            let _ = write!(s, "<node id=\"{}\">", NodeId::Room(id));
            data(&mut s, "n_layer", "room");
            data(&mut s, "n_label", &r.name());
            data(&mut s, "n_room_type", &r.room_type);
            if let Some(i) = r.instance {
                data(&mut s, "n_instance", &i.to_string());
            }
            if let Some(e) = &r.extent {
                position_data(&mut s, &e.center(), &e.extent());
            }
            if let Some(region) = &r.region {
                data(&mut s, "n_area_m2", &xml_double(region.area_m2));
                data(&mut s, "n_polygon", &polygon_json(&region.polygon_in_world));
            }
            s.push_str("</node>\n");
        }
        for (id, n) in self.objects() {
            let _ = write!(s, "<node id=\"{}\">", NodeId::Object(id));
            data(&mut s, "n_layer", "object");
            data(&mut s, "n_label", n.label());
            data(&mut s, "n_category", &n.category);
            if let Some(d) = n.descriptions.first() {
                data(&mut s, "n_description", d);
            }
            data(&mut s, "n_confidence", &xml_double(n.confidence));
            position_data(&mut s, &n.centroid(), &n.bbox().extent());
            data(&mut s, "n_num_points", &n.cloud().len().to_string());
            if n.removed.is_some() {
                data(&mut s, "n_state", "removed");
            } else if n.added.is_some() {
                data(&mut s, "n_state", "added");
            }
            if n.moved_from.is_some() || n.moved_to.is_some() {
                data(&mut s, "n_identity", &NodeId::Object(self.identity(id)).to_string());
            }
            s.push_str("</node>\n");
        }
        let mut edge_no = 0usize;
        let mut edge = |s: &mut String, src: NodeId, dst: NodeId, kind: &str| {
            let _ = write!(s, "<edge id=\"e{edge_no}\" source=\"{src}\" target=\"{dst}\">");
            edge_no += 1;
            data(s, "e_kind", kind);
        };
        for f in self.floors() {
            edge(&mut s, NodeId::Building, NodeId::Floor(f.index), "contains");
            s.push_str("</edge>\n");
        }
        for (id, _) in self.rooms() {
            edge(&mut s, self.room_parent(id), NodeId::Room(id), "contains");
            s.push_str("</edge>\n");
        }
        for (id, n) in self.objects() {
            if let Some(r) = n.room() {
                edge(&mut s, NodeId::Room(r), NodeId::Object(id), "contains");
                s.push_str("</edge>\n");
            }
        }
        for ((a, b), r, preds) in self.exported_relations(options) {
            edge(&mut s, NodeId::Object(a), NodeId::Object(b), "relation");
            let names: Vec<&str> = preds.iter().map(|(p, _)| *p).collect();
            data(&mut s, "e_predicates", &names.join("; "));
            let support: u64 = preds.iter().map(|(_, p)| u64::from(p.support)).sum();
            data(&mut s, "e_support", &support.to_string());
            data(&mut s, "e_distance_m", &xml_double(r.distance_m));
            data(&mut s, "e_closest_distance_m", &xml_double(r.closest_distance_m));
            s.push_str("</edge>\n");
        }
        for (from, to) in self.moves() {
            edge(&mut s, NodeId::Object(from), NodeId::Object(to), "moved_to");
            s.push_str("</edge>\n");
        }
        for ((a, b), count) in self.room_adjacencies() {
            edge(&mut s, NodeId::Room(a), NodeId::Room(b), "adjacent");
            data(&mut s, "e_traversals", &count.to_string());
            if let Some(d) = self.doorway(a, b) {
                let p = &d.position_in_world;
                for (k, v) in [("x", p.x), ("y", p.y), ("z", p.z), ("width_m", d.width_m)] {
                    data(&mut s, &format!("e_doorway_{k}"), &xml_double(v));
                }
            }
            s.push_str("</edge>\n");
        }
        for st in self.stairs() {
            edge(&mut s, NodeId::Floor(st.lower), NodeId::Floor(st.upper), "stairs");
            data(&mut s, "e_traversals", &st.traversals.to_string());
            for (end, p) in [("bottom", &st.bottom_in_world), ("top", &st.top_in_world)] {
                for (axis, v) in [("x", p.x), ("y", p.y), ("z", p.z)] {
                    data(&mut s, &format!("e_{end}_{axis}"), &xml_double(v));
                }
            }
            s.push_str("</edge>\n");
        }
        s.push_str("</graph>\n</graphml>\n");
        writer.write_all(s.as_bytes()).map_err(GraphError::io("writing GraphML"))
    }
}
