//! Per-run metrics (DESIGN.md section 5, "Metrics per run"), scored against the true
//! queue.

use crate::fuel::vt_micro_l_per_s;
use crate::G;
use serde::{Deserialize, Serialize};

/// Deceleration above which a sample counts as hard braking (m/s^2): 0.4 g.
pub const HARD_BRAKE_MPS2: f64 = 0.4 * G;

/// Closing speed (m/s) below which the time-to-collision is not scored: meeting the
/// queue at queue speed (the plan's purpose) would otherwise read as a conflict in its
/// last millimetres, since the BOQ is a point with no standstill gap.
pub const TTC_MIN_CLOSING_MPS: f64 = 0.5;

/// The metrics of one run. Distances in m, speeds in m/s, times in s (scenario time),
/// accelerations in m/s^2, jerk in m/s^3, fuel in litres. Activation fields are `None`
/// when DSH never activated (always for no DSH); event fields are `None` when the event
/// did not happen within the run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Metrics {
    /// The profile run.
    pub profile: String,
    /// When DSH activated.
    pub activation_time_s: Option<f64>,
    /// The car's along-road position when DSH activated (`d_0`).
    pub activation_position_m: Option<f64>,
    /// The car's speed at activation (`v_0`).
    pub activation_speed_mps: Option<f64>,
    /// From the car to the true BOQ at activation.
    pub activation_distance_m: Option<f64>,
    /// Speed when the car reached the true BOQ.
    pub speed_at_boq_mps: Option<f64>,
    /// When the car reached the true BOQ.
    pub boq_time_s: Option<f64>,
    /// `max(0, speed_at_boq - v_q)`: how much too fast the car met the queue.
    pub speed_excess_at_boq_mps: Option<f64>,
    /// When the car passed the true FOQ.
    pub queue_exit_time_s: Option<f64>,
    /// Largest deceleration (positive number).
    pub max_decel_mps2: f64,
    /// Largest acceleration.
    pub max_accel_mps2: f64,
    /// Largest |jerk|.
    pub max_jerk_mps3: f64,
    /// RMS acceleration over the section.
    pub rms_accel_mps2: f64,
    /// RMS jerk over the section.
    pub rms_jerk_mps3: f64,
    /// Number of episodes with deceleration above 0.4 g.
    pub hard_brake_events: u32,
    /// Smallest time-to-collision with the true BOQ before reaching it: gap / (v - v_q),
    /// scored while closing faster than [`TTC_MIN_CLOSING_MPS`].
    pub min_ttc_s: Option<f64>,
    /// Time to travel the section (from the start to `end_m`).
    pub travel_time_s: Option<f64>,
    /// Fuel over the section (VT-Micro), litres.
    pub fuel_l: f64,
    /// Times the plan was redone after activation.
    pub replans: u32,
    /// Times information expired and the driver took over.
    pub fallbacks: u32,
}

/// Accumulates [`Metrics`] sample by sample.
#[derive(Debug, Clone, Default)]
pub struct MetricsRecorder {
    n: u64,
    sum_a2: f64,
    sum_j2: f64,
    max_decel: f64,
    max_accel: f64,
    max_jerk: f64,
    hard: u32,
    braking_hard: bool,
    min_ttc: Option<f64>,
    fuel_l: f64,
    boq: Option<(f64, f64)>,
    v_q: f64,
    exit: Option<f64>,
}

/// One sample for the recorder: the state at time `t_s` and the true queue then.
#[derive(Debug, Clone, Copy)]
pub struct MetricSample {
    /// Time (s).
    pub t_s: f64,
    /// Position (m).
    pub d_m: f64,
    /// Speed (m/s).
    pub v_mps: f64,
    /// Acceleration (m/s^2).
    pub a_mps2: f64,
    /// Jerk (m/s^3).
    pub jerk_mps3: f64,
    /// Time step (s).
    pub dt_s: f64,
    /// True BOQ (m); [`f64::INFINITY`] while there is no queue (a
    /// traffic simulation's, [`EgoLoop::step_driven`](crate::EgoLoop::step_driven)).
    pub boq_m: f64,
    /// True FOQ (m); [`f64::INFINITY`] while there is no queue.
    pub foq_m: f64,
    /// True queue speed (m/s).
    pub v_q_mps: f64,
}

