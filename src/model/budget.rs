//! What a scene will need in memory, estimated from its sizes before anything is allocated, and
//! held against what the machine has free: a scene that cannot fit is refused with its fields and
//! the estimate, instead of running for minutes and aborting on an allocation.

use crate::error::{Error, Result};

/// Memory the kernel can give without swapping (bytes), from /proc/meminfo; None where unknown.
pub fn available_bytes() -> Option<f64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kib: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024.0)
}

/// The Model of a beam of `balls` balls and `bonds` bonds (bytes): per ball its particle (80 B),
/// supports, layer factor and groups; per bond the bond (64 B) and its entry in the lattice's
/// pair list, with room for the vectors' growth.
pub fn model_bytes(balls: f64, bonds: f64) -> f64 {
    balls * 200.0 + bonds * 150.0
}

/// Nonzeros of a nested-dissection Cholesky factor of `dofs` free DOFs of a 3-D lattice:
/// c n^(4/3), with c = 15 above the measured 11.3 (paper beam, parallel bond, 397,747 DOFs,
/// 3.3e8 nonzeros) and 14.5 (paper beam, central quarter, 50,375 DOFs, 2.7e7).
pub fn cholesky_nonzeros(dofs: f64) -> f64 {
    15.0 * dofs.powf(4.0 / 3.0)
}

/// The exact solver's factorization of `dofs` free DOFs (bytes): 10 bytes per nonzero of the
/// factor, its 8-byte value and the supernodes' index and assembly share (the paper beam's full
/// model peaked at 3.0 GB for 3.3e8 nonzeros, 9.1 bytes each).
pub fn cholesky_bytes(dofs: f64) -> f64 {
    cholesky_nonzeros(dofs) * 10.0
}

/// Refuses `need` bytes for `what` when the machine has less free; `fields` names what sets it.
pub fn check(what: &str, fields: &str, need: f64) -> Result<()> {
    let Some(free) = available_bytes() else {
        return Ok(());
    };
    if need > free {
        return Err(Error::input(
            "scene",
            fields,
            format!(
                "{what} needs about {:.1} GB, and this machine has {:.1} GB free (accepted: a \
                 scene whose estimate fits in the free memory: fewer balls)",
                need / 1e9,
                free / 1e9
            ),
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_factor_estimate_bounds_the_measured_factors_from_above() {
        // Measured nonzeros of the paper beam's factors (README, "Speed of the exact solve").
        for (dofs, measured) in [(397_747.0, 3.3e8), (50_375.0, 2.7e7), (99_437.0, 5.0e7)] {
            let est = cholesky_nonzeros(dofs);
            assert!(
                est >= measured && est < 2.0 * measured,
                "{dofs}: {est:e} vs {measured:e}"
            );
        }
    }

    #[test]
    fn a_need_beyond_the_free_memory_is_refused_naming_the_fields() {
        let Some(free) = available_bytes() else {
            return;
        };
        let e = check("the test", "lattice.nx", 2.0 * free)
            .unwrap_err()
            .to_string();
        assert!(e.contains("lattice.nx") && e.contains("GB"), "{e}");
        check("the test", "lattice.nx", 0.5 * free).unwrap();
    }
}
