//! The DSH planner: activation (eq. 1-2), fusion of queue reports, delay compensation,
//! re-planning and fallback (DESIGN.md section 5, "A moving queue").
//!
//! Sans-IO: feed it reports with [`Planner::handle_report`] as they arrive, and call
//! [`Planner::update`] every control step with the current time and the car's position and
//! speed; it returns what the car should follow.
//!
//! States ([`Phase`]): `Cruise` (no plan: the driver drives), `Approach`, `InQueue`,
//! `Recovery` (following the plan's advisory), and `Fallback` (the plan's information
//! expired before the car left the queue: the driver drives until fresh information comes).

use std::collections::HashMap;

use crate::profile::{Plan, PlanPhase, Profile, ProfileParams, QueueGeometry};
use serde::{Deserialize, Serialize};

/// DSH parameters; defaults are DESIGN.md section 5's.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DshParams {
    /// Activation range `R` (m): DSH activates on the first valid queue message with
    /// `0 < d_b - d <= R` (eq. 1, the paper's OBU range). 1000.
    pub activation_range_m: f64,
    /// Profile shape parameters (eq. 3-17).
    pub profile: ProfileParams,
    /// Re-plan when new information moves the BOQ or FOQ by more than this (m): 25.
    pub replan_position_m: f64,
    /// Re-plan when new information moves the queue speed by more than this (m/s): 1.
    pub replan_speed_mps: f64,
    /// Delay compensation (the paper's future work): extrapolate the BOQ to now from the
    /// report's generation time and growth rate, and aim where the car will meet it.
    pub delay_compensation: bool,
    /// Reports about one queue generated within this window (s) of the freshest one are
    /// considered equally fresh; among them the BOQ that the most independent sources
    /// agree on wins, and on a tie the most upstream one (the cautious one).
    pub fusion_window_s: f64,
    /// A report's validity is cut to this (s), whatever its sender claims: 60.
    pub max_validity_s: f64,
    /// Reports (one per sender and queue) held at most; beyond, the one that
    /// expires first is dropped and counted ([`Planner::evicted_reports`]): 1024.
    pub max_reports: usize,
}

impl Default for DshParams {
    fn default() -> Self {
        Self {
            activation_range_m: 1000.0,
            profile: ProfileParams::default(),
            replan_position_m: 25.0,
            replan_speed_mps: 1.0,
            delay_compensation: true,
            fusion_window_s: 1.0,
            max_validity_s: 60.0,
            max_reports: 1024,
        }
    }
}

/// One queue report as received (from an RSU, a UAV-borne OBU, ...), in domain units.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct QueueReport {
    /// Sender id.
    pub source: u32,
    /// Who vouches for it, for counting independent sources: the signer's
    /// certificate (its HashedId8 as a number) when the report was signed
    /// and verified, else the sender id. Reports of one principal count as
    /// one source in fusion however many sender ids carry them.
    pub principal: u64,
    /// The sender's queue id (reports about the same queue share it).
    pub queue_id: u32,
    /// When the information was generated (s, scenario time).
    pub generated_s: f64,
    /// How long it stays valid after generation (s).
    pub validity_s: f64,
    /// BOQ along the road (m).
    pub back_m: f64,
    /// FOQ along the road (m).
    pub front_m: f64,
    /// Speed in the queue (m/s).
    pub speed_mps: f64,
    /// Rate at which the BOQ moves upstream (m/s), if reported.
    pub growth_mps: Option<f64>,
}

impl QueueReport {
    fn valid_at(&self, now_s: f64) -> bool {
        now_s <= self.generated_s + self.validity_s
    }
}

/// What the car should follow this step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Guidance {
    /// The DSH advisory speed (m/s), for the speed controller.
    Advisory {
        /// Reference speed.
        v_ref: f64,
    },
    /// No valid DSH plan: the driver drives.
    Driver,
}

