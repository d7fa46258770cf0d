//! VT-Micro fuel consumption (Ahn, Rakha, Trani and Van Aerde, "Estimating vehicle fuel
//! consumption and emissions based on instantaneous speed and acceleration levels",
//! J. Transportation Engineering 128(2), 182-190, 2002).
//!
//! `ln F = sum_{i=0..3} sum_{j=0..3} K_ij s^i a^j`, with `K = L` for `a >= 0` and `K = M`
//! for `a < 0`, where `s` is the speed in **km/h**, `a` the acceleration in **km/h/s** and
//! `F` the fuel rate in **litres per second**. The coefficients are the published
//! light-duty composite-vehicle fuel ones (as tabulated by Alsabaan et al. 2012 and used in
//! Veins-based studies). At idle `F = exp(-7.73452) = 0.44 mL/s` (1.6 L/h); at a steady
//! 90 km/h about 2.0 mL/s (7.9 L/100 km).

/// `L[i][j]`: coefficient of `s^i a^j` for `a >= 0`.
const L: [[f64; 4]; 4] = [
    [-7.73452, 0.22946, -0.00561, 9.773e-5],
    [0.02799, 0.0068, -7.7221e-4, 8.38e-6],
    [-2.228e-4, -4.402e-5, 7.90e-7, 8.17e-7],
    [1.09e-6, 4.80e-8, 3.27e-8, -7.79e-9],
];

/// `M[i][j]`: coefficient of `s^i a^j` for `a < 0`.
const M: [[f64; 4]; 4] = [
    [-7.73452, -0.01799, -0.00427, 1.8829e-4],
    [0.02804, 0.00772, 8.3744e-4, -3.387e-5],
    [-2.1988e-4, -5.219e-5, -7.44e-6, 2.77e-7],
    [1.08e-6, 2.47e-7, 4.87e-8, 3.79e-10],
];

/// Speed range (km/h) the regression is evaluated on; inputs are clamped to it.
pub const SPEED_RANGE_KMH: (f64, f64) = (0.0, 120.0);
/// Acceleration range (km/h/s, about -1.4..3.6 m/s^2) the regression is evaluated on.
/// Outside it the cubic terms take over and the rate diverges (hard braking would read as
/// a fuel spike), so inputs are clamped to it.
pub const ACCEL_RANGE_KMHPS: (f64, f64) = (-5.0, 13.0);

/// Instantaneous fuel rate in litres per second at speed `v_mps` (m/s) and acceleration
/// `a_mps2` (m/s^2).
pub fn vt_micro_l_per_s(v_mps: f64, a_mps2: f64) -> f64 {
    let s = (v_mps * 3.6).clamp(SPEED_RANGE_KMH.0, SPEED_RANGE_KMH.1);
    let a = (a_mps2 * 3.6).clamp(ACCEL_RANGE_KMHPS.0, ACCEL_RANGE_KMHPS.1);
    let k = if a >= 0.0 { &L } else { &M };
    let mut ln_f = 0.0;
    let mut si = 1.0;
    for row in k {
        let mut aj = 1.0;
        for c in row {
            ln_f += c * si * aj;
            aj *= a;
        }
        si *= s;
    }
    ln_f.exp()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn idle_and_cruise_are_plausible() {
        let idle = vt_micro_l_per_s(0.0, 0.0);
        assert!((idle - (-7.73452f64).exp()).abs() < 1e-12);
        let cruise = vt_micro_l_per_s(25.0, 0.0); // 90 km/h
        let l_per_100km = cruise / 25.0 * 100_000.0;
        assert!((6.0..10.0).contains(&l_per_100km), "{l_per_100km}");
    }

    #[test]
    fn accelerating_costs_more_than_cruising_and_braking_less() {
        let cruise = vt_micro_l_per_s(15.0, 0.0);
        assert!(vt_micro_l_per_s(15.0, 1.5) > 1.5 * cruise);
        assert!(vt_micro_l_per_s(15.0, -1.0) < cruise);
        // Hard braking is clamped, not a spike.
        assert!(vt_micro_l_per_s(15.0, -6.5) < cruise);
    }
}
