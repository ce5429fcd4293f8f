//! The relation edges of [`SceneGraph`]: predicates with support and check status, metric
//! distances.

use zing3d_geometry::closest_points_distance;
use zing3d_vocab::normalize_predicate;

use crate::error::{GraphError, Result};
use crate::ids::ObjectId;
use crate::relation::{CheckStatus, Relation};

use super::SceneGraph;

impl SceneGraph {
    /// Adds `support` for "`subject` `predicate` `object`" (e.g. cup, "on", table), creating the edge
    /// and the predicate (unchecked) as needed. The predicate is normalised (see
    /// [`normalize_predicate`]).
    pub fn add_relation(
        &mut self,
        subject: ObjectId,
        predicate: &str,
        object: ObjectId,
        support: u32,
    ) -> Result<()> {
        for id in [subject, object] {
            if !self.objects.contains_key(&id) {
                return Err(GraphError::UnknownObject(id));
            }
        }
        if subject == object {
            return Err(GraphError::InvalidArgument(format!("relation of {subject} with itself")));
        }
        let predicate = normalize_predicate(predicate);
        if predicate.is_empty() {
            return Err(GraphError::InvalidArgument("empty predicate".into()));
        }
        let key = (subject, object);
        match self.relations.get_mut(&key) {
            Some(r) => {
                r.add_support(predicate, support);
                self.changes.edges.mark_updated(key);
            }
            None => {
                let mut r = Relation::default();
                r.add_support(predicate, support);
                self.insert_relation_unchecked(key, r);
            }
        }
        Ok(())
    }

    /// Inserts a relation known to be new between two existing, distinct objects.
    pub(crate) fn insert_relation_unchecked(&mut self, key: (ObjectId, ObjectId), r: Relation) {
        self.relations.insert(key, r);
        self.neighbors.entry(key.0).or_default().insert(key.1);
        self.neighbors.entry(key.1).or_default().insert(key.0);
        self.changes.edges.mark_added(key);
    }

    /// The relation `subject -> object`.
    pub fn relation(&self, subject: ObjectId, object: ObjectId) -> Option<&Relation> {
        self.relations.get(&(subject, object))
    }

    /// Whether the relation `subject -> object` exists.
    pub fn contains_relation(&self, subject: ObjectId, object: ObjectId) -> bool {
        self.relations.contains_key(&(subject, object))
    }

    /// Relations as `((subject, object), relation)` in key order (contradicted predicates included).
    pub fn relations(&self) -> impl Iterator<Item = ((ObjectId, ObjectId), &Relation)> {
        self.relations.iter().map(|(&k, r)| (k, r))
    }

    /// Number of relations (edges), whatever their predicates' statuses.
    pub fn num_relations(&self) -> usize {
        self.relations.len()
    }

    /// Number of relations with a predicate that is not contradicted: the edges that the exports, the
    /// viewer's counts and every "N relations" the tools print show.
    pub fn num_live_relations(&self) -> usize {
        self.relations.values().filter(|r| r.has_live_predicate()).count()
    }

    /// Keys of the relations with `id` at either end, in key order.
    pub fn relation_keys_of(&self, id: ObjectId) -> Vec<(ObjectId, ObjectId)> {
        let mut keys = Vec::new();
        for &other in self.neighbors.get(&id).into_iter().flatten() {
            for key in [(id, other), (other, id)] {
                if self.relations.contains_key(&key) {
                    keys.push(key);
                }
            }
        }
        keys.sort_unstable();
        keys
    }

    /// Removes the relation `subject -> object`.
    pub fn remove_relation(&mut self, subject: ObjectId, object: ObjectId) -> Option<Relation> {
        let key = (subject, object);
        let r = self.relations.remove(&key)?;
        self.changes.edges.mark_removed(key);
        if !self.relations.contains_key(&(object, subject)) {
            for (a, b) in [(subject, object), (object, subject)] {
                if let Some(set) = self.neighbors.get_mut(&a) {
                    set.remove(&b);
                    if set.is_empty() {
                        self.neighbors.remove(&a);
                    }
                }
            }
        }
        Some(r)
    }

    /// Sets the geometric-check status of one predicate of a relation.
    pub fn set_predicate_status(
        &mut self,
        subject: ObjectId,
        object: ObjectId,
        predicate: &str,
        status: CheckStatus,
    ) -> Result<()> {
        let key = (subject, object);
        let r = self.relations.get_mut(&key).ok_or(GraphError::UnknownRelation(subject, object))?;
        let p = normalize_predicate(predicate);
        let s = r.predicates.get_mut(&p).ok_or(GraphError::UnknownPredicate {
            source_id: subject,
            target: object,
            predicate: p,
        })?;
        if s.status != status {
            s.status = status;
            self.changes.edges.mark_updated(key);
        }
        Ok(())
    }

    /// Sets a relation's centre-to-centre and closest-point distances, metres.
    pub fn set_relation_distances(
        &mut self,
        subject: ObjectId,
        object: ObjectId,
        distance_m: f64,
        closest_distance_m: f64,
    ) -> Result<()> {
        let key = (subject, object);
        let r = self.relations.get_mut(&key).ok_or(GraphError::UnknownRelation(subject, object))?;
        r.distance_m = distance_m;
        r.closest_distance_m = closest_distance_m;
        self.changes.edges.mark_updated(key);
        Ok(())
    }

    /// Distances between two objects: (centroid to centroid, closest points), metres.
    ///
    /// The closest-point distance is exact over the two clouds (a k-d tree over the larger) when both
    /// have points; otherwise it is the distance between the gravity boxes when both have one, else
    /// between the axis-aligned boxes.
    pub fn object_distances(&self, a: ObjectId, b: ObjectId) -> Result<(f64, f64)> {
        let na = self.objects.get(&a).ok_or(GraphError::UnknownObject(a))?;
        let nb = self.objects.get(&b).ok_or(GraphError::UnknownObject(b))?;
        let center = (na.geometry.centroid - nb.geometry.centroid).norm();
        let closest = if !na.cloud.is_empty() && !nb.cloud.is_empty() {
            closest_points_distance(&na.cloud, &nb.cloud).unwrap_or(f64::NAN)
        } else {
            match (na.geometry.gravity_box, nb.geometry.gravity_box) {
                (Some(ga), Some(gb)) => ga.distance_to_box(&gb),
                _ => na.geometry.bbox.distance_to_box(&nb.geometry.bbox),
            }
        };
        Ok((center, closest))
    }

    /// Recomputes, with [`SceneGraph::object_distances`], the distances of every relation touching `id`.
    pub fn refresh_relation_distances(&mut self, id: ObjectId) -> Result<()> {
        if !self.objects.contains_key(&id) {
            return Err(GraphError::UnknownObject(id));
        }
        for key in self.relation_keys_of(id) {
            let (d, c) = self.object_distances(key.0, key.1)?;
            self.set_relation_distances(key.0, key.1, d, c)?;
        }
        Ok(())
    }
}
