//! The paper's speed profiles (eq. 1-17), read as DESIGN.md section 5 states them.
//!
//! A [`Plan`] is fixed at activation (or at a re-plan): where it starts (`d_0`), at what
//! speed (`v_0`), and the queue it aims at (BOQ `d_b`, FOQ `d_f`, queue speed `v_q`).
//! [`Plan::v_ref`] then gives the advisory speed at any along-road position `d`.
//!
//! All three profiles share the segment length `s = (d_b - d_0) / N` with
//! `N = ceil((v_0 - v_q) / delta)`, and the recovery zone `[d_f, d_f + N_a s]` with
//! `N_a = ceil((v_lim - v_q) / delta)`, so that they compare fairly.

use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// Which speed profile DSH follows, or none (the driver baseline).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Profile {
    /// No DSH: the driver keeps speed until the queue is in sight, then brakes.
    None,
    /// Staircase of `N` decrements of `delta` (eq. 3-9).
    Step,
    /// The staircase with each step smoothed by a logistic (eq. 10-13).
    StepSigmoid,
    /// One logistic over the whole approach (eq. 14-17).
    SingleSigmoid,
}

impl Profile {
    /// The four, in the paper's Figure 1 order.
    pub const ALL: [Profile; 4] = [
        Profile::None,
        Profile::Step,
        Profile::SingleSigmoid,
        Profile::StepSigmoid,
    ];

    /// The kebab-case name used on the command line, in files and folders.
    pub fn name(self) -> &'static str {
        match self {
            Profile::None => "none",
            Profile::Step => "step",
            Profile::StepSigmoid => "step-sigmoid",
            Profile::SingleSigmoid => "single-sigmoid",
        }
    }

    /// A human label for figures and tables.
    pub fn label(self) -> &'static str {
        match self {
            Profile::None => "No DSH",
            Profile::Step => "Step",
            Profile::StepSigmoid => "Step-Sigmoid",
            Profile::SingleSigmoid => "Single-Sigmoid",
        }
    }
}

impl fmt::Display for Profile {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A profile name that is not one of `none`, `step`, `step-sigmoid`, `single-sigmoid`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct UnknownProfile(pub String);

impl fmt::Display for UnknownProfile {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "unknown profile {:?} (expected none, step, step-sigmoid or single-sigmoid)",
            self.0
        )
    }
}

impl std::error::Error for UnknownProfile {}

impl FromStr for Profile {
    type Err = UnknownProfile;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "none" => Ok(Profile::None),
            "step" => Ok(Profile::Step),
            "step-sigmoid" => Ok(Profile::StepSigmoid),
            "single-sigmoid" => Ok(Profile::SingleSigmoid),
            other => Err(UnknownProfile(other.to_string())),
        }
    }
}

/// Shape parameters of the profiles. Defaults are DESIGN.md section 5's.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ProfileParams {
    /// Step size `delta` (m/s per segment), the paper's `a_deceleration` of eq. 3, 5 and 8
    /// read as a per-segment decrement. Default 2.0.
    pub step_dv_mps: f64,
    /// Steepness `k_s` (1/m) of each step's logistic in Step-Sigmoid (eq. 10, 12): 0.09.
    pub step_sigmoid_k_per_m: f64,
    /// Steepness `k` (1/m) of the Single-Sigmoid logistic (eq. 14, 16) at the reference
    /// approach length below: 0.009.
    pub single_sigmoid_k_per_m: f64,
    /// The approach length (m) at which `single_sigmoid_k_per_m` applies; `k` scales as
    /// `reference / L` so a shorter approach keeps the same shape. The paper's 1000 m.
    pub single_sigmoid_ref_length_m: f64,
}

impl Default for ProfileParams {
    fn default() -> Self {
        Self {
            step_dv_mps: 2.0,
            step_sigmoid_k_per_m: 0.09,
            single_sigmoid_k_per_m: 0.009,
            single_sigmoid_ref_length_m: 1000.0,
        }
    }
}

/// The queue a plan aims at, in along-road metres and m/s.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct QueueGeometry {
    /// Back of queue `d_b` (where the car meets it).
    pub back_m: f64,
    /// Front of queue `d_f` (where the car leaves it).
    pub front_m: f64,
    /// Speed in the queue `v_q`.
    pub speed_mps: f64,
}

/// Phase of a plan at a position.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PlanPhase {
    /// `d_0 <= d < d_b`.
    Approach,
    /// `d_b <= d <= d_f`.
    InQueue,
    /// `d_f < d <= d_f + N_a s`.
    Recovery,
    /// Past the recovery zone: `v_ref = v_lim`.
    Done,
}

