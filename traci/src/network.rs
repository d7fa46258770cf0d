//! The SUMO inputs generated from a scenario's `[traffic]` table (engine =
//! "sumo"): a straight freeway along the x axis whose x coordinate is the
//! scenario's along-road distance `d` (nodes at `y = 0`, netconvert told not
//! to shift them), split into edges at the bottleneck; a flow of
//! `vehsPerHour`; induction loops; and a `.sumocfg` with the step length,
//! seed, begin and end. Plain XML written by hand, the network built by
//! Debian's `netconvert`.

use std::fmt::Write as _;
use std::io;
use std::path::{Path, PathBuf};
use std::process::Command;

use v2x_scenario::{Bottleneck, BottleneckKind, Scenario, TrafficEngine};

/// The vehicle class the generated flow uses (and an incident disallows).
pub const VEHICLE_CLASS: &str = "passenger";

/// SUMO's id of the ego vehicle (`ego.engine = "sumo"`); the flow's are
/// `f.<n>`.
pub const EGO_VEHICLE_ID: &str = "ego";

/// The generated vehicle type's length plus the gap it keeps standing (m):
/// a follower's front stops this far behind a queued vehicle's front.
pub const VEHICLE_SPACING_M: f64 = 7.5;

/// The ego vehicle's departure (`ego.engine = "sumo"`), at the scenario's
/// t = 0.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EgoDeparture {
    /// Along the road (m), on the first edge.
    pub along_m: f64,
    /// Speed (m/s).
    pub speed_mps: f64,
}

/// The freeway of one run, in the scenario's units.
#[derive(Debug, Clone, PartialEq)]
pub struct Freeway {
    /// Start along the road (m).
    pub from_m: f64,
    /// End (m).
    pub to_m: f64,
    /// Lanes upstream of the bottleneck.
    pub lanes: u32,
    /// Speed limit (m/s), every lane.
    pub speed_mps: f64,
    /// Vehicles per hour entering at `from_m`.
    pub demand_veh_per_h: f64,
    /// The bottleneck.
    pub bottleneck: Option<Bottleneck>,
    /// Induction loops along the road (m), one per lane each.
    pub loops_m: Vec<f64>,
    /// The scenario step (s).
    pub dt_s: f64,
    /// SUMO steps per scenario step.
    pub divisor: u32,
    /// SUMO's end time (s).
    pub end_s: f64,
    /// SUMO's `--seed`.
    pub seed: u32,
    /// SUMO seconds before the scenario's t = 0 (`traffic.warmup_s`).
    pub warmup_s: f64,
    /// The ego vehicle, when SUMO drives it.
    pub ego: Option<EgoDeparture>,
}

/// One edge of the freeway.
#[derive(Debug, Clone, PartialEq)]
pub struct Segment {
    /// Edge id (`e0`, `e1`, ...); its lanes are `<id>_<index>`, 0 the rightmost.
    pub id: String,
    /// Start along the road (m).
    pub from_m: f64,
    /// End (m).
    pub to_m: f64,
    /// Lanes.
    pub lanes: u32,
}

/// An induction loop the freeway carries.
#[derive(Debug, Clone, PartialEq)]
pub struct LoopSite {
    /// Its id (`loop_<k>_<lane>`).
    pub id: String,
    /// Along the road (m).
    pub position_m: f64,
    /// Lane index.
    pub lane: u32,
}

/// The files written for a run.
#[derive(Debug, Clone, PartialEq)]
pub struct SumoFiles {
    /// The folder.
    pub dir: PathBuf,
    /// `traffic.sumocfg`.
    pub config: PathBuf,
    /// `traffic.net.xml` (from netconvert).
    pub net: PathBuf,
}

