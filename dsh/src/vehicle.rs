//! Longitudinal point-mass vehicle with a speed controller and a first-order actuator lag
//! (DESIGN.md section 5, "Vehicle"). Deterministic for a given time step.

use serde::{Deserialize, Serialize};

/// Vehicle and speed-controller parameters. Defaults are DESIGN.md section 5's; the paper
/// used CarSim's vehicle, for which this is the simplest stand-in that still shows the
/// profiles' comfort differences (jerk comes from the lag).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct VehicleParams {
    /// Proportional gain `Kp` (1/s) of `a_cmd = Kp (v_ref - v)`: 1.0.
    pub kp_per_s: f64,
    /// Largest deceleration the speed controller commands (m/s^2, positive): 3.0.
    pub a_dec_max_mps2: f64,
    /// Largest acceleration the speed controller commands (m/s^2): 2.0.
    pub a_acc_max_mps2: f64,
    /// Actuator lag time constant `tau` (s): 0.5.
    pub tau_s: f64,
    /// Physical braking limit (m/s^2, positive) applied to any command, the driver's
    /// included: 9.0 (about 0.9 g on dry asphalt).
    pub a_brake_limit_mps2: f64,
}

impl Default for VehicleParams {
    fn default() -> Self {
        Self {
            kp_per_s: 1.0,
            a_dec_max_mps2: 3.0,
            a_acc_max_mps2: 2.0,
            tau_s: 0.5,
            a_brake_limit_mps2: 9.0,
        }
    }
}

/// Position (m along the road), speed (m/s) and actual acceleration (m/s^2).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct VehicleState {
    /// Along-road position `d`.
    pub d_m: f64,
    /// Speed `v`, never negative.
    pub v_mps: f64,
    /// Actual (lagged) acceleration `a`.
    pub a_mps2: f64,
}

/// The vehicle model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Vehicle {
    /// Parameters.
    pub params: VehicleParams,
    /// Current state.
    pub state: VehicleState,
}

impl Vehicle {
    /// A vehicle at `d_m` moving at `v_mps` with zero acceleration.
    pub fn new(params: VehicleParams, d_m: f64, v_mps: f64) -> Self {
        Self {
            params,
            state: VehicleState {
                d_m,
                v_mps: v_mps.max(0.0),
                a_mps2: 0.0,
            },
        }
    }

    /// The speed controller: `a_cmd = clamp(Kp (v_ref - v), -a_dec_max, a_acc_max)`.
    pub fn speed_command(&self, v_ref: f64) -> f64 {
        let p = &self.params;
        (p.kp_per_s * (v_ref - self.state.v_mps)).clamp(-p.a_dec_max_mps2, p.a_acc_max_mps2)
    }

    /// Advances by `dt_s` under acceleration command `a_cmd`: the actuator lag is
    /// discretised exactly (`a += (1 - exp(-dt/tau)) (a_cmd - a)`), then speed and
    /// position by the trapezoid rule. Speed stops at zero (no reversing).
    /// Returns the jerk (m/s^3) over the step.
    pub fn step(&mut self, a_cmd: f64, dt_s: f64) -> f64 {
        let p = &self.params;
        let a_cmd = a_cmd.max(-p.a_brake_limit_mps2);
        let s = &mut self.state;
        let a_old = s.a_mps2;
        let alpha = if p.tau_s > 0.0 {
            1.0 - (-dt_s / p.tau_s).exp()
        } else {
            1.0
        };
        let mut a = a_old + alpha * (a_cmd - a_old);
        let mut v = s.v_mps + a * dt_s;
        if v < 0.0 {
            v = 0.0;
            a = a.max(-s.v_mps / dt_s);
        }
        s.d_m += 0.5 * (s.v_mps + v) * dt_s;
        s.v_mps = v;
        s.a_mps2 = a;
        (a - a_old) / dt_s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn controller_saturates() {
        let v = Vehicle::new(VehicleParams::default(), 0.0, 20.0);
        assert_eq!(v.speed_command(10.0), -3.0);
        assert_eq!(v.speed_command(30.0), 2.0);
        assert!((v.speed_command(19.0) + 1.0).abs() < 1e-12);
    }

    #[test]
    fn step_response_of_two_mps_matches_the_second_order_model() {
        // tau v'' + v' + Kp v = Kp v_ref: wn = sqrt(2), zeta = 0.707; the peak of v' for a
        // 2 m/s step is 4 e^{-pi/4} sin(pi/4) = 1.29 m/s^2, the first jerk 4 m/s^3.
        let mut veh = Vehicle::new(VehicleParams::default(), 0.0, 25.0);
        let mut max_dec: f64 = 0.0;
        let mut max_jerk: f64 = 0.0;
        for _ in 0..2000 {
            let cmd = veh.speed_command(23.0);
            let j = veh.step(cmd, 0.01);
            max_dec = max_dec.max(-veh.state.a_mps2);
            max_jerk = max_jerk.max(j.abs());
        }
        assert!((max_dec - 1.29).abs() < 0.03, "{max_dec}");
        assert!((max_jerk - 4.0).abs() < 0.05, "{max_jerk}");
        assert!((veh.state.v_mps - 23.0).abs() < 1e-3);
    }

    #[test]
    fn never_reverses() {
        let mut veh = Vehicle::new(VehicleParams::default(), 0.0, 1.0);
        for _ in 0..1000 {
            veh.step(-8.0, 0.01);
            assert!(veh.state.v_mps >= 0.0);
        }
        assert_eq!(veh.state.v_mps, 0.0);
    }
}
