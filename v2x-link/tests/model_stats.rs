//! Statistical and exact tests of the radio model (issue 4, item 7).
//!
//! Every test has a fixed seed, so it is deterministic; the statistical
//! bounds are nonetheless chosen so that a correct model would fail them
//! with a small probability for a random seed. A bound of 4.5 standard
//! errors on an (asymptotically) normal statistic fails with probability
//! 2 (1 - Phi(4.5)) = 6.8e-6.
//!
//! Run with `--nocapture` to see the measured figures.

use v2x_radio::config::{Gilbert, Jitter, LinkConfig, LinkModel, Outage, PairOverride};
use v2x_radio::model::{
    gilbert_bad_fraction, gilbert_stationary_loss, mean_rx_power_dbm, nakagami_m, pdr_at,
};
use v2x_node::{GeoPos, Instant, NodeId, TxMeta};
use v2x_radio::{Delivery, LossReason, RadioModel};

/// Standard errors in every statistical bound.
const Z: f64 = 4.5;

fn origin() -> GeoPos {
    GeoPos::new(40.0, -83.0)
}

/// A receiver `d` metres north of the origin (exact to ~1e-9 m).
fn at_distance(d: f64) -> GeoPos {
    origin().offset(0.0, d, 0.0)
}

fn frame(sender: u32, seq: u32, t_us: u64) -> TxMeta {
    TxMeta {
        sender: NodeId(sender),
        seq,
        tx_time: Instant::from_micros(t_us),
        position: origin(),
        tx_power_dbm: 20.0,
        channel: 172,
    }
}

/// `n` frames from `tx`, every `interval_ms`, at `rx` standing `d` m away.
fn run(
    config: &LinkConfig,
    seed: u64,
    tx: u32,
    rx: u32,
    n: u32,
    d: f64,
    interval_ms: u64,
) -> Vec<(TxMeta, Delivery)> {
    let mut m = RadioModel::new(config, seed, NodeId(rx), Instant::ZERO).unwrap();
    let pos = at_distance(d);
    (0..n)
        .map(|k| {
            let f = frame(tx, k, u64::from(k) * interval_ms * 1000);
            (f, m.deliver(f.tx_time, &f, &pos))
        })
        .collect()
}

fn lost(outcomes: &[(TxMeta, Delivery)]) -> Vec<bool> {
    outcomes.iter().map(|(_, d)| !d.is_delivered()).collect()
}

fn loss_rate(lost: &[bool]) -> f64 {
    lost.iter().filter(|l| **l).count() as f64 / lost.len() as f64
}

/// Lengths of the runs of consecutive losses.
fn bursts(lost: &[bool]) -> Vec<usize> {
    let mut out = Vec::new();
    let mut run = 0;
    for &l in lost {
        if l {
            run += 1;
        } else if run > 0 {
            out.push(run);
            run = 0;
        }
    }
    if run > 0 {
        out.push(run);
    }
    out
}

fn lossless() -> LinkConfig {
    LinkConfig {
        jitter_ms: 0.0,
        ..LinkConfig::default()
    }
}

#[test]
fn bernoulli_loss_is_within_the_binomial_bound() {
    let n = 100_000;
    for p in [0.01, 0.2, 0.5] {
        let c = LinkConfig {
            loss: p,
            ..lossless()
        };
        let out = run(&c, 1, 1, 2, n, 10.0, 100);
        assert!(out.iter().all(|(_, d)| matches!(
            d,
            Delivery::Deliver { .. } | Delivery::Drop(LossReason::Random)
        )));
        let measured = loss_rate(&lost(&out));
        let bound = Z * (p * (1.0 - p) / f64::from(n)).sqrt();
        println!("bernoulli p {p}: measured {measured:.5} (bound +-{bound:.5}, n {n})");
        assert!((measured - p).abs() <= bound, "p {p}: measured {measured}");
    }
}

