//! Two visits of one house (`write_revisit`): each a dataset with its truth, one world frame, and the
//! changes the second visit's truth lists are what its frames show.

use std::collections::HashSet;

use zing3d_datasets::ReadOptions;
use zing3d_eval::{SceneTruth, TruthChangeKind};
use zing3d_synth::{SynthConfig, TRUTH_FILE, VISIT_DIRS, write_revisit};

#[test]
fn a_revisit_writes_two_datasets_whose_truths_and_frames_show_the_changes() {
    let dir = tempfile::tempdir().unwrap();
    let cfg =
        SynthConfig { seed: 2, rooms: 3, frames: 60, width: 160, height: 120, ..SynthConfig::default() };
    let mut last = (0, 0);
    let s = write_revisit(&cfg, 4, dir.path(), &mut |done, total| last = (done, total)).unwrap();
    assert_eq!(last, (120, 120), "progress counts both visits' frames");
    assert_eq!((s.first.frames, s.second.frames), (60, 60));
    let truth = |k: usize| SceneTruth::load(&dir.path().join(VISIT_DIRS[k]).join(TRUTH_FILE)).unwrap();
    let (first, second) = (truth(0), truth(1));
    assert_eq!((first.visit, second.visit), (Some(1), Some(2)));
    assert!(first.changes.is_empty());
    assert_eq!(second.changes, s.changes);
    assert_eq!(second.changes.len(), 4, "{:?}", second.changes);
    // One house, one world frame: the same rooms.
    assert_eq!(first.rooms, second.rooms);
    let ids = |t: &SceneTruth| t.objects.iter().map(|o| o.id).collect::<HashSet<u32>>();
    let (before, after) = (ids(&first), ids(&second));
    for c in &second.changes {
        match c.change {
            TruthChangeKind::Removed => {
                assert!(before.contains(&c.id) && !after.contains(&c.id), "{c:?}");
                assert!(second.relations.iter().all(|r| r.subject != c.id && r.object != c.id));
            }
            TruthChangeKind::Added => assert!(!before.contains(&c.id) && after.contains(&c.id), "{c:?}"),
            TruthChangeKind::Moved => {
                let (a, b) = (c.from.unwrap(), c.to.unwrap());
                let d = ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt();
                assert!(d >= 0.3, "{c:?}");
                let o = second.objects.iter().find(|o| o.id == c.id).unwrap();
                let centre = o.obb.centre;
                assert!((0..3).all(|i| (centre[i] - b[i]).abs() < 0.05), "{c:?} vs {centre:?}");
            }
        }
    }
    // Unchanged objects keep their boxes.
    let changed: HashSet<u32> = second.changes.iter().map(|c| c.id).collect();
    for o in first.objects.iter().filter(|o| !changed.contains(&o.id)) {
        let again = second.objects.iter().find(|x| x.id == o.id).unwrap();
        assert_eq!(again.obb, o.obb, "{}", o.label);
    }
    // The removed object shows in no frame of the second visit; the added one in some.
    let shown = |k: usize| -> HashSet<u32> {
        let ds = zing3d_datasets::open(&dir.path().join(VISIT_DIRS[k]), &ReadOptions::default()).unwrap();
        let mut ids = HashSet::new();
        for i in 0..ds.len() {
            let frame = ds.load(i).unwrap();
            ids.extend(frame.instances.unwrap().iter().copied().filter(|&i| i > 0));
        }
        ids
    };
    let (seen_before, seen_after) = (shown(0), shown(1));
    for c in &second.changes {
        match c.change {
            TruthChangeKind::Removed => assert!(!seen_after.contains(&c.id), "{c:?} still shows"),
            TruthChangeKind::Added => assert!(!seen_before.contains(&c.id), "{c:?} showed before"),
            TruthChangeKind::Moved => {}
        }
    }
    // A two-storey house is refused.
    let two = SynthConfig { floors: 2, ..cfg };
    let err = write_revisit(&two, 2, dir.path(), &mut |_, _| {}).unwrap_err().to_string();
    assert!(err.contains("one-storey"), "{err}");
}

/// Builds `dataset` with the simulated VLM into `out`, continuing `from` when given.
fn build(
    dataset: &std::path::Path,
    out: &std::path::Path,
    from: Option<&std::path::Path>,
) -> zing3d_graph::SceneGraph {
    let sim = zing3d_synth::SimVlm::open(dataset, zing3d_synth::SimProfile::with_noise(1.0, 0)).unwrap();
    let options = zing3d_pipeline::BuildOptions {
        backend: Some(std::sync::Arc::new(sim) as std::sync::Arc<dyn zing3d_vlm::VlmBackend>),
        write_viewer: false,
        from: from.map(std::path::Path::to_path_buf),
        ..zing3d_pipeline::BuildOptions::new(
            dataset.to_path_buf(),
            out.to_path_buf(),
            zing3d_vlm::VlmConfig::default().resolve_sim().unwrap(),
        )
    };
    let summary = zing3d_pipeline::build(&options, &mut |_| {}).unwrap();
    zing3d_graph::SceneGraph::from_json_str(&std::fs::read_to_string(&summary.graph_path).unwrap()).unwrap()
}

