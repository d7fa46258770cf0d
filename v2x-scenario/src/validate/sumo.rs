//! The checks of a SUMO co-simulation: the `[traffic]` keys of each engine, the
//! freeway's geometry and bottleneck, and the ego as one of SUMO's vehicles.

use crate::schema::{BottleneckKind, EgoEngine, LinkModel, Scenario, TrafficEngine};

use super::error::ScenarioError;
use super::ids;

impl Scenario {
    /// The ego as one of SUMO's vehicles: SUMO, an emulated link, a
    /// departure on the freeway's first edge at no more than the limit,
    /// and a scored section that ends on the freeway.
    pub(super) fn check_sumo_ego(&self) -> Result<(), ScenarioError> {
        if self.ego.engine != EgoEngine::Sumo {
            return Ok(());
        }
        let err = |s: String| Err(ScenarioError::EgoSumo(s));
        let Some((from_m, to_m)) = self.sumo_extent() else {
            return err("needs [traffic] engine = \"sumo\"".into());
        };
        if self.link.model == LinkModel::Ideal {
            return err(
                "needs an emulated link (link.model other than \"ideal\"): the ideal-information \
                 loop runs without SUMO"
                    .into(),
            );
        }
        let first_edge_end = self
            .traffic
            .as_ref()
            .and_then(|t| t.bottleneck)
            .map_or(to_m, |b| b.position_m);
        let x = self.ego.start_m;
        if !(x >= from_m && x < first_edge_end) {
            return err(format!(
                "departs on the freeway's first edge: ego.start_m ({x}) must be in \
                 [traffic.from_m, the bottleneck or traffic.to_m) = [{from_m}, {first_edge_end})"
            ));
        }
        if self.ego.speed_mps > self.road.speed_limit_mps {
            return err(format!(
                "departs at most at the speed limit: ego.speed_mps ({}) > road.speed_limit_mps ({})",
                self.ego.speed_mps, self.road.speed_limit_mps
            ));
        }
        if self.end_m() > to_m {
            return err(format!(
                "is scored on SUMO's road: the section's end ({}) must not be past traffic.to_m ({to_m})",
                self.end_m()
            ));
        }
        Ok(())
    }

    /// The `[traffic]` keys of each engine, and the SUMO freeway's geometry.
    pub(super) fn check_sumo(&self) -> Result<(), ScenarioError> {
        let Some(t) = &self.traffic else {
            return Ok(());
        };
        let sumo_keys = [
            ("lanes", t.lanes.is_some()),
            ("demand_veh_per_h", t.demand_veh_per_h.is_some()),
            ("from_m", t.from_m.is_some()),
            ("to_m", t.to_m.is_some()),
            ("bottleneck", t.bottleneck.is_some()),
            ("sumo_step_divisor", t.sumo_step_divisor.is_some()),
            ("loops_m", !t.loops_m.is_empty()),
            ("penetration", t.penetration.is_some()),
            ("dsh_share", t.dsh_share.is_some()),
            ("boq_reference_m", t.boq_reference_m.is_some()),
            ("warmup_s", t.warmup_s.is_some()),
        ];
        if t.engine == TrafficEngine::Platoon {
            if let Some((key, _)) = sumo_keys.iter().find(|(_, set)| *set) {
                return Err(ScenarioError::WrongEngine {
                    key,
                    engine: "sumo",
                });
            }
            return Ok(());
        }
        if t.vehicles != 0 {
            return Err(ScenarioError::WrongEngine {
                key: "vehicles",
                engine: "platoon",
            });
        }
        // SUMO's connected vehicles take the node ids from id_base up.
        ids::check_free(self, u64::from(t.id_base)..u64::from(u32::MAX) + 1)?;
        let step_s = self.run.dt_s / f64::from(t.sumo_step_divisor());
        let ms = step_s * 1000.0;
        if (ms - ms.round()).abs() > 1e-6 || ms.round() < 1.0 {
            return Err(ScenarioError::SumoStep { step_s });
        }
        let Some((from_m, to_m)) = self.sumo_extent() else {
            return Ok(());
        };
        let inside = |key: String, value: f64, margin_m: f64| {
            if value >= from_m + margin_m && value <= to_m - margin_m {
                Ok(())
            } else {
                Err(ScenarioError::OutsideFreeway {
                    key,
                    value,
                    from_m,
                    to_m,
                    margin_m,
                })
            }
        };
        if to_m - from_m < 100.0 {
            return Err(ScenarioError::FreewayTooShort { from_m, to_m });
        }
        for (i, &x) in t.loops_m.iter().enumerate() {
            inside(format!("traffic.loops_m.{i}"), x, 1.0)?;
        }
        if let Some(x) = t.boq_reference_m {
            inside("traffic.boq_reference_m".into(), x, 0.0)?;
        }
        if let Some(b) = &t.bottleneck {
            let lanes = t.lanes();
            let (kind, need, other, end) = match b.kind {
                BottleneckKind::LaneDrop => (
                    "lane_drop",
                    ("lanes_after", b.lanes_after),
                    ("lanes_closed", b.lanes_closed),
                    b.position_m,
                ),
                BottleneckKind::Incident => (
                    "incident",
                    ("lanes_closed", b.lanes_closed),
                    ("lanes_after", b.lanes_after),
                    b.position_m + b.length_m,
                ),
            };
            if other.1.is_some() {
                return Err(ScenarioError::ExtraKey { key: other.0, kind });
            }
            if b.kind == BottleneckKind::LaneDrop && b.start_s != 0.0 {
                return Err(ScenarioError::ExtraKey {
                    key: "start_s",
                    kind,
                });
            }
            let Some(value) = need.1 else {
                return Err(ScenarioError::MissingKey { key: need.0, kind });
            };
            if value == 0 || value >= lanes {
                return Err(ScenarioError::BottleneckLanes {
                    key: need.0,
                    value,
                    max: lanes.saturating_sub(1),
                    lanes,
                });
            }
            inside("traffic.bottleneck.position_m".into(), b.position_m, 50.0)?;
            if b.kind == BottleneckKind::Incident {
                inside("traffic.bottleneck.position_m + length_m".into(), end, 50.0)?;
            }
        }
        Ok(())
    }
}
