//! Bounds on what a command is asked to do that no single input file sees: the effective load
//! (the scene's load times `--load-scale`) and the number of worker threads.

use crate::error::{Error, Result};
use crate::model::Model;

/// The effective total load accepted (N): the scene's own bound on `load.total_force_n` above,
/// and below a floor far above where the squared ball forces of a residual underflow (a ball
/// force of 1e-9 N / 1e6 balls squares to 1e-30 N^2; f64 underflows near 1e-308).
pub const MIN_EFFECTIVE_LOAD_N: f64 = 1e-9;
pub const MAX_EFFECTIVE_LOAD_N: f64 = 1e6;

/// The effective load of `model` scaled by `load_scale`, refused outside
/// [`MIN_EFFECTIVE_LOAD_N`, `MAX_EFFECTIVE_LOAD_N`] (a scene without a static load, such as a
/// displacement-controlled one, is not bounded here). `field` names the factor for the message.
pub fn effective_load_n(model: &Model, load_scale: f64, field: &str) -> Result<f64> {
    let scene_load = model.total_load_n;
    let load = scene_load * load_scale;
    if scene_load == 0.0 && load_scale.is_finite() && load_scale > 0.0 {
        return Ok(0.0);
    }
    if !load.is_finite() || !(MIN_EFFECTIVE_LOAD_N..=MAX_EFFECTIVE_LOAD_N).contains(&load.abs()) {
        return Err(Error::input(
            field,
            "load.total_force_n x load_scale",
            format!(
                "the effective load {scene_load:e} N x {load_scale:e} = {load:e} N is out of range \
                 (accepted: {MIN_EFFECTIVE_LOAD_N:e} N <= load.total_force_n x load_scale <= \
                 {MAX_EFFECTIVE_LOAD_N:e} N)"
            ),
        ));
    }
    Ok(load)
}

/// The cores this machine offers.
pub fn cores() -> usize {
    std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1)
}

/// The most worker threads accepted: 8 per core, at least 64. More only adds start-up time (a
/// pool is built thread by thread) and contention; none of the solvers scales past the cores.
pub fn max_threads() -> usize {
    (8 * cores()).max(64)
}

/// Parses `--threads` (and other counts of workers): a whole number within 1..=`max`.
pub fn worker_count(text: &str, flag: &str, max: usize) -> std::result::Result<usize, String> {
    let range = format!("accepted: a whole number, 1 <= {flag} <= {max}");
    let v: i128 = text
        .trim()
        .parse()
        .map_err(|_| format!("\"{text}\" is not a whole number ({range})"))?;
    if v < 1 || v > max as i128 {
        return Err(format!("{v} is out of range ({range})"));
    }
    Ok(v as usize)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn worker_counts() {
        assert_eq!(worker_count("4", "--threads", 64), Ok(4));
        for bad in ["0", "-1", "10000", "x", "1.5"] {
            let e = worker_count(bad, "--threads", 64).unwrap_err();
            assert!(e.contains("1 <= --threads <= 64"), "{e}");
        }
    }
}
