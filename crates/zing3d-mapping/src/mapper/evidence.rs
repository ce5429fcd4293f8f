//! The engine's evidence across chunks and visits: confirmation of one-chunk objects, evidence of
//! absence, and the start of the next visit.

use std::collections::BTreeSet;

use zing3d_geometry::Frame;
use zing3d_graph::ObjectId;

use super::{ChunkWork, Mapper};

impl Mapper {
    /// Starts the next visit: a new sequence of the same scene, in the same world frame, continues the
    /// graph. Its chunks, numbered from 0 again by the caller, are told apart from the earlier visits'
    /// (they follow the last chunk done), and the objects' sightings record the new visit.
    pub fn next_visit(&mut self) {
        // A graph read without its engine state still tells its visits and chunks.
        let (mut visit, mut next_chunk) =
            (self.state.visit, self.state.chunks_done.iter().next_back().map_or(0, |c| c + 1));
        for (_, o) in self.graph.objects() {
            visit = visit.max(o.last_seen.map_or(0, |s| s.visit)).max(o.removed.map_or(0, |s| s.visit));
            next_chunk = next_chunk.max(o.sources.iter().map(|s| s.chunk as usize + 1).max().unwrap_or(0));
        }
        self.state.visit = visit + 1;
        self.state.chunk_offset = next_chunk;
        self.state.visit_agreement = crate::report::VisitAgreement::default();
        self.remember_free_floor();
    }

    /// Chunks of this visit applied (earlier visits' chunks not counted).
    pub fn chunks_done_this_visit(&self) -> usize {
        self.state.chunks_done.range(self.state.chunk_offset..).count()
    }

    /// The visit now being mapped (1 for a build's first sequence).
    pub fn visit(&self) -> u32 {
        self.state.visit
    }

    /// Negative evidence: objects one earlier chunk saw that this chunk shows in plain sight without
    /// any of its objects landing on them count a miss; at `confirm.misses` they are dropped. Returns
    /// how many were.
    pub(super) fn confirm(
        &mut self,
        ci: usize,
        frames: &[Frame],
        work: &ChunkWork,
        warnings: &mut Vec<String>,
    ) -> usize {
        let cfg = self.config.confirm;
        if !cfg.enabled {
            return 0;
        }
        let single: Vec<ObjectId> = self
            .graph
            .objects()
            .filter(|(id, n)| {
                // One marked removed keeps its history (it was confirmed before it went). An earlier
                // visit's object seen by one chunk only is still tried: a hallucination of that visit
                // is dropped as before (measured: node precision of seed 1's second visit 0.971 with,
                // 0.943 without).
                !work.touched.contains(id) && n.removed.is_none() && {
                    let chunks: BTreeSet<u32> = n.sources.iter().map(|s| s.chunk).collect();
                    chunks.len() == 1 && !chunks.contains(&(ci as u32))
                }
            })
            .map(|(id, _)| id)
            .collect();
        let mut dropped = 0usize;
        for id in single {
            let Some(node) = self.graph.object(id) else { continue };
            if crate::confirm::frames_seeing(node, frames, &cfg) < cfg.min_frames {
                continue;
            }
            let misses = self.state.unconfirmed.entry(id).or_insert(0);
            *misses += 1;
            if *misses >= cfg.misses {
                let label = node.label().to_string();
                // An earlier visit's object whose place is empty now (no view of this visit saw it in
                // place), with a like object new nearby: it moved, most likely. It vanished (marked removed, for the moves to link), it was
                // no hallucination.
                let visit = self.state.visit;
                let earlier = node.first_seen.is_some_and(|f| f.visit < visit)
                    && self.state.in_place_visit.get(&id) != Some(&visit);
                if earlier && self.like_new_nearby(id) {
                    let at = frames.last().map(|f| super::evidence::sighting(self.state.visit, f));
                    self.graph.set_removed(id, at).unwrap_or_default();
                    self.state.unconfirmed.remove(&id);
                    warnings.push(format!(
                        "chunk {ci}: graph object {} ({label}) of an earlier visit was in plain sight of {} \
                         later chunks without any object landing on it, and a like object is new nearby: \
                         marked removed (vanished)",
                        id.0, cfg.misses
                    ));
                    continue;
                }
                self.graph.remove_object(id);
                self.state.forget(id);
                warnings.push(format!(
                    "chunk {ci}: graph object {} ({label}), seen by one chunk only, was in plain sight of {} \
                     later chunks without any object landing on it: dropped as unconfirmed",
                    id.0, cfg.misses
                ));
                dropped += 1;
            }
        }
        dropped
    }