#[test]
fn loss_sweeps_are_coupled_by_the_seed() {
    let at = |p: f64| {
        let c = LinkConfig {
            loss: p,
            ..lossless()
        };
        lost(&run(&c, 9, 1, 2, 5000, 10.0, 100))
    };
    let (low, high) = (at(0.1), at(0.2));
    assert!(low.iter().zip(&high).all(|(l, h)| !l || *h));
    assert!(loss_rate(&high) > loss_rate(&low));
}

/// Asymptotic variance (times n) of the loss rate of a Gilbert-Elliott
/// chain: p(1 - p) + 2 (lb - lg)^2 pi_B pi_G lambda / (1 - lambda), with
/// lambda = 1 - p_gb - p_bg the chain's second eigenvalue.
fn gilbert_variance(g: &Gilbert) -> f64 {
    let p = gilbert_stationary_loss(g);
    let pi_b = gilbert_bad_fraction(g);
    let lambda = 1.0 - g.p_good_bad - g.p_bad_good;
    p * (1.0 - p)
        + 2.0 * (g.loss_bad - g.loss_good).powi(2) * pi_b * (1.0 - pi_b) * lambda / (1.0 - lambda)
}

#[test]
fn gilbert_stationary_loss_matches_the_closed_form() {
    let n = 200_000;
    let g = Gilbert {
        p_good_bad: 0.05,
        p_bad_good: 0.25,
        loss_good: 0.02,
        loss_bad: 0.8,
    };
    let c = LinkConfig {
        gilbert: Some(g),
        ..lossless()
    };
    let out = run(&c, 3, 1, 2, n, 10.0, 100);
    let measured = loss_rate(&lost(&out));
    let expected = gilbert_stationary_loss(&g);
    let bound = Z * (gilbert_variance(&g) / f64::from(n)).sqrt();
    println!("gilbert stationary loss: measured {measured:.5}, closed form {expected:.5} (bound +-{bound:.5}, n {n})");
    assert!((expected - 0.15).abs() < 1e-12);
    assert!(
        (measured - expected).abs() <= bound,
        "{measured} vs {expected}"
    );
}

#[test]
fn gilbert_mean_burst_is_one_over_p_bad_good() {
    let n = 200_000;
    let g = Gilbert {
        p_good_bad: 0.05,
        p_bad_good: 0.25,
        loss_good: 0.0,
        loss_bad: 1.0,
    };
    let c = LinkConfig {
        gilbert: Some(g),
        ..lossless()
    };
    let l = lost(&run(&c, 5, 1, 2, n, 10.0, 100));
    let b = bursts(&l);
    let count = b.len() as f64;
    let mean = b.iter().sum::<usize>() as f64 / count;
    // Bursts are i.i.d. geometric(p_bg): mean 1/p_bg, variance (1-p_bg)/p_bg^2.
    let expected = 1.0 / g.p_bad_good;
    let bound = Z * ((1.0 - g.p_bad_good) / g.p_bad_good.powi(2) / count).sqrt();
    // Share of bursts of length 1: p_bg, binomial over the bursts.
    let ones = b.iter().filter(|&&x| x == 1).count() as f64 / count;
    let ones_bound = Z * (g.p_bad_good * (1.0 - g.p_bad_good) / count).sqrt();
    let loss = loss_rate(&l);
    let loss_bound = Z * (gilbert_variance(&g) / f64::from(n)).sqrt();
    println!(
        "gilbert bursts: {count} bursts, mean {mean:.4} vs 1/p_bg {expected} (bound +-{bound:.4}); \
         length-1 share {ones:.4} vs {} (+-{ones_bound:.4}); loss {loss:.5} vs pi_B {:.5} (+-{loss_bound:.5})",
        g.p_bad_good,
        gilbert_bad_fraction(&g)
    );
    assert!((mean - expected).abs() <= bound, "{mean}");
    assert!((ones - g.p_bad_good).abs() <= ones_bound, "{ones}");
    assert!(
        (loss - gilbert_bad_fraction(&g)).abs() <= loss_bound,
        "{loss}"
    );
    // Bursty, not independent: independent loss at the same rate would have
    // a mean burst of 1 / (1 - 1/6) = 1.2.
    assert!(mean > 3.0);
}

