//! Reading records written before the rule was a value (`accepted`, `verdict` in words and
//! `same_surface` instead of `rule`), as `--explain` checkpoints of earlier runs hold them.

use serde::Deserialize;

use super::{Evidence, Rule};

/// [`Evidence`] as stored, old or new.
#[derive(Deserialize)]
pub(super) struct EvidenceRecord {
    candidate: u32,
    candidate_label: String,
    label: f64,
    description: f64,
    point_overlap: f64,
    box_overlap: f64,
    gap_m: f64,
    centroid_distance_m: f64,
    size_m: f64,
    tolerance_m: f64,
    crowded: bool,
    seen_inside: Option<f64>,
    same_room: Option<bool>,
    #[serde(default)]
    overlap: Option<f64>,
    #[serde(default)]
    rule: Option<Rule>,
    score: f64,
    #[serde(default)]
    verdict: Option<String>,
    #[serde(default)]
    same_surface: bool,
}

/// The rule an old record's words name (each rule's words began the same way).
fn rule_of_verdict(verdict: &str, same_surface: bool) -> Rule {
    const PREFIXES: [(&str, Rule); 12] = [
        ("outvoted label", Rule::OutvotedLabel),
        ("one frame showed both", Rule::ShownTogether),
        ("labels unrelated", Rule::LabelsUnrelated),
        ("point overlap", Rule::PointOverlapAlone),
        ("related label (", Rule::RelatedLabelTooLittleOverlap),
        ("several of this kind", Rule::Crowded),
        ("adjacent part", Rule::AdjacentPart),
        ("centroids", Rule::WithinTolerance),
        ("seen outside", Rule::SeenOutside),
        ("too far", Rule::TooFar),
        ("overlap", Rule::SameKindOverlap),
        ("", Rule::TooFar),
    ];
    if same_surface {
        return Rule::SameSurface;
    }
    if verdict.starts_with("overlap") && verdict.contains("related label") {
        return Rule::RelatedLabelOverlap;
    }
    PREFIXES.iter().find(|(p, _)| verdict.starts_with(p)).map_or(Rule::TooFar, |(_, r)| *r)
}

impl From<EvidenceRecord> for Evidence {
    fn from(r: EvidenceRecord) -> Self {
        let rule =
            r.rule.unwrap_or_else(|| rule_of_verdict(r.verdict.as_deref().unwrap_or(""), r.same_surface));
        Evidence {
            overlap: r.overlap.unwrap_or(r.point_overlap.max(super::BOX_OVERLAP_WEIGHT * r.box_overlap)),
            candidate: r.candidate,
            candidate_label: r.candidate_label,
            label: r.label,
            description: r.description,
            point_overlap: r.point_overlap,
            box_overlap: r.box_overlap,
            gap_m: r.gap_m,
            centroid_distance_m: r.centroid_distance_m,
            size_m: r.size_m,
            tolerance_m: r.tolerance_m,
            crowded: r.crowded,
            seen_inside: r.seen_inside,
            same_room: r.same_room,
            rule,
            score: r.score,
        }
    }
}
