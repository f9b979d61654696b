//! Second-order forward differentiation: a number carrying its gradient and Hessian with respect
//! to N variables, so that one evaluation of a bond's energy gives the energy, the internal
//! forces (gradient) and the consistent tangent (Hessian), exact to rounding and symmetric by
//! construction. Only the upper triangle of the Hessian (h[a][b], b >= a) is computed;
//! [`Jet::hessian`] returns the full matrix.

use std::ops::{Add, Mul, Neg, Sub};

/// A value with its gradient and (symmetric, fully stored) Hessian in N variables.
#[derive(Clone, Copy, Debug)]
pub struct Jet<const N: usize> {
    pub v: f64,
    pub g: [f64; N],
    /// Upper triangle (b >= a) only.
    pub h: [[f64; N]; N],
}

impl<const N: usize> Jet<N> {
    /// A constant.
    pub fn cst(v: f64) -> Self {
        Jet {
            v,
            g: [0.0; N],
            h: [[0.0; N]; N],
        }
    }

    /// Variable number `k` at value `v`.
    pub fn var(v: f64, k: usize) -> Self {
        let mut j = Jet::cst(v);
        j.g[k] = 1.0;
        j
    }

    /// A jet in N variables from one in M of them, its variables placed at `at..at + M`.
    pub fn embed<const M: usize>(j: &Jet<M>, at: usize) -> Self {
        let mut out = Jet::cst(j.v);
        for a in 0..M {
            out.g[at + a] = j.g[a];
            for b in a..M {
                out.h[at + a][at + b] = j.h[a][b];
            }
        }
        out
    }

    /// The full (symmetric) Hessian.
    pub fn hessian(&self) -> [[f64; N]; N] {
        let mut h = self.h;
        for a in 0..N {
            for b in 0..a {
                h[a][b] = h[b][a];
            }
        }
        h
    }

    /// f(self) given f, f' and f'' at self.v (chain rule to second order).
    pub fn apply(self, f: f64, d1: f64, d2: f64) -> Self {
        let mut out = Jet::cst(f);
        for a in 0..N {
            out.g[a] = d1 * self.g[a];
            for b in a..N {
                out.h[a][b] = d1 * self.h[a][b] + d2 * self.g[a] * self.g[b];
            }
        }
        out
    }

    pub fn sqrt(self) -> Self {
        let s = self.v.sqrt();
        self.apply(s, 0.5 / s, -0.25 / (s * self.v))
    }

    pub fn recip(self) -> Self {
        let r = 1.0 / self.v;
        self.apply(r, -r * r, 2.0 * r * r * r)
    }

    pub fn scale(self, s: f64) -> Self {
        let mut out = self;
        out.v *= s;
        for a in 0..N {
            out.g[a] *= s;
            for b in a..N {
                out.h[a][b] *= s;
            }
        }
        out
    }

    /// The value of a power series sum c_k x^k (with its derivatives) at this jet.
    pub fn series(self, c: &[f64]) -> Self {
        let x = self.v;
        let (mut f, mut d1, mut d2) = (0.0, 0.0, 0.0);
        for &ck in c.iter().rev() {
            d2 = d2 * x + 2.0 * d1;
            d1 = d1 * x + f;
            f = f * x + ck;
        }
        self.apply(f, d1, d2)
    }
}

impl<const N: usize> Add for Jet<N> {
    type Output = Self;
    fn add(self, o: Self) -> Self {
        let mut out = self;
        out.v += o.v;
        for a in 0..N {
            out.g[a] += o.g[a];
            for b in a..N {
                out.h[a][b] += o.h[a][b];
            }
        }
        out
    }
}

impl<const N: usize> Sub for Jet<N> {
    type Output = Self;
    fn sub(self, o: Self) -> Self {
        self + (-o)
    }
}

impl<const N: usize> Neg for Jet<N> {
    type Output = Self;
    fn neg(self) -> Self {
        self.scale(-1.0)
    }
}

