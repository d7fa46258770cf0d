//! Loading a scenario: TOML text, then the `--set` overrides, then the schema, then the
//! checks serde cannot make; every failure is a [`ScenarioError`] naming the key.

use std::path::{Path, PathBuf};

use crate::overrides::{apply_set, SetError};
use crate::schema::{BottleneckKind, LinkModel, Scenario, TrafficEngine};

/// At most this many background cars (a sanity bound on `traffic.vehicles`).
pub const MAX_TRAFFIC_VEHICLES: u32 = 100_000;

/// The ego vehicle's node id (the runners' `EGO_ID`), which traffic must not take.
const EGO_NODE_ID: u32 = 100;

/// Why a scenario could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// The file could not be read.
    #[error("cannot read scenario {}", path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// Something is wrong inside a scenario file.
    #[error("in {}", path.display())]
    InFile {
        /// The file.
        path: PathBuf,
        /// What.
        #[source]
        source: Box<ScenarioError>,
    },
    /// The text is not TOML.
    #[error("invalid TOML")]
    Toml(#[source] toml::de::Error),
    /// A `--set` override could not be applied.
    #[error(transparent)]
    Set(#[from] SetError),
    /// The document does not fit the schema (unknown key, wrong type, missing key).
    #[error("invalid scenario")]
    Schema(#[source] toml::de::Error),
    /// A value that must be a finite number > 0.
    #[error("{key} must be a positive number, got {value}")]
    NotPositive {
        /// The dotted key.
        key: &'static str,
        /// Its value.
        value: f64,
    },
    /// `detection = ["loops"]` without SUMO's loops to read.
    #[error(
        "rsu {0}: detection = [\"loops\"] reads SUMO's induction loops: it needs [traffic] \
         engine = \"sumo\" and traffic.loops_m"
    )]
    LoopsDetection(u32),
    /// `[uav] detection = "camera"` without SUMO's vehicles to see.
    #[error(
        "uav {0}: detection = \"camera\" sees SUMO's vehicles: it needs [traffic] engine = \"sumo\""
    )]
    CameraDetection(u32),
    /// A value that must be a finite number >= 0.
    #[error("{key} must be a non-negative number, got {value}")]
    NotNonNegative {
        /// The dotted key.
        key: &'static str,
        /// Its value.
        value: f64,
    },
    /// A speed below zero.
    #[error("{key} must not be negative, got {value}")]
    NegativeSpeed {
        /// The dotted key.
        key: &'static str,
        /// Its value.
        value: f64,
    },
    /// A value that must be finite.
    #[error("{key} must be a finite number, got {value}")]
    NotFinite {
        /// The dotted key.
        key: &'static str,
        /// Its value.
        value: f64,
    },
    /// An interval of zero.
    #[error("{key} must be positive, got 0")]
    ZeroInterval {
        /// The dotted key.
        key: &'static str,
    },
    /// The front of the queue upstream of its back.
    #[error("queue.front_m ({front_m}) must not be upstream of queue.back_m ({back_m})")]
    QueueReversed {
        /// `queue.back_m`.
        back_m: f64,
        /// `queue.front_m`.
        front_m: f64,
    },
    /// A polyline road with fewer than two points.
    #[error("road.points needs at least two points, got {0}")]
    TooFewRoadPoints(usize),
    /// Too many background cars.
    #[error("traffic.vehicles must be at most {MAX_TRAFFIC_VEHICLES}, got {0}")]
    TooManyVehicles(u32),
    /// Background-car ids past `u32::MAX`.
    #[error("traffic.id_base ({id_base}) + traffic.vehicles ({vehicles}) overflows a node id")]
    IdOverflow {
        /// `traffic.id_base`.
        id_base: u32,
        /// `traffic.vehicles`.
        vehicles: u32,
    },
    /// Two nodes (RSUs, the UAV, the ego, attackers) with the same id.
    #[error("node id {0} is used twice (rsu, uav, attacker ids and the ego's 100 must differ)")]
    DuplicateNodeId(u32),
    /// Background-car ids that include another node's.
    #[error("traffic ids {first}..{end} include node id {id}, which is taken")]
    IdTaken {
        /// First background-car id.
        first: u64,
        /// One past the last.
        end: u64,
        /// The other node's id (an RSU, the UAV or the ego vehicle).
        id: u32,
    },
    /// `[congestion]` with what it cannot work with.
    #[error("congestion.algorithm = \"j2945_1\" {0}")]
    Congestion(&'static str),
    /// A `[traffic]` key that the table's engine does not use.
    #[error("traffic.{key} applies only to traffic.engine = \"{engine}\"")]
    WrongEngine {
        /// The key, within `[traffic]`.
        key: &'static str,
        /// The engine that uses it.
        engine: &'static str,
    },
    /// A key that the bottleneck's kind needs.
    #[error("traffic.bottleneck.{key} is required for kind = \"{kind}\"")]
    MissingKey {
        /// The key, within `traffic.bottleneck`.
        key: &'static str,
        /// The kind.
        kind: &'static str,
    },
    /// A key that the bottleneck's kind does not use.
    #[error("traffic.bottleneck.{key} does not apply to kind = \"{kind}\"")]
    ExtraKey {
        /// The key, within `traffic.bottleneck`.
        key: &'static str,
        /// The kind.
        kind: &'static str,
    },
    /// A lane count that leaves no lane open, or removes none.
    #[error("traffic.bottleneck.{key} must be in [1, {max}] (fewer than traffic.lanes = {lanes}), got {value}")]
    BottleneckLanes {
        /// `lanes_after` or `lanes_closed`.
        key: &'static str,
        /// Its value.
        value: u32,
        /// traffic.lanes - 1.
        max: u32,
        /// traffic.lanes.
        lanes: u32,
    },
    /// A SUMO freeway position outside the freeway.
    #[error("{key} = {value} must lie inside the SUMO freeway [traffic.from_m, traffic.to_m] = [{from_m}, {to_m}], {margin_m} m from either end")]
    OutsideFreeway {
        /// The dotted key.
        key: String,
        /// Its value.
        value: f64,
        /// Start of the freeway.
        from_m: f64,
        /// End of the freeway.
        to_m: f64,
        /// Distance kept from its ends.
        margin_m: f64,
    },
    /// A SUMO freeway shorter than 100 m.
    #[error("traffic.to_m ({to_m}) must be at least 100 m past traffic.from_m ({from_m})")]
    FreewayTooShort {
        /// Start.
        from_m: f64,
        /// End.
        to_m: f64,
    },
    /// A SUMO step that is not a whole number of milliseconds.
    #[error("run.dt_s / traffic.sumo_step_divisor = {step_s} s must be a whole number of milliseconds (SUMO's step length)")]
    SumoStep {
        /// The SUMO step (s).
        step_s: f64,
    },
    /// `ego.engine = "sumo"` without what it needs.
    #[error("ego.engine = \"sumo\" {0}")]
    EgoSumo(String),
    /// A bad `[link]` value.
    #[error(transparent)]
    Link(#[from] v2x_radio::config::ConfigError),
    /// A numeric field outside its physical range.
    #[error(transparent)]
    OutOfRange(#[from] crate::ranges::OutOfRange),
}

impl Scenario {
    /// Parses TOML text, applying `--set` overrides first, and checks it. Builds the
    /// road geometry, so that the first position lookup costs no more than the others.
    pub fn from_toml_str(text: &str, sets: &[String]) -> Result<Self, ScenarioError> {
        let mut value: toml::Value = toml::from_str(text).map_err(ScenarioError::Toml)?;
        for s in sets {
            apply_set(&mut value, s)?;
        }
        let sc: Scenario = value.try_into().map_err(ScenarioError::Schema)?;
        sc.validate()?;
        sc.road.geometry();
        Ok(sc)
    }

    /// Reads and parses a scenario file, applying `--set` overrides.
    pub fn load(path: &Path, sets: &[String]) -> Result<Self, ScenarioError> {
        let text = std::fs::read_to_string(path).map_err(|source| ScenarioError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_toml_str(&text, sets).map_err(|e| ScenarioError::InFile {
            path: path.to_path_buf(),
            source: Box::new(e),
        })
    }

    /// Checks the values serde cannot, returning the first problem.
    pub fn validate(&self) -> Result<(), ScenarioError> {
        let positive = [
            ("road.speed_limit_mps", self.road.speed_limit_mps),
            ("run.duration_s", self.run.duration_s),
            ("run.dt_s", self.run.dt_s),
            ("dsh.activation_range_m", self.dsh.activation_range_m),
            ("dsh.step_dv_mps", self.dsh.step_dv_mps),
            ("info.interval_s", self.info.interval_s),
        ];
        for (key, value) in positive {
            if !(value.is_finite() && value > 0.0) {
                return Err(ScenarioError::NotPositive { key, value });
            }
        }
        if self.queue.front_m < self.queue.back_m {
            return Err(ScenarioError::QueueReversed {
                back_m: self.queue.back_m,
                front_m: self.queue.front_m,
            });
        }
        for (key, value) in [
            ("queue.speed_mps", self.queue.speed_mps),
            ("ego.speed_mps", self.ego.speed_mps),
        ] {
            if value < 0.0 {
                return Err(ScenarioError::NegativeSpeed { key, value });
            }
        }
        if let Some(p) = &self.road.points {
            if p.len() < 2 {
                return Err(ScenarioError::TooFewRoadPoints(p.len()));
            }
        }
        for r in &self.rsu {
            let loops = self
                .traffic
                .as_ref()
                .is_some_and(|t| t.engine == crate::TrafficEngine::Sumo && !t.loops_m.is_empty());
            if r.detection.loops && !loops {
                return Err(ScenarioError::LoopsDetection(r.id));
            }
            let v = r.queue_speed_threshold_mps;
            if !(v.is_finite() && v > 0.0) {
                return Err(ScenarioError::NotPositive {
                    key: "rsu.queue_speed_threshold_mps",
                    value: v,
                });
            }
        }
        if let Some(u) = &self.uav {
            let sumo = self
                .traffic
                .as_ref()
                .is_some_and(|t| t.engine == crate::TrafficEngine::Sumo);
            if u.detection == crate::UavDetection::Camera && !sumo {
                return Err(ScenarioError::CameraDetection(u.id));
            }
        }
        let mut seen = std::collections::BTreeSet::new();
        let nodes = self.rsu.iter().map(|r| r.id);
        let nodes = nodes.chain(self.uav.map(|u| u.id)).chain([EGO_NODE_ID]);
        for id in nodes.chain(self.attacker.iter().map(|a| a.id)) {
            if !seen.insert(id) {
                return Err(ScenarioError::DuplicateNodeId(id));
            }
        }
        if let Some(t) = &self.traffic {
            if t.vehicles > MAX_TRAFFIC_VEHICLES {
                return Err(ScenarioError::TooManyVehicles(t.vehicles));
            }
            for (key, value) in [
                ("traffic.spacing_m", t.spacing_m),
                ("traffic.speed_mps", t.speed_mps),
            ] {
                if !(value.is_finite() && value >= 0.0) {
                    return Err(ScenarioError::NotNonNegative { key, value });
                }
            }
            if !t.start_m.is_finite() {
                return Err(ScenarioError::NotFinite {
                    key: "traffic.start_m",
                    value: t.start_m,
                });
            }
            if t.tx_interval_ms == 0 {
                return Err(ScenarioError::ZeroInterval {
                    key: "traffic.tx_interval_ms",
                });
            }
            let ids = u64::from(t.id_base)..u64::from(t.id_base) + u64::from(t.vehicles);
            if ids.end > u64::from(u32::MAX) + 1 {
                return Err(ScenarioError::IdOverflow {
                    id_base: t.id_base,
                    vehicles: t.vehicles,
                });
            }
            let taken = self
                .rsu
                .iter()
                .map(|r| r.id)
                .chain(self.uav.map(|u| u.id))
                .chain(self.attacker.iter().map(|a| a.id))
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
        }
        self.link.validate()?;
        crate::ranges::check(self)?;
        self.check_congestion()?;
        self.check_sumo()?;
        self.check_sumo_ego()
    }

    /// The ego as one of SUMO's vehicles: SUMO, an emulated link, a
    /// departure on the freeway's first edge at no more than the limit,
    /// and a scored section that ends on the freeway.
    fn check_sumo_ego(&self) -> Result<(), ScenarioError> {
        if self.ego.engine != crate::EgoEngine::Sumo {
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

    /// J2945/1 reads the channel busy ratio and the density of the cars
    /// heard: it needs the channel model and cars that listen.
    fn check_congestion(&self) -> Result<(), ScenarioError> {
        if self.congestion.algorithm == crate::CongestionAlgorithm::Off {
            return Ok(());
        }
        if self.link.model != LinkModel::Channel {
            return Err(ScenarioError::Congestion(
                "needs link.model = \"channel\" (it reads the channel busy ratio)",
            ));
        }
        match &self.traffic {
            // The ego's BSMs alone.
            None => Ok(()),
            Some(t) if t.receive == crate::TrafficReceive::None => Err(ScenarioError::Congestion(
                "needs traffic.receive = \"decode\" (it counts the cars heard)",
            )),
            Some(_) => Ok(()),
        }
    }

    /// The `[traffic]` keys of each engine, and the SUMO freeway's geometry.
    fn check_sumo(&self) -> Result<(), ScenarioError> {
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
        let taken = self.rsu.iter().map(|r| r.id).chain(self.uav.map(|u| u.id));
        let taken = taken
            .chain(self.attacker.iter().map(|a| a.id))
            .chain([EGO_NODE_ID]);
        for id in taken {
            if id >= t.id_base {
                return Err(ScenarioError::IdTaken {
                    first: u64::from(t.id_base),
                    end: u64::from(u32::MAX) + 1,
                    id,
                });
            }
        }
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

#[cfg(test)]
mod tests {
    use super::*;

    const MIN: &str = r#"
name = "t"
[road]
speed_limit_mps = 25.0
[ego]
speed_mps = 25.0
[queue]
back_m = 1000.0
front_m = 1500.0
speed_mps = 5.0
[[rsu]]
id = 1
position_m = 1000.0
"#;

    fn load(sets: &[&str]) -> Result<Scenario, ScenarioError> {
        let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
        Scenario::from_toml_str(MIN, &sets)
    }

    #[test]
    fn rsu_detection_key() {
        let s = load(&[]).unwrap();
        assert!(s.rsu[0].detection.is_scripted());
        let with = |extra: &str| Scenario::from_toml_str(&format!("{MIN}{extra}"), &[]);
        let s = with("detection = [\"bsm\"]\nqueue_speed_threshold_mps = 8.0\n").unwrap();
        assert!(s.rsu[0].detection.bsm && !s.rsu[0].detection.loops);
        assert_eq!(s.rsu[0].queue_speed_threshold_mps, 8.0);
        assert!(matches!(
            with("detection = [\"loops\"]\n"),
            Err(ScenarioError::LoopsDetection(1))
        ));
        assert!(matches!(
            with("detection = [\"radar\"]\n"),
            Err(ScenarioError::Schema(_))
        ));
        assert!(matches!(
            with("queue_speed_threshold_mps = 0.0\n"),
            Err(ScenarioError::NotPositive { .. })
        ));
    }

    #[test]
    fn uav_camera_detection_key() {
        let with =
            |extra: &str| Scenario::from_toml_str(&format!("{MIN}[uav]\nid = 2\n{extra}"), &[]);
        let s = with("").unwrap();
        let u = s.uav.unwrap();
        assert!(u.detection.is_scripted());
        // 84 degrees at 100 m: 2 x 100 x tan(42 deg) = 180.08 m.
        assert!((2.0 * u.camera_half_footprint_m() - 180.08).abs() < 0.01);
        // A camera sees SUMO's vehicles: none without SUMO.
        assert!(matches!(
            with("detection = \"camera\"\n"),
            Err(ScenarioError::CameraDetection(2))
        ));
        let sumo = "detection = \"camera\"\ncamera_fov_deg = 60.0\n[traffic]\nengine = \"sumo\"\n";
        let u = with(sumo).unwrap().uav.unwrap();
        assert_eq!(u.detection, crate::UavDetection::Camera);
        assert_eq!(u.camera_fov_deg, 60.0);
        for bad in [
            "camera_fov_deg = 0.0\n",
            "camera_fov_deg = 180.0\n",
            "camera_speed_error_mps = -1.0\n",
        ] {
            let err = with(bad).unwrap_err().to_string();
            assert!(err.contains("uav.camera_"), "{bad}: {err}");
        }
    }

    #[test]
    fn minimal_scenario_gets_the_defaults() {
        let s = load(&[]).unwrap();
        assert_eq!(s.dsh.profile, dsh::Profile::SingleSigmoid);
        assert_eq!(s.dsh.activation_range_m, 1000.0);
        assert_eq!(s.link.range_m, 1000.0);
        assert_eq!(s.rsu[0].tx_interval_ms, 100);
        assert_eq!(s.end_m(), 2500.0);
        assert_eq!(
            s.road.position_at(0.0),
            crate::LatLon {
                lat: 40.0,
                lon: -83.0
            }
        );
    }

    #[test]
    fn set_overrides_by_dotted_path() {
        let s = load(&[
            "dsh.profile=step",
            "queue.growth_mps=2",
            "link.gilbert.p_good_bad = 0.1",
            "link.gilbert.p_bad_good=0.5",
            "link.gilbert.loss_good=0",
            "link.gilbert.loss_bad=1.0",
            "rsu.0.position_m=900.5",
            "dsh.delay_compensation=false",
            "run.end_m=3000",
        ])
        .unwrap();
        assert_eq!(s.dsh.profile, dsh::Profile::Step);
        assert_eq!(s.queue.growth_mps, 2.0);
        assert_eq!(s.link.gilbert.unwrap().p_good_bad, 0.1);
        assert_eq!(s.rsu[0].position_m, 900.5);
        assert!(!s.dsh.delay_compensation);
        assert_eq!(s.end_m(), 3000.0);
    }

    #[test]
    fn set_rejects_typos_and_bad_values() {
        for bad in [
            "dsh.profil=step",
            "dsh.profile=fast",
            "queue.back_m=far",
            "rsu.3.position_m=1",
            "name.x=1",
            "noequals",
            "link.loss=1.5",
            "link.lose=0.1",
            "link.model=two-ray",
        ] {
            assert!(load(&[bad]).is_err(), "{bad} accepted");
        }
    }

    #[test]
    fn each_check_has_its_error() {
        let cases: [(&[&str], &str); 12] = [
            (&["run.dt_s=0"], "run.dt_s must be a positive number, got 0"),
            (
                &["queue.front_m=900"],
                "queue.front_m (900) must not be upstream of queue.back_m (1000)",
            ),
            (
                &["ego.speed_mps=-1"],
                "ego.speed_mps must not be negative, got -1",
            ),
            (
                &["road.points=[[40.0, -83.0]]"],
                "road.points needs at least two points, got 1",
            ),
            (
                &["traffic.vehicles=100001"],
                "traffic.vehicles must be at most 100000, got 100001",
            ),
            (
                &["traffic.spacing_m=-5"],
                "traffic.spacing_m must be a non-negative number, got -5",
            ),
            (
                &["traffic.start_m=inf"],
                "traffic.start_m must be a finite number, got inf",
            ),
            (
                &["traffic.tx_interval_ms=0"],
                "traffic.tx_interval_ms must be positive, got 0",
            ),
            (
                &["traffic.vehicles=2", "traffic.id_base=4294967295"],
                "traffic.id_base (4294967295) + traffic.vehicles (2) overflows a node id",
            ),
            (
                &["traffic.vehicles=10", "traffic.id_base=95"],
                "traffic ids 95..105 include node id 100, which is taken",
            ),
            (
                &["link.loss=1.5"],
                "link.loss: 1.5 is not a probability in [0, 1]",
            ),
            (
                &["rsu.3.id=1"],
                "--set rsu.3.id: index 3 out of range (len 1)",
            ),
        ];
        for (sets, want) in cases {
            let e = load(sets).expect_err(want);
            assert_eq!(e.to_string(), want, "{sets:?}");
        }
        assert!(matches!(
            Scenario::from_toml_str("name = ", &[]),
            Err(ScenarioError::Toml(_))
        ));
        assert!(matches!(
            load(&["dsh.profil=step"]),
            Err(ScenarioError::Schema(_))
        ));
    }

    #[test]
    fn sumo_traffic_keys_are_checked_and_name_the_key() {
        let sumo = [
            "traffic.engine=\"sumo\"",
            "traffic.lanes=3",
            "traffic.demand_veh_per_h=4000",
            "traffic.to_m=3000",
            "run.dt_s=0.1",
        ];
        let with = |extra: &[&str]| {
            let mut sets: Vec<&str> = sumo.to_vec();
            sets.extend_from_slice(extra);
            load(&sets)
        };
        let drop =
            "traffic.bottleneck={ kind = \"lane_drop\", position_m = 2000.0, lanes_after = 1 }";
        let s = with(&[
            drop,
            "traffic.sumo_step_divisor=2",
            "traffic.loops_m=[1500.0]",
        ])
        .unwrap();
        let t = s.traffic.as_ref().unwrap();
        assert_eq!(t.engine, crate::TrafficEngine::Sumo);
        assert_eq!(t.bottleneck.unwrap().lanes_after, Some(1));
        assert_eq!(s.sumo_extent(), Some((0.0, 3000.0)));
        // Defaults.
        let d = load(&["traffic.engine=\"sumo\""]).unwrap();
        let t = d.traffic.as_ref().unwrap();
        assert_eq!(
            (t.lanes(), t.demand_veh_per_h(), t.sumo_step_divisor()),
            (3, 3600.0, 1)
        );
        assert_eq!(d.sumo_extent(), Some((0.0, 2500.0)));

        let cases: [(&[&str], &str); 20] = [
            (
                &["traffic.warmup_s=-5"],
                "traffic.warmup_s = -5 is outside its allowed range [0, 86400]",
            ),
            (&["ego.engine=\"sumo\"", "link.model=\"ideal\""], "ego.engine = \"sumo\" needs an emulated link (link.model other than \"ideal\"): the ideal-information loop runs without SUMO"),
            (
                &["ego.engine=\"sumo\"", drop, "ego.start_m=2000"],
                "ego.engine = \"sumo\" departs on the freeway's first edge: ego.start_m (2000) must be in [traffic.from_m, the bottleneck or traffic.to_m) = [0, 2000)",
            ),
            (
                &["ego.engine=\"sumo\"", "traffic.from_m=100"],
                "ego.engine = \"sumo\" departs on the freeway's first edge: ego.start_m (0) must be in [traffic.from_m, the bottleneck or traffic.to_m) = [100, 3000)",
            ),
            (
                &["ego.engine=\"sumo\"", "ego.speed_mps=30"],
                "ego.engine = \"sumo\" departs at most at the speed limit: ego.speed_mps (30) > road.speed_limit_mps (25)",
            ),
            (
                &["ego.engine=\"sumo\"", "run.end_m=3500"],
                "ego.engine = \"sumo\" is scored on SUMO's road: the section's end (3500) must not be past traffic.to_m (3000)",
            ),
            (&["traffic.lanes=0"], "traffic.lanes = 0 is outside its allowed range [1, 8]"),
            (
                &["traffic.dsh_share=-0.1"],
                "traffic.dsh_share = -0.1 is outside its allowed range [0, 1]",
            ),
            (
                &["traffic.id_base=1"],
                "traffic ids 1..4294967296 include node id 1, which is taken",
            ),
            (
                &["traffic.penetration=1.5"],
                "traffic.penetration = 1.5 is outside its allowed range [0, 1]",
            ),
            (
                &["traffic.demand_veh_per_h=-1"],
                "traffic.demand_veh_per_h = -1 is outside its allowed range [0, 30000]",
            ),
            (&["traffic.vehicles=5"], "traffic.vehicles applies only to traffic.engine = \"platoon\""),
            (
                &["traffic.sumo_step_divisor=3"],
                "run.dt_s / traffic.sumo_step_divisor = 0.03333333333333333 s must be a whole number of milliseconds (SUMO's step length)",
            ),
            (
                &["traffic.to_m=50"],
                "traffic.to_m (50) must be at least 100 m past traffic.from_m (0)",
            ),
            (
                &["traffic.bottleneck={ kind = \"lane_drop\", position_m = 2000.0 }"],
                "traffic.bottleneck.lanes_after is required for kind = \"lane_drop\"",
            ),
            (
                &["traffic.bottleneck={ kind = \"lane_drop\", position_m = 2000.0, lanes_after = 3 }"],
                "traffic.bottleneck.lanes_after must be in [1, 2] (fewer than traffic.lanes = 3), got 3",
            ),
            (
                &["traffic.bottleneck={ kind = \"incident\", position_m = 2000.0, lanes_closed = 1, lanes_after = 1 }"],
                "traffic.bottleneck.lanes_after does not apply to kind = \"incident\"",
            ),
            (
                &["traffic.bottleneck={ kind = \"incident\", position_m = 2900.0, lanes_closed = 1 }"],
                "traffic.bottleneck.position_m + length_m = 3000 must lie inside the SUMO freeway [traffic.from_m, traffic.to_m] = [0, 3000], 50 m from either end",
            ),
            (
                &["traffic.loops_m=[3500.0]"],
                "traffic.loops_m.0 = 3500 must lie inside the SUMO freeway [traffic.from_m, traffic.to_m] = [0, 3000], 1 m from either end",
            ),
            (
                &["traffic.bottleneck={ kind = \"incident\", position_m = 2000.0, lanes_closed = 1, start_s = -1.0 }"],
                "traffic.bottleneck.start_s = -1 is outside its allowed range [0, 86400]",
            ),
        ];
        for (extra, want) in cases {
            let e = with(extra).expect_err(want);
            assert_eq!(e.to_string(), want, "{extra:?}");
        }
        let ego = with(&["ego.engine=\"sumo\"", "traffic.warmup_s=60"]).unwrap();
        assert_eq!(ego.ego.engine, crate::EgoEngine::Sumo);
        assert_eq!(ego.traffic.as_ref().unwrap().warmup_s(), 60.0);
        assert_eq!(
            load(&["ego.engine=\"sumo\""]).unwrap_err().to_string(),
            "ego.engine = \"sumo\" needs [traffic] engine = \"sumo\""
        );
        // SUMO keys without the SUMO engine.
        let e = load(&["traffic.lanes=2"]).unwrap_err();
        assert_eq!(
            e.to_string(),
            "traffic.lanes applies only to traffic.engine = \"sumo\""
        );
        let e = load(&["traffic.dsh_share=0.5"]).unwrap_err();
        assert_eq!(
            e.to_string(),
            "traffic.dsh_share applies only to traffic.engine = \"sumo\""
        );
        assert!(matches!(
            load(&["traffic.engine=\"vissim\""]),
            Err(ScenarioError::Schema(_))
        ));
    }

    #[test]
    fn load_names_the_file() {
        let missing = Path::new("no/such/scenario.toml");
        let e = Scenario::load(missing, &[]).unwrap_err();
        assert!(matches!(e, ScenarioError::Read { .. }), "{e:?}");
        assert_eq!(e.to_string(), "cannot read scenario no/such/scenario.toml");

        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/quick.toml");
        let e = Scenario::load(&path, &["run.dt_s=-1".into()]).unwrap_err();
        let ScenarioError::InFile { path: p, source } = &e else {
            panic!("{e:?}");
        };
        assert_eq!(p, &path);
        assert!(matches!(
            **source,
            ScenarioError::NotPositive {
                key: "run.dt_s",
                ..
            }
        ));
        // Through anyhow, the chain reads as before.
        let chain = format!("{:#}", anyhow::Error::from(e));
        assert!(
            chain.ends_with(": run.dt_s must be a positive number, got -1"),
            "{chain}"
        );
    }

    #[test]
    fn congestion_control_needs_the_channel_and_cars_that_listen() {
        let cars = "traffic.vehicles=10";
        let ok = load(&[
            cars,
            "link.model=\"channel\"",
            "congestion.algorithm=\"j2945_1\"",
        ])
        .unwrap();
        assert_eq!(ok.congestion.algorithm, crate::CongestionAlgorithm::J2945_1);
        assert_eq!(
            load(&[]).unwrap().congestion.algorithm,
            crate::CongestionAlgorithm::Off
        );
        for (sets, needs) in [
            (vec![cars], "link.model"),
            (
                vec![cars, "link.model=\"channel\"", "traffic.receive=\"none\""],
                "traffic.receive",
            ),
        ] {
            let mut sets = sets;
            sets.push("congestion.algorithm=\"j2945_1\"");
            let e = load(&sets).unwrap_err().to_string();
            assert!(e.contains(needs), "{sets:?}: {e}");
        }
        assert!(load(&["congestion.algorithm=\"dcc\""]).is_err());
        // Without cars it runs the ego's BSMs alone.
        assert!(load(&["link.model=\"channel\"", "congestion.algorithm=\"j2945_1\""]).is_ok());
    }
}
