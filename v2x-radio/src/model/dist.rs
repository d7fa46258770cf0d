//! The two laws the radio model draws besides plain uniforms (those are
//! `rand`'s `Standard` `f64`, in `[0, 1)`), built once from a checked
//! configuration on top of `rand_distr`:
//!
//! - [`JitterDist`]: the latency jitter. `uniform` is `rand`'s
//!   `Uniform::new_inclusive(0, jitter_ms)`, `exponential` is
//!   `rand_distr::Exp` of mean `jitter_ms`, and `normal` is the half-normal
//!   `|N(0, jitter_ms)|` (`rand_distr` has no half-normal: this folds its
//!   `Normal`).
//! - [`Fading`]: the Nakagami power gain, `rand_distr::Gamma(m, 1/m)` (mean
//!   1), for the two shapes the model switches between.
//!
//! Every constructor returns a [`ConfigError`] where `rand` or `rand_distr`
//! would reject (or, for `Uniform`, panic on) a parameter, so sampling
//! never panics. Each draw multiplies a standard variate by the scale, so
//! how many words of the stream a draw consumes (`Uniform`: one; the
//! ziggurat `Normal` and `Exp`: one, rarely more; `Gamma`: a rejection
//! loop) depends on the stream and, for `Gamma`, on the shape, never on
//! `jitter_ms` or on a frame's fate.

use rand::distributions::Uniform;
use rand::Rng;
use rand_distr::{Distribution, Exp, Gamma, Normal};

use crate::config::{ConfigError, Jitter};

/// The jitter law of a pair, in ms.
#[derive(Debug, Clone, Copy)]
pub(crate) enum JitterDist {
    /// Uniform in `[0, jitter_ms]`.
    Uniform(Uniform<f64>),
    /// `|N(0, jitter_ms)|`.
    HalfNormal(Normal<f64>),
    /// Exponential of mean `jitter_ms`.
    Exponential(Exp<f64>),
}

impl JitterDist {
    /// The `kind` law of scale `jitter_ms`; `key` names the value in the
    /// error (`jitter_ms`, `pairs[2].jitter_ms`).
    pub(crate) fn new(kind: Jitter, jitter_ms: f64, key: &str) -> Result<Self, ConfigError> {
        let err = |problem: String| ConfigError {
            key: key.into(),
            problem,
        };
        // `Uniform` asserts instead of returning an error, and `Normal`
        // accepts a negative deviation: check before building either.
        if !(jitter_ms.is_finite() && jitter_ms >= 0.0) {
            return Err(err(format!("{jitter_ms} must be finite and >= 0")));
        }
        Ok(match kind {
            Jitter::Uniform => JitterDist::Uniform(Uniform::new_inclusive(0.0, jitter_ms)),
            Jitter::Normal => JitterDist::HalfNormal(
                Normal::new(0.0, jitter_ms).map_err(|e| err(format!("normal jitter: {e}")))?,
            ),
            // Mean `jitter_ms`, so rate `1 / jitter_ms` (infinite at 0: every
            // draw is then 0).
            Jitter::Exponential => JitterDist::Exponential(
                Exp::new(1.0 / jitter_ms).map_err(|e| err(format!("exponential jitter: {e}")))?,
            ),
        })
    }

    /// One jitter draw (ms), `>= 0`.
    pub(crate) fn sample<R: Rng + ?Sized>(&self, rng: &mut R) -> f64 {
        match self {
            JitterDist::Uniform(d) => d.sample(rng),
            // For a zero-mean normal, folding at 0 and truncating at 0
            // (resampling negatives) give the same half-normal law; folding
            // takes one normal draw per frame.
            JitterDist::HalfNormal(d) => d.sample(rng).abs(),
            JitterDist::Exponential(d) => d.sample(rng),
        }
    }
}

/// The Nakagami-m power gain: `Gamma(m, 1/m)`, mean 1, variance `1/m`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Fading {
    near: Gamma<f64>,
    far: Gamma<f64>,
}

impl Fading {
    /// The gains of shapes `near_m` and `far_m`.
    pub(crate) fn new(near_m: f64, far_m: f64) -> Result<Self, ConfigError> {
        let gain = |m: f64| {
            Gamma::new(m, 1.0 / m).map_err(|e| ConfigError {
                key: "model".into(),
                problem: format!("nakagami shape {m}: {e}"),
            })
        };
        Ok(Fading {
            near: gain(near_m)?,
            far: gain(far_m)?,
        })
    }

