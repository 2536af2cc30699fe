//! Planned tail motions (Sect. 5): cubic point-to-point in joint space, sine
//! trajectories, the COM angle of a bent arc (Eq. 86) and its inverse, and the
//! PT↔R3 direction matching of E2 and E3.

use std::f64::consts::{FRAC_PI_2, TAU};

/// `s ↦ 3s² − 2s³` on [0, 1] (zero end velocities), held outside.
pub fn cubic(q0: f64, q1: f64, t: f64, duration: f64) -> f64 {
    let s = (t / duration).clamp(0.0, 1.0);
    q0 + (q1 - q0) * s * s * (3.0 - 2.0 * s)
}

/// `a·sin(2π t / period)`
pub fn sine(amplitude: f64, period: f64, t: f64) -> f64 {
    amplitude * (TAU * t / period).sin()
}

/// `(α − sin α)` without cancellation near 0.
fn alpha_minus_sin(a: f64) -> f64 {
    if a.abs() < 0.5 {
        // α³/6 − α⁵/120 + α⁷/5040 − α⁹/362880 + α¹¹/39916800 − …
        let a2 = a * a;
        let mut term = a * a2 / 6.0;
        let mut sum = term;
        for k in 2..12 {
            let k = k as f64;
            term *= -a2 / ((2.0 * k) * (2.0 * k + 1.0));
            sum += term;
        }
        sum
    } else {
        a - a.sin()
    }
}

/// Eq. 86: the COM angle of a uniform arc of central angle `α_c`,
/// `tan θ_com = (α_c − sin α_c)/(1 − cos α_c)`; odd in α_c.
pub fn com_angle(alpha_c: f64) -> f64 {
    let a = alpha_c.abs();
    let d = 2.0 * (0.5 * a).sin().powi(2); // 1 − cos α, exactly
    alpha_c.signum() * alpha_minus_sin(a).atan2(d)
}

/// `dθ_com/dα_c` of Eq. 86 (zero at α_c = 2π, where the arc closes).
pub fn com_angle_slope(alpha_c: f64) -> f64 {
    let a = alpha_c.abs();
    if a < 1e-4 {
        return 1.0 / 3.0;
    }
    let (n, d) = (alpha_minus_sin(a), 2.0 * (0.5 * a).sin().powi(2));
    (d * d - n * a.sin()) / (n * n + d * d)
}

/// Inverse of Eq. 86 on [−90°, 90°]: the central angle whose arc has COM
/// angle `theta` (bracketed Newton on (0, 2π]). Errors outside the range.
pub fn arc_angle(theta: f64) -> Result<f64, String> {
    if !theta.is_finite() || theta.abs() > FRAC_PI_2 + 1e-15 {
        return Err(format!(
            "COM angle {:.3}° is outside [−90°, 90°]",
            theta.to_degrees()
        ));
    }
    let t = theta.abs().min(FRAC_PI_2);
    if t == 0.0 {
        return Ok(0.0);
    }
    let (mut lo, mut hi) = (0.0, TAU);
    let mut a = (3.0 * t).min(TAU); // θ ≈ α/3 near 0
    for _ in 0..200 {
        let f = com_angle(a) - t;
        if f == 0.0 {
            break;
        }
        if f > 0.0 {
            hi = a;
        } else {
            lo = a;
        }
        let s = com_angle_slope(a);
        let newton = a - f / s;
        a = if s > 0.0 && newton > lo && newton < hi {
            newton
        } else {
            0.5 * (lo + hi)
        };
        if hi - lo < 1e-15 * TAU || (f / s).abs() < 1e-16 * a {
            break;
        }
    }
    Ok(theta.signum() * a)
}

/// `dα_c/dθ_com`, for target rates.
pub fn arc_angle_slope(alpha_c: f64) -> f64 {
    1.0 / com_angle_slope(alpha_c)
}

/// PT angles `(θ_ta, θ_tb)` giving the tail direction `Ry(α)·Rx(θ_com)·[0, −1, 0]` (E2).
pub fn pendulum_for_roll(theta_com: f64, alpha: f64) -> (f64, f64) {
    let ta = (theta_com.sin() * alpha.cos()).atan2(theta_com.cos());
    let tb = (-theta_com.sin() * alpha.sin()).asin();
    (ta, tb)
}

