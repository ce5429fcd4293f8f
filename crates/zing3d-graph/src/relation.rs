//! Edges: object-object relations and room-room adjacency.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};
use zing3d_vocab::normalize_predicate;

/// Outcome of checking a predicate against the geometry ("cup on table": is the cup's bottom near the
/// table's top?).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CheckStatus {
    /// Not checked yet.
    #[default]
    Unchecked,
    /// The geometry agrees.
    Consistent,
    /// The geometry disagrees: kept in the graph, left out of default exports.
    Contradicted,
    /// The check could not decide (missing geometry, predicate with no geometric meaning).
    Indeterminate,
}

impl CheckStatus {
    /// The status as written in files: `unchecked`, `consistent`, `contradicted`, `indeterminate`.
    pub fn as_str(&self) -> &'static str {
        match self {
            CheckStatus::Unchecked => "unchecked",
            CheckStatus::Consistent => "consistent",
            CheckStatus::Contradicted => "contradicted",
            CheckStatus::Indeterminate => "indeterminate",
        }
    }
}

/// One predicate of a relation: how often it was asserted and whether the geometry agrees.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct PredicateSupport {
    /// Times the predicate was asserted (chunks, frames or votes: the caller's unit).
    pub support: u32,
    /// Geometric check status.
    pub status: CheckStatus,
}

/// A directed object-object relation (subject -> object), holding every predicate seen.
#[derive(Debug, Clone, PartialEq)]
pub struct Relation {
    pub(crate) predicates: BTreeMap<String, PredicateSupport>,
    /// Centre-to-centre distance between the objects' centroids, metres (NaN when unknown or stale).
    pub distance_m: f64,
    /// Distance between the closest points of the objects, metres (NaN when unknown or stale).
    pub closest_distance_m: f64,
}

impl Default for Relation {
    fn default() -> Self {
        Self { predicates: BTreeMap::new(), distance_m: f64::NAN, closest_distance_m: f64::NAN }
    }
}

impl Relation {
    /// Every predicate with its support and status, in predicate order (contradicted ones included).
    pub fn predicates(&self) -> impl Iterator<Item = (&str, &PredicateSupport)> {
        self.predicates.iter().map(|(p, s)| (p.as_str(), s))
    }

    /// One predicate's support and status.
    pub fn predicate(&self, predicate: &str) -> Option<&PredicateSupport> {
        self.predicates.get(&normalize_predicate(predicate))
    }

    /// The predicates that are not [`CheckStatus::Contradicted`], in predicate order.
    pub fn live_predicates(&self) -> impl Iterator<Item = (&str, &PredicateSupport)> {
        self.predicates().filter(|(_, s)| s.status != CheckStatus::Contradicted)
    }

    /// Whether any predicate is not contradicted (the relation appears in default exports).
    pub fn has_live_predicate(&self) -> bool {
        self.live_predicates().next().is_some()
    }

    /// Number of predicates, contradicted ones included.
    pub fn num_predicates(&self) -> usize {
        self.predicates.len()
    }

    /// Sum of the supports of all predicates.
    pub fn total_support(&self) -> u64 {
        self.predicates.values().map(|s| u64::from(s.support)).sum()
    }

    /// Adds support for a predicate (already normalised), creating it unchecked if new.
    pub(crate) fn add_support(&mut self, predicate: String, support: u32) {
        let s = self.predicates.entry(predicate).or_default();
        s.support = s.support.saturating_add(support);
    }

    /// Merges `other`'s predicates into this relation: supports add; a predicate whose two statuses
    /// differ becomes unchecked. Distances become unknown (the geometry they described changed).
    pub(crate) fn absorb(&mut self, other: Relation) {
        for (p, s) in other.predicates {
            match self.predicates.get_mut(&p) {
                Some(mine) => {
                    mine.support = mine.support.saturating_add(s.support);
                    if mine.status != s.status {
                        mine.status = CheckStatus::Unchecked;
                    }
                }
                None => {
                    self.predicates.insert(p, s);
                }
            }
        }
        self.invalidate_distances();
    }

    pub(crate) fn invalidate_distances(&mut self) {
        self.distance_m = f64::NAN;
        self.closest_distance_m = f64::NAN;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn predicates_normalise_and_absorb() {
        let mut a = Relation::default();
        a.add_support("on".into(), 2);
        if let Some(s) = a.predicates.get_mut("on") {
            s.status = CheckStatus::Consistent;
        }
        a.distance_m = 1.0;
        let mut b = Relation::default();
        b.add_support("on".into(), 1);
        b.add_support("near".into(), 4);
        a.absorb(b);
        assert_eq!(a.predicate("ON"), Some(&PredicateSupport { support: 3, status: CheckStatus::Unchecked }));
        assert_eq!(a.total_support(), 7);
        assert!(a.distance_m.is_nan());
        a.predicates.values_mut().for_each(|s| s.status = CheckStatus::Contradicted);
        assert!(!a.has_live_predicate());
    }
}