/// A speed plan: one profile evaluated on one activation (eq. 1-2) and one queue.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plan {
    /// The profile; [`Profile::None`] plans hold `v_0` then follow the queue.
    pub profile: Profile,
    /// Where the plan starts, `d_0` (m).
    pub d0: f64,
    /// Speed at the start, `v_0` (m/s).
    pub v0: f64,
    /// The queue aimed at.
    pub queue: QueueGeometry,
    /// Speed limit `v_lim` (m/s).
    pub v_lim: f64,
    /// Shape parameters.
    pub params: ProfileParams,
    /// Number of approach segments `N` (eq. 4); 0 when `v_0 <= v_q`.
    pub n_dec: u32,
    /// Approach segment length `s` (m), eq. 3 read as `(d_b - d_0) / N`.
    pub seg_m: f64,
    /// Number of recovery segments `N_a` (eq. 7).
    pub n_acc: u32,
    /// Recovery segment length (m): `s` of the first plan, kept through re-plans so a
    /// late re-plan does not shrink the recovery.
    pub rec_seg_m: f64,
}

/// Logistic function `sig(x) = 1 / (1 + exp(-x))`.
pub fn sigmoid(x: f64) -> f64 {
    1.0 / (1.0 + (-x).exp())
}

impl Plan {
    /// Makes a plan starting at `d0` with speed `v0` toward `queue`.
    ///
    /// `rec_seg_m` is the recovery segment length to use; `None` takes this plan's own
    /// approach segment length (as at first activation).
    pub fn new(
        profile: Profile,
        d0: f64,
        v0: f64,
        queue: QueueGeometry,
        v_lim: f64,
        params: ProfileParams,
        rec_seg_m: Option<f64>,
    ) -> Self {
        let delta = params.step_dv_mps.max(1e-6);
        let dv = v0 - queue.speed_mps;
        let n_dec = if dv > 1e-9 {
            (dv / delta - 1e-9).ceil().max(1.0) as u32
        } else {
            0
        };
        let approach = (queue.back_m - d0).max(0.0);
        let seg_m = approach / f64::from(n_dec.max(1));
        let rec_seg_m = rec_seg_m.unwrap_or(seg_m).max(1.0);
        let dv_acc = v_lim - queue.speed_mps;
        let n_acc = if dv_acc > 1e-9 {
            (dv_acc / delta - 1e-9).ceil().max(1.0) as u32
        } else {
            0
        };
        Self {
            profile,
            d0,
            v0,
            queue,
            v_lim,
            params,
            n_dec,
            seg_m,
            n_acc,
            rec_seg_m,
        }
    }

    /// `dv = v_0 - v_q` (eq. 2).
    pub fn dv(&self) -> f64 {
        self.v0 - self.queue.speed_mps
    }

    /// End of the recovery zone, `d_f + N_a s`.
    pub fn recovery_end_m(&self) -> f64 {
        self.queue.front_m + f64::from(self.n_acc) * self.rec_seg_m
    }

    /// The phase at position `d`.
    pub fn phase(&self, d: f64) -> PlanPhase {
        if d < self.queue.back_m {
            PlanPhase::Approach
        } else if d <= self.queue.front_m {
            PlanPhase::InQueue
        } else if d <= self.recovery_end_m() {
            PlanPhase::Recovery
        } else {
            PlanPhase::Done
        }
    }

    /// The advisory speed `v_ref` (m/s) at along-road position `d` (m).
    pub fn v_ref(&self, d: f64) -> f64 {
        let v_q = self.queue.speed_mps;
        let v = match self.phase(d) {
            PlanPhase::Approach => {
                if d <= self.d0 || self.n_dec == 0 {
                    self.v0
                } else {
                    self.approach(d)
                }
            }
            PlanPhase::InQueue => v_q,
            PlanPhase::Recovery => self.recovery(d),
            PlanPhase::Done => self.v_lim,
        };
        v.min(self.v_lim.max(v_q))
    }

    fn approach(&self, d: f64) -> f64 {
        let v_q = self.queue.speed_mps;
        let delta = self.params.step_dv_mps;
        let n = self.n_dec;
        let s = self.seg_m;
        match self.profile {
            // Eq. 4-6: v_ref = max(v_q, v_0 - delta * ceil((d - d_0) / s)).
            Profile::Step => (self.v0 - delta * ((d - self.d0) / s).ceil()).max(v_q),
            // Eq. 10-11: a sum of N logistics, one per segment, centred mid-segment.
            Profile::StepSigmoid => {
                let k = self.params.step_sigmoid_k_per_m;
                let drop = f64::from(n) * delta;
                let frac = normalised_sum(k, n, self.d0, s, self.queue.back_m, d);
                (self.v0 - drop * frac).max(v_q)
            }
            // Eq. 14-15: one logistic over [d_0, d_b], normalised to hit v_0 and v_q.
            Profile::SingleSigmoid => {
                let l = self.queue.back_m - self.d0;
                self.v0 - self.dv() * single(self.k_single(l), self.d0, l, d)
            }
            Profile::None => self.v0,
        }
    }