/// Planner state.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Phase {
    /// Not activated (or done with the queue): the driver drives.
    Cruise,
    /// Decelerating toward the BOQ along the profile.
    Approach,
    /// Between BOQ and FOQ at queue speed.
    InQueue,
    /// Accelerating back to the speed limit after the FOQ.
    Recovery,
    /// Information expired before the queue was passed: the driver drives.
    Fallback,
}

/// The moment DSH activated (eq. 1-2).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Activation {
    /// Time (s).
    pub time_s: f64,
    /// Car position `d_0` (m).
    pub position_m: f64,
    /// Car speed `v_0` (m/s).
    pub speed_mps: f64,
    /// The BOQ DSH aimed at (m), as it believed it then.
    pub believed_back_m: f64,
}

/// The fused picture of the queue ahead, after extrapolation and compensation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FusedQueue {
    /// The BOQ DSH aims at (m): the meeting point when compensating.
    pub aim_back_m: f64,
    /// The BOQ extrapolated to now (m) (equal to the reported one without compensation).
    pub back_now_m: f64,
    /// FOQ (m).
    pub front_m: f64,
    /// Queue speed (m/s).
    pub speed_mps: f64,
    /// Source of the winning report.
    pub source: u32,
}

/// The DSH planner for one vehicle.
#[derive(Debug, Clone)]
pub struct Planner {
    profile: Profile,
    params: DshParams,
    v_lim: f64,
    /// Latest report per (source, queue), in order of first arrival.
    reports: Vec<QueueReport>,
    /// Where each (source, queue) is in `reports`.
    index: HashMap<(u32, u32), usize>,
    /// Reports dropped to stay within `max_reports`.
    evicted: u64,
    plan: Option<Plan>,
    phase: Phase,
    activation: Option<Activation>,
    replans: u32,
    fallbacks: u32,
    rec_seg_m: Option<f64>,
}

impl Planner {
    /// A planner following `profile` under speed limit `v_lim_mps`.
    /// With [`Profile::None`] it never activates.
    pub fn new(profile: Profile, params: DshParams, v_lim_mps: f64) -> Self {
        Self {
            profile,
            params,
            v_lim: v_lim_mps,
            reports: Vec::new(),
            index: HashMap::new(),
            evicted: 0,
            plan: None,
            phase: Phase::Cruise,
            activation: None,
            replans: 0,
            fallbacks: 0,
            rec_seg_m: None,
        }
    }

    /// Takes a received report. Older reports than the one held for the same
    /// (source, queue) are ignored; the validity is cut to `max_validity_s`;
    /// a new (source, queue) beyond `max_reports` takes the place of the
    /// report that expires first.
    pub fn handle_report(&mut self, mut report: QueueReport) {
        report.validity_s = report.validity_s.min(self.params.max_validity_s);
        let key = (report.source, report.queue_id);
        if let Some(&i) = self.index.get(&key) {
            if self.reports[i].generated_s <= report.generated_s {
                self.reports[i] = report;
            }
            return;
        }
        if self.reports.len() >= self.params.max_reports.max(1) {
            let expires = |r: &QueueReport| r.generated_s + r.validity_s;
            let first = self
                .reports
                .iter()
                .enumerate()
                .min_by(|a, b| expires(a.1).total_cmp(&expires(b.1)))
                .map(|(i, _)| i);
            if let Some(i) = first {
                self.reports.remove(i);
                self.evicted += 1;
                self.reindex();
            }
        }
        self.index.insert(key, self.reports.len());
        self.reports.push(report);
    }

    fn reindex(&mut self) {
        self.index.clear();
        for (i, r) in self.reports.iter().enumerate() {
            self.index.insert((r.source, r.queue_id), i);
        }
    }

    /// Reports held now.
    pub fn reports(&self) -> usize {
        self.reports.len()
    }

    /// Reports dropped so far to stay within `max_reports`.
    pub fn evicted_reports(&self) -> u64 {
        self.evicted
    }

    /// The current phase.
    pub fn phase(&self) -> Phase {
        self.phase
    }