/// The second visit continues the first visit's graph (`--from`): the objects keep their ids, the
/// sightings say which visit saw them last, and what was taken away was last seen in the first.
#[test]
fn a_second_visit_continues_the_graph_and_each_object_knows_when_it_was_seen() {
    let dir = tempfile::tempdir().unwrap();
    let cfg =
        SynthConfig { seed: 1, rooms: 3, frames: 90, width: 320, height: 240, ..SynthConfig::default() };
    let s = write_revisit(&cfg, 4, dir.path(), &mut |_, _| {}).unwrap();
    let (out1, out2) = (dir.path().join("out1"), dir.path().join("out2"));
    let first = build(&dir.path().join(VISIT_DIRS[0]), &out1, None);
    let second = build(&dir.path().join(VISIT_DIRS[1]), &out2, Some(&out1));
    let chunks_before = first.objects().flat_map(|(_, o)| o.sources.iter().map(|c| c.chunk)).max().unwrap();
    let mut seen_again = 0;
    for (id, o) in first.objects() {
        let (f, l) = (o.first_seen.unwrap(), o.last_seen.unwrap());
        assert_eq!((f.visit, l.visit), (1, 1), "{id:?} {}", o.label());
        assert!(f.frame_index <= l.frame_index && f.timestamp_s.is_some());
        // Kept under its id (unless merged into another), with its first sighting.
        if let Some(again) = second.object(id) {
            assert_eq!(again.first_seen, o.first_seen, "{}", o.label());
            seen_again += usize::from(again.last_seen.unwrap().visit == 2);
        }
    }
    assert!(2 * seen_again >= first.num_objects(), "{seen_again} of {} seen again", first.num_objects());
    for (_, o) in second.objects() {
        let (f, l) = (o.first_seen.unwrap(), o.last_seen.unwrap());
        assert!((f.visit, f.frame_index) <= (l.visit, l.frame_index));
        if f.visit == 2 {
            // A visit-2 object's chunks follow the first visit's.
            assert!(o.sources.iter().all(|c| c.chunk > chunks_before), "{}: {:?}", o.label(), o.sources);
        }
    }
    // What was taken away is not seen in the second visit.
    let removed = s.changes.iter().find(|c| c.change == TruthChangeKind::Removed).unwrap();
    let at = removed.from.unwrap();
    let near = |o: &zing3d_graph::ObjectNode| {
        let c = o.centroid();
        ((c.x - at[0]).powi(2) + (c.y - at[1]).powi(2)).sqrt() < 0.5
    };
    for (_, o) in second.objects().filter(|(_, o)| near(o) && o.last_seen.unwrap().visit == 2) {
        assert!(
            !o.label().contains("lamp"),
            "the removed {} was seen in visit 2: {}",
            removed.label,
            o.label()
        );
    }
    assert!(
        first.objects().any(|(_, o)| near(o)),
        "the first visit mapped the {} that was then removed",
        removed.label
    );
    // Evidence of absence: one visit alone marks nothing removed; the second marks removed only
    // objects that stood where something was taken away or moved from.
    assert!(first.objects().all(|(_, o)| o.removed.is_none()));
    let marked: Vec<&zing3d_graph::ObjectNode> =
        second.objects().filter(|(_, o)| o.removed.is_some()).map(|(_, o)| o).collect();
    assert!(!marked.is_empty(), "nothing marked removed");
    for o in &marked {
        let c = o.centroid();
        let vacated = s.changes.iter().filter_map(|ch| ch.from).any(|f| (c.x - f[0]).hypot(c.y - f[1]) < 0.5);
        assert!(vacated, "{} marked removed where nothing changed", o.label());
        assert_eq!(o.removed.unwrap().visit, 2);
    }
    // A third visit sees the house as the first did (every change undone): what was marked removed
    // is present again, and did not move.
    let third = build(&dir.path().join(VISIT_DIRS[0]), &dir.path().join("out3"), Some(&out2));
    for (id, o) in second.objects().filter(|(_, o)| o.removed.is_some()) {
        if let Some(again) = third.object(id) {
            assert!(again.removed.is_none(), "{} stays removed though it is back", o.label());
            assert_eq!(again.last_seen.unwrap().visit, 3, "{}", o.label());
            assert_eq!(again.moved_to, None, "{} is back, it did not move", o.label());
        }
    }
}

