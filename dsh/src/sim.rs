//! A deterministic closed loop on virtual time with ideal information: the OBU learns the
//! true queue (optionally aged) as soon as the car is within the activation range, every
//! `interval_s`. This is what `v2x run` and `v2x sweep` run for `link.model = "ideal"`
//! (`v2x_sim::run_profile`); the emulated link replaces it otherwise.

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

/// The ego vehicle's closed loop, one control step at a time: planner, driver, vehicle
/// and metrics. [`simulate`] drives it with ideal information; the OBU agent drives the
/// same loop with the reports it decodes from the link.
#[derive(Debug, Clone)]
pub struct EgoLoop {
    profile: Profile,
    activation_range_m: f64,
    dt_s: f64,
    vehicle: Vehicle,
    driver: Driver,
    planner: Planner,
    rec: MetricsRecorder,
    jerk: f64,
    activation_distance: Option<f64>,
}

impl EgoLoop {
    /// A car at the configuration's start position and speed.
    pub fn new(cfg: &SimConfig) -> Self {
        EgoLoop {
            profile: cfg.profile,
            activation_range_m: cfg.dsh.activation_range_m,
            dt_s: cfg.dt_s,
            vehicle: Vehicle::new(cfg.vehicle, cfg.start_m, cfg.start_speed_mps),
            driver: Driver::new(cfg.driver, cfg.start_speed_mps.min(cfg.speed_limit_mps)),
            planner: Planner::new(cfg.profile, cfg.dsh, cfg.speed_limit_mps),
            rec: MetricsRecorder::default(),
            jerk: 0.0,
            activation_distance: None,
        }
    }

    /// Hands a received queue report to the planner (DSH uses only what it receives).
    pub fn handle_report(&mut self, report: QueueReport) {
        self.planner.handle_report(report);
    }

    /// The car now.
    pub fn state(&self) -> crate::VehicleState {
        self.vehicle.state
    }

    /// The planner (phase, activation, counters).
    pub fn planner(&self) -> &Planner {
        &self.planner
    }

    /// The activation range (m).
    pub fn activation_range_m(&self) -> f64 {
        self.activation_range_m
    }

    /// One control step at time `t_s`: plans, records the sample and the metrics at
    /// `t_s`, then advances the vehicle by `dt`. `truth` (the real queue) is used only
    /// for the driver's own sight of the queue and for scoring.
    pub fn step(&mut self, t_s: f64, truth: &QueueTruth) -> Sample {
        let st = self.vehicle.state;
        let back_now = truth.back_at(t_s);
        let was_active = self.planner.activation().is_some();
        let guidance = self.planner.update(t_s, st.d_m, st.v_mps);
        if !was_active && self.planner.activation().is_some() {
            self.activation_distance = Some(back_now - st.d_m);
        }
        let seen = SeenQueue {
            back_m: back_now,
            front_m: truth.front_at(t_s),
            speed_mps: truth.speed_mps,
        };
        let drv = self.driver.command(t_s, st.d_m, st.v_mps, Some(seen));
        let (a_cmd, v_ref) = match guidance {
            Guidance::Advisory { v_ref } => (self.vehicle.speed_command(v_ref), v_ref),
            Guidance::Driver => (drv.a_cmd, drv.v_des),
        };
        let sample = self.record(
            t_s,
            st,
            v_ref,
            (back_now, truth.front_at(t_s), truth.speed_mps),
        );
        self.jerk = self.vehicle.step(a_cmd, self.dt_s);
        sample
    }

    /// The sample of state `st` at `t_s` with reference `v_ref`, its metrics
    /// recorded against the true queue's (back, front, speed).
    fn record(
        &mut self,
        t_s: f64,
        st: crate::VehicleState,
        v_ref: f64,
        (back_m, front_m, v_q_mps): (f64, f64, f64),
    ) -> Sample {
        self.rec.push(&MetricSample {
            t_s,
            d_m: st.d_m,
            v_mps: st.v_mps,
            a_mps2: st.a_mps2,
            jerk_mps3: self.jerk,
            dt_s: self.dt_s,
            boq_m: back_m,
            foq_m: front_m,
            v_q_mps,
        });
        Sample {
            t_s,
            d_m: st.d_m,
            v_mps: st.v_mps,
            a_mps2: st.a_mps2,
            jerk_mps3: self.jerk,
            v_ref_mps: v_ref,
            phase: self.planner.phase(),
            true_back_m: back_m,
        }
    }

