//! SUMO in lockstep with the run's virtual clock: [`SumoTraffic`] writes
//! the run's freeway ([`crate::network`]), starts `sumo` as a child process
//! with `--remote-port` on 127.0.0.1 (its stdout and stderr to files in the
//! run's folder), and steps it `divisor` times per scenario step over
//! TraCI, keeping each vehicle's state from variable subscriptions (new
//! vehicles are subscribed as they depart, found through a subscription to
//! the departed and arrived vehicle lists), after `traffic.warmup_s` of
//! SUMO's time before the scenario's t = 0. Deterministic per seed: SUMO
//! gets `--seed` from `run.seed`, and the client sends the same commands in
//! the same order each run. The child is killed by its PID when the
//! `SumoTraffic` is dropped without [`SumoTraffic::close`].

use std::collections::BTreeMap;
use std::fs::File;
use std::net::{Ipv4Addr, TcpListener};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use v2x_scenario::Scenario;

use crate::client::{Client, ClientError};
use crate::constants::*;
use crate::message::{Request, Response, SubscriptionResult};
use crate::network::{Freeway, LoopSite, NetworkError, SumoFiles, VEHICLE_CLASS};
use crate::value::Value;

/// The vehicle variables subscribed for every vehicle.
pub const VEHICLE_VARS: [u8; 4] = [VAR_POSITION, VAR_SPEED, VAR_ACCELERATION, VAR_LANE_ID];

/// How long SUMO may take to open its TraCI port.
const START_WAIT: Duration = Duration::from_secs(30);

