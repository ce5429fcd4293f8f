//! Healing after association: the parts one chunk object held whole are joined, then the objects the
//! chunk touched are checked again against their neighbours (their geometry has grown).

use zing3d_graph::ObjectId;

use super::{ChunkWork, Mapper};
use crate::Result;
use crate::association::{Evidence, Rule};
use crate::report::{AssociationRecord, Outcome, Stage};

impl Mapper {
    /// Healing: joins the parts one chunk object held whole ([`Mapper::held_whole`]), then re-checks
    /// the touched objects against their neighbours (their geometry has grown) and merges the pairs
    /// now clearly one object. Returns how many merges it made.
    pub(super) fn heal(
        &mut self,
        work: &mut ChunkWork,
        records: &mut Vec<AssociationRecord>,
    ) -> Result<usize> {
        let mut merged = 0usize;
        while let Some((a, b)) = work.held_whole.pop() {
            if a == b || !self.graph.contains_object(a) || !self.graph.contains_object(b) {
                continue;
            }
            let (keep, gone) = if a < b { (a, b) } else { (b, a) };
            if self.config.explain
                && let (Some(g), Some(k)) = (self.graph.object(gone), self.graph.object(keep))
            {
                let evidence = Evidence {
                    candidate: keep.0,
                    candidate_label: k.label().to_string(),
                    label: self.similarity.similarity(g.label(), k.label()),
                    gap_m: g.bbox().distance_to_box(k.bbox()),
                    rule: Rule::HeldWhole,
                    ..Default::default()
                };
                records.push(AssociationRecord {
                    stage: Stage::Heal,
                    chunk_object: None,
                    object: Some(gone.0),
                    label: g.label().to_string(),
                    outcome: Outcome::Merged,
                    merged_into: Some(keep.0),
                    candidates: vec![evidence],
                    candidates_left_out: 0,
                });
            }
            self.join(keep, gone, work)?;
            merged += 1;
        }
        if !self.config.association.heal {
            return Ok(merged);
        }
        let mut queue: Vec<ObjectId> = work.touched.iter().copied().collect();
        while let Some(id) = queue.pop() {
            let Some(node) = self.graph.object(id) else { continue };
            let associator = self.associator();
            let sigma = associator.sigma_of(id);
            let extra = self.config.association.dedupe_extra_overlap;
            let (found, candidates) = associator.find_match(node, sigma, None, extra);
            if self.config.explain && !candidates.is_empty() {
                records.push(
                    AssociationRecord {
                        stage: Stage::Heal,
                        chunk_object: None,
                        object: Some(id.0),
                        label: node.label().to_string(),
                        outcome: if found.is_some() { Outcome::Merged } else { Outcome::KeptApart },
                        merged_into: found.map(|f| f.0),
                        candidates: Vec::new(),
                        candidates_left_out: 0,
                    }
                    .with_candidates(candidates),
                );
            }
            let Some(other) = found else { continue };
            let (keep, gone) = if other < id { (other, id) } else { (id, other) };
            self.join(keep, gone, work)?;
            merged += 1;
            queue.retain(|x| *x != gone);
            queue.push(keep);
        }
        Ok(merged)
    }

    /// Merges graph object `gone` into `keep`, with its engine state, for this chunk's work too.
    fn join(&mut self, keep: ObjectId, gone: ObjectId, work: &mut ChunkWork) -> Result<()> {
        self.graph.merge_objects(keep, gone)?;
        self.state.room_votes.merge_objects(keep, gone);
        let (evidence, uncertainty) = self.state.forget(gone);
        if let Some(e) = evidence {
            self.state.centroid_evidence.entry(keep).or_default().add(&e);
        }
        if let Some(u) = uncertainty {
            self.state.uncertainty.entry(keep).or_default().add(&u);
        }
        self.apply_centroid(keep)?;
        work.absorbed(keep, gone);
        Ok(())
    }

