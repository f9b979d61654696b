//! One number, four or eight: the arithmetic the bonded law is written in, so that one source
//! gives a scalar law (run tails, reports, the failure solver) and a four-lane AVX2 or eight-lane
//! AVX-512 law (the force pass), with the same bits. Every operation is an IEEE operation rounded once (no estimates),
//! so a lane computes exactly what the scalar code computes.
//!
//! The compiler does not vectorise the whole bonded law on its own: its forty-odd inputs and
//! outputs per slot defeat the loop vectoriser's alias checks, and a lane-array copy of them
//! stalled on store forwarding (a third of the pass, by perf).

use std::ops::{Add, Mul, Neg, Sub};

pub trait Lane:
    Copy + Add<Output = Self> + Sub<Output = Self> + Mul<Output = Self> + Neg<Output = Self>
{
    /// Slots per value.
    const LANES: usize;
    fn splat(x: f64) -> Self;
    /// self * a + b, rounded once.
    fn mul_add(self, a: Self, b: Self) -> Self;
    /// self * a - b, rounded once.
    fn mul_sub(self, a: Self, b: Self) -> Self;
    /// b - self * a, rounded once.
    fn neg_mul_add(self, a: Self, b: Self) -> Self;
    fn abs(self) -> Self;
    /// -1 where self < 0, 1 elsewhere.
    fn sign_of(self) -> Self;
    /// Whether some lane of self is above `limit`.
    fn any_above(self, limit: f64) -> bool;
    /// Lane by lane f(self, other), for the rare exact paths.
    fn map2(self, other: Self, f: impl Fn(f64, f64) -> f64) -> Self;
    /// Lanes from p[0..].
    ///
    /// # Safety
    /// p must point at as many readable f64 as there are lanes.
    unsafe fn load(p: *const f64) -> Self;
    /// Lanes into p[0..].
    ///
    /// # Safety
    /// p must point at as many writable f64 as there are lanes.
    unsafe fn store(self, p: *mut f64);
}

impl Lane for f64 {
    const LANES: usize = 1;
    #[inline(always)]
    fn splat(x: f64) -> Self {
        x
    }
    #[inline(always)]
    fn mul_add(self, a: Self, b: Self) -> Self {
        f64::mul_add(self, a, b)
    }
    #[inline(always)]
    fn mul_sub(self, a: Self, b: Self) -> Self {
        f64::mul_add(self, a, -b)
    }
    #[inline(always)]
    fn neg_mul_add(self, a: Self, b: Self) -> Self {
        f64::mul_add(-self, a, b)
    }
    #[inline(always)]
    fn abs(self) -> Self {
        f64::abs(self)
    }
    #[inline(always)]
    fn sign_of(self) -> Self {
        if self < 0.0 {
            -1.0
        } else {
            1.0
        }
    }
    #[inline(always)]
    fn any_above(self, limit: f64) -> bool {
        self > limit
    }
    #[inline(always)]
    fn map2(self, other: Self, f: impl Fn(f64, f64) -> f64) -> Self {
        f(self, other)
    }
    #[inline(always)]
    unsafe fn load(p: *const f64) -> Self {
        // SAFETY: one readable f64 (caller).
        unsafe { *p }
    }
    #[inline(always)]
    unsafe fn store(self, p: *mut f64) {
        // SAFETY: one writable f64 (caller).
        unsafe { *p = self }
    }
}

#[cfg(target_arch = "x86_64")]
pub use avx512::F64x8;

#[cfg(target_arch = "x86_64")]
mod avx512 {
    use super::Lane;
    use std::arch::x86_64::*;
    use std::ops::{Add, Mul, Neg, Sub};

    /// Eight f64 lanes in one AVX-512 register. Only built inside functions compiled with
    /// AVX-512F enabled, after the CPU was checked for it (`forces::pick_chunk_fn`).
    #[derive(Clone, Copy)]
    pub struct F64x8(__m512d);

    impl F64x8 {
        /// Lanes from s[0..8].
        #[inline(always)]
        pub fn from_slice(s: &[f64]) -> Self {
            assert!(s.len() >= 8);
            // SAFETY: eight readable f64 (asserted); callers run with AVX-512F (type contract).
            F64x8(unsafe { _mm512_loadu_pd(s.as_ptr()) })
        }
        /// Lanes into s[0..8].
        #[inline(always)]
        pub fn to_slice(self, s: &mut [f64]) {
            assert!(s.len() >= 8);
            // SAFETY: as `load`.
            unsafe { _mm512_storeu_pd(s.as_mut_ptr(), self.0) }
        }
        #[inline(always)]
        fn to_array(self) -> [f64; 8] {
            let mut a = [0.0; 8];
            self.to_slice(&mut a);
            a
        }
    }

