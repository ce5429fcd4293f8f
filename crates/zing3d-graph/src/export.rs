//! Exports for other tools: GraphML (networkx, yEd, Gephi), networkx node-link JSON, Graphviz DOT and PLY.
//! None of them can be read back; the JSON format of [`crate::SceneGraph::save_json`] is the one to load.
//!
//! By default exports leave out contradicted predicates and relations left with no predicate
//! ([`ExportOptions::include_contradicted`] keeps them). Node ids are `"building"`, `"room:<id>"` and
//! `"object:<id>"`. Hierarchy edges point from parent to child (`building -> room:1 -> object:3`, kind
//! `contains`); room adjacency is one edge from the smaller to the larger room id (kind `adjacent`).

use std::fmt::Write as _;
use std::io::Write;

use serde_json::{Value, json};

use crate::error::{GraphError, Result};
use crate::graph::{SceneGraph, aabb_corners};
use crate::ids::{NodeId, ObjectId};
use crate::object::ObjectNode;
use crate::relation::{CheckStatus, PredicateSupport, Relation};

/// The `format` of the node-link JSON's `graph` attributes.
pub const NODE_LINK_FORMAT: &str = "zing3d-scene-graph-node-link";

/// What graph exports (GraphML, node-link JSON, DOT) include.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ExportOptions {
    /// Keep predicates whose geometric check contradicted them (and relations with only such
    /// predicates). Default false.
    pub include_contradicted: bool,
}

impl ExportOptions {
    fn predicates<'a>(&self, r: &'a Relation) -> Vec<(&'a str, &'a PredicateSupport)> {
        r.predicates()
            .filter(|(_, s)| self.include_contradicted || s.status != CheckStatus::Contradicted)
            .collect()
    }
}

/// How PLY vertices are coloured.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum PlyColorMode {
    /// One distinct colour per object (from its id), for telling instances apart.
    #[default]
    PerObject,
    /// The clouds' own colours (the per-object colour for clouds without any, and for boxes).
    Original,
}

/// PLY encoding.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum PlyEncoding {
    /// `format ascii 1.0`.
    Ascii,
    /// `format binary_little_endian 1.0`.
    #[default]
    BinaryLittleEndian,
}

/// What the PLY export writes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PlyOptions {
    /// Vertex colours. Default [`PlyColorMode::PerObject`].
    pub color_mode: PlyColorMode,
    /// Add each object's box (its gravity box, else its axis-aligned box) as 8 vertices and 12 edges of
    /// an `edge` element. Default true.
    pub include_boxes: bool,
    /// Encoding. Default binary little endian.
    pub encoding: PlyEncoding,
}

impl Default for PlyOptions {
    fn default() -> Self {
        Self {
            color_mode: PlyColorMode::PerObject,
            include_boxes: true,
            encoding: PlyEncoding::BinaryLittleEndian,
        }
    }
}

/// A distinct, deterministic colour for an object: golden-ratio hue steps at fixed saturation and value.
pub fn object_color(id: ObjectId) -> [u8; 3] {
    golden_ratio_color(u64::from(id.0), 0.65, 0.95)
}

/// The `index`-th of a sequence of well-separated colours: the hue advances by the golden ratio of a
/// turn per step, at the given saturation and value (HSV, in `[0, 1]`).
pub fn golden_ratio_color(index: u64, saturation: f64, value: f64) -> [u8; 3] {
    let h = (index as f64 * 0.618_033_988_749_895).fract() * 6.0;
    let (s, v) = (saturation, value);
    let f = h.fract();
    let (p, q, t) = (v * (1.0 - s), v * (1.0 - s * f), v * (1.0 - s * (1.0 - f)));
    let (r, g, b) = match h as u32 {
        0 => (v, t, p),
        1 => (q, v, p),
        2 => (p, v, t),
        3 => (p, q, v),
        4 => (t, p, v),
        _ => (v, p, q),
    };
    [(r * 255.0).round() as u8, (g * 255.0).round() as u8, (b * 255.0).round() as u8]
}