/// erf by Abramowitz and Stegun 7.1.26 (absolute error below 1.5e-7).
fn erf(x: f64) -> f64 {
    let t = 1.0 / (1.0 + 0.327_591_1 * x.abs());
    let y = 1.0
        - t * (0.254_829_592
            + t * (-0.284_496_736
                + t * (1.421_413_741 + t * (-1.453_152_027 + t * 1.061_405_429))))
            * (-x * x).exp();
    y.copysign(x)
}

#[test]
fn latency_percentiles_match_the_distributions() {
    let n = 20_000u32;
    let (base, scale) = (3.0, 2.0);
    // Standard normal quantiles at (1 + q) / 2 for q = 0.5, 0.95, 0.99.
    let half_normal_z = [0.674_489_750, 1.959_963_985, 2.575_829_304];
    for jitter in [Jitter::Uniform, Jitter::Normal, Jitter::Exponential] {
        let c = LinkConfig {
            latency_ms: base,
            jitter_ms: scale,
            jitter,
            ..LinkConfig::default()
        };
        let out = run(&c, 17, 1, 2, n, 10.0, 100);
        let mut lat: Vec<f64> = out
            .iter()
            .map(|(f, d)| (d.at().unwrap().micros() - f.tx_time.micros()) as f64 / 1000.0)
            .collect();
        lat.sort_by(f64::total_cmp);
        let cdf = |x: f64| -> f64 {
            let x = (x - base).max(0.0);
            match jitter {
                Jitter::Uniform => (x / scale).min(1.0),
                Jitter::Normal => erf(x / (scale * std::f64::consts::SQRT_2)),
                Jitter::Exponential => 1.0 - (-x / scale).exp(),
            }
        };
        for (i, q) in [0.5, 0.95, 0.99].into_iter().enumerate() {
            let rank = (q * f64::from(n)).ceil() as usize - 1;
            let x = lat[rank];
            let closed = base
                + match jitter {
                    Jitter::Uniform => q * scale,
                    Jitter::Normal => half_normal_z[i] * scale,
                    Jitter::Exponential => -scale * (1.0 - q).ln(),
                };
            // The sample q-quantile x satisfies F(x) = q within the
            // binomial error of the count below it, sqrt(q (1-q) / n), plus
            // one rank; delivery times are rounded to 1 us (0.0005 ms).
            let tol = Z * (q * (1.0 - q) / f64::from(n)).sqrt() + 1.0 / f64::from(n);
            let (lo, hi) = (cdf(x - 0.0005), cdf(x + 0.0005));
            println!(
                "{jitter:?} p{:.0}: measured {x:.4} ms, closed form {closed:.4} ms, F(measured) {:.4} (q +-{tol:.4})",
                q * 100.0,
                cdf(x)
            );
            assert!(
                hi >= q - tol && lo <= q + tol,
                "{jitter:?} q {q}: x {x}, F {lo}..{hi}"
            );
        }
        assert!(lat[0] >= base);
        if jitter == Jitter::Uniform {
            assert!(*lat.last().unwrap() <= base + scale);
        }
    }
}

fn everything() -> LinkConfig {
    LinkConfig {
        model: LinkModel::Nakagami,
        jitter: Jitter::Normal,
        loss: 0.1,
        gilbert: Some(Gilbert {
            p_good_bad: 0.05,
            p_bad_good: 0.3,
            loss_good: 0.0,
            loss_bad: 0.9,
        }),
        ..LinkConfig::default()
    }
}

