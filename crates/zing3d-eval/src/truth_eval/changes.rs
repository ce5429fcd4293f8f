//! Change detection against a revisit's truth (`changes` of the second visit's `truth.json`): which
//! graph objects were marked removed, and whether they stood where something was taken away.
//!
//! A node marked removed (`ObjectNode::removed`) **vacates** a change when its centroid lies within
//! [`VACATED_M`] (horizontally) of the changed object's former box centre (`from`). It is a correct
//! removal when it vacates a `removed` change; it vacates a `moved` change when it is the object's old
//! place (right as absence; the move itself is scored below); otherwise it
//! is a wrong removal. Among the wrong ones, a **false removal** is a node whose centroid lies inside
//! (grown by the box margin) an object this visit's truth still has, unchanged, in place.
//!
//! A **move** the graph linked (`moved_to`) is right when one `moved` change has its former centre
//! within [`VACATED_M`] of the old node and its new centre (`to`) within [`VACATED_M`] of the new
//! node. A node marked **added** is right within [`VACATED_M`] of an `added` change's centre.

use zing3d_graph::SceneGraph;

use crate::truth::{SceneTruth, TruthChangeKind};

/// A removed node vacates a change whose former centre lies within this, metres (horizontally).
pub const VACATED_M: f64 = 0.5;

/// What the change scoring found.
#[derive(Debug, Clone, Default, PartialEq)]
pub(super) struct ChangeScores {
    pub removed_nodes: usize,
    pub removed_precision: Option<f64>,
    pub removed_recall: Option<f64>,
    pub vacated_moved: usize,
    pub false_removals: usize,
    pub moved_links: usize,
    pub moved_precision: Option<f64>,
    pub moved_recall: Option<f64>,
    pub added_nodes: usize,
    pub added_precision: Option<f64>,
    pub added_recall: Option<f64>,
}

pub(super) fn score_changes(graph: &SceneGraph, truth: &SceneTruth, margin_m: f64) -> ChangeScores {
    let up = graph.config().world_up;
    let removed: Vec<_> =
        graph.objects().filter(|(_, o)| o.removed.is_some()).map(|(_, o)| o.centroid()).collect();
    let near = |c: &zing3d_geometry::nalgebra::Point3<f64>, from: &[f64; 3]| {
        (c.x - from[0]).hypot(c.y - from[1]) <= VACATED_M
    };
    let vacates = |c: &zing3d_geometry::nalgebra::Point3<f64>, kind: TruthChangeKind| {
        truth.changes.iter().filter(|ch| ch.change == kind).filter_map(|ch| ch.from).any(|f| near(c, &f))
    };
    let changed: std::collections::HashSet<u32> = truth.changes.iter().map(|c| c.id).collect();
    let (mut right, mut moved, mut wrong, mut false_removals) = (0usize, 0usize, 0usize, 0usize);
    for c in &removed {
        if vacates(c, TruthChangeKind::Removed) {
            right += 1;
        } else if vacates(c, TruthChangeKind::Moved) {
            moved += 1;
        } else {
            wrong += 1;
            let in_place = truth
                .objects
                .iter()
                .filter(|o| !changed.contains(&o.id))
                .any(|o| o.obb.distance_to_point(c, up) <= margin_m);
            false_removals += usize::from(in_place);
        }
    }
    let gone: Vec<[f64; 3]> = truth
        .changes
        .iter()
        .filter(|ch| ch.change == TruthChangeKind::Removed)
        .filter_map(|ch| ch.from)
        .collect();
    let found = gone.iter().filter(|f| removed.iter().any(|c| near(c, f))).count();
    let ratio = |a: usize, b: usize| (b > 0).then(|| a as f64 / b as f64);
    let moves: Vec<_> = truth.changes.iter().filter(|c| c.change == TruthChangeKind::Moved).collect();
    let links: Vec<_> = graph
        .moves()
        .filter_map(|(a, b)| Some((graph.object(a)?.centroid(), graph.object(b)?.centroid())))
        .collect();
    let link_right = |(a, b): &(_, _), c: &crate::truth::TruthChange| {
        c.from.is_some_and(|f| near(a, &f)) && c.to.is_some_and(|t| near(b, &t))
    };
    let moved_right = links.iter().filter(|l| moves.iter().any(|c| link_right(l, c))).count();
    let moved_found = moves.iter().filter(|c| links.iter().any(|l| link_right(l, c))).count();
    let added: Vec<_> = graph
        .objects()
        .filter(|(_, o)| o.added.is_some() && o.removed.is_none())
        .map(|(_, o)| o.centroid())
        .collect();
    let appeared: Vec<[f64; 3]> =
        truth.changes.iter().filter(|c| c.change == TruthChangeKind::Added).filter_map(|c| c.to).collect();
    let added_right = added.iter().filter(|c| appeared.iter().any(|t| near(c, t))).count();
    let added_found = appeared.iter().filter(|t| added.iter().any(|c| near(c, t))).count();
    ChangeScores {
        removed_nodes: removed.len(),
        removed_precision: ratio(right, right + wrong),
        removed_recall: ratio(found, gone.len()),
        vacated_moved: moved,
        false_removals,
        moved_links: links.len(),
        moved_precision: ratio(moved_right, links.len()),
        moved_recall: ratio(moved_found, moves.len()),
        added_nodes: added.len(),
        added_precision: ratio(added_right, added.len()),
        added_recall: ratio(added_found, appeared.len()),
    }
}