impl<const N: usize> Mul for Jet<N> {
    type Output = Self;
    fn mul(self, o: Self) -> Self {
        let mut out = Jet::cst(self.v * o.v);
        for a in 0..N {
            out.g[a] = self.v * o.g[a] + o.v * self.g[a];
            for b in a..N {
                // The outer products summed first: h stays exactly symmetric.
                out.h[a][b] = self.v * o.h[a][b]
                    + o.v * self.h[a][b]
                    + (self.g[a] * o.g[b] + o.g[a] * self.g[b]);
            }
        }
        out
    }
}

impl<const N: usize> Add<f64> for Jet<N> {
    type Output = Self;
    fn add(self, o: f64) -> Self {
        let mut out = self;
        out.v += o;
        out
    }
}

impl<const N: usize> Mul<f64> for Jet<N> {
    type Output = Self;
    fn mul(self, o: f64) -> Self {
        self.scale(o)
    }
}

/// Vectors of jets.
pub type V3<const N: usize> = [Jet<N>; 3];

pub fn dot<const N: usize>(a: &V3<N>, b: &V3<N>) -> Jet<N> {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

pub fn cross<const N: usize>(a: &V3<N>, b: &V3<N>) -> V3<N> {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

pub fn add3<const N: usize>(a: &V3<N>, b: &V3<N>) -> V3<N> {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

pub fn sub3<const N: usize>(a: &V3<N>, b: &V3<N>) -> V3<N> {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

pub fn scale3<const N: usize>(s: Jet<N>, a: &V3<N>) -> V3<N> {
    [s * a[0], s * a[1], s * a[2]]
}

/// a.b for a constant a.
pub fn dot_c<const N: usize>(a: [f64; 3], b: &V3<N>) -> Jet<N> {
    b[0] * a[0] + b[1] * a[1] + b[2] * a[2]
}

pub fn cst3<const N: usize>(a: [f64; 3]) -> V3<N> {
    [Jet::cst(a[0]), Jet::cst(a[1]), Jet::cst(a[2])]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn derivatives_of_a_known_function() {
        // f(x, y) = sqrt(x) * y^2 + 1/(x y) at (2, 3).
        let x = Jet::<2>::var(2.0, 0);
        let y = Jet::<2>::var(3.0, 1);
        let f = x.sqrt() * y * y + (x * y).recip();
        let (xv, yv) = (2.0f64, 3.0f64);
        let want_v = xv.sqrt() * yv * yv + 1.0 / (xv * yv);
        let fx = 0.5 / xv.sqrt() * yv * yv - 1.0 / (xv * xv * yv);
        let fy = 2.0 * xv.sqrt() * yv - 1.0 / (xv * yv * yv);
        let fxx = -0.25 * xv.powf(-1.5) * yv * yv + 2.0 / (xv.powi(3) * yv);
        let fxy = yv / xv.sqrt() + 1.0 / (xv * xv * yv * yv);
        let fyy = 2.0 * xv.sqrt() + 2.0 / (xv * yv.powi(3));
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-14 * b.abs().max(1.0);
        assert!(close(f.v, want_v));
        assert!(close(f.g[0], fx) && close(f.g[1], fy));
        assert!(close(f.h[0][0], fxx) && close(f.h[1][1], fyy));
        let h = f.hessian();
        assert!(close(h[0][1], fxy) && close(h[1][0], fxy));
    }

    #[test]
    fn series_matches_the_function() {
        // exp(x) = sum x^k / k!: value and both derivatives equal exp(x).
        let c: Vec<f64> = (0..25)
            .scan(1.0, |f, k| {
                let v = 1.0 / *f;
                *f *= (k + 1) as f64;
                Some(v)
            })
            .collect();
        let x = Jet::<1>::var(0.7, 0).series(&c);
        let e = 0.7f64.exp();
        assert!((x.v - e).abs() < 1e-15 * e);
        assert!((x.g[0] - e).abs() < 1e-14 * e);
        assert!((x.h[0][0] - e).abs() < 1e-14 * e);
    }
}