    macro_rules! binop {
        ($tr:ident, $f:ident, $intr:ident) => {
            impl $tr for F64x8 {
                type Output = F64x8;
                #[inline(always)]
                fn $f(self, o: F64x8) -> F64x8 {
                    // SAFETY: AVX-512F (type contract).
                    F64x8(unsafe { $intr(self.0, o.0) })
                }
            }
        };
    }
    binop!(Add, add, _mm512_add_pd);
    binop!(Sub, sub, _mm512_sub_pd);
    binop!(Mul, mul, _mm512_mul_pd);

    impl Neg for F64x8 {
        type Output = F64x8;
        #[inline(always)]
        fn neg(self) -> F64x8 {
            // SAFETY: AVX-512F (type contract). 0 - x would turn -0 into +0; a sign flip is
            // what scalar negation does.
            F64x8(unsafe {
                _mm512_castsi512_pd(_mm512_xor_si512(
                    _mm512_castpd_si512(self.0),
                    _mm512_set1_epi64(i64::MIN),
                ))
            })
        }
    }

    impl Lane for F64x8 {
        const LANES: usize = 8;
        #[inline(always)]
        fn splat(x: f64) -> Self {
            // SAFETY: AVX-512F (type contract).
            F64x8(unsafe { _mm512_set1_pd(x) })
        }
        #[inline(always)]
        fn mul_add(self, a: Self, b: Self) -> Self {
            // SAFETY: AVX-512F (type contract).
            F64x8(unsafe { _mm512_fmadd_pd(self.0, a.0, b.0) })
        }
        #[inline(always)]
        fn mul_sub(self, a: Self, b: Self) -> Self {
            // SAFETY: AVX-512F (type contract).
            F64x8(unsafe { _mm512_fmsub_pd(self.0, a.0, b.0) })
        }
        #[inline(always)]
        fn neg_mul_add(self, a: Self, b: Self) -> Self {
            // SAFETY: AVX-512F (type contract).
            F64x8(unsafe { _mm512_fnmadd_pd(self.0, a.0, b.0) })
        }
        #[inline(always)]
        fn abs(self) -> Self {
            // SAFETY: AVX-512F (type contract).
            F64x8(unsafe {
                _mm512_castsi512_pd(_mm512_and_si512(
                    _mm512_castpd_si512(self.0),
                    _mm512_set1_epi64(i64::MAX),
                ))
            })
        }
        #[inline(always)]
        fn sign_of(self) -> Self {
            // SAFETY: AVX-512F (type contract).
            unsafe {
                let neg = _mm512_cmp_pd_mask::<_CMP_LT_OQ>(self.0, _mm512_setzero_pd());
                F64x8(_mm512_mask_blend_pd(
                    neg,
                    _mm512_set1_pd(1.0),
                    _mm512_set1_pd(-1.0),
                ))
            }
        }
        #[inline(always)]
        fn any_above(self, limit: f64) -> bool {
            // SAFETY: AVX-512F (type contract).
            unsafe { _mm512_cmp_pd_mask::<_CMP_GT_OQ>(self.0, _mm512_set1_pd(limit)) != 0 }
        }
        #[inline(always)]
        fn map2(self, other: Self, f: impl Fn(f64, f64) -> f64) -> Self {
            let (a, b) = (self.to_array(), other.to_array());
            let r: [f64; 8] = std::array::from_fn(|l| f(a[l], b[l]));
            F64x8::from_slice(&r)
        }
        #[inline(always)]
        unsafe fn load(p: *const f64) -> Self {
            // SAFETY: eight readable f64 (caller); AVX-512F (type contract).
            F64x8(unsafe { _mm512_loadu_pd(p) })
        }
        #[inline(always)]
        unsafe fn store(self, p: *mut f64) {
            // SAFETY: eight writable f64 (caller); AVX-512F (type contract).
            unsafe { _mm512_storeu_pd(p, self.0) }
        }
    }
}

#[cfg(target_arch = "x86_64")]
pub use avx2::F64x4;

#[cfg(target_arch = "x86_64")]
mod avx2 {
    use super::Lane;
    use std::arch::x86_64::*;
    use std::ops::{Add, Mul, Neg, Sub};

