//! Loading a scenario: TOML text, then the `--set` overrides, then the schema, then the
//! checks serde cannot make; every failure is a [`ScenarioError`] naming the key.

mod error;
mod ids;
mod sumo;

use std::path::Path;

use crate::overrides::apply_set;
use crate::ranges::{self, Range};
use crate::schema::{CongestionAlgorithm, LinkModel, Scenario, TrafficReceive, UavDetection};

pub use crate::ranges::MAX_TRAFFIC_VEHICLES;
pub use error::ScenarioError;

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
        for (key, value) in [
            ("road.speed_limit_mps", self.road.speed_limit_mps),
            ("run.duration_s", self.run.duration_s),
            ("run.dt_s", self.run.dt_s),
            ("dsh.activation_range_m", self.dsh.activation_range_m),
            ("dsh.step_dv_mps", self.dsh.step_dv_mps),
            ("info.interval_s", self.info.interval_s),
        ] {
            positive(key, value)?;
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
            let loops = self.sumo_traffic().is_some_and(|t| !t.loops_m.is_empty());
            if r.detection.loops && !loops {
                return Err(ScenarioError::LoopsDetection(r.id));
            }
            positive("rsu.queue_speed_threshold_mps", r.queue_speed_threshold_mps)?;
        }
        if let Some(u) = &self.uav {
            if u.detection == UavDetection::Camera && self.sumo_traffic().is_none() {
                return Err(ScenarioError::CameraDetection(u.id));
            }
        }
        ids::check_unique(self)?;
        if let Some(t) = &self.traffic {
            if t.vehicles > MAX_TRAFFIC_VEHICLES {
                return Err(ScenarioError::TooManyVehicles(t.vehicles));
            }
            for (key, value) in [
                ("traffic.spacing_m", t.spacing_m),
                ("traffic.speed_mps", t.speed_mps),
            ] {
                if !Range::NON_NEGATIVE.contains(value) {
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
            ids::check_free(self, ids)?;
        }
        self.link.validate()?;
        ranges::check(self)?;
        self.check_usable()?;
        self.check_congestion()?;
        self.check_sumo()?;
        self.check_sumo_ego()
    }

    /// Values in range that make a run that cannot work (issue 28): a road
    /// of no length, an end the ego has passed at its start, a scripted queue
    /// whose every report the agent refuses as implausible (its speed over
    /// the limit by more than 1 m/s, its growth faster than the limit:
    /// `obu_agent::validate`).
    fn check_usable(&self) -> Result<(), ScenarioError> {
        let unusable = |key, value, problem: String| {
            Err(ScenarioError::Unusable {
                key,
                value,
                problem,
            })
        };
        if self.road.points.is_some() {
            let len = self.road.geometry().segments_length_m();
            if len < 1.0 {
                return unusable(
                    "road.points",
                    len,
                    "the road is shorter than 1 m (its points coincide)".into(),
                );
            }
        }
        if let Some(end) = self.run.end_m {
            if end <= self.ego.start_m {
                return unusable(
                    "run.end_m",
                    end,
                    format!(
                        "not past ego.start_m ({}): the run would end before the ego drives",
                        self.ego.start_m
                    ),
                );
            }
        }
        let v_lim = self.road.speed_limit_mps;
        if self.queue.speed_mps > v_lim + 1.0 {
            return unusable(
                "queue.speed_mps",
                self.queue.speed_mps,
                format!("over road.speed_limit_mps ({v_lim}) + 1 m/s: the agent refuses every such report as implausible"),
            );
        }
        let g = self.queue.growth_mps;
        if g.abs() > v_lim {
            return unusable(
                "queue.growth_mps",
                g,
                format!("faster than road.speed_limit_mps ({v_lim}): the agent refuses every such report as implausible"),
            );
        }
        Ok(())
    }

    /// J2945/1 reads the channel busy ratio and the density of the cars
    /// heard: it needs the channel model and cars that listen.
    fn check_congestion(&self) -> Result<(), ScenarioError> {
        if self.congestion.algorithm == CongestionAlgorithm::Off {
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
            Some(t) if t.receive == TrafficReceive::None => Err(ScenarioError::Congestion(
                "needs traffic.receive = \"decode\" (it counts the cars heard)",
            )),
            Some(_) => Ok(()),
        }
    }
}

/// `value` must be a finite number > 0.
fn positive(key: &'static str, value: f64) -> Result<(), ScenarioError> {
    if Range::POSITIVE.contains(value) {
        Ok(())
    } else {
        Err(ScenarioError::NotPositive { key, value })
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
            CongestionAlgorithm::Off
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