/// Escapes text for XML content and attribute values; characters XML 1.0 forbids become U+FFFD.
fn xml_escape(s: &str) -> String {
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
fn xml_double(v: f64) -> String {
    if v.is_nan() {
        "NaN".into()
    } else if v.is_infinite() {
        if v > 0.0 { "INF".into() } else { "-INF".into() }
    } else {
        format!("{v}")
    }
}

/// Longest DOT string written, in bytes of its escaped text: Graphviz refuses strings over 16,384
/// characters, and labels this long are unreadable anyway.
const MAX_DOT_STRING_BYTES: usize = 4096;
/// Ends a DOT string cut at [`MAX_DOT_STRING_BYTES`].
const DOT_ELLIPSIS: &str = "…";

/// The body of a double-quoted DOT string for `s`: quotes and backslashes escaped, newlines as `\n`
/// (a Graphviz line break), carriage returns dropped, tabs as spaces; the other control characters and
/// the non-characters U+FFFE and U+FFFF become U+FFFD (Graphviz fails on NUL, and copies the others into
/// its SVG, which they make invalid XML). Text escaping to more than [`MAX_DOT_STRING_BYTES`] bytes is cut
/// between characters (never inside an escape) and ends with [`DOT_ELLIPSIS`].
fn dot_escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len().min(MAX_DOT_STRING_BYTES));
    // Length of `out` at the last character boundary where the ellipsis still fits.
    let mut cut = 0;
    let mut buf = [0u8; 4];
    for c in s.chars() {
        let piece: &str = match c {
            '"' => "\\\"",
            '\\' => "\\\\",
            '\n' => "\\n",
            '\r' => "",
            '\t' => " ",
            c if c.is_control() || c == '\u{FFFE}' || c == '\u{FFFF}' => "\u{FFFD}",
            c => c.encode_utf8(&mut buf),
        };
        if out.len() + piece.len() > MAX_DOT_STRING_BYTES {
            out.truncate(cut);
            out.push_str(DOT_ELLIPSIS);
            return out;
        }
        out.push_str(piece);
        if out.len() + DOT_ELLIPSIS.len() <= MAX_DOT_STRING_BYTES {
            cut = out.len();
        }
    }
    out
}