    /// Four f64 lanes in one AVX2 register. Only built inside functions compiled with AVX2 and
    /// FMA enabled, after the CPU was checked for them (`forces::pick_chunk_fn`).
    #[derive(Clone, Copy)]
    pub struct F64x4(__m256d);

    macro_rules! binop {
        ($tr:ident, $f:ident, $intr:ident) => {
            impl $tr for F64x4 {
                type Output = F64x4;
                #[inline(always)]
                fn $f(self, o: F64x4) -> F64x4 {
                    // SAFETY: AVX (type contract).
                    F64x4(unsafe { $intr(self.0, o.0) })
                }
            }
        };
    }
    binop!(Add, add, _mm256_add_pd);
    binop!(Sub, sub, _mm256_sub_pd);
    binop!(Mul, mul, _mm256_mul_pd);

    impl Neg for F64x4 {
        type Output = F64x4;
        #[inline(always)]
        fn neg(self) -> F64x4 {
            // SAFETY: AVX (type contract). A sign flip, as scalar negation (0 - x would turn
            // -0 into +0).
            F64x4(unsafe { _mm256_xor_pd(self.0, _mm256_set1_pd(-0.0)) })
        }
    }

    impl Lane for F64x4 {
        const LANES: usize = 4;
        #[inline(always)]
        fn splat(x: f64) -> Self {
            // SAFETY: AVX (type contract).
            F64x4(unsafe { _mm256_set1_pd(x) })
        }
        #[inline(always)]
        fn mul_add(self, a: Self, b: Self) -> Self {
            // SAFETY: FMA (type contract).
            F64x4(unsafe { _mm256_fmadd_pd(self.0, a.0, b.0) })
        }
        #[inline(always)]
        fn mul_sub(self, a: Self, b: Self) -> Self {
            // SAFETY: FMA (type contract).
            F64x4(unsafe { _mm256_fmsub_pd(self.0, a.0, b.0) })
        }
        #[inline(always)]
        fn neg_mul_add(self, a: Self, b: Self) -> Self {
            // SAFETY: FMA (type contract).
            F64x4(unsafe { _mm256_fnmadd_pd(self.0, a.0, b.0) })
        }
        #[inline(always)]
        fn abs(self) -> Self {
            // SAFETY: AVX (type contract).
            F64x4(unsafe { _mm256_andnot_pd(_mm256_set1_pd(-0.0), self.0) })
        }
        #[inline(always)]
        fn sign_of(self) -> Self {
            // SAFETY: AVX (type contract).
            unsafe {
                let neg = _mm256_cmp_pd::<_CMP_LT_OQ>(self.0, _mm256_setzero_pd());
                F64x4(_mm256_blendv_pd(
                    _mm256_set1_pd(1.0),
                    _mm256_set1_pd(-1.0),
                    neg,
                ))
            }
        }
        #[inline(always)]
        fn any_above(self, limit: f64) -> bool {
            // SAFETY: AVX (type contract).
            unsafe {
                let above = _mm256_cmp_pd::<_CMP_GT_OQ>(self.0, _mm256_set1_pd(limit));
                _mm256_movemask_pd(above) != 0
            }
        }
        #[inline(always)]
        fn map2(self, other: Self, f: impl Fn(f64, f64) -> f64) -> Self {
            let (mut a, mut b) = ([0.0; 4], [0.0; 4]);
            // SAFETY: four writable f64 each.
            unsafe {
                self.store(a.as_mut_ptr());
                other.store(b.as_mut_ptr());
            }
            let r = [f(a[0], b[0]), f(a[1], b[1]), f(a[2], b[2]), f(a[3], b[3])];
            // SAFETY: four readable f64.
            unsafe { F64x4::load(r.as_ptr()) }
        }
        #[inline(always)]
        unsafe fn load(p: *const f64) -> Self {
            // SAFETY: four readable f64 (caller); AVX (type contract).
            F64x4(unsafe { _mm256_loadu_pd(p) })
        }
        #[inline(always)]
        unsafe fn store(self, p: *mut f64) {
            // SAFETY: four writable f64 (caller); AVX (type contract).
            unsafe { _mm256_storeu_pd(p, self.0) }
        }
    }
}

#[cfg(target_arch = "x86_64")]
pub use avx2_pair::F64x4x2;

#[cfg(target_arch = "x86_64")]
mod avx2_pair {
    use super::Lane;
    use std::arch::x86_64::*;
    use std::ops::{Add, Mul, Neg, Sub};

