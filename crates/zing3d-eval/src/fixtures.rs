//! Small hand-built graphs and inventories for unit tests.

use nalgebra::Point3;
use zing3d_geometry::Aabb;
use zing3d_graph::{ChunkSource, GraphConfig, ObjectGeometry, ObjectNode, SceneGraph};

use crate::inventory::{Inventory, InventoryObject};

/// Chunk objects `(chunk, id)`.
pub(crate) type Members<'a> = &'a [(u32, u32)];

/// A graph with one 0.2 m cube object per entry (label, sources), the i-th centred at x = i metres.
pub(crate) fn graph_of(objects: &[(&str, Members)]) -> SceneGraph {
    let centres: Vec<Point3<f64>> = (0..objects.len()).map(|i| Point3::new(i as f64, 0.0, 0.0)).collect();
    graph_at(&objects.iter().zip(centres).map(|(&(l, s), c)| (l, s, c)).collect::<Vec<_>>())
}

/// A graph with one 0.2 m cube object per entry (label, sources, centre in world, metres).
pub(crate) fn graph_at(objects: &[(&str, Members, Point3<f64>)]) -> SceneGraph {
    let mut g = SceneGraph::new(GraphConfig::default()).expect("default config is valid");
    for &(label, sources, c) in objects {
        let half = nalgebra::Vector3::new(0.1, 0.1, 0.1);
        let mut node = ObjectNode::new(label, ObjectGeometry::from_aabb(Aabb::new(c - half, c + half)));
        for &(chunk, id) in sources {
            node = node.with_source(chunk, id);
        }
        g.insert_object(node);
    }
    g
}

/// An inventory of (gid, label, members).
pub(crate) fn inventory_of(objects: &[(&str, &str, Members)]) -> Inventory {
    Inventory::new(
        objects
            .iter()
            .map(|&(gid, label, members)| InventoryObject {
                gid: gid.into(),
                label: label.into(),
                members: members.iter().map(|&m| ChunkSource::from(m)).collect(),
            })
            .collect(),
    )
    .expect("fixture inventory is valid")
}