#[cfg(test)]
mod tests {
    use crate::fixtures::{box_cloud, empty_graph, eval, node_from, object, truth_of};
    use crate::truth::{TruthChange, TruthChangeKind};
    use zing3d_graph::Sighting;

    #[test]
    fn removed_nodes_are_scored_by_where_they_stood_and_left_out_of_the_scene() {
        // The second visit: a sofa and a table stay; a lamp was taken away from (1, 1); a chair moved
        // from (3, 3) to (4, 3).
        let mut truth = truth_of(
            vec![
                object(1, "sofa", &[], [0.0, 3.0, 0.4], [1.0, 0.4, 0.4]),
                object(2, "table", &[], [2.0, 0.0, 0.4], [0.5, 0.5, 0.4]),
                object(3, "chair", &[], [4.0, 3.0, 0.45], [0.25, 0.25, 0.45]),
            ],
            &[],
        );
        let change = |change, id, label: &str, from: Option<[f64; 3]>, to| TruthChange {
            change,
            id,
            label: label.into(),
            from,
            to,
        };
        truth.changes = vec![
            change(TruthChangeKind::Removed, 9, "lamp", Some([1.0, 1.0, 0.8]), None),
            change(TruthChangeKind::Moved, 3, "chair", Some([3.0, 3.0, 0.45]), Some([4.0, 3.0, 0.45])),
        ];
        let mut g = empty_graph();
        let mut add = |label: &str, centre: [f64; 3], half: [f64; 3], removed: bool| {
            let mut n = node_from(label, box_cloud(centre, half));
            if removed {
                n.removed = Some(Sighting { visit: 2, frame_index: 7, timestamp_s: None });
            }
            g.insert_object(n);
        };
        add("sofa", [0.0, 3.0, 0.4], [1.0, 0.4, 0.4], false);
        add("table", [2.0, 0.0, 0.4], [0.5, 0.5, 0.4], false);
        add("chair", [4.0, 3.0, 0.45], [0.25, 0.25, 0.45], false);
        add("lamp", [1.1, 1.0, 0.8], [0.15, 0.15, 0.8], true); // the lamp's old place: right
        add("chair", [3.0, 3.1, 0.45], [0.25, 0.25, 0.45], true); // the chair's old place
        add("table", [2.0, 0.1, 0.4], [0.4, 0.4, 0.4], true); // the table is still there: false
        let r = eval(&g, &truth);
        assert_eq!((r.removed_nodes, r.vacated_moved, r.false_removals), (3, 1, 1), "{r}");
        assert_eq!((r.removed_precision, r.removed_recall), (Some(0.5), Some(1.0)));
        // Removed nodes are not the scene's: the three present ones match the three objects.
        assert_eq!((r.nodes, r.correct, r.duplicates), (3, 3, 0), "{r}");
        assert!(r.to_string().contains("3 nodes marked removed"), "{r}");
        // Without changes or removed nodes there is nothing to score.
        truth.changes.clear();
        let plain = eval(&empty_graph(), &truth);
        assert_eq!((plain.removed_nodes, plain.removed_precision, plain.removed_recall), (0, None, None));
    }

