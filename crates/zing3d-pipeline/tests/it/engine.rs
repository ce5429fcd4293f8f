//! The engine's relations on the living room (every 5th frame, chunks of 10, replayed reference
//! answers), on the one build of this test binary ([`crate::living_room`]); the inventory itself is
//! scored with the evaluation crate in `living_room_matches_the_inventory_exactly`.

#[test]
fn living_room_relations_are_checked() {
    let graph = &crate::living_room().graph;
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
