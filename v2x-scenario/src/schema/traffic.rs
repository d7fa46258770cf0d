//! `[traffic]` (background vehicles, a platoon or SUMO's) and `[congestion]`, the
//! congestion control of their BSMs.

use serde::{Deserialize, Serialize};

/// `[congestion]`: how the `[traffic]` cars adapt their BSMs to the
/// channel load.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Congestion {
    /// The algorithm.
    pub algorithm: CongestionAlgorithm,
}

impl Congestion {
    pub(super) fn is_off(&self) -> bool {
        self.algorithm == CongestionAlgorithm::Off
    }
}

/// A congestion-control algorithm.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum CongestionAlgorithm {
    /// Every car sends at `traffic.tx_interval_ms` with `link.tx_power_dbm`.
    #[default]
    #[serde(rename = "off")]
    Off,
    /// SAE J2945/1 (2016) section 6.3.8: inter-transmit time from the
    /// vehicle density, radiated power from the channel busy percentage
    /// (`obu_agent::congestion`).
    #[serde(rename = "j2945_1")]
    J2945_1,
}

/// The `[traffic]` table: background vehicles.
///
/// With `engine = "platoon"` (the default) each is a constant-speed car
/// broadcasting BSMs (SAE J2945/1: 10 Hz), for load and scale runs. Car `k`
/// (0-based) has node id `id_base + k` and starts at
/// `start_m - k * spacing_m` along the road, so they form a platoon led by
/// car 0. They take part in the link like any node; they run no DSH.
///
/// With `engine = "sumo"` the traffic comes from SUMO (issue 18,
/// `v2x-traci`): a straight freeway of `lanes` lanes from `from_m` to
/// `to_m` along the road, fed with `demand_veh_per_h`, with an optional
/// `bottleneck` where a queue forms by itself; SUMO steps in lockstep with
/// the run's clock (`sumo_step_divisor` SUMO steps per `run.dt_s`) with
/// `run.seed` as its seed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Traffic {
    /// Where the vehicles come from.
    #[serde(skip_serializing_if = "TrafficEngine::is_platoon")]
    pub engine: TrafficEngine,
    /// How many cars (platoon).
    pub vehicles: u32,
    /// Gap between consecutive cars along the road (m) (platoon).
    pub spacing_m: f64,
    /// Their constant speed (m/s) (platoon).
    pub speed_mps: f64,
    /// Along-road position of the leading car at t = 0 (m) (platoon).
    pub start_m: f64,
    /// Node id (and TemporaryID) of the leading car; the others count up.
    pub id_base: u32,
    /// BSM period (ms).
    pub tx_interval_ms: u64,
    /// What the cars do with what they hear.
    #[serde(skip_serializing_if = "TrafficReceive::is_decode")]
    pub receive: TrafficReceive,
    /// Each BSM goes out this much (ms) before or after its period's end,
    /// uniformly at random (seeded per car), so the cars' phases drift as
    /// real OBUs' do; 0 (default) keeps them on a fixed grid.
    #[serde(skip_serializing_if = "is_zero")]
    pub tx_jitter_ms: f64,
    /// SUMO: lanes of the freeway upstream of the bottleneck.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub lanes: Option<u32>,
    /// SUMO: vehicles per hour entering at `from_m`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub demand_veh_per_h: Option<f64>,
    /// SUMO: where the freeway starts along the road (m); default 0.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub from_m: Option<f64>,
    /// SUMO: where it ends (m); default the end of the scored section
    /// (`run.end_m`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub to_m: Option<f64>,
    /// SUMO: the bottleneck, if any.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub bottleneck: Option<Bottleneck>,
    /// SUMO: SUMO steps per scenario step (SUMO's step length is
    /// `run.dt_s / sumo_step_divisor`, a whole number of milliseconds).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sumo_step_divisor: Option<u32>,
    /// SUMO: induction loops (one per lane) at these along-road positions (m).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub loops_m: Vec<f64>,
    /// SUMO: the share of SUMO's vehicles that are connected (broadcast
    /// BSMs through the emulated link), [0, 1]; default 1.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub penetration: Option<f64>,
    /// SUMO: the share of the connected vehicles that run DSH, [0, 1];
    /// default 0. Each hears the RSU's and the UAV's queue messages, plans
    /// with the ego's profile and parameters, and follows the advisory
    /// through TraCI's `setSpeed` (back to SUMO's car-following when no
    /// plan holds).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub dsh_share: Option<f64>,
    /// SUMO: the fixed upstream point of `metrics.json`'s `traffic` section
    /// (when SUMO's back of queue first reaches it); default 500 m upstream
    /// of the bottleneck (or of `to_m` without one).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub boq_reference_m: Option<f64>,
    /// SUMO: seconds SUMO runs before the scenario's t = 0 (rounded to
    /// whole steps), so that the queue has formed when the run starts;
    /// default 0. Scenario times (`bottleneck.start_s`, the ego's departure)
    /// stay on the scenario's clock.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub warmup_s: Option<f64>,
}