    fn recovery(&self, d: f64) -> f64 {
        let v_q = self.queue.speed_mps;
        let delta = self.params.step_dv_mps;
        let n = self.n_acc;
        let s = self.rec_seg_m;
        let d_f = self.queue.front_m;
        if n == 0 {
            return self.v_lim;
        }
        let v = match self.profile {
            // Eq. 7-9.
            Profile::Step | Profile::None => v_q + delta * ((d - d_f) / s).ceil(),
            // Eq. 12-13.
            Profile::StepSigmoid => {
                let k = self.params.step_sigmoid_k_per_m;
                let end = self.recovery_end_m();
                v_q + f64::from(n) * delta * normalised_sum(k, n, d_f, s, end, d)
            }
            // Eq. 16-17, over the same recovery zone as the others.
            Profile::SingleSigmoid => {
                let l = f64::from(n) * s;
                v_q + (self.v_lim - v_q) * single(self.k_single(l), d_f, l, d)
            }
        };
        v.min(self.v_lim)
    }

    fn k_single(&self, l: f64) -> f64 {
        self.params.single_sigmoid_k_per_m * self.params.single_sigmoid_ref_length_m / l.max(1.0)
    }
}

/// Single-Sigmoid shape `S(d)` over `[start, start + l]`: exactly 0 at the start and 1 at
/// the end (DESIGN.md's normalisation of eq. 14).
fn single(k: f64, start: f64, l: f64, d: f64) -> f64 {
    let lo = sigmoid(-k * l / 2.0);
    let hi = sigmoid(k * l / 2.0);
    let m = start + l / 2.0;
    ((sigmoid(k * (d - m)) - lo) / (hi - lo)).clamp(0.0, 1.0)
}

/// `sum_{i=1..n} sig(k (d - (start + (i - 1/2) s)))`, affinely rescaled so that it is
/// exactly 0 at `start` and exactly 1 at `end`. DESIGN.md's raw sum is about 0.011 at the
/// start and `n - 0.011` at the end for the paper's `k s / 2 = 4.5`, which would leave a
/// 0.02 m/s jump at activation and at the BOQ, so the profile would neither start at `v_0`
/// nor be continuous; the rescaling changes each step's height by about 0.2 %.
fn normalised_sum(k: f64, n: u32, start: f64, s: f64, end: f64, d: f64) -> f64 {
    let raw = |x: f64| -> f64 {
        (1..=n)
            .map(|i| sigmoid(k * (x - (start + (f64::from(i) - 0.5) * s))))
            .sum::<f64>()
    };
    let lo = raw(start);
    let hi = raw(end);
    ((raw(d) - lo) / (hi - lo)).clamp(0.0, 1.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn mil(profile: Profile) -> Plan {
        Plan::new(
            profile,
            4200.0,
            25.0,
            QueueGeometry {
                back_m: 5200.0,
                front_m: 5700.0,
                speed_mps: 5.0,
            },
            25.0,
            ProfileParams::default(),
            None,
        )
    }

    #[test]
    fn segments_follow_eq_3_and_4() {
        let p = mil(Profile::Step);
        assert_eq!(p.n_dec, 10);
        assert!((p.seg_m - 100.0).abs() < 1e-9);
        assert_eq!(p.n_acc, 10);
        assert!((p.recovery_end_m() - 6700.0).abs() < 1e-9);
    }

    #[test]
    fn step_values_at_known_points() {
        let p = mil(Profile::Step);
        assert_eq!(p.v_ref(4200.0), 25.0);
        assert_eq!(p.v_ref(4200.5), 23.0);
        assert_eq!(p.v_ref(4300.0), 23.0);
        assert_eq!(p.v_ref(4300.5), 21.0);
        assert_eq!(p.v_ref(5150.0), 5.0);
        assert_eq!(p.v_ref(5700.0), 5.0);
        assert_eq!(p.v_ref(5700.5), 7.0);
        assert_eq!(p.v_ref(6650.0), 25.0);
        assert_eq!(p.v_ref(9000.0), 25.0);
    }

    #[test]
    fn sigmoids_hit_their_endpoints_exactly() {
        for prof in [Profile::StepSigmoid, Profile::SingleSigmoid] {
            let p = mil(prof);
            assert!((p.v_ref(4200.0) - 25.0).abs() < 1e-9, "{prof}");
            assert!((p.v_ref(5200.0 - 1e-9) - 5.0).abs() < 1e-6, "{prof}");
            assert!((p.v_ref(6700.0) - 25.0).abs() < 1e-6, "{prof}");
            // Mid-approach the single sigmoid is exactly halfway.
            if prof == Profile::SingleSigmoid {
                assert!((p.v_ref(4700.0) - 15.0).abs() < 1e-9);
            }
        }
    }

    #[test]
    fn no_speed_difference_holds_speed() {
        let p = Plan::new(
            Profile::SingleSigmoid,
            0.0,
            4.0,
            QueueGeometry {
                back_m: 500.0,
                front_m: 800.0,
                speed_mps: 5.0,
            },
            20.0,
            ProfileParams::default(),
            None,
        );
        assert_eq!(p.n_dec, 0);
        assert_eq!(p.v_ref(100.0), 4.0);
        assert_eq!(p.v_ref(600.0), 5.0);
    }

    #[test]
    fn profile_names_round_trip() {
        for p in Profile::ALL {
            assert_eq!(p.name().parse::<Profile>().unwrap(), p);
        }
        assert!("fast".parse::<Profile>().is_err());
    }
}