    /// The current plan, if any.
    pub fn plan(&self) -> Option<&Plan> {
        self.plan.as_ref()
    }

    /// The first activation, if DSH has activated.
    pub fn activation(&self) -> Option<Activation> {
        self.activation
    }

    /// How many times the plan was redone after activation.
    pub fn replans(&self) -> u32 {
        self.replans
    }

    /// How many times information expired and the driver took over.
    pub fn fallbacks(&self) -> u32 {
        self.fallbacks
    }

    /// Fuses the valid reports into the queue nearest ahead of `d` (or containing it).
    ///
    /// Per queue: the reports generated within `fusion_window_s` of the freshest one are
    /// candidates. Candidates whose BOQs (extrapolated to now when compensating) lie
    /// within `replan_position_m` of each other, in a chain, agree; the group of agreeing
    /// candidates with the most distinct principals (independent sources) wins, on a tie
    /// the most upstream group, and within it the report whose BOQ lies furthest
    /// upstream. So one source that contradicts two agreeing ones is outvoted, and
    /// between one source and another the cautious BOQ wins. The nearest such queue
    /// whose FOQ is still ahead is returned.
    ///
    /// O(n log n) in the reports held: one pass finds each queue's freshest report, a
    /// sort orders the candidates by queue and BOQ, one sweep groups them; queues are
    /// visited in order of first appearance and ties keep the first group, so the
    /// result does not depend on hashing.
    pub fn fuse(&self, now_s: f64, d: f64, v: f64) -> Option<FusedQueue> {
        let comp = self.params.delay_compensation;
        let valid = || self.reports.iter().filter(move |r| r.valid_at(now_s));
        // Per queue id, in order of first appearance: (queue id, freshest
        // generation time, the chosen report with its BOQ now and growth).
        type Candidate<'a> = Option<(&'a QueueReport, f64, f64)>;
        let mut queues: Vec<(u32, f64, Candidate<'_>)> = Vec::new();
        let mut slot: HashMap<u32, usize> = HashMap::new();
        for r in valid() {
            let i = *slot.entry(r.queue_id).or_insert_with(|| {
                queues.push((r.queue_id, f64::NEG_INFINITY, None));
                queues.len() - 1
            });
            queues[i].1 = queues[i].1.max(r.generated_s);
        }
        // (queue slot, BOQ now, growth, report) of every fresh candidate.
        let mut candidates: Vec<(usize, f64, f64, &QueueReport)> = Vec::new();
        for r in valid() {
            let i = slot[&r.queue_id];
            if r.generated_s < queues[i].1 - self.params.fusion_window_s {
                continue;
            }
            let w = r.growth_mps.unwrap_or(0.0);
            let back_now = if comp {
                r.back_m - w * (now_s - r.generated_s).max(0.0)
            } else {
                r.back_m
            };
            candidates.push((i, back_now.min(r.front_m), w, r));
        }
        candidates.sort_by(|a, b| a.0.cmp(&b.0).then(a.1.total_cmp(&b.1)));
        let agree_m = self.params.replan_position_m;
        let mut best_support = vec![0usize; queues.len()];
        let mut principals: Vec<u64> = Vec::new();
        let mut start = 0;
        while start < candidates.len() {
            let (i, first_back, w, r) = candidates[start];
            let mut end = start + 1;
            while end < candidates.len()
                && candidates[end].0 == i
                && candidates[end].1 - candidates[end - 1].1 <= agree_m
            {
                end += 1;
            }
            principals.clear();
            principals.extend(candidates[start..end].iter().map(|c| c.3.principal));
            principals.sort_unstable();
            principals.dedup();
            // Strictly more support replaces: on a tie the upstream group
            // (sorted first) stays.
            if principals.len() > best_support[i] {
                best_support[i] = principals.len();
                queues[i].2 = Some((r, first_back, w));
            }
            start = end;
        }
        let mut best: Option<FusedQueue> = None;
        for (_, _, chosen) in queues {
            let Some((r, back_now, w)) = chosen else {
                continue;
            };
            if r.front_m < d {
                continue;
            }
            let aim = if comp && back_now > d && w > 0.0 {
                // d_b* = d + (d_b(now) - d) v_avg / (v_avg + w), v_avg = (v + v_q) / 2.
                let v_avg = 0.5 * (v + r.speed_mps);
                d + (back_now - d) * v_avg / (v_avg + w)
            } else {
                back_now
            };
            let fused = FusedQueue {
                aim_back_m: aim,
                back_now_m: back_now,
                front_m: r.front_m,
                speed_mps: r.speed_mps,
                source: r.source,
            };
            if best.is_none_or(|b| fused.aim_back_m < b.aim_back_m) {
                best = Some(fused);
            }
        }
        best
    }