#[test]
fn same_seed_same_outcome_different_seed_different_outcome() {
    let c = everything();
    let a = run(&c, 42, 1, 2, 2000, 900.0, 100);
    let b = run(&c, 42, 1, 2, 2000, 900.0, 100);
    let other = run(&c, 43, 1, 2, 2000, 900.0, 100);
    assert_eq!(a, b);
    assert_ne!(lost(&a), lost(&other));
    let times = |v: &[(TxMeta, Delivery)]| v.iter().map(|(_, d)| d.at()).collect::<Vec<_>>();
    assert_ne!(times(&a), times(&other));
}

/// Pearson correlation of two loss sequences.
fn correlation(a: &[bool], b: &[bool]) -> f64 {
    let n = a.len() as f64;
    let x: Vec<f64> = a.iter().map(|&v| f64::from(u8::from(v))).collect();
    let y: Vec<f64> = b.iter().map(|&v| f64::from(u8::from(v))).collect();
    let (mx, my) = (x.iter().sum::<f64>() / n, y.iter().sum::<f64>() / n);
    let cov: f64 = x.iter().zip(&y).map(|(a, b)| (a - mx) * (b - my)).sum();
    let vx: f64 = x.iter().map(|a| (a - mx).powi(2)).sum();
    let vy: f64 = y.iter().map(|b| (b - my).powi(2)).sum();
    cov / (vx * vy).sqrt()
}

#[test]
fn receivers_lose_independently() {
    let n = 50_000;
    // Bernoulli: the sample correlation of independent sequences has
    // standard error 1/sqrt(n).
    let c = LinkConfig {
        loss: 0.3,
        ..lossless()
    };
    let (a, b) = (
        lost(&run(&c, 1, 1, 2, n, 10.0, 100)),
        lost(&run(&c, 1, 1, 3, n, 10.0, 100)),
    );
    let r = correlation(&a, &b);
    let bound = Z / f64::from(n).sqrt();
    println!("bernoulli receivers 2 and 3: correlation {r:.5} (bound +-{bound:.5})");
    assert_ne!(a, b);
    assert!(r.abs() <= bound, "{r}");
    // Gilbert-Elliott: autocorrelation lambda^k in each sequence inflates the
    // variance of the cross-correlation to (1 + 2 lambda^2 / (1 - lambda^2)) / n.
    let g = Gilbert {
        p_good_bad: 0.05,
        p_bad_good: 0.25,
        loss_good: 0.0,
        loss_bad: 1.0,
    };
    let c = LinkConfig {
        gilbert: Some(g),
        ..lossless()
    };
    let (a, b) = (
        lost(&run(&c, 1, 1, 2, n, 10.0, 100)),
        lost(&run(&c, 1, 1, 3, n, 10.0, 100)),
    );
    let l2 = (1.0 - g.p_good_bad - g.p_bad_good).powi(2);
    let bound = Z * ((1.0 + 2.0 * l2 / (1.0 - l2)) / f64::from(n)).sqrt();
    let r = correlation(&a, &b);
    println!("gilbert receivers 2 and 3: correlation {r:.5} (bound +-{bound:.5})");
    assert_ne!(a, b);
    assert!(r.abs() <= bound, "{r}");
}

#[test]
fn a_pair_does_not_depend_on_other_traffic() {
    let c = everything();
    let pos = at_distance(700.0);
    let mut alone = RadioModel::new(&c, 7, NodeId(2), Instant::ZERO).unwrap();
    let mut busy = RadioModel::new(&c, 7, NodeId(2), Instant::ZERO).unwrap();
    for k in 0..2000u32 {
        let f = frame(1, k, u64::from(k) * 100_000);
        let noise = frame(5, k, u64::from(k) * 100_000 + 500);
        let a = alone.deliver(f.tx_time, &f, &pos);
        busy.deliver(noise.tx_time, &noise, &pos);
        busy.deliver(noise.tx_time, &noise, &pos);
        assert_eq!(a, busy.deliver(f.tx_time, &f, &pos), "frame {k}");
    }
}

