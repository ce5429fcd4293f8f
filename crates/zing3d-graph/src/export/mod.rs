//! Exports for other tools: GraphML (networkx, yEd, Gephi), networkx node-link JSON, Graphviz DOT and PLY.
//! None of them can be read back; the JSON format of [`crate::SceneGraph::save_json`] is the one to load.
//!
//! By default exports leave out contradicted predicates and relations left with no predicate
//! ([`ExportOptions::include_contradicted`] keeps them). Node ids are `"building"`, `"floor:<index>"`
//! (only when the graph has a floor layer), `"room:<id>"` and `"object:<id>"`. Hierarchy edges point
//! from parent to child (kind `contains`): `building -> room:1 -> object:3` without floors, and
//! `building -> floor:0 -> room:1 -> object:3` with them (a room on no storey stays under the
//! building). Room adjacency is one edge from the smaller to the larger room id (kind `adjacent`); a
//! flight of stairs is one edge from the lower storey to the upper one (kind `stairs`) with its foot
//! and head (world frame, metres) and its traversals. A graph without floors exports as it did before
//! the floor layer, byte for byte.
//!
//! One module per format: `graphml.rs`, `node_link.rs`, `dot.rs`, `ply.rs` (through the geometry
//! crate's PLY writer). This one holds what they share: the options, the colours, the relations an
//! export includes.

mod dot;
mod graphml;
mod node_link;
mod ply;
#[cfg(test)]
mod tests;

pub use zing3d_geometry::PlyEncoding;

use crate::graph::SceneGraph;
use crate::ids::{NodeId, ObjectId, RoomId};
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

/// An export format: the one switch over the exporters that the CLI (`zing3d export --to`) and the
/// service (`GET .../export/{format}`) both use.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ExportFormat {
    /// The graph's own versioned JSON ([`crate::SceneGraph::save_json`], with clouds, pretty), the one
    /// that loads back.
    Json,
    /// GraphML, for networkx, yEd and Gephi.
    Graphml,
    /// networkx node-link JSON.
    NodeLink,
    /// Graphviz DOT.
    Dot,
    /// PLY: the objects' clouds and boxes.
    Ply,
}

impl ExportFormat {
    /// Every format, in the order their names are listed.
    pub const ALL: [Self; 5] = [Self::Json, Self::Graphml, Self::NodeLink, Self::Dot, Self::Ply];

    /// The format's name (`json`, `graphml`, `node-link`, `dot`, `ply`).
    pub fn name(self) -> &'static str {
        match self {
            Self::Json => "json",
            Self::Graphml => "graphml",
            Self::NodeLink => "node-link",
            Self::Dot => "dot",
            Self::Ply => "ply",
        }
    }

    /// The format of a name, as [`ExportFormat::name`] gives it.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|f| f.name() == name)
    }

    /// The media type of the format's bytes.
    pub fn content_type(self) -> &'static str {
        match self {
            Self::Json | Self::NodeLink => "application/json",
            Self::Graphml => "application/graphml+xml",
            Self::Dot => "text/vnd.graphviz",
            Self::Ply => "application/octet-stream",
        }
    }
}

impl SceneGraph {
    /// Writes the graph in `format` to `out`: graph exports with `options`, PLY with `ply`.
    ///
    /// # Errors
    /// What the format's writer returns.
    pub fn export<W: std::io::Write>(
        &self,
        format: ExportFormat,
        out: W,
        options: &ExportOptions,
        ply: &PlyOptions,
    ) -> crate::Result<()> {
        match format {
            ExportFormat::Json => {
                self.save_json(out, &crate::SaveOptions { include_clouds: true, pretty: true })
            }
            ExportFormat::Graphml => self.write_graphml(out, options),
            ExportFormat::NodeLink => self.write_node_link_json(out, options),
            ExportFormat::Dot => self.write_dot(out, options),
            ExportFormat::Ply => self.write_ply(out, ply),
        }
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

impl SceneGraph {
    /// The node a room hangs under in exports: its storey when it is on one of the graph's storeys,
    /// else the building.
    fn room_parent(&self, id: RoomId) -> NodeId {
        match self.room_floor(id) {
            Some(f) => NodeId::Floor(f.index),
            None => NodeId::Building,
        }
    }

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
}