    /// One control step: time `now_s`, car position `d` (m) and speed `v` (m/s).
    pub fn update(&mut self, now_s: f64, d: f64, v: f64) -> Guidance {
        let held = self.reports.len();
        self.reports.retain(|r| r.valid_at(now_s));
        if self.reports.len() != held {
            self.reindex();
        }
        if self.profile == Profile::None {
            self.phase = Phase::Cruise;
            return Guidance::Driver;
        }
        let fused = self.fuse(now_s, d, v);
        match (self.plan, fused) {
            (None, Some(q)) => {
                let gap = q.aim_back_m - d;
                let first = self.activation.is_none();
                // Eq. 1: activate within range before the BOQ; after a fallback also when
                // fresh information finds the car already in the queue.
                if (gap > 0.0 && gap <= self.params.activation_range_m)
                    || (!first && d <= q.front_m)
                {
                    if first {
                        self.activation = Some(Activation {
                            time_s: now_s,
                            position_m: d,
                            speed_mps: v,
                            believed_back_m: q.aim_back_m,
                        });
                    } else {
                        self.replans += 1;
                    }
                    let v0 = v.min(self.v_lim.max(q.speed_mps));
                    self.plan = Some(self.make_plan(d, v0, &q));
                    return self.follow(d);
                }
                self.phase = if first {
                    Phase::Cruise
                } else {
                    Phase::Fallback
                };
                Guidance::Driver
            }
            (None, None) => {
                if self.phase != Phase::Fallback {
                    self.phase = Phase::Cruise;
                }
                Guidance::Driver
            }
            (Some(plan), Some(q)) => {
                // Once the car is in the queue its back no longer matters.
                let approaching = d < plan.queue.back_m || d < q.aim_back_m;
                let moved = (approaching
                    && (q.aim_back_m - plan.queue.back_m).abs() > self.params.replan_position_m)
                    || (q.front_m - plan.queue.front_m).abs() > self.params.replan_position_m
                    || (q.speed_mps - plan.queue.speed_mps).abs() > self.params.replan_speed_mps;
                if moved && d <= plan.queue.front_m.max(q.front_m) {
                    // Re-plan from the current reference speed.
                    let v0 = plan.v_ref(d);
                    self.plan = Some(self.make_plan(d, v0, &q));
                    self.replans += 1;
                }
                self.follow(d)
            }
            (Some(plan), None) => {
                if d > plan.queue.front_m {
                    // Past the queue: the recovery needs no information.
                    self.follow(d)
                } else {
                    self.plan = None;
                    self.phase = Phase::Fallback;
                    self.fallbacks += 1;
                    Guidance::Driver
                }
            }
        }
    }

    fn make_plan(&mut self, d: f64, v0: f64, q: &FusedQueue) -> Plan {
        let plan = Plan::new(
            self.profile,
            d,
            v0,
            QueueGeometry {
                back_m: q.aim_back_m.max(d),
                front_m: q.front_m,
                speed_mps: q.speed_mps,
            },
            self.v_lim,
            self.params.profile,
            self.rec_seg_m,
        );
        if self.rec_seg_m.is_none() {
            self.rec_seg_m = Some(plan.rec_seg_m);
        }
        plan
    }

