//! Node ids: the RSUs, the UAV, the attackers and the ego each need their own, and
//! the background vehicles take a block of ids that must hold none of theirs.

use std::collections::BTreeSet;
use std::ops::Range;

use crate::schema::Scenario;

use super::error::ScenarioError;

/// The ego vehicle's node id (the runners' `EGO_ID`), which traffic must not take.
const EGO_NODE_ID: u32 = 100;

/// No two nodes share an id; the first id seen again is named, in the order RSUs,
/// the UAV, the ego, attackers.
pub(super) fn check_unique(s: &Scenario) -> Result<(), ScenarioError> {
    let mut seen = BTreeSet::new();
    let nodes = s.rsu.iter().map(|r| r.id);
    let nodes = nodes.chain(s.uav.map(|u| u.id)).chain([EGO_NODE_ID]);
    for id in nodes.chain(s.attacker.iter().map(|a| a.id)) {
        if !seen.insert(id) {
            return Err(ScenarioError::DuplicateNodeId(id));
        }
    }
    Ok(())
}

/// The background vehicles' ids `ids` hold no other node's; the first one inside is
/// named, in the order RSUs, the UAV, attackers, the ego.
pub(super) fn check_free(s: &Scenario, ids: Range<u64>) -> Result<(), ScenarioError> {
    let taken = s.rsu.iter().map(|r| r.id).chain(s.uav.map(|u| u.id));
    let taken = taken
        .chain(s.attacker.iter().map(|a| a.id))
        .chain([EGO_NODE_ID]);
    for id in taken {
        if ids.contains(&u64::from(id)) {
            return Err(ScenarioError::IdTaken {
                first: ids.start,
                end: ids.end,
                id,
            });
        }
    }
    Ok(())
}
