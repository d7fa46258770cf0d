//! Properties of the three profiles over random activations (issue 3, item 4).

use dsh::{Plan, Profile, ProfileParams, QueueGeometry};
use proptest::prelude::*;

const DSH: [Profile; 3] = [Profile::Step, Profile::StepSigmoid, Profile::SingleSigmoid];

fn plan(profile: Profile, v0: f64, v_q: f64, approach: f64, delta: f64, v_lim: f64) -> Plan {
    let params = ProfileParams {
        step_dv_mps: delta,
        ..ProfileParams::default()
    };
    Plan::new(
        profile,
        1000.0,
        v0,
        QueueGeometry {
            back_m: 1000.0 + approach,
            front_m: 1000.0 + approach + 400.0,
            speed_mps: v_q,
        },
        v_lim,
        params,
        None,
    )
}

/// Positions from `a` to `b` inclusive in `n` equal steps.
fn grid(a: f64, b: f64, n: usize) -> impl Iterator<Item = f64> {
    (0..=n).map(move |i| a + (b - a) * i as f64 / n as f64)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(32))]

    #[test]
    fn starts_at_v0_stays_under_the_limit_decreases_and_reaches_v_q(
        v_lim in 15.0f64..35.0,
        v0_frac in 0.3f64..1.0,
        v_q in 0.0f64..10.0,
        approach in 200.0f64..1500.0,
        delta in 0.5f64..4.0,
    ) {
        let v0 = (v_q + 0.5 + (v_lim - v_q - 0.5) * v0_frac).min(v_lim);
        for profile in DSH {
            let p = plan(profile, v0, v_q, approach, delta, v_lim);
            prop_assert!((p.v_ref(p.d0) - v0).abs() < 1e-9, "{profile}: starts at {}", p.v_ref(p.d0));
            let mut prev = f64::INFINITY;
            for d in grid(p.d0, p.queue.back_m - 1e-6, 4000) {
                let v = p.v_ref(d);
                prop_assert!(v <= v_lim + 1e-9, "{profile}: {v} over the limit at {d}");
                prop_assert!(v <= prev + 1e-9, "{profile}: rises at {d}: {prev} -> {v}");
                prop_assert!(v >= v_q - 1e-9, "{profile}: below v_q at {d}");
                prev = v;
            }
            let at_boq = p.v_ref(p.queue.back_m - 1e-6);
            prop_assert!((at_boq - v_q).abs() < 1e-3, "{profile}: {at_boq} at the BOQ");
            for d in grid(p.queue.back_m, p.queue.front_m, 100) {
                prop_assert_eq!(p.v_ref(d), v_q);
            }
            // Recovery rises monotonically to the limit, never above it.
            let mut prev = v_q;
            for d in grid(p.queue.front_m, p.recovery_end_m() + 100.0, 4000) {
                let v = p.v_ref(d);
                prop_assert!(v <= v_lim + 1e-9 && v >= prev - 1e-9, "{profile}: recovery at {d}");
                prev = v;
            }
            prop_assert!((p.v_ref(p.recovery_end_m() + 1.0) - v_lim).abs() < 1e-9);
        }
    }

    #[test]
    fn step_has_n_steps_of_delta(
        n in 1u32..15,
        delta in 0.5f64..3.0,
        v_q in 0.0f64..8.0,
        approach in 200.0f64..1500.0,
        remainder in 0.0f64..1.0,
    ) {
        // dv = (n - 1 + remainder) delta, so N = n; all steps but the last are exactly delta.
        let dv = (f64::from(n) - 1.0 + remainder.max(0.05)) * delta;
        let v0 = v_q + dv;
        let p = plan(Profile::Step, v0, v_q, approach, delta, v0 + 5.0);
        prop_assert_eq!(p.n_dec, n);
        let mut jumps = Vec::new();
        let mut prev = p.v_ref(p.d0);
        for d in grid(p.d0, p.queue.back_m - 1e-6, 20_000) {
            let v = p.v_ref(d);
            if (prev - v).abs() > 1e-9 {
                jumps.push(prev - v);
            }
            prev = v;
        }
        prop_assert_eq!(jumps.len() as u32, n, "jumps {:?}", jumps);
        for (i, j) in jumps.iter().enumerate() {
            if (i as u32) < n - 1 {
                prop_assert!((j - delta).abs() < 1e-9, "step {i} is {j}");
            } else {
                prop_assert!(*j <= delta + 1e-9 && *j > 0.0);
            }
        }
        prop_assert!((jumps.iter().sum::<f64>() - dv).abs() < 1e-9);
    }

    #[test]
    fn sigmoid_profiles_are_continuous(
        v0 in 12.0f64..30.0,
        v_q in 0.0f64..10.0,
        approach in 200.0f64..1500.0,
    ) {
        // A continuous (here Lipschitz) profile's largest change between samples h apart
        // halves when h halves; a jump stays the same size. Check over the approach, the
        // queue and the recovery, and that no 1 cm step changes the speed by 1 cm/s.
        for profile in [Profile::StepSigmoid, Profile::SingleSigmoid] {
            let p = plan(profile, v0, v_q, approach, 2.0, 30.0);
            let end = p.recovery_end_m() + 10.0;
            let worst = |h: f64| {
                let n = ((end - p.d0) / h) as usize;
                let mut prev = p.v_ref(p.d0);
                let mut worst: f64 = 0.0;
                for i in 1..=n {
                    let v = p.v_ref(p.d0 + i as f64 * h);
                    worst = worst.max((v - prev).abs());
                    prev = v;
                }
                worst
            };
            let (coarse, fine) = (worst(0.02), worst(0.01));
            prop_assert!(fine < 0.6 * coarse, "{profile}: {fine} at 1 cm vs {coarse} at 2 cm");
            prop_assert!(fine < 0.01, "{profile}: {fine} m/s in 1 cm");
        }
    }
}