/// Why the co-simulation failed.
#[derive(Debug, thiserror::Error)]
pub enum SumoError {
    /// The scenario has no `[traffic]` table with `engine = "sumo"`.
    #[error("the scenario has no [traffic] table with engine = \"sumo\"")]
    NotSumo,
    /// The inputs could not be made.
    #[error(transparent)]
    Network(#[from] NetworkError),
    /// sumo could not be started.
    #[error("cannot start sumo (Debian's sumo package, 1.15; .ci/run installs it)")]
    Spawn(#[source] std::io::Error),
    /// A log file could not be created.
    #[error("cannot create {}", path.display())]
    Log {
        /// The file.
        path: PathBuf,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// SUMO exited (or was killed) while the run needed it.
    #[error("sumo exited ({status}); its stderr: {stderr}")]
    Exited {
        /// Its exit status.
        status: ExitStatus,
        /// The end of its stderr.
        stderr: String,
    },
    /// A TraCI exchange failed.
    #[error(transparent)]
    Traci(#[from] ClientError),
    /// A reply of the wrong shape for its request.
    #[error("unexpected TraCI response to {0}")]
    Unexpected(&'static str),
}

/// One SUMO vehicle after a step.
#[derive(Debug, Clone, PartialEq)]
pub struct VehicleState {
    /// SUMO's id (`f.<n>`: the n-th vehicle of the flow).
    pub id: String,
    /// Front bumper along the road (m, the scenario's `d`).
    pub along_m: f64,
    /// Lane id (`e<k>_<index>`, or an internal lane in a junction).
    pub lane: String,
    /// Lane index, 0 the rightmost.
    pub lane_index: u32,
    /// Speed (m/s).
    pub speed_mps: f64,
    /// Acceleration (m/s^2).
    pub accel_mps2: f64,
}

/// An induction loop's last-step values.
#[derive(Debug, Clone, PartialEq)]
pub struct LoopReading {
    /// The loop.
    pub site: LoopSite,
    /// Vehicles over it in the last SUMO step.
    pub vehicles: i32,
    /// Their mean speed (m/s; -1 with none).
    pub mean_speed_mps: f64,
}

/// SUMO driven in lockstep; see the module docs.
#[derive(Debug)]
pub struct SumoTraffic {
    child: Child,
    client: Client,
    freeway: Freeway,
    /// `freeway.loop_sites()`, made once.
    loop_sites: Vec<LoopSite>,
    files: SumoFiles,
    version: (i32, String),
    sumo_steps: u64,
    vehicles: BTreeMap<String, VehicleState>,
    departed: u64,
    arrived: u64,
    incident_applied: bool,
    closed: bool,
}

/// A free TCP port on 127.0.0.1 (bound, read, released for SUMO to take).
fn free_port() -> std::io::Result<u16> {
    let l = TcpListener::bind((Ipv4Addr::LOCALHOST, 0))?;
    Ok(l.local_addr()?.port())
}

fn tail(path: &Path) -> String {
    let text = std::fs::read_to_string(path).unwrap_or_default();
    let lines: Vec<&str> = text.lines().rev().take(5).collect();
    lines.into_iter().rev().collect::<Vec<_>>().join(" | ")
}

impl SumoTraffic {
    /// Generates `scenario`'s freeway in `dir` (which must exist), starts
    /// SUMO on it and connects.
    pub fn start(scenario: &Scenario, dir: &Path) -> Result<Self, SumoError> {
        let freeway = Freeway::from_scenario(scenario).ok_or(SumoError::NotSumo)?;
        Self::start_freeway(freeway, dir)
    }

    /// As [`SumoTraffic::start`], for a freeway given directly.
    pub fn start_freeway(freeway: Freeway, dir: &Path) -> Result<Self, SumoError> {
        let files = freeway.write(dir)?;
        let log = |name: &str| {
            let path = dir.join(name);
            File::create(&path).map_err(|source| SumoError::Log { path, source })
        };
        let (stdout, stderr) = (log("sumo.stdout")?, log("sumo.stderr")?);
        let port = free_port().map_err(SumoError::Spawn)?;
        let mut child = Command::new("sumo")
            .current_dir(dir)
            .args(["-c", "traffic.sumocfg", "--remote-port"])
            .arg(port.to_string())
            .stdin(Stdio::null())
            .stdout(stdout)
            .stderr(stderr)
            .spawn()
            .map_err(SumoError::Spawn)?;
        let started = Instant::now();
        let client = loop {
            match Client::connect(port, Duration::from_millis(100)) {
                Ok(c) => break c,
                Err(e) => {
                    if let Ok(Some(status)) = child.try_wait() {
                        return Err(SumoError::Exited {
                            status,
                            stderr: tail(&dir.join("sumo.stderr")),
                        });
                    }
                    if started.elapsed() > START_WAIT {
                        let _ = child.kill();
                        let _ = child.wait();
                        return Err(e.into());
                    }
                }
            }
        };
        let mut sumo = SumoTraffic {
            loop_sites: freeway.loop_sites(),
            child,
            client,
            freeway,
            files,
            version: (0, String::new()),
            sumo_steps: 0,
            vehicles: BTreeMap::new(),
            departed: 0,
            arrived: 0,
            incident_applied: false,
            closed: false,
        };
        sumo.version = sumo.traci(|c| c.version())?;
        sumo.traci(|c| {
            c.request(Request::subscribe_simulation(&[
                VAR_DEPARTED_VEHICLES_IDS,
                VAR_ARRIVED_VEHICLES_IDS,
            ]))
        })?;
        sumo.apply_incident()?;
        // The warm-up (`traffic.warmup_s`): SUMO's traffic before the
        // scenario's t = 0.
        for _ in 0..sumo.freeway.warmup_steps() {
            sumo.step()?;
        }
        Ok(sumo)
    }

    /// Runs a TraCI exchange; a broken connection from a SUMO that exited
    /// is reported as [`SumoError::Exited`].
    fn traci<T>(
        &mut self,
        f: impl FnOnce(&mut Client) -> Result<T, ClientError>,
    ) -> Result<T, SumoError> {
        match f(&mut self.client) {
            Ok(v) => Ok(v),
            Err(e @ (ClientError::Closed | ClientError::Io(_) | ClientError::Timeout(_))) => {
                // Give a dying SUMO a moment to be reaped.
                for _ in 0..50 {
                    if let Ok(Some(status)) = self.child.try_wait() {
                        self.closed = true;
                        return Err(SumoError::Exited {
                            status,
                            stderr: tail(&self.files.dir.join("sumo.stderr")),
                        });
                    }
                    std::thread::sleep(Duration::from_millis(10));
                }
                Err(e.into())
            }
            Err(e) => Err(e.into()),
        }
    }

    /// SUMO's process id.
    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    /// TraCI API version and SUMO's version string, from getVersion.
    pub fn version(&self) -> &(i32, String) {
        &self.version
    }

    /// The freeway.
    pub fn freeway(&self) -> &Freeway {
        &self.freeway
    }

    /// The files of the run.
    pub fn files(&self) -> &SumoFiles {
        &self.files
    }

    /// SUMO's time (s).
    pub fn time_s(&self) -> f64 {
        (self.sumo_steps * self.freeway.step_ms()) as f64 / 1000.0
    }

    /// Vehicles that departed and arrived so far.
    pub fn counts(&self) -> (u64, u64) {
        (self.departed, self.arrived)
    }

    /// The vehicles on the road after the last step, by id.
    pub fn vehicles(&self) -> impl Iterator<Item = &VehicleState> {
        self.vehicles.values()
    }

    /// One vehicle after the last step, if it is on the road.
    pub fn vehicle(&self, id: &str) -> Option<&VehicleState> {
        self.vehicles.get(id)
    }

    /// The number of vehicles on the road.
    pub fn vehicle_count(&self) -> usize {
        self.vehicles.len()
    }

    /// Advances one scenario step: `divisor` SUMO steps.
    pub fn step(&mut self) -> Result<(), SumoError> {
        for _ in 0..self.freeway.divisor.max(1) {
            self.sumo_step()?;
        }
        self.apply_incident()
    }

    fn sumo_step(&mut self) -> Result<(), SumoError> {
        let response = self.traci(|c| c.request(Request::SimStep { target_s: 0.0 }))?;
        let Response::Step(results) = response else {
            return Err(SumoError::Unexpected("a simulation step"));
        };
        self.sumo_steps += 1;
        let mut departed = Vec::new();
        let mut arrived = Vec::new();
        for r in &results {
            match r.response {
                RESPONSE_SUBSCRIBE_SIM_VARIABLE => {
                    let list = |var| {
                        r.get(var)
                            .and_then(Value::as_string_list)
                            .map(<[String]>::to_vec)
                            .unwrap_or_default()
                    };
                    departed = list(VAR_DEPARTED_VEHICLES_IDS);
                    arrived = list(VAR_ARRIVED_VEHICLES_IDS);
                }
                RESPONSE_SUBSCRIBE_VEHICLE_VARIABLE => self.update(r),
                _ => {}
            }
        }
        for id in &arrived {
            self.vehicles.remove(id);
        }
        self.arrived += arrived.len() as u64;
        self.departed += departed.len() as u64;
        if !departed.is_empty() {
            let requests: Vec<Request> = departed
                .iter()
                .map(|id| Request::subscribe_vehicle(id, &VEHICLE_VARS))
                .collect();
            let responses = self.traci(|c| c.exchange(&requests))?;
            for response in responses {
                match response {
                    Response::Subscribed(Some(r)) => self.update(&r),
                    _ => return Err(SumoError::Unexpected("a vehicle subscription")),
                }
            }
        }
        Ok(())
    }

    fn update(&mut self, r: &SubscriptionResult) {
        let position = r.get(VAR_POSITION).and_then(Value::as_position);
        let speed = r.get(VAR_SPEED).and_then(Value::as_f64);
        let accel = r.get(VAR_ACCELERATION).and_then(Value::as_f64);
        let lane = r.get(VAR_LANE_ID).and_then(Value::as_str);
        let (Some((x, _)), Some(speed), Some(accel), Some(lane)) = (position, speed, accel, lane)
        else {
            return;
        };
        if x == INVALID_DOUBLE_VALUE {
            return;
        }
        let lane_index = lane
            .rsplit('_')
            .next()
            .and_then(|i| i.parse().ok())
            .unwrap_or(0);
        self.vehicles.insert(
            r.object.clone(),
            VehicleState {
                id: r.object.clone(),
                along_m: x,
                lane: lane.to_string(),
                lane_index,
                speed_mps: speed,
                accel_mps2: accel,
            },
        );
    }

    /// Closes the incident's lanes once its start time has come.
    fn apply_incident(&mut self) -> Result<(), SumoError> {
        let Some((start_s, lanes)) = self.freeway.incident() else {
            return Ok(());
        };
        if self.incident_applied || self.time_s() + 1e-9 < start_s {
            return Ok(());
        }
        let requests: Vec<Request> = lanes
            .iter()
            .map(|l| Request::set_lane_disallowed(l, &[VEHICLE_CLASS]))
            .collect();
        self.traci(|c| c.exchange(&requests))?;
        self.incident_applied = true;
        Ok(())
    }

    /// The freeway's induction loops, in the order [`SumoTraffic::loops`]
    /// reads them.
    pub fn loop_sites(&self) -> &[LoopSite] {
        &self.loop_sites
    }

    /// The induction loops' last-step values.
    pub fn loops(&mut self) -> Result<Vec<LoopReading>, SumoError> {
        let requests: Vec<Request> = self
            .loop_sites
            .iter()
            .flat_map(|s| {
                [
                    Request::induction_loop(&s.id, LAST_STEP_VEHICLE_NUMBER),
                    Request::induction_loop(&s.id, LAST_STEP_MEAN_SPEED),
                ]
            })
            .collect();
        if requests.is_empty() {
            return Ok(Vec::new());
        }
        let responses = self.traci(|c| c.exchange(&requests))?;
        let values: Vec<Option<f64>> = responses
            .iter()
            .map(|r| match r {
                Response::Value { value, .. } => value.as_f64(),
                _ => None,
            })
            .collect();
        self.loop_sites
            .iter()
            .cloned()
            .zip(values.chunks(2))
            .map(|(site, v)| match v {
                [Some(n), Some(speed)] => Ok(LoopReading {
                    site,
                    vehicles: *n as i32,
                    mean_speed_mps: *speed,
                }),
                _ => Err(SumoError::Unexpected("an induction loop query")),
            })
            .collect()
    }

    /// `vehicle.setSpeed` (-1: back to the car-following model).
    pub fn set_speed(&mut self, id: &str, speed_mps: f64) -> Result<(), SumoError> {
        self.traci(|c| c.request(Request::set_speed(id, speed_mps)))
            .map(|_| ())
    }

    /// `vehicle.setSpeed` for each `(id, speed)` (-1: back to the
    /// car-following model), all in one TraCI message: one round trip for
    /// every car a step commands.
    pub fn set_speeds<'a>(
        &mut self,
        commands: impl IntoIterator<Item = (&'a str, f64)>,
    ) -> Result<(), SumoError> {
        let requests: Vec<Request> = commands
            .into_iter()
            .map(|(id, v)| Request::set_speed(id, v))
            .collect();
        if requests.is_empty() {
            return Ok(());
        }
        self.traci(|c| c.exchange(&requests)).map(|_| ())
    }

    /// `vehicle.slowDown` over `duration_s`.
    pub fn slow_down(
        &mut self,
        id: &str,
        speed_mps: f64,
        duration_s: f64,
    ) -> Result<(), SumoError> {
        self.traci(|c| c.request(Request::slow_down(id, speed_mps, duration_s)))
            .map(|_| ())
    }

    /// `lane.setMaxSpeed`.
    pub fn set_lane_max_speed(&mut self, lane: &str, speed_mps: f64) -> Result<(), SumoError> {
        self.traci(|c| c.request(Request::set_lane_max_speed(lane, speed_mps)))
            .map(|_| ())
    }

    /// Any exchange, for what the methods above do not cover.
    pub fn client(&mut self) -> &mut Client {
        &mut self.client
    }

    /// Closes the simulation (TraCI close) and waits for SUMO to exit,
    /// killing it by its PID after 5 s.
    pub fn close(mut self) -> Result<ExitStatus, SumoError> {
        let closed = self.client.close();
        self.closed = true;
        let deadline = Instant::now() + Duration::from_secs(5);
        let status = loop {
            match self.child.try_wait() {
                Ok(Some(status)) => break status,
                Ok(None) if Instant::now() < deadline => {
                    std::thread::sleep(Duration::from_millis(10))
                }
                _ => {
                    let _ = self.child.kill();
                    break self.child.wait().map_err(SumoError::Spawn)?;
                }
            }
        };
        closed?;
        Ok(status)
    }
}

impl Drop for SumoTraffic {
    fn drop(&mut self) {
        if let Ok(None) = self.child.try_wait() {
            let _ = self.child.kill();
        }
        let _ = self.child.wait();
    }
}
