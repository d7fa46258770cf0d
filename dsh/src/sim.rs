//! A deterministic closed loop on virtual time with ideal information: the OBU learns the
//! true queue (optionally aged) as soon as the car is within the activation range, every
//! `interval_s`. This is `v2x run` until the emulated link exists.

use crate::driver::{Driver, DriverParams, SeenQueue};
use crate::metrics::{MetricSample, Metrics, MetricsRecorder};
use crate::planner::{DshParams, Guidance, Phase, Planner, QueueReport};
use crate::profile::Profile;
use crate::vehicle::{Vehicle, VehicleParams};
use crate::Activation;
use serde::{Deserialize, Serialize};

/// The real queue, as a function of time: the BOQ moves upstream at `growth_mps` from
/// `back_m` at `t = 0`, never past the FOQ; the FOQ stays put.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct QueueTruth {
    /// BOQ at t = 0 (m).
    pub back_m: f64,
    /// FOQ (m).
    pub front_m: f64,
    /// Speed in the queue (m/s).
    pub speed_mps: f64,
    /// Rate at which the BOQ moves upstream (m/s); negative shrinks the queue.
    pub growth_mps: f64,
}

impl QueueTruth {
    /// BOQ at time `t_s`.
    pub fn back_at(&self, t_s: f64) -> f64 {
        (self.back_m - self.growth_mps * t_s).min(self.front_m)
    }

    /// FOQ at time `t_s`.
    pub fn front_at(&self, _t_s: f64) -> f64 {
        self.front_m
    }
}

/// The ideal information source.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct IdealInfo {
    /// Age of the information on delivery (s): a report delivered at `t` describes the
    /// queue at `t - age_s`. 0 is fresh.
    pub age_s: f64,
    /// Interval between deliveries (s): 0.1, the 10 Hz queue broadcast.
    pub interval_s: f64,
    /// Validity of each report after generation (s).
    pub validity_s: f64,
    /// Whether reports carry the growth rate (INFLO's optional field).
    pub report_growth: bool,
}

impl Default for IdealInfo {
    fn default() -> Self {
        Self {
            age_s: 0.0,
            interval_s: 0.1,
            validity_s: 2.0,
            report_growth: true,
        }
    }
}

/// Everything a run needs.
#[derive(Debug, Clone, PartialEq)]
pub struct SimConfig {
    /// Profile to follow.
    pub profile: Profile,
    /// DSH parameters.
    pub dsh: DshParams,
    /// Vehicle parameters.
    pub vehicle: VehicleParams,
    /// Driver parameters.
    pub driver: DriverParams,
    /// Speed limit (m/s).
    pub speed_limit_mps: f64,
    /// Ego start position (m) at t = 0.
    pub start_m: f64,
    /// Ego speed at t = 0 (m/s); also the driver's set speed (capped at the limit).
    pub start_speed_mps: f64,
    /// The real queue.
    pub queue: QueueTruth,
    /// The information source.
    pub info: IdealInfo,
    /// Longest run (s).
    pub duration_s: f64,
    /// Time step (s).
    pub dt_s: f64,
    /// End of the section (m): the run stops when the car passes it.
    pub end_m: f64,
}

/// One time step of a run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Sample {
    /// Time (s).
    pub t_s: f64,
    /// Position (m).
    pub d_m: f64,
    /// Speed (m/s).
    pub v_mps: f64,
    /// Actual acceleration (m/s^2).
    pub a_mps2: f64,
    /// Jerk over the step that ended here (m/s^3).
    pub jerk_mps3: f64,
    /// Reference: the DSH advisory, or the driver's aim when the driver drives (m/s).
    pub v_ref_mps: f64,
    /// Planner phase.
    pub phase: Phase,
    /// True BOQ now (m).
    pub true_back_m: f64,
}