/// Why the inputs could not be made.
#[derive(Debug, thiserror::Error)]
pub enum NetworkError {
    /// A file could not be written.
    #[error("cannot write {}", path.display())]
    Write {
        /// The file.
        path: PathBuf,
        /// Why.
        #[source]
        source: io::Error,
    },
    /// netconvert could not be started.
    #[error("cannot run netconvert (Debian's sumo package; .ci/run installs it)")]
    Spawn(#[source] io::Error),
    /// netconvert failed.
    #[error("netconvert failed ({status}): {log}")]
    Netconvert {
        /// Its exit status.
        status: std::process::ExitStatus,
        /// The end of what it printed.
        log: String,
    },
}

impl Freeway {
    /// The freeway of `scenario`'s `[traffic]` table, if its engine is SUMO.
    pub fn from_scenario(scenario: &Scenario) -> Option<Self> {
        let t = scenario.traffic.as_ref()?;
        if t.engine != TrafficEngine::Sumo {
            return None;
        }
        let (from_m, to_m) = scenario.sumo_extent()?;
        Some(Freeway {
            from_m,
            to_m,
            lanes: t.lanes(),
            speed_mps: scenario.road.speed_limit_mps,
            demand_veh_per_h: t.demand_veh_per_h(),
            bottleneck: t.bottleneck,
            loops_m: t.loops_m.clone(),
            dt_s: scenario.run.dt_s,
            divisor: t.sumo_step_divisor(),
            // A margin past the run's end, so that SUMO is never the first to stop.
            end_s: t.warmup_s() + scenario.run.duration_s + 1.0,
            seed: (scenario.run.seed % (1 << 31)) as u32,
            warmup_s: t.warmup_s(),
            ego: (scenario.ego.engine == v2x_scenario::EgoEngine::Sumo).then_some(EgoDeparture {
                along_m: scenario.ego.start_m,
                speed_mps: scenario.ego.speed_mps,
            }),
        })
    }

    /// SUMO's step length in whole milliseconds.
    pub fn step_ms(&self) -> u64 {
        (self.dt_s * 1000.0 / f64::from(self.divisor.max(1))).round() as u64
    }

    /// Scenario steps SUMO runs before t = 0: `warmup_s` in whole steps.
    pub fn warmup_steps(&self) -> u64 {
        (self.warmup_s / self.dt_s).round() as u64
    }

    /// SUMO's time at the scenario's t = 0 (s).
    pub fn sumo_t0_s(&self) -> f64 {
        self.warmup_steps() as f64 * self.dt_s
    }

    /// The edges, upstream first.
    pub fn segments(&self) -> Vec<Segment> {
        let seg = |k: usize, from_m: f64, to_m: f64, lanes: u32| Segment {
            id: format!("e{k}"),
            from_m,
            to_m,
            lanes,
        };
        match &self.bottleneck {
            None => vec![seg(0, self.from_m, self.to_m, self.lanes)],
            Some(b) => match b.kind {
                BottleneckKind::LaneDrop => vec![
                    seg(0, self.from_m, b.position_m, self.lanes),
                    seg(
                        1,
                        b.position_m,
                        self.to_m,
                        b.lanes_after.unwrap_or(self.lanes),
                    ),
                ],
                BottleneckKind::Incident => vec![
                    seg(0, self.from_m, b.position_m, self.lanes),
                    seg(1, b.position_m, b.position_m + b.length_m, self.lanes),
                    seg(2, b.position_m + b.length_m, self.to_m, self.lanes),
                ],
            },
        }
    }

    /// The lanes an incident closes, and when (SUMO's time, s); none for a
    /// lane drop.
    pub fn incident(&self) -> Option<(f64, Vec<String>)> {
        let b = self.bottleneck.as_ref()?;
        (b.kind == BottleneckKind::Incident).then(|| {
            let lanes = (0..b.lanes_closed.unwrap_or(0)).map(|i| format!("e1_{i}"));
            (self.sumo_t0_s() + b.start_s, lanes.collect())
        })
    }

    /// The induction loops: for each position, one per lane of the edge there.
    pub fn loop_sites(&self) -> Vec<LoopSite> {
        let segments = self.segments();
        let mut sites = Vec::new();
        for (k, &x) in self.loops_m.iter().enumerate() {
            let Some(seg) = segments.iter().find(|s| x >= s.from_m && x < s.to_m) else {
                continue;
            };
            for lane in 0..seg.lanes {
                sites.push(LoopSite {
                    id: format!("loop_{k}_{lane}"),
                    position_m: x,
                    lane,
                });
            }
        }
        sites
    }

