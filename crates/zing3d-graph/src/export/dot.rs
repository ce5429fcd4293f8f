//! Graphviz DOT.

use std::fmt::Write as _;
use std::io::Write;

use super::ExportOptions;
use crate::error::{GraphError, Result};
use crate::graph::SceneGraph;
use crate::ids::{NodeId, ObjectId, RoomId};
use crate::object::ObjectNode;
use crate::room::{FloorNode, RoomNode};

/// Longest DOT string written, in bytes of its escaped text: Graphviz refuses strings over 16,384
/// characters, and labels this long are unreadable anyway.
pub(super) const MAX_DOT_STRING_BYTES: usize = 4096;
/// Ends a DOT string cut at [`MAX_DOT_STRING_BYTES`].
pub(super) const DOT_ELLIPSIS: &str = "…";

/// The body of a double-quoted DOT string for `s`: quotes and backslashes escaped, newlines as `\n`
/// (a Graphviz line break), carriage returns dropped, tabs as spaces; the other control characters and
/// the non-characters U+FFFE and U+FFFF become U+FFFD (Graphviz fails on NUL, and copies the others into
/// its SVG, which they make invalid XML). Text escaping to more than [`MAX_DOT_STRING_BYTES`] bytes is cut
/// between characters (never inside an escape) and ends with [`DOT_ELLIPSIS`].
pub(super) fn dot_escape(s: &str) -> String {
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

/// An object's node statement.
fn dot_object_line(id: ObjectId, n: &ObjectNode) -> String {
    format!("\"{}\" [label=\"{}\"];", NodeId::Object(id), dot_escape(n.label()))
}

/// `v` with at most `decimals` decimals, trailing zeros dropped (`0.80` is `"0.8"`, `2.0` is `"2"`).
pub(super) fn short_number(v: f64, decimals: usize) -> String {
    let s = format!("{v:.decimals$}");
    if s.contains('.') { s.trim_end_matches('0').trim_end_matches('.').to_owned() } else { s }
}

/// `count` and a noun, plural unless the count is one (`"1 traversal"`, `"3 traversals"`).
pub(super) fn counted(count: u32, noun: &str) -> String {
    if count == 1 { format!("1 {noun}") } else { format!("{count} {noun}s") }
}

/// A storey's node label: its name and the height of its floor, and of its ceiling when known
/// ("floor 1\n2.8 m", "floor 0\n0 to 2.6 m").
fn floor_label(f: &FloorNode) -> String {
    match f.ceiling_m {
        Some(c) => format!("{}\n{} to {} m", f.name(), short_number(f.height_m, 2), short_number(c, 2)),
        None => format!("{}\n{} m", f.name(), short_number(f.height_m, 2)),
    }
}

impl SceneGraph {
    /// Writes the cluster of room `id` (the room and its objects) to `s`, each line indented by `indent`.
    fn write_dot_room_cluster(&self, s: &mut String, id: RoomId, r: &RoomNode, indent: &str) {
        let _ = writeln!(s, "{indent}subgraph \"cluster_room_{}\" {{", id.0);
        let _ = writeln!(s, "{indent}  label=\"{}\";", dot_escape(&r.name()));
        let label = match &r.region {
            Some(region) => format!("{}\n{} m²", r.name(), short_number(region.area_m2, 1)),
            None => r.name(),
        };
        let _ = writeln!(
            s,
            "{indent}  \"{}\" [label=\"{}\", shape=folder];",
            NodeId::Room(id),
            dot_escape(&label)
        );
        for o in self.room_objects(id) {
            if let Some(n) = self.object(o) {
                let _ = writeln!(s, "{indent}  {}", dot_object_line(o, n));
            }
        }
        let _ = writeln!(s, "{indent}}}");
    }

    /// Writes the graph as Graphviz DOT: one cluster per room holding the room and its objects
    /// (membership is shown by the cluster, not by edges), relations labelled with their predicates,
    /// dashed undirected edges for room adjacency (labelled with the traversals, and the doorway's width
    /// when there is one), dotted edges from the building to its rooms; a room with a region shows its
    /// floor area under its name.
    ///
    /// With a floor layer, each storey is a cluster `cluster_floor_<index>` holding its node
    /// (`floor:<index>`, labelled with its name and heights) and its rooms' clusters, with dotted edges
    /// building -> storey -> room; each flight of stairs is a bold edge from the lower storey to the
    /// upper one labelled "stairs, N traversals". Rooms on no storey stay at the top level.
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
        for f in self.floors() {
            let _ = writeln!(s, "  subgraph \"cluster_floor_{}\" {{", f.index);
            let _ = writeln!(s, "    label=\"{}\";", dot_escape(&f.name()));
            let _ = writeln!(
                s,
                "    \"{}\" [label=\"{}\", shape=tab];",
                NodeId::Floor(f.index),
                dot_escape(&floor_label(f))
            );
            for (id, r) in self.rooms().filter(|(id, _)| self.room_parent(*id) == NodeId::Floor(f.index)) {
                self.write_dot_room_cluster(&mut s, id, r, "    ");
            }
            s.push_str("  }\n");
        }
        for (id, r) in self.rooms().filter(|(id, _)| self.room_parent(*id) == NodeId::Building) {
            self.write_dot_room_cluster(&mut s, id, r, "  ");
        }
        for (id, n) in self.objects().filter(|(_, n)| n.room().is_none()) {
            let _ = writeln!(s, "  {}", dot_object_line(id, n));
        }
        for f in self.floors() {
            let _ = writeln!(s, "  \"building\" -> \"{}\" [style=dotted];", NodeId::Floor(f.index));
        }
        for (id, _) in self.rooms() {
            let _ = writeln!(s, "  \"{}\" -> \"{}\" [style=dotted];", self.room_parent(id), NodeId::Room(id));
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
            let label = match self.doorway(a, b) {
                Some(d) => format!("{count}, doorway {} m", short_number(d.width_m, 2)),
                None => count.to_string(),
            };
            let _ = writeln!(
                s,
                "  \"{}\" -> \"{}\" [dir=none, style=dashed, label=\"{label}\"];",
                NodeId::Room(a),
                NodeId::Room(b)
            );
        }
        for st in self.stairs() {
            let _ = writeln!(
                s,
                "  \"{}\" -> \"{}\" [style=bold, label=\"stairs, {}\"];",
                NodeId::Floor(st.lower),
                NodeId::Floor(st.upper),
                counted(st.traversals, "traversal")
            );
        }
        s.push_str("}\n");
        writer.write_all(s.as_bytes()).map_err(GraphError::io("writing DOT"))
    }
}
