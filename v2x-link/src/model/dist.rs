//! The few distributions the radio model draws from, on top of `rand`'s
//! uniform `f64` (the workspace builds offline, so `rand_distr` is not used;
//! these are the textbook algorithms, checked by moment tests below).

use rand::Rng;

/// Uniform on `(0, 1]`: safe under `ln`.
pub(crate) fn unit_open<R: Rng + ?Sized>(rng: &mut R) -> f64 {
    1.0 - rng.gen::<f64>()
}

/// Standard normal by Box-Muller (two uniforms per draw, the second variate
/// is discarded so that every call consumes the same number of draws).
pub(crate) fn standard_normal<R: Rng + ?Sized>(rng: &mut R) -> f64 {
    let u1 = unit_open(rng);
    let u2: f64 = rng.gen();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// Gamma(`shape`, scale 1) by Marsaglia and Tsang, "A simple method for
/// generating gamma variables", ACM TOMS 26(3), 2000; for `shape < 1` the
/// boost `Gamma(shape + 1) * U^(1 / shape)` of the same paper. `shape > 0`.
pub(crate) fn gamma<R: Rng + ?Sized>(rng: &mut R, shape: f64) -> f64 {
    debug_assert!(shape > 0.0);
    if shape < 1.0 {
        let boost = unit_open(rng).powf(1.0 / shape);
        return gamma(rng, shape + 1.0) * boost;
    }
    let d = shape - 1.0 / 3.0;
    let c = 1.0 / (9.0 * d).sqrt();
    loop {
        let x = standard_normal(rng);
        let v = 1.0 + c * x;
        if v <= 0.0 {
            continue;
        }
        let v = v * v * v;
        let u = unit_open(rng);
        let x2 = x * x;
        if u < 1.0 - 0.0331 * x2 * x2 || u.ln() < 0.5 * x2 + d * (1.0 - v + v.ln()) {
            return d * v;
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
    fn normal_has_mean_0_and_variance_1() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let n = 50_000;
        let xs: Vec<f64> = (0..n).map(|_| standard_normal(&mut rng)).collect();
        let (mean, var) = moments(&xs);
        // sd of the mean 1/sqrt(n); of the variance sqrt(2/n).
        let n = n as f64;
        assert!(mean.abs() < 4.5 / n.sqrt(), "mean {mean}");
        assert!((var - 1.0).abs() < 4.5 * (2.0 / n).sqrt(), "var {var}");
    }

    #[test]
    fn gamma_has_mean_and_variance_equal_to_its_shape() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let n = 50_000;
        for shape in [0.75, 1.5, 4.0] {
            let xs: Vec<f64> = (0..n).map(|_| gamma(&mut rng, shape)).collect();
            let (mean, var) = moments(&xs);
            // Gamma(k, 1): mean k, variance k, fourth central moment
            // 3k^2 + 6k, so var(sample variance) ~ (3k^2 + 6k - k^2) / n.
            let n = n as f64;
            let sd_mean = (shape / n).sqrt();
            let sd_var = ((2.0 * shape * shape + 6.0 * shape) / n).sqrt();
            assert!(
                (mean - shape).abs() < 4.5 * sd_mean,
                "k {shape}: mean {mean}"
            );
            assert!((var - shape).abs() < 4.5 * sd_var, "k {shape}: var {var}");
            assert!(xs.iter().all(|x| *x > 0.0));
        }
    }
}