    /// Evidence of absence (`absence.rs`): each view of the chunk that sees through an object it did
    /// not associate counts for its removal, a view that sees it in place (or the chunk associating
    /// it) undoes that; at `absence.views` the object is marked removed, and seen in place again it is
    /// present again. Returns how many were marked removed.
    pub(super) fn absence(
        &mut self,
        ci: usize,
        frames: &[Frame],
        work: &ChunkWork,
        warnings: &mut Vec<String>,
        retired: &mut usize,
    ) -> usize {
        let cfg = self.config.absence;
        if !cfg.enabled {
            return 0;
        }
        let voxel_m = f64::from(self.config.lift.voxel_m);
        let views: Vec<crate::absence::View<'_>> = frames.iter().map(crate::absence::View::new).collect();
        let visit = self.state.visit;
        let ids: Vec<ObjectId> = self.graph.objects().map(|(id, _)| id).collect();
        let mut marked = 0usize;
        for id in ids {
            // Associated by this chunk: seen in place, whatever views saw through it before.
            let in_place_now = work.touched.contains(&id);
            let before =
                if in_place_now { 0 } else { self.state.absent_views.get(&id).copied().unwrap_or(0) };
            let (mut count, mut deciding, mut in_place) = (before, None, in_place_now);
            let earlier =
                self.graph.object(id).is_some_and(|n| n.first_seen.is_some_and(|f| f.visit < visit));
            if in_place_now && earlier {
                self.state.visit_agreement.in_place += 1;
            }
            if !in_place {
                let Some(node) = self.graph.object(id) else { continue };
                // What a view sees behind the object is explained by the structure model or by
                // another object of the map (its box grown by two voxels).
                let explained = |p: &zing3d_geometry::nalgebra::Point3<f64>| {
                    self.structure.is_structural(p) || {
                        let probe = zing3d_geometry::Aabb::new(*p, *p);
                        self.graph.objects_near(&probe, 2.0 * voxel_m).into_iter().any(|o| o != id)
                    }
                };
                for (f, view) in frames.iter().zip(&views) {
                    match crate::absence::sight(node, view, &cfg, voxel_m, &explained) {
                        crate::absence::Sight::Through => {
                            count += 1;
                            deciding = Some(f);
                            self.state.visit_agreement.through += u32::from(earlier);
                        }
                        crate::absence::Sight::InPlace => {
                            count = 0;
                            deciding = None;
                            in_place = true;
                            self.state.visit_agreement.in_place += u32::from(earlier);
                        }
                        crate::absence::Sight::Silent => {}
                    }
                }
            }
            if in_place {
                self.state.in_place_visit.insert(id, visit);
            }
            let Some(node) = self.graph.object(id) else { continue };
            let (label, was_removed) = (node.label().to_string(), node.removed.is_some());
            if in_place && count == 0 && was_removed {
                // The id exists: setting its state cannot fail.
                self.graph.set_removed(id, None).unwrap_or_default();
            }
            if count >= cfg.views && !was_removed {
                let at = deciding.or(frames.last()).map(|f| sighting(visit, f));
                *retired += self.graph.set_removed(id, at).unwrap_or_default();
                warnings.push(format!(
                    "chunk {ci}: graph object {} ({label}) seen through by {count} views since it was last seen in \
                     place: marked removed",
                    id.0
                ));
                marked += 1;
            }
            if count == 0 {
                self.state.absent_views.remove(&id);
            } else {
                self.state.absent_views.insert(id, count);
            }
        }
        self.check_visit_agreement(ci, warnings);
        marked
    }

    /// Once a later visit's views have judged enough objects of the earlier map, says whether they
    /// agree with it: a sequence in another world frame sees through most of the old objects and
    /// finds few in place. A warning, once per visit; the engine goes on (the scene may have changed
    /// that much).
    fn check_visit_agreement(&mut self, ci: usize, warnings: &mut Vec<String>) {
        let a = &mut self.state.visit_agreement;
        let total = a.in_place + a.through;
        if self.state.visit < 2 || a.checked || total < AGREEMENT_VIEWS {
            return;
        }
        a.checked = true;
        let share = f64::from(a.in_place) / f64::from(total);
        if share < AGREEMENT_SHARE {
            warnings.push(format!(
                "chunk {ci}: visit {}'s views disagree with the earlier map: of {total} judgements of its \
                 objects, {} see them in place and {} see through them ({:.0}% in place). Do both sequences \
                 share one world frame (the same origin and axes)? Objects seen through will be marked removed",
                self.state.visit,
                a.in_place,
                a.through,
                100.0 * share
            ));
        }
    }
}

/// Judgements (a view that sees an earlier visit's object in place or through it, a chunk that
/// associates one) before a visit's agreement with the earlier map is checked.
const AGREEMENT_VIEWS: u32 = 30;
/// Below this share of judgements in place, the visit disagrees with the earlier map.
const AGREEMENT_SHARE: f64 = 0.5;

/// The sighting of frame `f` in `visit`.
pub(super) fn sighting(visit: u32, f: &Frame) -> zing3d_graph::Sighting {
    zing3d_graph::Sighting {
        visit,
        frame_index: f.index as u32,
        timestamp_s: f.timestamp_s.filter(|t| t.is_finite()),
    }
}