#[test]
fn unit_disk_delivers_exactly_inside_the_range() {
    let c = LinkConfig::default();
    let inside = run(&c, 1, 1, 2, 1000, 999.99, 100);
    let outside = run(&c, 1, 1, 2, 1000, 1000.01, 100);
    // Exactly at the range, placed north or east (degrees leave ~1e-9 m of
    // noise either way): inside.
    let mut m = RadioModel::new(&c, 1, NodeId(2), Instant::ZERO).unwrap();
    for rx in [
        origin().offset(0.0, 1000.0, 0.0),
        origin().offset(1000.0, 0.0, 0.0),
    ] {
        assert!(m
            .deliver(Instant::ZERO, &frame(1, 0, 0), &rx)
            .is_delivered());
    }
    assert!(inside.iter().all(|(_, d)| d.is_delivered()));
    assert!(outside
        .iter()
        .all(|(_, d)| *d == Delivery::Drop(LossReason::OutOfRange)));
    // The mean log-distance power is reported.
    let Delivery::Deliver { rx_power_dbm, .. } = inside[0].1 else {
        unreachable!()
    };
    let expected = mean_rx_power_dbm(&c, 20.0, 999.99);
    assert!((rx_power_dbm.unwrap() - expected).abs() < 1e-9);
}

/// Regularized upper incomplete gamma Q(a, x) by the series of the lower
/// one, for the two Nakagami shapes.
fn gamma_q(a: f64, x: f64) -> f64 {
    let gamma_a = if a == 1.5 {
        0.886_226_925_452_758
    } else {
        assert_eq!(a, 0.75);
        1.225_416_702_465_177_6
    };
    let (mut term, mut sum) = (1.0 / a, 1.0 / a);
    for k in 1..500 {
        term *= x / (a + f64::from(k));
        sum += term;
        if term < sum * 1e-17 {
            break;
        }
    }
    1.0 - x.powf(a) * (-x).exp() * sum / gamma_a
}

#[test]
fn nakagami_pdr_falls_with_distance_and_matches_the_closed_form() {
    let c = LinkConfig {
        model: LinkModel::Nakagami,
        ..lossless()
    };
    let n = 20_000u32;
    let mut last = f64::INFINITY;
    let mut at_80 = (0.0, 0.0);
    for d in [
        10.0, 40.0, 79.9, 80.1, 150.0, 300.0, 600.0, 900.0, 1000.0, 1100.0, 1300.0, 1600.0, 2000.0,
    ] {
        let out = run(&c, 21, 1, 2, n, d, 100);
        for (_, o) in &out {
            match o {
                Delivery::Deliver { rx_power_dbm, .. } => {
                    assert!(rx_power_dbm.unwrap() >= c.sensitivity_dbm)
                }
                Delivery::Drop(r) => assert_eq!(*r, LossReason::BelowSensitivity),
            }
        }
        let pdr = 1.0 - loss_rate(&lost(&out));
        // Closed form: P(Gamma(m, P/m) >= S) = Q(m, m S / P), in mW.
        let m = nakagami_m(d);
        let mean_mw = 10f64.powf(mean_rx_power_dbm(&c, 20.0, d) / 10.0);
        let s_mw = 10f64.powf(c.sensitivity_dbm / 10.0);
        let expected = gamma_q(m, m * s_mw / mean_mw);
        let bound = Z * (expected * (1.0 - expected) / f64::from(n)).sqrt() + 1.0 / f64::from(n);
        println!(
            "nakagami {d} m (m = {m}): pdr {pdr:.4}, closed form {expected:.4} (+-{bound:.4})"
        );
        assert!(
            (pdr - expected).abs() <= bound,
            "{d} m: {pdr} vs {expected}"
        );
        // Same seed, same draws: within one shape the PDR cannot rise.
        assert!(pdr <= last, "{d} m: {pdr} > {last}");
        last = pdr;
        if d == 79.9 {
            at_80.0 = pdr;
        } else if d == 80.1 {
            at_80.1 = pdr;
        }
    }
    assert!(at_80.0 > at_80.1 + 0.005, "{at_80:?}");
}