    /// One control step at time `t_s` of a car that a traffic simulation
    /// drives (the ego as one of SUMO's vehicles, issue 18): its state `st`
    /// comes from the simulation, the planner plans from it, and the
    /// sample and metrics are recorded at `t_s` against `truth`, the
    /// simulation's own queue (`None`: it has none now). The vehicle model
    /// and the driver are not used: the simulation's car-following drives,
    /// and the guidance returned is for it ([`crate::Follower`]). Jerk is
    /// the change of `st.a_mps2` since the last step over `dt`; the
    /// sample's reference speed is the advisory, or `st.v_mps` while the
    /// simulation drives.
    pub fn step_driven(
        &mut self,
        t_s: f64,
        st: crate::VehicleState,
        truth: Option<&QueueTruth>,
    ) -> (Sample, Guidance) {
        self.jerk = if self.rec.is_empty() {
            0.0
        } else {
            (st.a_mps2 - self.vehicle.state.a_mps2) / self.dt_s
        };
        self.vehicle.state = st;
        let (back, front, v_q) = truth.map_or((f64::INFINITY, f64::INFINITY, 0.0), |q| {
            (q.back_at(t_s), q.front_at(t_s), q.speed_mps)
        });
        let was_active = self.planner.activation().is_some();
        let guidance = self.planner.update(t_s, st.d_m, st.v_mps);
        if !was_active && self.planner.activation().is_some() {
            self.activation_distance = back.is_finite().then_some(back - st.d_m);
        }
        let v_ref = match guidance {
            Guidance::Advisory { v_ref } => v_ref,
            Guidance::Driver => st.v_mps,
        };
        let sample = self.record(t_s, st, v_ref, (back, front, v_q));
        (sample, guidance)
    }

    /// The metrics of the run; `travel_time_s` is when the car passed the section's end.
    pub fn finish(&self, travel_time_s: Option<f64>) -> (Metrics, Option<Activation>) {
        let activation = self.planner.activation();
        let mut metrics = self.rec.finish(self.profile.name(), travel_time_s);
        if let Some(a) = activation {
            metrics.activation_time_s = Some(a.time_s);
            metrics.activation_position_m = Some(a.position_m);
            metrics.activation_speed_mps = Some(a.speed_mps);
            metrics.activation_distance_m = self.activation_distance;
        }
        metrics.replans = self.planner.replans();
        metrics.fallbacks = self.planner.fallbacks();
        (metrics, activation)
    }
}

/// Runs one scenario to the end of the section or the duration, whichever comes first.
pub fn simulate(cfg: &SimConfig) -> SimResult {
    let dt = cfg.dt_s;
    let steps = (cfg.duration_s / dt).round() as u64;
    let mut ego = EgoLoop::new(cfg);
    let mut samples = Vec::with_capacity(steps as usize + 1);
    let mut next_info_step: u64 = 0;
    let info_every = ((cfg.info.interval_s / dt).round() as u64).max(1);
    let mut travel = None;
    let q = cfg.queue;
    for k in 0..=steps {
        let t = k as f64 * dt;
        let d = ego.state().d_m;
        if cfg.profile != Profile::None
            && k >= next_info_step
            && q.back_at(t) - d <= cfg.dsh.activation_range_m
        {
            let t_gen = t - cfg.info.age_s;
            ego.handle_report(QueueReport {
                source: 1,
                principal: 1,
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
        let sample = ego.step(t, &q);
        samples.push(sample);
        if sample.d_m >= cfg.end_m {
            travel = Some(t);
            break;
        }
    }
    let (metrics, activation) = ego.finish(travel);
    SimResult {
        samples,
        metrics,
        activation,
    }
}