/// Moves and additions (another house, where the first visit mapped the chairs that are pushed): a
/// linked move joins a vanished node and a new one like it, at one moved object's former and new
/// places; an added node stands where something appeared.
#[test]
fn a_second_visit_links_moves_and_marks_what_appeared() {
    let dir = tempfile::tempdir().unwrap();
    let cfg =
        SynthConfig { seed: 5, rooms: 3, frames: 90, width: 320, height: 240, ..SynthConfig::default() };
    let s = write_revisit(&cfg, 4, dir.path(), &mut |_, _| {}).unwrap();
    let out1 = dir.path().join("out1");
    build(&dir.path().join(VISIT_DIRS[0]), &out1, None);
    let second = build(&dir.path().join(VISIT_DIRS[1]), &dir.path().join("out2"), Some(&out1));
    // Moves: a vanished node and a new one like it, each at one moved object's former and new place;
    // an added node stands where something appeared (or, its old node unknown, a moved one went).
    let within = |o: &zing3d_graph::ObjectNode, p: Option<[f64; 3]>| {
        let c = o.centroid();
        p.is_some_and(|p| (c.x - p[0]).hypot(c.y - p[1]) < 0.5)
    };
    let moves: Vec<_> = second.moves().collect();
    assert!(!moves.is_empty(), "no move linked");
    for &(from, to) in &moves {
        let (a, b) = (second.object(from).unwrap(), second.object(to).unwrap());
        assert!(a.removed.is_some() && b.moved_from == Some(from) && second.identity(to) == from);
        let right = s
            .changes
            .iter()
            .any(|c| c.change == TruthChangeKind::Moved && within(a, c.from) && within(b, c.to));
        assert!(right, "{} -> {} linked where nothing moved", a.label(), b.label());
    }
    for (_, o) in second.objects().filter(|(_, o)| o.added.is_some()) {
        assert!(
            s.changes.iter().any(|c| within(o, c.to)),
            "{} marked added where nothing appeared",
            o.label()
        );
        assert_eq!(o.first_seen.unwrap().visit, 2);
    }
    assert!(second.objects().any(|(_, o)| o.added.is_some()), "the box brought in is not marked added");
}

/// A second visit whose poses are in another world frame (the same frames, shifted 1.3 m) is warned
/// about: its views see through most of the earlier map's objects; registered, it is not.
#[test]
fn a_second_visit_in_another_world_frame_is_warned_about() {
    let dir = tempfile::tempdir().unwrap();
    let cfg =
        SynthConfig { seed: 5, rooms: 3, frames: 90, width: 320, height: 240, ..SynthConfig::default() };
    write_revisit(&cfg, 0, dir.path(), &mut |_, _| {}).unwrap();
    let out1 = dir.path().join("out1");
    build(&dir.path().join(VISIT_DIRS[0]), &out1, None);
    let warned = |out: &std::path::Path| {
        let report: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("run_report.json")).unwrap()).unwrap();
        report["chunks"]
            .as_array()
            .unwrap()
            .iter()
            .flat_map(|c| c["warnings"].as_array().cloned().unwrap_or_default())
            .any(|w| w.as_str().is_some_and(|w| w.contains("disagree with the earlier map")))
    };
    let registered = dir.path().join("registered");
    build(&dir.path().join(VISIT_DIRS[1]), &registered, Some(&out1));
    assert!(!warned(&registered), "the same world frame was warned about");
    // Shift every pose: x += 1.0 m, y += 0.8 m.
    let manifest = dir.path().join(VISIT_DIRS[1]).join("zing3d.toml");
    let text = std::fs::read_to_string(&manifest).unwrap();
    let shifted: Vec<String> = text
        .lines()
        .map(|line| match line.strip_prefix("world_from_camera = [").and_then(|l| l.strip_suffix(']')) {
            Some(values) => {
                let mut v: Vec<f64> = values.split(',').map(|x| x.trim().parse().unwrap()).collect();
                v[3] += 1.0;
                v[7] += 0.8;
                format!("world_from_camera = {v:?}")
            }
            None => line.to_owned(),
        })
        .collect();
    std::fs::write(&manifest, shifted.join("\n")).unwrap();
    let moved = dir.path().join("moved");
    build(&dir.path().join(VISIT_DIRS[1]), &moved, Some(&out1));
    assert!(warned(&moved), "a sequence in another world frame went unnoticed");
}
