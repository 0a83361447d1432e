//! χ² distribution functions (no_std): survival function and quantile.

const EPS: f64 = 1e-15;
const TINY: f64 = 1e-300;
const MAX_TERMS: u32 = 1000;

/// Regularised upper incomplete gamma function Q(a, x) = Γ(a, x)/Γ(a), for a > 0, x ≥ 0.
/// Returns NaN for arguments outside that domain.
pub fn gamma_q(a: f64, x: f64) -> f64 {
    if !(a > 0.0) || !(x >= 0.0) {
        return f64::NAN;
    }
    if x == f64::INFINITY {
        return 0.0;
    }
    if x == 0.0 {
        return 1.0;
    }
    let log_prefactor = -x + a * libm::log(x) - libm::lgamma(a);
    if x < a + 1.0 {
        // Series for P(a, x).
        let (mut ap, mut del) = (a, 1.0 / a);
        let mut sum = del;
        for _ in 0..MAX_TERMS {
            ap += 1.0;
            del *= x / ap;
            sum += del;
            if libm::fabs(del) < libm::fabs(sum) * EPS {
                break;
            }
        }
        (1.0 - sum * libm::exp(log_prefactor)).clamp(0.0, 1.0)
    } else {
        // Continued fraction for Q(a, x) (modified Lentz).
        let mut b = x + 1.0 - a;
        let mut c = 1.0 / TINY;
        let mut d = 1.0 / b;
        let mut h = d;
        for i in 1..MAX_TERMS {
            let an = -(i as f64) * (i as f64 - a);
            b += 2.0;
            d = an * d + b;
            if libm::fabs(d) < TINY {
                d = TINY;
            }
            c = b + an / c;
            if libm::fabs(c) < TINY {
                c = TINY;
            }
            d = 1.0 / d;
            let del = d * c;
            h *= del;
            if libm::fabs(del - 1.0) < EPS {
                break;
            }
        }
        (libm::exp(log_prefactor) * h).clamp(0.0, 1.0)
    }
}

/// P(X > x) for X ~ χ²(dof). NaN for dof = 0 or a negative or NaN x.
pub fn chi2_sf(x: f64, dof: u32) -> f64 {
    if dof == 0 {
        return f64::NAN;
    }
    gamma_q(dof as f64 / 2.0, x / 2.0)
}

/// The value x with P(X > x) = alpha for X ~ χ²(dof): the test's critical value.
/// NaN for dof = 0 or alpha outside (0, 1).
pub fn chi2_critical(alpha: f64, dof: u32) -> f64 {
    if dof == 0 || !(alpha > 0.0 && alpha < 1.0) {
        return f64::NAN;
    }
    let mut hi = dof as f64 + 10.0;
    while chi2_sf(hi, dof) > alpha && hi < 1e7 {
        hi *= 2.0;
    }
    let mut lo = 0.0;
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if chi2_sf(mid, dof) > alpha {
            lo = mid;
        } else {
            hi = mid;
        }
        if hi - lo <= 1e-12 * hi {
            break;
        }
    }
    0.5 * (lo + hi)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn critical_values_match_the_tables() {
        // Reference: localization-math.md §7.2 / standard χ² tables.
        let table = [
            (3, 0.05, 7.815),
            (3, 0.001, 16.266),
            (6, 0.05, 12.592),
            (6, 0.01, 16.812),
            (12, 0.001, 32.909),
            (30, 0.01, 50.892),
        ];
        for (dof, alpha, expected) in table {
            let got = chi2_critical(alpha, dof);
            assert!(
                (got - expected).abs() < 2e-3,
                "dof {dof} alpha {alpha}: {got}"
            );
            assert!((chi2_sf(got, dof) - alpha).abs() < 1e-9);
        }
    }

    #[test]
    fn survival_function_edges() {
        assert_eq!(chi2_sf(0.0, 4), 1.0);
        assert_eq!(chi2_sf(f64::INFINITY, 4), 0.0);
        assert!(chi2_sf(f64::NAN, 4).is_nan());
        assert!(chi2_sf(1.0, 0).is_nan());
        // χ²(2) has sf exp(-x/2).
        assert!((chi2_sf(3.0, 2) - libm::exp(-1.5)).abs() < 1e-13);
    }
}