    fn follow(&mut self, d: f64) -> Guidance {
        let Some(plan) = self.plan else {
            return Guidance::Driver;
        };
        self.phase = match plan.phase(d) {
            PlanPhase::Approach => Phase::Approach,
            PlanPhase::InQueue => Phase::InQueue,
            PlanPhase::Recovery => Phase::Recovery,
            PlanPhase::Done => {
                self.plan = None;
                self.phase = Phase::Cruise;
                return Guidance::Driver;
            }
        };
        Guidance::Advisory {
            v_ref: plan.v_ref(d),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn report(source: u32, generated_s: f64, back_m: f64) -> QueueReport {
        QueueReport {
            source,
            principal: u64::from(source),
            queue_id: 1,
            generated_s,
            validity_s: 2.0,
            back_m,
            front_m: 5700.0,
            speed_mps: 5.0,
            growth_mps: None,
        }
    }

    #[test]
    fn activates_only_within_range() {
        let mut p = Planner::new(Profile::Step, DshParams::default(), 25.0);
        p.handle_report(report(1, 0.0, 5200.0));
        assert_eq!(p.update(0.0, 4000.0, 25.0), Guidance::Driver);
        assert_eq!(p.phase(), Phase::Cruise);
        p.handle_report(report(1, 1.0, 5200.0));
        assert_eq!(
            p.update(1.0, 4200.0, 25.0),
            Guidance::Advisory { v_ref: 25.0 }
        );
        assert_eq!(p.phase(), Phase::Approach);
        let a = p.activation().unwrap();
        assert_eq!((a.time_s, a.position_m, a.speed_mps), (1.0, 4200.0, 25.0));
    }

    #[test]
    fn falls_back_when_information_expires_and_recovers_with_fresh_information() {
        let mut p = Planner::new(Profile::SingleSigmoid, DshParams::default(), 25.0);
        p.handle_report(report(1, 0.0, 5200.0));
        assert!(matches!(
            p.update(0.0, 4300.0, 25.0),
            Guidance::Advisory { .. }
        ));
        assert_eq!(p.update(2.5, 4360.0, 24.0), Guidance::Driver);
        assert_eq!(p.phase(), Phase::Fallback);
        assert_eq!(p.fallbacks(), 1);
        p.handle_report(report(1, 3.0, 5200.0));
        assert!(matches!(
            p.update(3.0, 4380.0, 24.0),
            Guidance::Advisory { .. }
        ));
        assert_eq!(p.phase(), Phase::Approach);
        assert_eq!(p.activation().unwrap().time_s, 0.0);
    }

    #[test]
    fn replans_only_past_the_thresholds() {
        let mut p = Planner::new(Profile::Step, DshParams::default(), 25.0);
        p.handle_report(report(1, 0.0, 5200.0));
        p.update(0.0, 4300.0, 25.0);
        p.handle_report(report(1, 0.1, 5180.0));
        p.update(0.1, 4302.0, 25.0);
        assert_eq!(p.replans(), 0);
        p.handle_report(report(1, 0.2, 5150.0));
        p.update(0.2, 4305.0, 25.0);
        assert_eq!(p.replans(), 1);
        let plan = p.plan().unwrap();
        assert_eq!(plan.queue.back_m, 5150.0);
        assert_eq!(plan.d0, 4305.0);
    }

    #[test]
    fn fusion_prefers_the_cautious_of_equally_fresh_reports() {
        let mut p = Planner::new(Profile::Step, DshParams::default(), 25.0);
        p.handle_report(report(1, 10.0, 5200.0));
        p.handle_report(report(2, 10.2, 5150.0));
        let q = p.fuse(10.3, 4300.0, 25.0).unwrap();
        assert_eq!((q.source, q.aim_back_m), (2, 5150.0));
        // A much fresher report wins even if it is less cautious.
        p.handle_report(report(1, 11.5, 5210.0));
        let q = p.fuse(11.6, 4300.0, 25.0).unwrap();
        assert_eq!((q.source, q.aim_back_m), (1, 5210.0));
    }

    #[test]
    fn compensation_extrapolates_and_aims_at_the_meeting_point() {
        let mut p = Planner::new(Profile::Step, DshParams::default(), 25.0);
        let mut r = report(1, 0.0, 5200.0);
        r.growth_mps = Some(2.0);
        r.validity_s = 10.0;
        p.handle_report(r);
        let q = p.fuse(5.0, 4200.0, 15.0).unwrap();
        assert!((q.back_now_m - 5190.0).abs() < 1e-9);
        // v_avg = 10, w = 2: 990 * 10 / 12 = 825 m ahead.
        assert!((q.aim_back_m - 5025.0).abs() < 1e-9);
        let no_comp = DshParams {
            delay_compensation: false,
            ..DshParams::default()
        };
        let mut p2 = Planner::new(Profile::Step, no_comp, 25.0);
        p2.handle_report(r);
        assert_eq!(p2.fuse(5.0, 4200.0, 15.0).unwrap().aim_back_m, 5200.0);
    }

    #[test]
    fn no_dsh_never_activates() {
        let mut p = Planner::new(Profile::None, DshParams::default(), 25.0);
        p.handle_report(report(1, 0.0, 5200.0));
        assert_eq!(p.update(0.0, 4500.0, 25.0), Guidance::Driver);
        assert!(p.activation().is_none());
    }

    #[test]
    fn reports_are_bounded_validity_clamped_and_fusion_still_finds_the_queue() {
        let params = DshParams {
            max_reports: 64,
            ..DshParams::default()
        };
        let mut p = Planner::new(Profile::SingleSigmoid, params, 25.0);
        // 10,000 plausible reports from distinct senders, each claiming an
        // hour of validity, all about a queue at 1,500-1,600 m.
        for k in 0..10_000u32 {
            p.handle_report(QueueReport {
                source: 1_000 + k,
                principal: u64::from(1_000 + k),
                queue_id: 1,
                generated_s: f64::from(k) * 1e-3,
                validity_s: 3600.0,
                back_m: 1_500.0,
                front_m: 1_600.0,
                speed_mps: 5.0,
                growth_mps: None,
            });
            assert!(p.reports() <= 64);
        }
        assert_eq!(p.evicted_reports(), 10_000 - 64);
        let fused = p.fuse(10.0, 0.0, 25.0).expect("a queue");
        assert_eq!(fused.back_now_m, 1_500.0);
        // Clamped to max_validity_s (60 s): gone a minute later, whatever
        // the senders claimed.
        assert!(p.fuse(10.0 + 61.0, 0.0, 25.0).is_none());
    }

    #[test]
    fn fusion_counts_independent_sources_and_is_cautious_on_a_tie() {
        let mut p = Planner::new(Profile::SingleSigmoid, DshParams::default(), 25.0);
        // One source says 4700 m, another 5200 m: a tie, the upstream BOQ.
        p.handle_report(report(9, 0.0, 4700.0));
        p.handle_report(report(1, 0.0, 5200.0));
        assert_eq!(p.fuse(0.5, 0.0, 25.0).unwrap().back_now_m, 4700.0);
        // A second source agrees with 5200 m (within 25 m): two outvote one.
        p.handle_report(report(2, 0.0, 5210.0));
        let fused = p.fuse(0.5, 0.0, 25.0).unwrap();
        assert_eq!((fused.back_now_m, fused.source), (5200.0, 1));
        // The same principal under a second sender id counts once.
        let mut relay = report(3, 0.0, 4710.0);
        relay.principal = 9;
        p.handle_report(relay);
        assert_eq!(p.fuse(0.5, 0.0, 25.0).unwrap().back_now_m, 5200.0);
        // A second genuine principal for 4700 m makes it 2:2, upstream wins.
        p.handle_report(report(4, 0.0, 4690.0));
        assert_eq!(p.fuse(0.5, 0.0, 25.0).unwrap().back_now_m, 4690.0);
    }
}