#[test]
fn pdr_table_delivers_the_interpolated_ratio() {
    let c = LinkConfig {
        model: LinkModel::PdrTable,
        pdr_table: vec![[0.0, 1.0], [400.0, 0.9], [800.0, 0.3], [1000.0, 0.0]],
        ..lossless()
    };
    let n = 20_000u32;
    for d in [100.0, 600.0, 900.0] {
        let p = pdr_at(&c.pdr_table, d);
        let pdr = 1.0 - loss_rate(&lost(&run(&c, 4, 1, 2, n, d, 100)));
        let bound = Z * (p * (1.0 - p) / f64::from(n)).sqrt();
        println!("pdr-table {d} m: measured {pdr:.4}, table {p:.4} (+-{bound:.4})");
        assert!((pdr - p).abs() <= bound, "{d}: {pdr} vs {p}");
    }
    let beyond = run(&c, 4, 1, 2, 100, 1000.5, 100);
    assert!(beyond
        .iter()
        .all(|(_, d)| *d == Delivery::Drop(LossReason::OutOfRange)));
    assert_eq!(
        RadioModel::new(&c, 1, NodeId(1), Instant::ZERO)
            .unwrap()
            .max_range_m(),
        1000.0
    );
}

#[test]
fn outages_drop_exactly_the_frames_sent_inside_the_window() {
    let c = LinkConfig {
        outages: vec![Outage {
            start_s: 2.0,
            end_s: 3.0,
        }],
        pairs: vec![PairOverride {
            tx: Some(1),
            outages: vec![Outage {
                start_s: 4.0,
                end_s: 4.5,
            }],
            ..PairOverride::default()
        }],
        ..lossless()
    };
    // Scenario time zero at 7 s of the caller's clock.
    let epoch = Instant::from_secs_f64(7.0);
    let pos = at_distance(100.0);
    for (sender, windows) in [(1u32, vec![(2.0, 3.0), (4.0, 4.5)]), (9, vec![(2.0, 3.0)])] {
        let mut m = RadioModel::new(&c, 1, NodeId(2), epoch).unwrap();
        for k in 0..60u32 {
            let t_s = f64::from(k) / 10.0;
            let f = frame(sender, k, epoch.micros() + u64::from(k) * 100_000);
            let d = m.deliver(f.tx_time, &f, &pos);
            let inside = windows.iter().any(|&(a, b)| t_s >= a && t_s < b);
            if inside {
                assert_eq!(
                    d,
                    Delivery::Drop(LossReason::Outage),
                    "sender {sender} at {t_s} s"
                );
            } else {
                assert!(d.is_delivered(), "sender {sender} at {t_s} s: {d:?}");
            }
        }
    }
}

#[test]
fn pair_overrides_apply_to_the_named_pair_only() {
    let c = LinkConfig {
        pairs: vec![
            PairOverride {
                tx: Some(1),
                rx: Some(2),
                loss: Some(1.0),
                ..PairOverride::default()
            },
            PairOverride {
                rx: Some(3),
                latency_ms: Some(10.0),
                ..PairOverride::default()
            },
            PairOverride {
                tx: Some(4),
                rx: Some(3),
                latency_ms: Some(20.0),
                ..PairOverride::default()
            },
        ],
        ..lossless()
    };
    let latency = |tx: u32, rx: u32| -> Vec<Option<u64>> {
        run(&c, 1, tx, rx, 200, 50.0, 100)
            .iter()
            .map(|(f, d)| d.at().map(|at| at.micros() - f.tx_time.micros()))
            .collect()
    };
    assert!(latency(1, 2).iter().all(Option::is_none));
    assert!(latency(4, 2).iter().all(|l| *l == Some(3000)));
    assert!(latency(1, 3).iter().all(|l| *l == Some(10_000)));
    assert!(latency(4, 3).iter().all(|l| *l == Some(20_000)));
    assert!(latency(2, 1).iter().all(|l| *l == Some(3000)));
    let m = RadioModel::new(&c, 1, NodeId(3), Instant::ZERO).unwrap();
    assert_eq!(m.pair_config(NodeId(4)).latency_ms, 20.0);
    assert_eq!(m.pair_config(NodeId(4)).loss, 0.0);
}

