//! A second visit of the real living room: the same frames again, continuing the first build's graph
//! (`--from`). Nothing changed, so nothing is marked removed, moved or added, the views agree with the
//! earlier map, and the objects keep their ids and are last seen in visit 2.

use std::path::PathBuf;

use zing3d_datasets::ReadOptions;
use zing3d_graph::SceneGraph;
use zing3d_pipeline::BuildOptions;

use crate::{LivingRoom, data_dir, living_room, replay_vlm};

#[test]
fn the_living_room_seen_again_changes_nothing() {
    let LivingRoom { graph: first, out, .. } = living_room();
    let again = PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("pipeline-living-room-again-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&again);
    let options = BuildOptions {
        read: ReadOptions { stride: 5, ..Default::default() },
        from: Some(out.clone()),
        write_viewer: false,
        ..BuildOptions::new(data_dir().join("icl_livingroom1"), again.clone(), replay_vlm())
    };
    let summary = zing3d_pipeline::build(&options, &mut |_| {}).unwrap();
    assert_eq!((summary.chunks_applied, summary.chunks_failed), (5, 0));
    let second = SceneGraph::from_json_str(&std::fs::read_to_string(&summary.graph_path).unwrap()).unwrap();
    assert_eq!(second.num_objects(), first.num_objects());
    for (id, o) in first.objects() {
        let a = second.object(id).unwrap_or_else(|| panic!("{} lost its id", o.label()));
        assert_eq!(a.label(), o.label());
        assert_eq!((a.first_seen.unwrap().visit, a.last_seen.unwrap().visit), (1, 2), "{}", o.label());
        assert!(a.removed.is_none() && a.added.is_none() && a.moved_to.is_none() && a.moved_from.is_none());
        assert!((a.centroid() - o.centroid()).norm() < 0.05, "{} moved in the map", o.label());
    }
    let report = std::fs::read_to_string(again.join("run_report.json")).unwrap();
    assert!(!report.contains("disagree with the earlier map"), "a false world-frame warning");
}