    /// One power gain, of the near shape if `near`, else of the far one.
    pub(crate) fn sample<R: Rng + ?Sized>(&self, rng: &mut R, near: bool) -> f64 {
        if near {
            self.near.sample(rng)
        } else {
            self.far.sample(rng)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    /// Sample mean and variance.
    fn moments(xs: &[f64]) -> (f64, f64) {
        let n = xs.len() as f64;
        let mean = xs.iter().sum::<f64>() / n;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0);
        (mean, var)
    }

    #[test]
    fn half_normal_has_the_folded_moments() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let n = 50_000;
        let sd = 2.0;
        let d = JitterDist::new(Jitter::Normal, sd, "jitter_ms").unwrap();
        let xs: Vec<f64> = (0..n).map(|_| d.sample(&mut rng)).collect();
        let (mean, var) = moments(&xs);
        // |N(0, s)|: E x = s sqrt(2/pi) =: m, E x^2 = s^2, E x^3 = 2 s^2 m,
        // E x^4 = 3 s^4; so variance v = s^2 - m^2 and fourth central
        // moment mu4 = 3 s^4 - 2 s^2 m^2 - 3 m^4, and the sample variance
        // has variance ~ (mu4 - v^2) / n.
        let s2 = sd * sd;
        let m = sd * (2.0 / std::f64::consts::PI).sqrt();
        let v = s2 - m * m;
        let mu4 = 3.0 * s2 * s2 - 2.0 * s2 * m * m - 3.0 * m.powi(4);
        let n = n as f64;
        assert!((mean - m).abs() < 4.5 * (v / n).sqrt(), "mean {mean}");
        assert!(
            (var - v).abs() < 4.5 * ((mu4 - v * v) / n).sqrt(),
            "var {var}"
        );
        assert!(xs.iter().all(|x| *x >= 0.0));
    }

    #[test]
    fn nakagami_gain_has_mean_1_and_variance_1_over_m() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let n = 50_000;
        let f = Fading::new(1.5, 0.75).unwrap();
        for (near, m) in [(true, 1.5), (false, 0.75)] {
            let xs: Vec<f64> = (0..n).map(|_| f.sample(&mut rng, near)).collect();
            let (mean, var) = moments(&xs);
            // Gamma(k, 1) has mean k, variance k and fourth central moment
            // 3k^2 + 6k, so var(sample variance) ~ (2k^2 + 6k) / n; scaled
            // by 1/m = 1/k: divide the mean's sd by k, the variance's by k^2.
            let n = n as f64;
            let sd_mean = (m / n).sqrt() / m;
            let sd_var = ((2.0 * m * m + 6.0 * m) / n).sqrt() / (m * m);
            assert!((mean - 1.0).abs() < 4.5 * sd_mean, "m {m}: mean {mean}");
            assert!((var - 1.0 / m).abs() < 4.5 * sd_var, "m {m}: var {var}");
            assert!(xs.iter().all(|x| *x > 0.0));
        }
    }

    #[test]
    fn bad_shapes_are_config_errors_not_panics() {
        for bad in [0.0, -1.0, f64::NAN] {
            assert_eq!(Fading::new(bad, 0.75).unwrap_err().key, "model");
            assert_eq!(Fading::new(1.5, bad).unwrap_err().key, "model");
        }
    }

    #[test]
    fn bad_scales_are_config_errors_not_panics() {
        for kind in [Jitter::Uniform, Jitter::Normal, Jitter::Exponential] {
            for bad in [-1.0, f64::NAN, f64::INFINITY] {
                let e = JitterDist::new(kind, bad, "pairs[0].jitter_ms").unwrap_err();
                assert_eq!(e.key, "pairs[0].jitter_ms");
            }
            let zero = JitterDist::new(kind, 0.0, "jitter_ms").unwrap();
            let mut rng = ChaCha8Rng::seed_from_u64(1);
            assert!((0..100).all(|_| zero.sample(&mut rng) == 0.0), "{kind:?}");
        }
    }
}