    /// Eight f64 lanes in two AVX2 registers: a group of eight slots shares each base-pointer
    /// load and constant broadcast of the law, which AVX2's sixteen registers cannot keep.
    /// Intrinsics directly (not through `F64x4`): they are inlined only into code compiled with
    /// their features, and a wrapper in between is not.
    #[derive(Clone, Copy)]
    pub struct F64x4x2(__m256d, __m256d);

    macro_rules! both {
        ($intr:ident, $a:expr, $($b:expr),*) => {
            // SAFETY: AVX2 and FMA (type contract).
            unsafe { F64x4x2($intr($a.0, $($b.0),*), $intr($a.1, $($b.1),*)) }
        };
    }

    macro_rules! binop {
        ($tr:ident, $f:ident, $intr:ident) => {
            impl $tr for F64x4x2 {
                type Output = F64x4x2;
                #[inline(always)]
                fn $f(self, o: F64x4x2) -> F64x4x2 {
                    both!($intr, self, o)
                }
            }
        };
    }
    binop!(Add, add, _mm256_add_pd);
    binop!(Sub, sub, _mm256_sub_pd);
    binop!(Mul, mul, _mm256_mul_pd);

    impl Neg for F64x4x2 {
        type Output = F64x4x2;
        #[inline(always)]
        fn neg(self) -> F64x4x2 {
            // A sign flip, as scalar negation.
            both!(_mm256_xor_pd, self, F64x4x2::splat(-0.0))
        }
    }

    impl Lane for F64x4x2 {
        const LANES: usize = 8;
        #[inline(always)]
        fn splat(x: f64) -> Self {
            // SAFETY: AVX (type contract).
            let h = unsafe { _mm256_set1_pd(x) };
            F64x4x2(h, h)
        }
        #[inline(always)]
        fn mul_add(self, a: Self, b: Self) -> Self {
            both!(_mm256_fmadd_pd, self, a, b)
        }
        #[inline(always)]
        fn mul_sub(self, a: Self, b: Self) -> Self {
            both!(_mm256_fmsub_pd, self, a, b)
        }
        #[inline(always)]
        fn neg_mul_add(self, a: Self, b: Self) -> Self {
            both!(_mm256_fnmadd_pd, self, a, b)
        }
        #[inline(always)]
        fn abs(self) -> Self {
            both!(_mm256_andnot_pd, F64x4x2::splat(-0.0), self)
        }
        #[inline(always)]
        fn sign_of(self) -> Self {
            // SAFETY: AVX (type contract).
            unsafe {
                let zero = _mm256_setzero_pd();
                let (one, minus) = (_mm256_set1_pd(1.0), _mm256_set1_pd(-1.0));
                let n0 = _mm256_cmp_pd::<_CMP_LT_OQ>(self.0, zero);
                let n1 = _mm256_cmp_pd::<_CMP_LT_OQ>(self.1, zero);
                F64x4x2(
                    _mm256_blendv_pd(one, minus, n0),
                    _mm256_blendv_pd(one, minus, n1),
                )
            }
        }
        #[inline(always)]
        fn any_above(self, limit: f64) -> bool {
            // SAFETY: AVX (type contract).
            unsafe {
                let l = _mm256_set1_pd(limit);
                let a0 = _mm256_cmp_pd::<_CMP_GT_OQ>(self.0, l);
                let a1 = _mm256_cmp_pd::<_CMP_GT_OQ>(self.1, l);
                _mm256_movemask_pd(_mm256_or_pd(a0, a1)) != 0
            }
        }
        #[inline(always)]
        fn map2(self, other: Self, f: impl Fn(f64, f64) -> f64) -> Self {
            let (mut a, mut b) = ([0.0; 8], [0.0; 8]);
            // SAFETY: eight writable, then readable, f64 each.
            unsafe {
                self.store(a.as_mut_ptr());
                other.store(b.as_mut_ptr());
                let r: [f64; 8] = std::array::from_fn(|l| f(a[l], b[l]));
                F64x4x2::load(r.as_ptr())
            }
        }
        #[inline(always)]
        unsafe fn load(p: *const f64) -> Self {
            // SAFETY: eight readable f64 (caller); AVX (type contract).
            unsafe { F64x4x2(_mm256_loadu_pd(p), _mm256_loadu_pd(p.add(4))) }
        }
        #[inline(always)]
        unsafe fn store(self, p: *mut f64) {
            // SAFETY: eight writable f64 (caller); AVX (type contract).
            unsafe {
                _mm256_storeu_pd(p, self.0);
                _mm256_storeu_pd(p.add(4), self.1);
            }
        }
    }
}