/// What `[traffic]`'s cars do with the frames around them.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TrafficReceive {
    /// Every frame the link delivers is decoded and counted, as a real OBU
    /// would (the cost grows with the square of the cars in range).
    #[default]
    Decode,
    /// The cars need nothing from others (no DSH, no display): the link
    /// delivers them nothing and they decode nothing. They still transmit
    /// and, on `link.model = "channel"`, still sense the channel (their
    /// carrier sense, collisions and channel busy ratio are unchanged).
    /// SUMO vehicles that run DSH (`dsh_share`) still receive and decode.
    None,
}

fn is_zero(x: &f64) -> bool {
    *x == 0.0
}

impl TrafficReceive {
    fn is_decode(&self) -> bool {
        *self == TrafficReceive::Decode
    }
}

/// Where `[traffic]`'s vehicles come from.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TrafficEngine {
    /// The constant-speed platoon.
    #[default]
    Platoon,
    /// SUMO, over TraCI.
    Sumo,
}

impl TrafficEngine {
    fn is_platoon(&self) -> bool {
        *self == TrafficEngine::Platoon
    }
}

/// A SUMO freeway's bottleneck, where the queue forms.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Bottleneck {
    /// Lane drop (fewer lanes from `position_m` on) or incident (lanes
    /// closed over `length_m` from `position_m`, from `start_s` on).
    pub kind: BottleneckKind,
    /// Along-road position (m).
    pub position_m: f64,
    /// Lane drop: lanes downstream of `position_m`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lanes_after: Option<u32>,
    /// Incident: lanes closed (the rightmost ones).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lanes_closed: Option<u32>,
    /// Incident: length of the closed stretch (m); default 100.
    #[serde(default = "default_incident_length")]
    pub length_m: f64,
    /// Incident: scenario time the lanes close (s); default 0.
    #[serde(default)]
    pub start_s: f64,
}

fn default_incident_length() -> f64 {
    100.0
}

/// The kind of a [`Bottleneck`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BottleneckKind {
    /// An edge with fewer lanes after the position.
    LaneDrop,
    /// Lanes closed through TraCI at a time.
    Incident,
}

impl Traffic {
    /// The SUMO freeway's lanes (default 3).
    pub fn lanes(&self) -> u32 {
        self.lanes.unwrap_or(3)
    }

    /// The SUMO demand (veh/h, default 3600).
    pub fn demand_veh_per_h(&self) -> f64 {
        self.demand_veh_per_h.unwrap_or(3600.0)
    }

    /// The share of SUMO vehicles that broadcast BSMs (default 1).
    pub fn penetration(&self) -> f64 {
        self.penetration.unwrap_or(1.0)
    }

    /// The share of connected SUMO vehicles that run DSH (default 0).
    pub fn dsh_share(&self) -> f64 {
        self.dsh_share.unwrap_or(0.0)
    }

    /// SUMO's warm-up before t = 0 (s, default 0).
    pub fn warmup_s(&self) -> f64 {
        self.warmup_s.unwrap_or(0.0)
    }

    /// SUMO steps per scenario step (default 1).
    pub fn sumo_step_divisor(&self) -> u32 {
        self.sumo_step_divisor.unwrap_or(1)
    }
}

impl Default for Traffic {
    fn default() -> Self {
        Traffic {
            engine: TrafficEngine::Platoon,
            vehicles: 0,
            spacing_m: 10.0,
            speed_mps: 20.0,
            start_m: 0.0,
            id_base: 1000,
            tx_interval_ms: 100,
            receive: TrafficReceive::Decode,
            tx_jitter_ms: 0.0,
            lanes: None,
            demand_veh_per_h: None,
            from_m: None,
            to_m: None,
            bottleneck: None,
            sumo_step_divisor: None,
            loops_m: Vec::new(),
            penetration: None,
            dsh_share: None,
            boq_reference_m: None,
            warmup_s: None,
        }
    }
}
