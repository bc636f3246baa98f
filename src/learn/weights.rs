//! A particle filter's weights: log weights normalised, weights from them, and systematic
//! resampling (Kitagawa 1996; Douc, Cappe and Moulines 2005 on its low variance).

/// Shift `log_w` so that its largest is 0 (all 0 when none is finite).
pub fn lse_normalise(log_w: &mut [f64]) {
    let m = log_w.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    if m.is_finite() {
        log_w.iter_mut().for_each(|w| *w -= m);
    } else {
        log_w.iter_mut().for_each(|w| *w = 0.0);
    }
}

/// ln sum exp of `v` (the largest taken out first); -inf for none, or when all are -inf.
pub fn log_sum_exp(v: impl Iterator<Item = f64>) -> f64 {
    let v: Vec<f64> = v.collect();
    let m = v.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    if !m.is_finite() {
        return m;
    }
    m + v.iter().map(|x| (x - m).exp()).sum::<f64>().ln()
}

/// Normalised weights of log weights.
pub fn weights(log_w: &[f64]) -> Vec<f64> {
    let w: Vec<f64> = log_w.iter().map(|l| l.exp()).collect();
    let s: f64 = w.iter().sum();
    w.into_iter().map(|x| x / s).collect()
}

/// Systematic resampling: indices of `n` draws from `w` (normalised).
pub fn systematic(w: &[f64], n: usize, u0: f64) -> Vec<usize> {
    let mut out = Vec::with_capacity(n);
    let (mut c, mut i) = (w[0], 0);
    for k in 0..n {
        let u = (u0 + k as f64) / n as f64;
        while u > c && i + 1 < w.len() {
            i += 1;
            c += w[i];
        }
        out.push(i);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn weights_sum_to_one_in_the_ratio_of_their_exponentials() {
        let mut lw = vec![-1000.0, -1000.0 + 2f64.ln(), -1000.0 + 4f64.ln()];
        lse_normalise(&mut lw);
        assert_eq!(lw[2], 0.0);
        let w = weights(&lw);
        for (a, b) in w.iter().zip([1.0 / 7.0, 2.0 / 7.0, 4.0 / 7.0]) {
            assert!((a - b).abs() < 1e-12, "{w:?}");
        }
        let mut none = vec![f64::NEG_INFINITY; 2];
        lse_normalise(&mut none);
        assert_eq!(weights(&none), vec![0.5, 0.5]);
    }

    #[test]
    fn systematic_resampling_draws_each_particle_its_share_of_n() {
        // n u_k = u0 + k strata: a particle of weight w gets floor or ceil of n w draws (for
        // u0 inside (0, 1): at u0 = 0 a stratum starts on a cumulative weight, a tie).
        let w = [0.5, 0.25, 0.125, 0.125];
        for u0 in [0.01, 0.3, 0.99] {
            let idx = systematic(&w, 8, u0);
            let count = |i: usize| idx.iter().filter(|&&k| k == i).count();
            assert_eq!(
                (count(0), count(1), count(2), count(3)),
                (4, 2, 1, 1),
                "{u0}"
            );
            assert!(idx.windows(2).all(|p| p[0] <= p[1]), "in order");
        }
    }
}
