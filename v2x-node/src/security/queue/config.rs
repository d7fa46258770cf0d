//! The receive queue's scheduling, cost model and limits.

/// How the queue orders frames.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scheduling {
    /// Flows by signer and sender, known signers first (module docs).
    Fair,
    /// Arrival order, in batches the control loop waits for: the old
    /// receiver.
    Fifo,
}

impl Scheduling {
    /// `fair` or `fifo`.
    pub const fn name(self) -> &'static str {
        match self {
            Scheduling::Fair => "fair",
            Scheduling::Fifo => "fifo",
        }
    }
}

/// What one verification costs the node.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Cost {
    /// Modelled, for runs on virtual time (deterministic): µs of CPU per
    /// signature verification and per certificate-chain verification.
    Fixed {
        /// One SPDU signature.
        signature_us: u32,
        /// One certificate's issuer signature.
        chain_us: u32,
    },
    /// Measured: the wall time each verification took (processes).
    Measured,
}

impl Cost {
    /// The model's defaults, this machine's measured rates rounded
    /// (BENCHMARKS.md, "IEEE 1609.2 signing and verification": 7,400 to
    /// 12,900 cached verifications a second on one core, 1,800 to 2,800
    /// with the chain): 100 µs a signature, 300 µs a chain.
    pub const DEFAULT_FIXED: Cost = Cost::Fixed {
        signature_us: 100,
        chain_us: 300,
    };
}

/// The receive queue's limits and budget.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReceiverConfig {
    /// How frames are ordered.
    pub scheduling: Scheduling,
    /// Share of one CPU (0 < share <= 1) the verifier may use: after a
    /// verification that took `c`, the next starts `c / share` later.
    pub share: f64,
    /// Credit the verifier may bank while idle, µs of CPU: a burst after a
    /// quiet spell is verified at once, up to this much.
    pub burst_us: u64,
    /// Most CPU spent verifying in one call ([`Cost::Measured`]), µs:
    /// the driver's timers and receptions are served between slices.
    pub slice_us: u64,
    /// How a verification's cost is known.
    pub cost: Cost,
    /// Frames waiting, all flows together.
    pub max_queued: usize,
    /// Frames waiting in one flow.
    pub max_per_source: usize,
    /// SPDUs (and, as many, certificates) that failed, remembered.
    pub failed_capacity: usize,
    /// Emulation seconds per wall second (a process's `--time-scale`):
    /// CPU is wall time.
    pub time_scale: f64,
}

impl Default for ReceiverConfig {
    /// Fair; half a CPU; 20 ms of burst; 2 ms slices; the fixed cost
    /// model; 1,024 frames waiting, 64 per flow; 4,096 failures
    /// remembered; real time.
    fn default() -> Self {
        ReceiverConfig {
            scheduling: Scheduling::Fair,
            share: 0.5,
            burst_us: 20_000,
            slice_us: 2_000,
            cost: Cost::DEFAULT_FIXED,
            max_queued: 1024,
            max_per_source: 64,
            failed_capacity: 4096,
            time_scale: 1.0,
        }
    }
}

impl ReceiverConfig {
    /// The same limits for a process whose clock runs `time_scale`
    /// emulation seconds per wall second: costs measured, CPU in wall time.
    pub fn on_wall_clock(mut self, time_scale: f64) -> Self {
        self.cost = Cost::Measured;
        self.time_scale = if time_scale.is_finite() && time_scale > 0.0 {
            time_scale
        } else {
            1.0
        };
        self
    }

    /// The old receiver ([`Scheduling::Fifo`]): all of a CPU, no credit,
    /// 4,096 frames waiting (the UDP transport's handover queue), no
    /// failures remembered.
    pub fn fifo() -> Self {
        ReceiverConfig {
            scheduling: Scheduling::Fifo,
            share: 1.0,
            burst_us: 0,
            max_queued: 4096,
            max_per_source: 4096,
            failed_capacity: 0,
            ..ReceiverConfig::default()
        }
    }
}
