//! The engine, run directly on replayed reference answers of the ICL-NUIM living room (every 5th
//! frame, chunks of 10): the inventory objects and the checked relations. It lives with the pipeline's
//! tests because replaying answers needs the VLM layer, which the engine itself does not depend on.

use std::collections::{BTreeMap, BTreeSet};
use std::sync::Arc;

use zing3d_datasets::{Frame, ReadOptions};
use zing3d_graph::{GraphConfig, SceneGraph};
use zing3d_mapping::{Mapper, MappingConfig};
use zing3d_vlm::{ChunkFrame, ChunkRequest, VlmBackend};

use crate::data_dir;

/// Runs the whole living room through the replayed reference answers; returns the mapper.
fn build_living_room() -> Mapper {
    let root = data_dir().join("icl_livingroom1");
    let dataset = zing3d_datasets::open(&root, &ReadOptions { stride: 5, ..Default::default() }).unwrap();
    let backend: Arc<dyn VlmBackend> = Arc::new(
        zing3d_vlm::ReplayBackend::new(
            &root.join("reference_2dsg"),
            zing3d_vlm::BoxConvention::GeminiYxyx1000,
        )
        .unwrap(),
    );
    let runner = zing3d_vlm::VlmRunner::new(backend, zing3d_vlm::RunOptions::default()).unwrap();
    let graph_config = GraphConfig { world_up: dataset.world_up(), ..Default::default() };
    let mut mapper = Mapper::new(SceneGraph::new(graph_config).unwrap(), MappingConfig::default()).unwrap();
    let frames: Vec<Frame> = (0..dataset.len()).map(|i| dataset.load(i).unwrap()).collect();
    let chunks: Vec<Vec<Frame>> = frames.chunks(10).map(|c| c.to_vec()).collect();
    let requests: Vec<ChunkRequest> = chunks
        .iter()
        .enumerate()
        .map(|(i, c)| ChunkRequest {
            chunk_index: i,
            frames: c
                .iter()
                .map(|f| ChunkFrame { name: f.name.clone(), image: Arc::new(f.color.clone()) })
                .collect(),
        })
        .collect();
    let (outcomes, _) = runner.run_collect(requests);
    for o in outcomes {
        let g = o.result.expect("replayed chunk parses");
        let r = mapper.process_chunk(&g, &chunks[o.chunk_index]).unwrap();
        eprintln!("chunk {}: {:?} warnings {:?}", r.chunk_index, r.assignments, r.warnings);
    }
    mapper
}

#[test]
fn living_room_gives_the_five_inventory_objects() {
    let mapper = build_living_room();
    let graph = mapper.graph();
    let inventory: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(data_dir().join("icl_livingroom1/reference_2dsg/inventory.json")).unwrap(),
    )
    .unwrap();
    let mut gid_of: BTreeMap<(u32, u32), String> = BTreeMap::new();
    for o in inventory["objects"].as_array().unwrap() {
        for m in o["members"].as_array().unwrap() {
            gid_of.insert(
                (m[0].as_u64().unwrap() as u32, m[1].as_u64().unwrap() as u32),
                o["gid"].as_str().unwrap().into(),
            );
        }
    }
    let mut seen = BTreeSet::new();
    for (id, o) in graph.objects() {
        let gids: BTreeSet<&String> =
            o.sources.iter().filter_map(|s| gid_of.get(&(s.chunk, s.chunk_object))).collect();
        eprintln!("{id}: {} {:?} at {:?} sources {:?}", o.label(), gids, o.centroid(), o.sources);
        assert_eq!(gids.len(), 1, "object {id} ({}) mixes {:?}", o.label(), gids);
        assert!(seen.insert(gids.into_iter().next().unwrap().clone()), "duplicate of a ground-truth object");
    }
    assert_eq!(graph.num_objects(), 5);
}

#[test]
fn living_room_relations_are_checked() {
    let mapper = build_living_room();
    let graph = mapper.graph();
    let find =
        |label: &str| graph.objects().find(|(_, o)| o.label().contains(label)).map(|(id, _)| id).unwrap();
    for ((s, o), r) in graph.relations() {
        let preds: Vec<String> =
            r.predicates().map(|(p, sup)| format!("{p}:{}x{:?}", sup.support, sup.status)).collect();
        eprintln!(
            "{} -> {}: {:?} d={:.2} closest={:.2}",
            graph.object(s).unwrap().label(),
            graph.object(o).unwrap().label(),
            preds,
            r.distance_m,
            r.closest_distance_m
        );
    }
    let (vase, cabinet) = (find("vase"), find("cabinet"));
    let r = graph.relation(vase, cabinet).expect("vase -> cabinet relation");
    assert_eq!(r.predicate("on top of").map(|p| p.status), Some(zing3d_graph::CheckStatus::Consistent));
    assert!(r.distance_m.is_finite() && r.closest_distance_m < 0.1, "{r:?}");
}
