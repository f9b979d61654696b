//! Disjoint writes into one array from several threads.

use std::marker::PhantomData;

/// The widest vector unit the explicit loops are compiled for that this CPU has. Every variant
/// needs FMA: the kernels' `mul_add` must be one instruction, not a library call.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum VectorUnit {
    Avx512,
    Avx2,
    Baseline,
}

impl VectorUnit {
    pub fn detect() -> VectorUnit {
        #[cfg(target_arch = "x86_64")]
        {
            if std::is_x86_feature_detected!("fma") {
                if std::is_x86_feature_detected!("avx512f") {
                    return VectorUnit::Avx512;
                }
                if std::is_x86_feature_detected!("avx2") {
                    return VectorUnit::Avx2;
                }
            }
        }
        VectorUnit::Baseline
    }

    pub fn name(self) -> &'static str {
        match self {
            VectorUnit::Avx512 => "avx512",
            VectorUnit::Avx2 => "avx2",
            VectorUnit::Baseline => "baseline",
        }
    }
}

/// A mutable slice that threads write through in disjoint ranges. Every caller of `range`
/// guarantees that no two live ranges overlap and that nothing else reads the slice meanwhile;
/// the force pass keeps that by giving each particle, block and slot a single owner.
pub struct SharedMut<'a> {
    ptr: *mut f64,
    len: usize,
    _life: PhantomData<&'a mut [f64]>,
}

impl Clone for SharedMut<'_> {
    /// A second handle on the same elements: the `range` and `read` contracts still apply to
    /// every use of either.
    fn clone(&self) -> Self {
        SharedMut {
            ptr: self.ptr,
            len: self.len,
            _life: PhantomData,
        }
    }
}

unsafe impl Send for SharedMut<'_> {}
unsafe impl Sync for SharedMut<'_> {}

impl<'a> SharedMut<'a> {
    pub fn new(s: &'a mut [f64]) -> Self {
        SharedMut {
            ptr: s.as_mut_ptr(),
            len: s.len(),
            _life: PhantomData,
        }
    }

    /// Elements [a, b).
    ///
    /// # Safety
    /// No other live reference may overlap [a, b) (see the type's contract).
    #[allow(clippy::mut_from_ref)]
    pub unsafe fn range(&self, a: usize, b: usize) -> &'a mut [f64] {
        assert!(a <= b && b <= self.len, "range {a}..{b} of {}", self.len);
        // SAFETY: in bounds (asserted); exclusivity is the caller's contract.
        unsafe { std::slice::from_raw_parts_mut(self.ptr.add(a), b - a) }
    }

    /// Elements [a, b), to read.
    ///
    /// # Safety
    /// Nothing may write [a, b) while the slice lives.
    pub unsafe fn read(&self, a: usize, b: usize) -> &'a [f64] {
        assert!(a <= b && b <= self.len, "range {a}..{b} of {}", self.len);
        // SAFETY: in bounds (asserted); no writer is the caller's contract.
        unsafe { std::slice::from_raw_parts(self.ptr.add(a), b - a) }
    }
}

/// Lanes of the fixed-order sums: two AVX-512 registers, so that two chains of additions run at
/// once (one chain waits on the adder's latency at every step).
const L: usize = 16;

/// Sum of a * b in sixteen fixed lanes: vectorises, and gives the same bits whatever the thread
/// count, because the lanes and their order are fixed by the data alone.
#[inline(always)]
pub fn dot_lanes(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let mut acc = [0.0f64; L];
    let mut ca = a.chunks_exact(L);
    let mut cb = b.chunks_exact(L);
    for (x, y) in (&mut ca).zip(&mut cb) {
        for l in 0..L {
            acc[l] += x[l] * y[l];
        }
    }
    for (l, (x, y)) in ca.remainder().iter().zip(cb.remainder()).enumerate() {
        acc[l] += x * y;
    }
    lanes_total(acc)
}

/// Sum of a * a * w in sixteen fixed lanes.
#[inline(always)]
pub fn weighted_square_lanes(a: &[f64], w: &[f64]) -> f64 {
    let n = a.len().min(w.len());
    let (a, w) = (&a[..n], &w[..n]);
    let mut acc = [0.0f64; L];
    let mut ca = a.chunks_exact(L);
    let mut cw = w.chunks_exact(L);
    for (x, y) in (&mut ca).zip(&mut cw) {
        for l in 0..L {
            acc[l] += x[l] * x[l] * y[l];
        }
    }
    for (l, (x, y)) in ca.remainder().iter().zip(cw.remainder()).enumerate() {
        acc[l] += x * x * y;
    }
    lanes_total(acc)
}

/// Sum of a in sixteen fixed lanes.
#[inline(always)]
pub fn sum_lanes(a: &[f64]) -> f64 {
    let mut acc = [0.0f64; L];
    let mut ca = a.chunks_exact(L);
    for x in &mut ca {
        for l in 0..L {
            acc[l] += x[l];
        }
    }
    for (l, x) in ca.remainder().iter().enumerate() {
        acc[l] += x;
    }
    lanes_total(acc)
}

#[inline(always)]
fn lanes_total(acc: [f64; L]) -> f64 {
    let mut half = [0.0; 8];
    for l in 0..8 {
        half[l] = acc[l] + acc[l + 8];
    }
    ((half[0] + half[1]) + (half[2] + half[3])) + ((half[4] + half[5]) + (half[6] + half[7]))
}

/// Particle ids per block; chunk boundaries are multiples of it.
pub const BLOCK: usize = 128;

/// [f(0), f(1), f(2)]: `std::array::from_fn` is not inlined into the vectorised chunk code.
#[inline(always)]
pub(super) fn arr3<T>(mut f: impl FnMut(usize) -> T) -> [T; 3] {
    [f(0), f(1), f(2)]
}