const GRAPHML_KEYS: &[(&str, &str, &str)] = &[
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
    ("edge", "kind", "string"),
    ("edge", "predicates", "string"),
    ("edge", "support", "long"),
    ("edge", "distance_m", "double"),
    ("edge", "closest_distance_m", "double"),
    ("edge", "traversals", "long"),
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

impl SceneGraph {
    /// The object-object relations an export includes, with their exported predicates, in key order.
    fn exported_relations<'a>(
        &'a self,
        options: &'a ExportOptions,
    ) -> impl Iterator<Item = ((ObjectId, ObjectId), &'a Relation, Vec<(&'a str, &'a PredicateSupport)>)> + 'a
    {
        self.relations().filter_map(move |(k, r)| {
            let p = options.predicates(r);
            (!p.is_empty()).then_some((k, r, p))
        })
    }

    /// Writes the graph as GraphML (directed; keys declared with `attr.type`; networkx's `read_graphml`
    /// reads it). Predicates of a relation are joined with `"; "`; `support` is their total.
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
        for (domain, name, ty) in GRAPHML_KEYS {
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
            s.push_str("</node>\n");
        }
        let mut edge_no = 0usize;
        let mut edge = |s: &mut String, src: NodeId, dst: NodeId, kind: &str| {
            let _ = write!(s, "<edge id=\"e{edge_no}\" source=\"{src}\" target=\"{dst}\">");
            edge_no += 1;
            data(s, "e_kind", kind);
        };
        for (id, _) in self.rooms() {
            edge(&mut s, NodeId::Building, NodeId::Room(id), "contains");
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
        for ((a, b), count) in self.room_adjacencies() {
            edge(&mut s, NodeId::Room(a), NodeId::Room(b), "adjacent");
            data(&mut s, "e_traversals", &count.to_string());
            s.push_str("</edge>\n");
        }
        s.push_str("</graph>\n</graphml>\n");
        writer.write_all(s.as_bytes()).map_err(GraphError::io("writing GraphML"))
    }

    /// The graph in networkx's node-link format (`networkx.node_link_graph(data, edges="links")`):
    /// `{"directed": true, "multigraph": false, "graph": {...}, "nodes": [...], "links": [...]}`.
    /// Non-finite numbers are `null`.
    pub fn node_link_json(&self, options: &ExportOptions) -> Value {
        let xyz = |p: &nalgebra::Point3<f64>| json!([p.x, p.y, p.z]);
        let mut nodes = vec![json!({"id": "building", "layer": "building", "label": self.building().name})];
        for (id, r) in self.rooms() {
            nodes.push(json!({
                "id": NodeId::Room(id).to_string(),
                "layer": "room",
                "label": r.name(),
                "room_type": r.room_type,
                "instance": r.instance,
                "extent": r.extent.map(|e| json!({"min": xyz(&e.min), "max": xyz(&e.max)})),
            }));
        }
        for (id, n) in self.objects() {
            nodes.push(json!({
                "id": NodeId::Object(id).to_string(),
                "layer": "object",
                "label": n.label(),
                "category": n.category,
                "room": n.room().map(|r| NodeId::Room(r).to_string()),
                "confidence": n.confidence,
                "centroid": xyz(&n.centroid()),
                "bbox": {"min": xyz(&n.bbox().min), "max": xyz(&n.bbox().max)},
                "descriptions": n.descriptions,
                "sources": n.sources.iter().map(|s| [s.chunk, s.chunk_object]).collect::<Vec<_>>(),
                "num_points": n.cloud().len(),
            }));
        }
        let mut links = Vec::new();
        for (id, _) in self.rooms() {
            links.push(
                json!({"source": "building", "target": NodeId::Room(id).to_string(), "kind": "contains"}),
            );
        }
        for (id, n) in self.objects() {
            if let Some(r) = n.room() {
                links.push(json!({
                    "source": NodeId::Room(r).to_string(),
                    "target": NodeId::Object(id).to_string(),
                    "kind": "contains",
                }));
            }
        }
        for ((a, b), r, preds) in self.exported_relations(options) {
            links.push(json!({
                "source": NodeId::Object(a).to_string(),
                "target": NodeId::Object(b).to_string(),
                "kind": "relation",
                "predicates": preds.iter().map(|(p, _)| *p).collect::<Vec<_>>(),
                "predicate_details": preds
                    .iter()
                    .map(|(p, s)| json!({"predicate": p, "support": s.support, "status": s.status.as_str()}))
                    .collect::<Vec<_>>(),
                "distance_m": r.distance_m,
                "closest_distance_m": r.closest_distance_m,
            }));
        }
        for ((a, b), count) in self.room_adjacencies() {
            links.push(json!({
                "source": NodeId::Room(a).to_string(),
                "target": NodeId::Room(b).to_string(),
                "kind": "adjacent",
                "traversals": count,
            }));
        }
        let up = self.config().world_up.up();
        json!({
            "directed": true,
            "multigraph": false,
            "graph": {"format": NODE_LINK_FORMAT, "version": 1, "world_up": [up.x, up.y, up.z]},
            "nodes": nodes,
            "links": links,
        })
    }

    /// Writes [`SceneGraph::node_link_json`] to `writer`.
    pub fn write_node_link_json<W: Write>(&self, writer: W, options: &ExportOptions) -> Result<()> {
        let mut writer = std::io::BufWriter::new(writer);
        serde_json::to_writer(&mut writer, &self.node_link_json(options))?;
        writer.flush().map_err(GraphError::io("writing node-link JSON"))
    }

    /// Writes the graph as Graphviz DOT: one cluster per room holding the room and its objects
    /// (membership is shown by the cluster, not by edges), relations labelled with their predicates,
    /// dashed undirected edges for room adjacency, dotted edges from the building to its rooms.
    ///
    /// Names, labels and predicates are written as Graphviz reads them: control characters other than
    /// newlines become U+FFFD, and strings longer than 4096 bytes once escaped are cut and end with `…`
    /// (Graphviz refuses strings over 16,384 characters).
    pub fn write_dot<W: Write>(&self, mut writer: W, options: &ExportOptions) -> Result<()> {
        let mut s = String::new();
        let _ = writeln!(s, "digraph \"{}\" {{", dot_escape(&self.building().name));
        s.push_str("  node [shape=box, style=rounded];\n");
        let _ = writeln!(
            s,
            "  \"building\" [label=\"{}\", shape=house];",
            dot_escape(if self.building().name.is_empty() { "building" } else { &self.building().name })
        );
        let object_line = |id: ObjectId, n: &ObjectNode| {
            format!("\"{}\" [label=\"{}\"];", NodeId::Object(id), dot_escape(n.label()))
        };
        for (id, r) in self.rooms() {
            let _ = writeln!(s, "  subgraph \"cluster_room_{}\" {{", id.0);
            let _ = writeln!(s, "    label=\"{}\";", dot_escape(&r.name()));
            let _ = writeln!(
                s,
                "    \"{}\" [label=\"{}\", shape=folder];",
                NodeId::Room(id),
                dot_escape(&r.name())
            );
            for o in self.room_objects(id) {
                if let Some(n) = self.object(o) {
                    let _ = writeln!(s, "    {}", object_line(o, n));
                }
            }
            s.push_str("  }\n");
        }
        for (id, n) in self.objects().filter(|(_, n)| n.room().is_none()) {
            let _ = writeln!(s, "  {}", object_line(id, n));
        }
        for (id, _) in self.rooms() {
            let _ = writeln!(s, "  \"building\" -> \"{}\" [style=dotted];", NodeId::Room(id));
        }
        for ((a, b), _, preds) in self.exported_relations(options) {
            let names: Vec<&str> = preds.iter().map(|(p, _)| *p).collect();
            let _ = writeln!(
                s,
                "  \"{}\" -> \"{}\" [label=\"{}\"];",
                NodeId::Object(a),
                NodeId::Object(b),
                dot_escape(&names.join(", "))
            );
        }
        for ((a, b), count) in self.room_adjacencies() {
            let _ = writeln!(
                s,
                "  \"{}\" -> \"{}\" [dir=none, style=dashed, label=\"{count}\"];",
                NodeId::Room(a),
                NodeId::Room(b)
            );
        }
        s.push_str("}\n");
        writer.write_all(s.as_bytes()).map_err(GraphError::io("writing DOT"))
    }

    /// Writes the objects' clouds (and optionally their boxes) as PLY: `element vertex` with float
    /// `x y z`, uchar `red green blue` and int `object_id`, then, with boxes, `element edge` with int
    /// `vertex1 vertex2`. Cloud vertices come first (objects in id order), then 8 corners per object.
    ///
    /// Fails with [`GraphError::InvalidArgument`], writing nothing, when an object id or a vertex index
    /// does not fit PLY's `int` (above 2,147,483,647), rather than writing it wrapped.
    pub fn write_ply<W: Write>(&self, writer: W, options: &PlyOptions) -> Result<()> {
        let ply_int = |v: usize, what: &str| {
            i32::try_from(v).map_err(|_| {
                GraphError::InvalidArgument(format!("{what} {v} does not fit the PLY int property"))
            })
        };
        let mut vertices: Vec<([f32; 3], [u8; 3], i32)> = Vec::new();
        for (id, n) in self.objects() {
            let object_id = ply_int(id.0 as usize, "object id")?;
            let own = object_color(id);
            let c = n.cloud();
            for (i, p) in c.points.iter().enumerate() {
                let rgb = match options.color_mode {
                    PlyColorMode::Original if c.has_colors() => c.colors[i],
                    _ => own,
                };
                vertices.push(([p.x, p.y, p.z], rgb, object_id));
            }
        }
        let mut edges: Vec<[i32; 2]> = Vec::new();
        if options.include_boxes {
            for (id, n) in self.objects() {
                let corners = match n.gravity_box() {
                    Some(b) => b.corners(),
                    None => aabb_corners(n.bbox()),
                };
                if !corners.iter().all(|p| p.iter().all(|v| v.is_finite())) {
                    continue;
                }
                let base = ply_int(vertices.len() + 7, "vertex index")? - 7;
                let object_id = ply_int(id.0 as usize, "object id")?;
                for p in corners {
                    vertices.push(([p.x as f32, p.y as f32, p.z as f32], object_color(id), object_id));
                }
                for i in 0..4 {
                    let j = (i + 1) % 4;
                    edges.push([base + i, base + j]);
                    edges.push([base + i + 4, base + j + 4]);
                    edges.push([base + i, base + i + 4]);
                }
            }
        }
        let mut w = std::io::BufWriter::new(writer);
        let io = GraphError::io;
        let format = match options.encoding {
            PlyEncoding::Ascii => "ascii",
            PlyEncoding::BinaryLittleEndian => "binary_little_endian",
        };
        let mut header = format!(
            "ply\nformat {format} 1.0\ncomment zing3d-scene-graph PLY export, version 1\nelement vertex {}\n\
             property float x\nproperty float y\nproperty float z\n\
             property uchar red\nproperty uchar green\nproperty uchar blue\nproperty int object_id\n",
            vertices.len()
        );
        if options.include_boxes {
            let _ =
                write!(header, "element edge {}\nproperty int vertex1\nproperty int vertex2\n", edges.len());
        }
        header.push_str("end_header\n");
        w.write_all(header.as_bytes()).map_err(io("writing PLY header"))?;
        match options.encoding {
            PlyEncoding::Ascii => {
                for (p, c, id) in &vertices {
                    writeln!(w, "{} {} {} {} {} {} {id}", p[0], p[1], p[2], c[0], c[1], c[2])
                        .map_err(io("writing PLY"))?;
                }
                for [a, b] in &edges {
                    writeln!(w, "{a} {b}").map_err(io("writing PLY"))?;
                }
            }
            PlyEncoding::BinaryLittleEndian => {
                let mut buf = Vec::with_capacity(vertices.len() * 19 + edges.len() * 8);
                for (p, c, id) in &vertices {
                    for v in p {
                        buf.extend_from_slice(&v.to_le_bytes());
                    }
                    buf.extend_from_slice(c);
                    buf.extend_from_slice(&id.to_le_bytes());
                }
                for [a, b] in &edges {
                    buf.extend_from_slice(&a.to_le_bytes());
                    buf.extend_from_slice(&b.to_le_bytes());
                }
                w.write_all(&buf).map_err(io("writing PLY"))?;
            }
        }
        w.flush().map_err(io("writing PLY"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fixtures::tiny_graph;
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
        let mut text = String::new();
        loop {
            match reader.read_event().expect("well-formed XML") {
                Event::Start(e) | Event::Empty(e) if e.name().as_ref() == b"node" => {
                    out.nodes.push(attr(&e, b"id").expect("node id"));
                }
                Event::Start(e) | Event::Empty(e) if e.name().as_ref() == b"edge" => {
                    out.edges
                        .push((attr(&e, b"source").expect("source"), attr(&e, b"target").expect("target")));
                }
                Event::Start(e) | Event::Empty(e) if e.name().as_ref() == b"key" => {
                    out.keys
                        .push((attr(&e, b"attr.name").expect("name"), attr(&e, b"attr.type").expect("type")));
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
                        out.data.push((k, std::mem::take(&mut text)));
                    }
                }
                Event::Eof => break,
                _ => {}
            }
        }
        out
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
        let on = links
            .iter()
            .find(|l| l["source"] == "object:2" && l["target"] == "object:1")
            .expect("cup -> table");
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
        let opts = PlyOptions {
            color_mode: PlyColorMode::Original,
            include_boxes: false,
            encoding: PlyEncoding::Ascii,
        };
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
        let colors: std::collections::BTreeSet<[u8; 3]> =
            (0..50).map(|i| object_color(ObjectId(i))).collect();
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
        let predicate = zing3d_scene2d::normalize_predicate(NASTY);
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
        let mut v: Value =
            serde_json::from_str(&g.to_json_string(&Default::default()).expect("x")).expect("x");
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

    /// Cross-check with networkx. Needs python3 with networkx (`python3 -m pip install networkx`) and
    /// fails, saying so, without them.
    #[test]
    fn networkx_reads_the_exports() {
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
        let (mut g, _) = tiny_graph();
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
data = json.load(open(sys.argv[2]))
try:
    h = nx.node_link_graph(data, edges="links")
except TypeError:
    h = nx.node_link_graph(data)
assert (h.number_of_nodes(), h.number_of_edges()) == (7, 9)
assert h.nodes["object:3"]["label"] == 'lamp "A&B" <tall>'
assert h.nodes["building"]["label"] == names["node_link"], repr(h.nodes["building"]["label"])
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
}