/// PT tail direction `Rx(θ_ta)·Rz(θ_tb)·[0, −1, 0]` (in the torso frame).
pub fn pendulum_direction(ta: f64, tb: f64) -> [f64; 3] {
    // Rz(θ_tb)[0,−1,0] = [sin θ_tb, −cos θ_tb, 0], then Rx(θ_ta)
    let (st, ct) = (tb.sin(), tb.cos());
    [st, -ct * ta.cos(), -ct * ta.sin()]
}

/// R3 direction `Ry(α)·Rx(θ_com)·[0, −1, 0]`.
pub fn r3_direction(theta_com: f64, alpha: f64) -> [f64; 3] {
    let (s, c) = (theta_com.sin(), theta_com.cos());
    [-s * alpha.sin(), -c, -s * alpha.cos()]
}

/// `(θ_com, α)` of the R3 for a unit tail direction d (E3): `θ_com = acos(−d_y)`,
/// α from `Ry(α)Rx(θ_com)[0,−1,0] = d`.
pub fn r3_for_direction(d: [f64; 3]) -> (f64, f64) {
    let theta = (-d[1]).clamp(-1.0, 1.0).acos();
    (theta, (-d[0]).atan2(-d[2]))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn arc_angle_inverts_eq86_to_1e12_on_0_to_90_degrees() {
        for k in 1..=9000 {
            let th = (k as f64 * 0.01).to_radians();
            let a = arc_angle(th).unwrap();
            assert!(
                (com_angle(a) - th).abs() < 1e-12,
                "θ = {}°: {}",
                k as f64 * 0.01,
                com_angle(a) - th
            );
            assert!((arc_angle(-th).unwrap() + a).abs() == 0.0);
        }
        assert!((arc_angle(FRAC_PI_2).unwrap() - TAU).abs() < 1e-6);
        assert!(arc_angle(1.0e-9).unwrap() > 0.0);
        assert!(arc_angle(1.6).is_err() && arc_angle(f64::NAN).is_err());
    }

    #[test]
    fn eq86_round_trips_from_the_arc_side() {
        for k in 1..600 {
            let a = k as f64 * 0.01;
            let back = arc_angle(com_angle(a)).unwrap();
            assert!((back - a).abs() < 1e-9 * a.max(1.0), "α = {a}: {back}");
        }
    }

    #[test]
    fn small_arcs_have_a_third_of_their_angle() {
        assert!((com_angle(1e-6) - 1e-6 / 3.0).abs() < 1e-18);
        assert!(
            (com_angle_slope(0.2) - (com_angle(0.2 + 1e-6) - com_angle(0.2 - 1e-6)) / 2e-6).abs()
                < 1e-8
        );
    }

    #[test]
    fn pt_and_r3_directions_match_in_e2_and_e3() {
        for &(th, al) in &[(0.3, 0.2), (1.2, 0.7), (0.7, 1.5), (1.4, 0.01)] {
            let (ta, tb) = pendulum_for_roll(th, al);
            let (p, r) = (pendulum_direction(ta, tb), r3_direction(th, al));
            for i in 0..3 {
                assert!((p[i] - r[i]).abs() < 1e-12, "{p:?} vs {r:?}");
            }
            let (th2, al2) = r3_for_direction(r);
            assert!((th2 - th).abs() < 1e-12 && (al2 - al).abs() < 1e-12);
        }
    }

    #[test]
    fn cubic_has_zero_end_rates_and_hits_its_ends() {
        assert_eq!(cubic(1.0, 3.0, 0.0, 0.3), 1.0);
        assert_eq!(cubic(1.0, 3.0, 0.3, 0.3), 3.0);
        assert!((cubic(1.0, 3.0, 0.15, 0.3) - 2.0).abs() < 1e-15);
        let h = 1e-7;
        assert!((cubic(0.0, 1.0, h, 0.3) / h).abs() < 1e-5);
    }
}