impl MetricsRecorder {
    /// Whether no sample was pushed yet.
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// Adds a sample.
    pub fn push(&mut self, s: &MetricSample) {
        self.n += 1;
        self.sum_a2 += s.a_mps2 * s.a_mps2;
        self.sum_j2 += s.jerk_mps3 * s.jerk_mps3;
        self.max_decel = self.max_decel.max(-s.a_mps2);
        self.max_accel = self.max_accel.max(s.a_mps2);
        self.max_jerk = self.max_jerk.max(s.jerk_mps3.abs());
        let hard = -s.a_mps2 > HARD_BRAKE_MPS2;
        if hard && !self.braking_hard {
            self.hard += 1;
        }
        self.braking_hard = hard;
        self.fuel_l += vt_micro_l_per_s(s.v_mps, s.a_mps2) * s.dt_s;
        let gap = s.boq_m - s.d_m;
        if self.boq.is_none() {
            if gap <= 0.0 {
                self.boq = Some((s.t_s, s.v_mps));
                self.v_q = s.v_q_mps;
            } else if gap.is_finite() && s.v_mps - s.v_q_mps > TTC_MIN_CLOSING_MPS {
                let ttc = gap / (s.v_mps - s.v_q_mps);
                self.min_ttc = Some(self.min_ttc.map_or(ttc, |m: f64| m.min(ttc)));
            }
        }
        if self.exit.is_none() && s.d_m > s.foq_m {
            self.exit = Some(s.t_s);
        }
    }

    /// Finishes the metrics. `travel_time_s` is the section's, if the car completed it.
    pub fn finish(&self, profile: &str, travel_time_s: Option<f64>) -> Metrics {
        let n = self.n.max(1) as f64;
        Metrics {
            profile: profile.to_string(),
            activation_time_s: None,
            activation_position_m: None,
            activation_speed_mps: None,
            activation_distance_m: None,
            speed_at_boq_mps: self.boq.map(|b| b.1),
            boq_time_s: self.boq.map(|b| b.0),
            speed_excess_at_boq_mps: self.boq.map(|b| (b.1 - self.v_q).max(0.0)),
            queue_exit_time_s: self.exit,
            max_decel_mps2: self.max_decel.max(0.0),
            max_accel_mps2: self.max_accel.max(0.0),
            max_jerk_mps3: self.max_jerk,
            rms_accel_mps2: (self.sum_a2 / n).sqrt(),
            rms_jerk_mps3: (self.sum_j2 / n).sqrt(),
            hard_brake_events: self.hard,
            min_ttc_s: self.min_ttc,
            travel_time_s,
            fuel_l: self.fuel_l,
            replans: 0,
            fallbacks: 0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(t: f64, d: f64, v: f64, a: f64) -> MetricSample {
        MetricSample {
            t_s: t,
            d_m: d,
            v_mps: v,
            a_mps2: a,
            jerk_mps3: 0.0,
            dt_s: 1.0,
            boq_m: 100.0,
            foq_m: 200.0,
            v_q_mps: 5.0,
        }
    }

    #[test]
    fn counts_hard_brake_episodes_not_samples() {
        let mut r = MetricsRecorder::default();
        for (i, a) in [0.0, -5.0, -5.0, -1.0, -4.5, 0.0].into_iter().enumerate() {
            r.push(&sample(i as f64, 0.0, 20.0, a));
        }
        let m = r.finish("none", None);
        assert_eq!(m.hard_brake_events, 2);
        assert_eq!(m.max_decel_mps2, 5.0);
    }

    #[test]
    fn boq_exit_and_ttc() {
        let mut r = MetricsRecorder::default();
        r.push(&sample(0.0, 0.0, 15.0, 0.0)); // ttc 100 / 10 = 10
        r.push(&sample(1.0, 60.0, 9.0, 0.0)); // ttc 40 / 4 = 10
        r.push(&sample(2.0, 90.0, 7.0, 0.0)); // ttc 10 / 2 = 5
        r.push(&sample(2.5, 99.9, 5.1, 0.0)); // closing too slowly to count
        r.push(&sample(3.0, 101.0, 6.0, 0.0));
        r.push(&sample(4.0, 201.0, 6.0, 0.0));
        let m = r.finish("step", Some(4.0));
        assert_eq!(m.min_ttc_s, Some(5.0));
        assert_eq!(m.speed_at_boq_mps, Some(6.0));
        assert_eq!(m.speed_excess_at_boq_mps, Some(1.0));
        assert_eq!(m.queue_exit_time_s, Some(4.0));
    }

    #[test]
    fn no_queue_scores_no_ttc_boq_or_exit() {
        let mut r = MetricsRecorder::default();
        for i in 0..5 {
            r.push(&MetricSample {
                boq_m: f64::INFINITY,
                foq_m: f64::INFINITY,
                ..sample(f64::from(i), f64::from(i) * 20.0, 20.0, 0.0)
            });
        }
        let m = r.finish("none", None);
        assert_eq!(
            (m.min_ttc_s, m.boq_time_s, m.queue_exit_time_s),
            (None, None, None)
        );
    }
}