    /// Graph objects that the object merged into `existing` is too, besides it: each a candidate it
    /// was accepted by, of a like label (a strong one), touching `existing`, and never listed by a
    /// chunk with it (the VLM never told the two apart). One box that holds two parts no chunk saw
    /// together is one object's (seed 3's bookshelf, whose upper part one chunk grounded alone); twin
    /// objects side by side are listed together by the chunks that see both.
    pub(super) fn held_whole(&self, existing: ObjectId, candidates: &[Evidence]) -> Vec<ObjectId> {
        let cfg = &self.config.association;
        if !cfg.join_held_whole {
            return Vec::new();
        }
        let touching = f64::from(self.config.lift.voxel_m) * f64::from(cfg.overlap_radius_voxels);
        let Some(a) = self.graph.object(existing) else { return Vec::new() };
        candidates
            .iter()
            .filter(|e| {
                e.candidate != existing.0
                    && e.accepted()
                    && e.label >= cfg.strong_label
                    && e.gap_m <= touching
            })
            .map(|e| ObjectId(e.candidate))
            .filter(|&b| {
                self.graph.object(b).is_some_and(|n| {
                    !crate::association::shown_side_by_side(a, n, true)
                        && a.bbox().distance_to_box(n.bbox()) <= touching
                })
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::MappingConfig;
    use zing3d_geometry::nalgebra::Point3;
    use zing3d_geometry::{PointCloud, WorldUp};
    use zing3d_graph::{ObjectNode, SceneGraph};

    /// A bookshelf's part: a slab from `z0` to `z1` m high, seen by chunk `chunk`.
    fn part(label: &str, x: f32, z0: f32, z1: f32, chunk: u32) -> ObjectNode {
        let points = (0..20)
            .flat_map(|i| {
                (0..=((z1 - z0) / 0.02) as usize)
                    .map(move |k| Point3::new(x + 0.02 * i as f32, 0.0, z0 + 0.02 * k as f32))
            })
            .collect();
        let mut n = ObjectNode::from_cloud(label, PointCloud::from_points(points), WorldUp::z_up()).unwrap();
        n.sources.insert((chunk, 1).into());
        n
    }

    fn accepted(candidate: ObjectId, gap_m: f64) -> Evidence {
        Evidence {
            candidate: candidate.0,
            label: 1.0,
            gap_m,
            rule: Rule::SameKindOverlap,
            ..Default::default()
        }
    }

    #[test]
    fn one_box_that_holds_two_parts_no_chunk_listed_together_joins_them() {
        let cfg = MappingConfig::default();
        let mut graph = SceneGraph::new(cfg.graph_config(WorldUp::z_up())).unwrap();
        // A bookshelf's lower part (chunks 5) and its upper part, which chunk 3 grounded alone.
        let lower = graph.insert_object(part("bookshelf", 0.0, 0.0, 1.0, 5));
        let upper = graph.insert_object(part("bookshelf", 0.0, 1.02, 1.8, 3));
        // A bookshelf beside it that chunk 5 listed with the first: the VLM told them apart.
        let twin = graph.insert_object(part("bookshelf", 0.42, 0.0, 1.8, 5));
        // A bookshelf across the room.
        let far = graph.insert_object(part("bookshelf", 3.0, 0.0, 1.8, 2));
        let mapper = Mapper::new(graph, cfg).unwrap();
        let candidates =
            [accepted(lower, 0.0), accepted(upper, 0.0), accepted(twin, 0.0), accepted(far, 0.0)];
        assert_eq!(mapper.held_whole(lower, &candidates), vec![upper]);
        // Refused, or only near: not one object.
        let refused = Evidence { rule: Rule::Crowded, ..accepted(upper, 0.0) };
        assert!(mapper.held_whole(lower, &[refused]).is_empty());
        assert!(mapper.held_whole(lower, &[accepted(upper, 0.3)]).is_empty());
        // Switched off, nothing is held whole.
        let mut off = MappingConfig::default();
        off.association.join_held_whole = false;
        let g = mapper.into_graph();
        let mapper = Mapper::new(g, off).unwrap();
        assert!(mapper.held_whole(lower, &candidates).is_empty());
    }
}