#[test]
fn no_reordering_when_reorder_is_false() {
    let mut c = LinkConfig {
        jitter: Jitter::Exponential,
        jitter_ms: 50.0,
        ..LinkConfig::default()
    };
    let inversions = |c: &LinkConfig| {
        let times: Vec<Instant> = run(c, 2, 1, 2, 2000, 10.0, 10)
            .iter()
            .map(|(_, d)| d.at().unwrap())
            .collect();
        times.windows(2).filter(|w| w[1] < w[0]).count()
    };
    assert_eq!(inversions(&c), 0);
    c.reorder = true;
    let n = inversions(&c);
    println!("reorder = true: {n} inversions in 2000 frames (10 ms apart, exponential jitter mean 50 ms)");
    assert!(n > 100, "{n}");
}

#[test]
fn pair_overrides_set_the_jitter_scale_of_their_pairs() {
    for jitter in [Jitter::Uniform, Jitter::Normal, Jitter::Exponential] {
        let c = LinkConfig {
            jitter,
            jitter_ms: 2.0,
            pairs: vec![
                PairOverride {
                    rx: Some(3),
                    jitter_ms: Some(0.0),
                    ..PairOverride::default()
                },
                // Later entries win, and one that does not set jitter_ms
                // leaves it alone.
                PairOverride {
                    tx: Some(4),
                    rx: Some(3),
                    jitter_ms: Some(50.0),
                    ..PairOverride::default()
                },
                PairOverride {
                    tx: Some(4),
                    latency_ms: Some(3.0),
                    ..PairOverride::default()
                },
            ],
            ..LinkConfig::default()
        };
        let jitter_us = |tx: u32, rx: u32| -> Vec<u64> {
            run(&c, 1, tx, rx, 500, 50.0, 100)
                .iter()
                .map(|(f, d)| d.at().unwrap().micros() - f.tx_time.micros() - 3000)
                .collect()
        };
        let max = |v: &[u64]| *v.iter().max().unwrap();
        assert!(jitter_us(1, 3).iter().all(|j| *j == 0), "{jitter:?}");
        // In order (reorder off), so the largest is at least the largest draw.
        let (base, wide) = (jitter_us(1, 2), jitter_us(4, 3));
        assert!(max(&base) > 1000 && max(&base) < 20_000, "{jitter:?}");
        assert!(max(&wide) > 40_000, "{jitter:?}: {}", max(&wide));
    }
}

#[test]
fn bad_jitter_scales_are_config_errors() {
    for jitter in [Jitter::Uniform, Jitter::Normal, Jitter::Exponential] {
        for bad in [-1.0, f64::NAN, f64::INFINITY] {
            let base = LinkConfig {
                jitter,
                jitter_ms: bad,
                ..LinkConfig::default()
            };
            let pair = LinkConfig {
                jitter,
                pairs: vec![PairOverride {
                    jitter_ms: Some(bad),
                    ..PairOverride::default()
                }],
                ..LinkConfig::default()
            };
            for (c, key) in [(base, "jitter_ms"), (pair, "pairs[0].jitter_ms")] {
                let e = RadioModel::new(&c, 1, NodeId(2), Instant::ZERO).unwrap_err();
                assert_eq!(e.key, key, "{jitter:?} {bad}");
            }
        }
    }
}