    #[test]
    fn linked_moves_and_added_nodes_are_right_where_the_truth_moved_and_added() {
        // Two chairs moved 1 m; a box was brought in.
        let mut truth = truth_of(
            vec![
                object(1, "chair", &[], [1.0, 0.0, 0.45], [0.25, 0.25, 0.45]),
                object(2, "chair", &[], [4.0, 0.0, 0.45], [0.25, 0.25, 0.45]),
                object(3, "box", &[], [2.0, 3.0, 0.2], [0.2, 0.2, 0.2]),
            ],
            &[],
        );
        let change = |change, id, from: Option<[f64; 3]>, to: Option<[f64; 3]>| TruthChange {
            change,
            id,
            label: "x".into(),
            from,
            to,
        };
        truth.changes = vec![
            change(TruthChangeKind::Moved, 1, Some([0.0, 0.0, 0.45]), Some([1.0, 0.0, 0.45])),
            change(TruthChangeKind::Moved, 2, Some([3.0, 0.0, 0.45]), Some([4.0, 0.0, 0.45])),
            change(TruthChangeKind::Added, 3, None, Some([2.0, 3.0, 0.2])),
        ];
        let mut g = empty_graph();
        let mut add = |label: &str, centre: [f64; 3], half: [f64; 3]| {
            g.insert_object(node_from(label, box_cloud(centre, half)))
        };
        let chair = [0.25, 0.25, 0.45];
        let (old1, new1) = (add("chair", [0.0, 0.0, 0.45], chair), add("chair", [1.0, 0.0, 0.45], chair));
        let (old2, new2) = (add("chair", [3.0, 0.0, 0.45], chair), add("chair", [4.0, 0.0, 0.45], chair));
        let boxed = add("box", [2.0, 3.0, 0.2], [0.2, 0.2, 0.2]);
        let at = Sighting { visit: 2, frame_index: 9, timestamp_s: None };
        // One move right; the other crossed (the first chair's old place to the second's new one).
        g.link_move(old1, new1, at).unwrap();
        g.link_move(old2, new2, at).unwrap();
        let r = eval(&g, &truth);
        assert_eq!((r.moved_links, r.moved_precision, r.moved_recall), (2, Some(1.0), Some(1.0)), "{r}");
        assert_eq!((r.added_nodes, r.added_precision, r.added_recall), (0, None, Some(0.0)));
        g.unlink_move(old1);
        g.unlink_move(old2);
        g.link_move(old1, new2, at).unwrap();
        g.set_added(boxed, Some(at)).unwrap();
        g.set_added(new1, Some(at)).unwrap(); // a moved chair marked added: wrong
        let r = eval(&g, &truth);
        assert_eq!((r.moved_links, r.moved_precision, r.moved_recall), (1, Some(0.0), Some(0.0)), "{r}");
        assert_eq!((r.added_nodes, r.added_precision, r.added_recall), (2, Some(0.5), Some(1.0)), "{r}");
        assert!(r.to_string().contains("1 moves linked, precision 0.000"), "{r}");
    }
}
