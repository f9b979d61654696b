//! Faults planted in YADE's run directory (`engine::yade::export`): bonds.csv (kn, ks, kr, ktw
//! per bond), loads.csv, balls.csv (blocked DOFs), settings.json (the driver's tolerance), and
//! after the run displacements.csv.

use super::beam::{bond_fault, Geometry};
use super::files::{read_json, scale_json, scale_translations, write_json, Csv};
use super::log::{model_terms, Log, Skip};
use super::Fault;
use crate::measure::power::Term;
use std::path::Path;

/// How much the early-stop fault loosens the driver's tolerance.
pub const LOOSEN: f64 = 1e4;

/// Plants `fault` in the inputs.
pub fn before(fault: &Fault, dir: &Path, log: &mut Log) -> Result<(), Skip> {
    let settings_path = dir.join("settings.json");
    let mut settings = read_json(&settings_path).map_err(Skip::Error)?;
    let model = settings["model"].as_str().unwrap_or("").to_string();
    let balls_path = dir.join("balls.csv");
    let mut balls = Csv::read(&balls_path).map_err(Skip::Error)?;
    let bonds_path = dir.join("bonds.csv");
    let mut bonds = Csv::read(&bonds_path).map_err(Skip::Error)?;
    let col = |c: &Csv, name: &str, p: &Path| c.column(name, p).map_err(Skip::Error);
    let xyz = [
        col(&balls, "x_m", &balls_path)?,
        col(&balls, "y_m", &balls_path)?,
        col(&balls, "z_m", &balls_path)?,
    ];
    let positions = balls.points(xyz).map_err(Skip::Error)?;
    log.particles = Some(positions.len());
    let (ci, cj) = (
        col(&bonds, "i", &bonds_path)?,
        col(&bonds, "j", &bonds_path)?,
    );
    let pairs: Vec<(usize, usize)> = (0..bonds.rows.len())
        .map(|r| {
            let (i, j) = (bonds.number(r, ci)? as usize, bonds.number(r, cj)? as usize);
            Ok((i.min(j), i.max(j)))
        })
        .collect::<Result<_, String>>()
        .map_err(Skip::Error)?;
    let geometry = Geometry {
        positions: &positions,
        bonds: &pairs,
    };
    let stiffness_cols = [
        col(&bonds, "kn_n_per_m", &bonds_path)?,
        col(&bonds, "ks_n_per_m", &bonds_path)?,
        col(&bonds, "kr_nm_per_rad", &bonds_path)?,
        col(&bonds, "ktw_nm_per_rad", &bonds_path)?,
    ];
    match fault {
        Fault::None | Fault::Displacements { .. } => Ok(()),
        Fault::Stiffness { terms } => {
            let have = model_terms(&model)?;
            let mut planted = false;
            for &(term, e) in terms.iter().filter(|(t, _)| have.contains(t)) {
                let shortest = geometry.spacing();
                let rows: Vec<usize> = (0..pairs.len())
                    .filter(|&k| match term {
                        Term::Axis | Term::Diagonal => {
                            let (i, j) = pairs[k];
                            let l = dist(positions[i], positions[j]);
                            (l < 1.2 * shortest) == (term == Term::Axis)
                        }
                        _ => true,
                    })
                    .collect();
                let c = match term {
                    Term::Shear => stiffness_cols[1],
                    Term::Bending => stiffness_cols[2],
                    Term::Twisting => stiffness_cols[3],
                    _ => stiffness_cols[0],
                };
                for &r in &rows {
                    bonds.scale(r, c, 1.0 + e).map_err(Skip::Error)?;
                }
                log.notes.push(format!(
                    "bonds.csv: {} of {} bonds x (1 + {e:e})",
                    term.describe(),
                    rows.len()
                ));
                planted = true;
            }
            if !planted {
                return Err(Skip::NotApplicable(format!(
                    "the {model} model has none of these families"
                )));
            }
            bonds.write(&bonds_path).map_err(Skip::Error)
        }
        Fault::Load { relative } => {
            let path = dir.join("loads.csv");
            let mut loads = Csv::read(&path).map_err(Skip::Error)?;
            for r in 0..loads.rows.len() {
                for c in 1..4 {
                    loads.scale(r, c, 1.0 + relative).map_err(Skip::Error)?;
                }
            }
            log.notes
                .push(format!("loads.csv: every load x (1 + {relative:e})"));
            loads.write(&path).map_err(Skip::Error)
        }
        Fault::RemoveBond | Fault::HalveBond { .. } => {
            let (target, factor) = bond_fault(fault);
            let k = geometry
                .pick_bond(target)
                .ok_or_else(|| Skip::NotApplicable(format!("the beam has no {target:?} bond")))?;
            log.target = vec![pairs[k].0, pairs[k].1];
            for c in stiffness_cols {
                bonds.scale(k, c, factor).map_err(Skip::Error)?;
            }
            log.notes.push(format!(
                "bonds.csv: bond {k} (balls {}-{}) x {factor}",
                pairs[k].0, pairs[k].1
            ));
            bonds.write(&bonds_path).map_err(Skip::Error)
        }
        Fault::FreeSupport => {
            let c = col(&balls, "blocked", &balls_path)?;
            let held_z: Vec<bool> = balls.rows.iter().map(|r| r[c].contains('z')).collect();
            let p = geometry
                .pick_support(&held_z)
                .ok_or_else(|| Skip::NotApplicable("no support ball".into()))?;
            log.target = vec![p];
            balls.rows[p][c] = balls.rows[p][c].replace('z', "");
            log.notes
                .push(format!("balls.csv: ball {p} no longer blocked in z"));
            balls.write(&balls_path).map_err(Skip::Error)
        }
        Fault::EarlyStop => {
            let t = scale_json(&mut settings, "tolerance", LOOSEN).map_err(Skip::Error)?;
            log.notes.push(format!(
                "settings.json: tolerance x {LOOSEN:e} (now {t:e}): the driver stops early and \
                 says converged"
            ));
            write_json(&settings_path, &settings).map_err(Skip::Error)
        }
        Fault::MoveBall => Err(Skip::NotApplicable(
            "YADE takes each bond's rest length from the initial positions: a moved ball is \
             another beam, not an invisible fault"
                .into(),
        )),
    }
}

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2) + (b[2] - a[2]).powi(2)).sqrt()
}

/// Edits what the driver wrote.
pub fn after(fault: &Fault, dir: &Path, log: &mut Log) -> Result<(), String> {
    match fault {
        Fault::Displacements { relative } => {
            scale_translations(&dir.join("displacements.csv"), *relative)?;
            log.notes.push(format!(
                "displacements.csv: translations x (1 + {relative:e})"
            ));
            Ok(())
        }
        _ => Ok(()),
    }
}