    fn nodes_xml(&self) -> String {
        let segments = self.segments();
        let mut s = String::from("<nodes>\n");
        let xs = segments.iter().map(|g| g.from_m).chain([self.to_m]);
        for (k, x) in xs.enumerate() {
            let _ = writeln!(s, r#"    <node id="n{k}" x="{x:.3}" y="0.000"/>"#);
        }
        s + "</nodes>\n"
    }

    fn edges_xml(&self) -> String {
        let mut s = String::from("<edges>\n");
        for (k, g) in self.segments().iter().enumerate() {
            let _ = writeln!(
                s,
                r#"    <edge id="{}" from="n{k}" to="n{}" numLanes="{}" speed="{:.3}" priority="1"/>"#,
                g.id,
                k + 1,
                g.lanes,
                self.speed_mps
            );
        }
        s + "</edges>\n"
    }

    fn routes_xml(&self) -> String {
        let edges: Vec<String> = self.segments().into_iter().map(|g| g.id).collect();
        let mut s = String::from("<routes>\n");
        let _ = writeln!(
            s,
            r#"    <vType id="car" vClass="{VEHICLE_CLASS}" length="5.0" minGap="2.5" accel="2.6" decel="4.5" sigma="0.5"/>"#
        );
        let _ = writeln!(
            s,
            r#"    <route id="freeway" edges="{}"/>"#,
            edges.join(" ")
        );
        if self.demand_veh_per_h > 0.0 {
            let _ = writeln!(
                s,
                r#"    <flow id="f" type="car" route="freeway" begin="0" end="{:.3}" vehsPerHour="{:.3}" departLane="free" departSpeed="max"/>"#,
                self.end_s, self.demand_veh_per_h
            );
        }
        if let Some(ego) = &self.ego {
            // After the flow: SUMO wants a route file sorted by departure.
            let _ = writeln!(
                s,
                r#"    <vehicle id="{EGO_VEHICLE_ID}" type="car" route="freeway" depart="{:.3}" departPos="{:.3}" departSpeed="{:.3}" departLane="best"/>"#,
                self.sumo_t0_s(),
                ego.along_m - self.from_m,
                ego.speed_mps
            );
        }
        s + "</routes>\n"
    }

    fn additional_xml(&self) -> String {
        let segments = self.segments();
        let mut s = String::from("<additional>\n");
        for site in self.loop_sites() {
            let Some(seg) = segments
                .iter()
                .find(|g| site.position_m >= g.from_m && site.position_m < g.to_m)
            else {
                continue;
            };
            let _ = writeln!(
                s,
                r#"    <inductionLoop id="{}" lane="{}_{}" pos="{:.3}" period="60" file="loops.out.xml" friendlyPos="true"/>"#,
                site.id,
                seg.id,
                site.lane,
                site.position_m - seg.from_m
            );
        }
        s + "</additional>\n"
    }

    fn config_xml(&self) -> String {
        let step = self.step_ms();
        format!(
            r#"<configuration>
    <input>
        <net-file value="traffic.net.xml"/>
        <route-files value="traffic.rou.xml"/>
        <additional-files value="traffic.add.xml"/>
    </input>
    <time>
        <begin value="0"/>
        <end value="{end:.3}"/>
        <step-length value="{}.{:03}"/>
    </time>
    <processing>
        <time-to-teleport value="-1"/>
    </processing>
    <random_number>
        <seed value="{seed}"/>
    </random_number>
    <report>
        <no-step-log value="true"/>
        <no-warnings value="true"/>
        <duration-log.disable value="true"/>
    </report>
</configuration>
"#,
            step / 1000,
            step % 1000,
            end = self.end_s,
            seed = self.seed,
        )
    }

    /// Writes the inputs into `dir` (which must exist) and runs netconvert
    /// there (its output in `netconvert.log`).
    pub fn write(&self, dir: &Path) -> Result<SumoFiles, NetworkError> {
        let put = |name: &str, text: String| {
            let path = dir.join(name);
            std::fs::write(&path, text).map_err(|source| NetworkError::Write { path, source })
        };
        put("freeway.nod.xml", self.nodes_xml())?;
        put("freeway.edg.xml", self.edges_xml())?;
        put("traffic.rou.xml", self.routes_xml())?;
        put("traffic.add.xml", self.additional_xml())?;
        put("traffic.sumocfg", self.config_xml())?;
        let out = Command::new("netconvert")
            .current_dir(dir)
            .args([
                "--node-files",
                "freeway.nod.xml",
                "--edge-files",
                "freeway.edg.xml",
                "--output-file",
                "traffic.net.xml",
                "--offset.disable-normalization",
                "true",
                "--no-turnarounds",
                "true",
                "--no-warnings",
                "true",
            ])
            .output()
            .map_err(NetworkError::Spawn)?;
        let mut log = out.stdout;
        log.extend_from_slice(&out.stderr);
        put("netconvert.log", String::from_utf8_lossy(&log).into_owned())?;
        if !out.status.success() {
            let text = String::from_utf8_lossy(&log);
            let tail: String = text.lines().rev().take(5).collect::<Vec<_>>().join(" | ");
            return Err(NetworkError::Netconvert {
                status: out.status,
                log: tail,
            });
        }
        Ok(SumoFiles {
            dir: dir.to_path_buf(),
            config: dir.join("traffic.sumocfg"),
            net: dir.join("traffic.net.xml"),
        })
    }
}
