//! Exact conversion between a relaxation series (Generalized Maxwell) and a creep series
//! (Generalized Kelvin) by Laplace-domain partial fractions.
//!
//! Creep compliance and relaxation modulus are Stieltjes inverses, int_0^t E(t-s) dD(s) = 1, so
//! in the Laplace domain s^2 E-bar(s) D-bar(s) = 1. With Q(s) = s E-bar(s) (the operational
//! modulus of a Prony series) D-bar(s) = 1 / (s Q(s)), whose poles are the roots of Q: real,
//! negative and simple, one between each pair of consecutive poles -1/tau_n of Q (Q' > 0 there),
//! so bisection finds them all. The residue 1 / (r Q'(r)) at a root r is the compliance of one
//! Kelvin element with retardation time -1/r. The way back uses C(s) = s D-bar(s) the same way
//! (C' < 0 between its poles).

use super::kelvin::{GeneralizedKelvin, KelvinElement};
use super::maxwell::{GeneralizedMaxwell, MaxwellArm};

/// The root of a function that changes sign exactly once on the open interval (lo, hi) where
/// it is continuous, by bisection to the last representable bit.
fn bisect(f: impl Fn(f64) -> f64, mut lo: f64, mut hi: f64) -> f64 {
    let f_lo_sign = f(lo + (hi - lo) * 1e-12) > 0.0;
    for _ in 0..2000 {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if (f(mid) > 0.0) == f_lo_sign {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// Poles -1/tau of a series, most negative first, with equal times merged (their terms add).
fn merged_poles(times_and_weights: impl Iterator<Item = (f64, f64)>) -> Vec<(f64, f64)> {
    let mut v: Vec<(f64, f64)> = times_and_weights.collect();
    v.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut out: Vec<(f64, f64)> = Vec::with_capacity(v.len());
    for (t, w) in v {
        match out.last_mut() {
            Some(last) if (last.0 - t).abs() <= 1e-13 * t => last.1 += w,
            _ => out.push((t, w)),
        }
    }
    // -1/tau ascending means tau ascending.
    out.into_iter().map(|(t, w)| (-1.0 / t, w)).collect()
}

/// The creep compliance of a Generalized Maxwell model, as a Generalized Kelvin series.
pub fn maxwell_to_kelvin(gm: &GeneralizedMaxwell) -> GeneralizedKelvin {
    let arms = merged_poles(
        gm.arms
            .iter()
            .map(|a| (a.relaxation_time_s(), a.modulus_pa)),
    );
    let e_inf = gm.equilibrium_modulus_pa;
    // Q(s) = E_inf + sum E_n s tau_n / (1 + s tau_n), with tau_n = -1/p_n.
    let q = |s: f64| -> f64 {
        e_inf
            + arms
                .iter()
                .map(|&(p, e)| {
                    let st = -s / p;
                    e * st / (1.0 + st)
                })
                .sum::<f64>()
    };
    let dq = |s: f64| -> f64 {
        arms.iter()
            .map(|&(p, e)| {
                let tau = -1.0 / p;
                e * tau / (1.0 + s * tau).powi(2)
            })
            .sum::<f64>()
    };
    let mut brackets: Vec<(f64, f64)> = arms.windows(2).map(|w| (w[0].0, w[1].0)).collect();
    if e_inf > 0.0 {
        if let Some(&(p_last, _)) = arms.last() {
            brackets.push((p_last, 0.0));
        }
    }
    let elements = brackets
        .into_iter()
        .map(|(lo, hi)| {
            let r = bisect(q, lo, hi);
            let compliance = -1.0 / (r * dq(r));
            let modulus_pa = 1.0 / compliance;
            KelvinElement {
                modulus_pa,
                viscosity_pa_s: modulus_pa * (-1.0 / r),
            }
        })
        .collect();
    GeneralizedKelvin {
        instant_modulus_pa: gm.glassy_modulus_pa(),
        flow_viscosity_pa_s: (e_inf == 0.0)
            .then(|| gm.arms.iter().map(|a| a.viscosity_pa_s).sum::<f64>()),
        elements,
    }
}

/// The relaxation modulus of a Generalized Kelvin model, as a Generalized Maxwell series
/// (E_e = 0 when the model flows).
pub fn kelvin_to_maxwell(gk: &GeneralizedKelvin) -> GeneralizedMaxwell {
    let elements = merged_poles(
        gk.elements
            .iter()
            .map(|e| (e.retardation_time_s(), 1.0 / e.modulus_pa)),
    );
    let j0 = 1.0 / gk.instant_modulus_pa;
    let flow = gk.flow_viscosity_pa_s;
    // C(s) = 1/E_1 + 1/(eta_1 s) + sum J_k / (1 + s lambda_k), with lambda_k = -1/p_k.
    let c = |s: f64| -> f64 {
        j0 + flow.map(|eta| 1.0 / (eta * s)).unwrap_or(0.0)
            + elements
                .iter()
                .map(|&(p, j)| j / (1.0 - s / p))
                .sum::<f64>()
    };
    let dc = |s: f64| -> f64 {
        -flow.map(|eta| 1.0 / (eta * s * s)).unwrap_or(0.0)
            - elements
                .iter()
                .map(|&(p, j)| {
                    let lam = -1.0 / p;
                    j * lam / (1.0 + s * lam).powi(2)
                })
                .sum::<f64>()
    };
    let mut poles: Vec<f64> = elements.iter().map(|&(p, _)| p).collect();
    if flow.is_some() {
        poles.push(0.0);
    }
    let mut brackets: Vec<(f64, f64)> = Vec::new();
    if let Some(&first) = poles.first() {
        // Left of the most negative pole C falls from 1/E_1 > 0 to -inf: one root.
        // The root sits near -E_1 (1/eta_1 + sum J_k / lambda_k) when E_1 is the stiffest part.
        let rate = flow.map(|eta| 1.0 / eta).unwrap_or(0.0)
            + elements.iter().map(|&(p, j)| -j * p).sum::<f64>();
        let mut width = first.abs().max(gk.instant_modulus_pa * rate);
        let mut lo = first - width;
        while c(lo) <= 0.0 && lo.is_finite() {
            width *= 2.0;
            lo = first - width;
        }
        brackets.push((lo, first));
    }
    brackets.extend(poles.windows(2).map(|w| (w[0], w[1])));
    let arms = brackets
        .into_iter()
        .map(|(lo, hi)| {
            let r = bisect(c, lo, hi);
            let modulus_pa = 1.0 / (r * dc(r));
            MaxwellArm {
                modulus_pa,
                viscosity_pa_s: modulus_pa * (-1.0 / r),
            }
        })
        .collect();
    let equilibrium_modulus_pa = match flow {
        Some(_) => 0.0,
        None => 1.0 / (j0 + elements.iter().map(|&(_, j)| j).sum::<f64>()),
    };
    GeneralizedMaxwell {
        equilibrium_modulus_pa,
        arms,
    }
}