/// The outcome of a run.
#[derive(Debug, Clone, PartialEq)]
pub struct SimResult {
    /// One sample per step, the first at t = 0.
    pub samples: Vec<Sample>,
    /// The metrics.
    pub metrics: Metrics,
    /// The activation, if DSH activated.
    pub activation: Option<Activation>,
}

/// Runs one scenario to the end of the section or the duration, whichever comes first.
pub fn simulate(cfg: &SimConfig) -> SimResult {
    let dt = cfg.dt_s;
    let steps = (cfg.duration_s / dt).round() as u64;
    let mut vehicle = Vehicle::new(cfg.vehicle, cfg.start_m, cfg.start_speed_mps);
    let mut driver = Driver::new(cfg.driver, cfg.start_speed_mps.min(cfg.speed_limit_mps));
    let mut planner = Planner::new(cfg.profile, cfg.dsh, cfg.speed_limit_mps);
    let mut rec = MetricsRecorder::default();
    let mut samples = Vec::with_capacity(steps as usize + 1);
    let mut next_info_step: u64 = 0;
    let info_every = ((cfg.info.interval_s / dt).round() as u64).max(1);
    let mut jerk = 0.0;
    let mut travel = None;
    let mut activation_distance = None;
    for k in 0..=steps {
        let t = k as f64 * dt;
        let st = vehicle.state;
        let q = cfg.queue;
        let back_now = q.back_at(t);
        if cfg.profile != Profile::None
            && k >= next_info_step
            && back_now - st.d_m <= cfg.dsh.activation_range_m
        {
            let t_gen = t - cfg.info.age_s;
            planner.handle_report(QueueReport {
                source: 1,
                queue_id: 1,
                generated_s: t_gen,
                validity_s: cfg.info.validity_s,
                back_m: q.back_at(t_gen.max(0.0)),
                front_m: q.front_at(t_gen),
                speed_mps: q.speed_mps,
                growth_mps: cfg.info.report_growth.then_some(q.growth_mps),
            });
            next_info_step = k + info_every;
        }
        let was_active = planner.activation().is_some();
        let guidance = planner.update(t, st.d_m, st.v_mps);
        if !was_active && planner.activation().is_some() {
            activation_distance = Some(back_now - st.d_m);
        }
        let seen = SeenQueue {
            back_m: back_now,
            front_m: q.front_at(t),
            speed_mps: q.speed_mps,
        };
        let drv = driver.command(t, st.d_m, st.v_mps, Some(seen));
        let (a_cmd, v_ref) = match guidance {
            Guidance::Advisory { v_ref } => (vehicle.speed_command(v_ref), v_ref),
            Guidance::Driver => (drv.a_cmd, drv.v_des),
        };
        samples.push(Sample {
            t_s: t,
            d_m: st.d_m,
            v_mps: st.v_mps,
            a_mps2: st.a_mps2,
            jerk_mps3: jerk,
            v_ref_mps: v_ref,
            phase: planner.phase(),
            true_back_m: back_now,
        });
        rec.push(&MetricSample {
            t_s: t,
            d_m: st.d_m,
            v_mps: st.v_mps,
            a_mps2: st.a_mps2,
            jerk_mps3: jerk,
            dt_s: dt,
            boq_m: back_now,
            foq_m: q.front_at(t),
            v_q_mps: q.speed_mps,
        });
        if st.d_m >= cfg.end_m {
            travel = Some(t);
            break;
        }
        if k == steps {
            break;
        }
        jerk = vehicle.step(a_cmd, dt);
    }
    let activation = planner.activation();
    let mut metrics = rec.finish(cfg.profile.name(), travel);
    if let Some(a) = activation {
        metrics.activation_time_s = Some(a.time_s);
        metrics.activation_position_m = Some(a.position_m);
        metrics.activation_speed_mps = Some(a.speed_mps);
        metrics.activation_distance_m = activation_distance;
    }
    metrics.replans = planner.replans();
    metrics.fallbacks = planner.fallbacks();
    SimResult {
        samples,
        metrics,
        activation,
    }
}
