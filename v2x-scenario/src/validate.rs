//! Loading a scenario: TOML text, then the `--set` overrides, then the schema, then the
//! checks serde cannot make; every failure is a [`ScenarioError`] naming the key.

use std::path::{Path, PathBuf};

use crate::overrides::{apply_set, SetError};
use crate::schema::Scenario;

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
    /// A bad `[link]` value.
    #[error(transparent)]
    Link(#[from] v2x_link::config::ConfigError),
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
}
