//! networkx node-link JSON (`networkx.node_link_graph`).

use std::io::Write;

use serde_json::{Value, json};

use super::{ExportOptions, NODE_LINK_FORMAT};
use crate::error::{GraphError, Result};
use crate::graph::SceneGraph;
use crate::ids::NodeId;

impl SceneGraph {
    /// The graph in networkx's node-link format (`networkx.node_link_graph(data, edges="links")`):
    /// `{"directed": true, "multigraph": false, "graph": {...}, "nodes": [...], "links": [...]}`.
    /// Room nodes carry `area_m2` and `polygon` (the region's outline, `[[x, y, z], ...]`, world frame),
    /// adjacency links `doorway_position` and `doorway_width_m`; each `null` when the graph has none.
    /// Non-finite numbers are `null`.
    ///
    /// With a floor layer, storeys are nodes `floor:<index>` (`layer` `floor`, `index`, `height_m`,
    /// `ceiling_m` and `map`, `null` when unknown) between the building and their rooms, and each flight
    /// of stairs is a link of `kind` `stairs` from the lower storey to the upper one with `bottom` and
    /// `top` (`[x, y, z]`, world frame, metres) and `traversals`.
    ///
    /// With a history (revisits), object nodes carry `removed` / `added` (`{"visit", "frame_index"}`)
    /// and, when moved, `identity` (the first node of its moves); each move is a link of `kind`
    /// `moved_to` from the old place's node to the new one's.
    pub fn node_link_json(&self, options: &ExportOptions) -> Value {
        let xyz = |p: &nalgebra::Point3<f64>| json!([p.x, p.y, p.z]);
        let mut nodes = vec![json!({"id": "building", "layer": "building", "label": self.building().name})];
        for f in self.floors() {
            nodes.push(json!({
                "id": NodeId::Floor(f.index).to_string(),
                "layer": "floor",
                "label": f.name(),
                "index": f.index,
                "height_m": f.height_m,
                "ceiling_m": f.ceiling_m,
                "map": f.map,
            }));
        }
        for (id, r) in self.rooms() {
            nodes.push(json!({
                "id": NodeId::Room(id).to_string(),
                "layer": "room",
                "label": r.name(),
                "room_type": r.room_type,
                "instance": r.instance,
                "extent": r.extent.map(|e| json!({"min": xyz(&e.min), "max": xyz(&e.max)})),
                "area_m2": r.region.as_ref().map(|g| g.area_m2),
                "polygon": r.region.as_ref().map(|g| g.polygon_in_world.iter().map(xyz).collect::<Vec<_>>()),
            }));
        }
        for (id, n) in self.objects() {
            let mut node = json!({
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
            });
            // The scene's history, only where there is some (earlier files stay as they were).
            let sighting = |s: &crate::Sighting| json!({"visit": s.visit, "frame_index": s.frame_index});
            if let Some(r) = &n.removed {
                node["removed"] = sighting(r);
            }
            if let Some(a) = &n.added {
                node["added"] = sighting(a);
            }
            if n.moved_from.is_some() || n.moved_to.is_some() {
                node["identity"] = json!(NodeId::Object(self.identity(id)).to_string());
            }
            nodes.push(node);
        }
        let mut links = Vec::new();
        for f in self.floors() {
            links.push(json!({
                "source": "building",
                "target": NodeId::Floor(f.index).to_string(),
                "kind": "contains",
            }));
        }
        for (id, _) in self.rooms() {
            links.push(json!({
                "source": self.room_parent(id).to_string(),
                "target": NodeId::Room(id).to_string(),
                "kind": "contains",
            }));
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
        for (from, to) in self.moves() {
            links.push(json!({
                "source": NodeId::Object(from).to_string(),
                "target": NodeId::Object(to).to_string(),
                "kind": "moved_to",
            }));
        }
        for ((a, b), count) in self.room_adjacencies() {
            let doorway = self.doorway(a, b);
            links.push(json!({
                "source": NodeId::Room(a).to_string(),
                "target": NodeId::Room(b).to_string(),
                "kind": "adjacent",
                "traversals": count,
                "doorway_position": doorway.map(|d| xyz(&d.position_in_world)),
                "doorway_width_m": doorway.map(|d| d.width_m),
            }));
        }
        for st in self.stairs() {
            links.push(json!({
                "source": NodeId::Floor(st.lower).to_string(),
                "target": NodeId::Floor(st.upper).to_string(),
                "kind": "stairs",
                "bottom": xyz(&st.bottom_in_world),
                "top": xyz(&st.top_in_world),
                "traversals": st.traversals,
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
}
