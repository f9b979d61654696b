//! Faults planted in ESyS-Particle's run directory (`engine::esys::export`): groups.csv (the
//! stiffness of each interaction group) and bonds.csv (each bond's group), balls.csv (the tags
//! that bond a ball to a support wall), settings.json (the load wall, the tolerance), and after
//! the run displacements.csv. The wrapper stands for `mpirun` (`BBR_DEM_ESYS_MPIRUN`), which
//! starts every rank: the files are edited once, before any rank reads them.
//!
//! A bond whose stiffness changes alone gets a group of its own. bbr-dem recomputes ESyS's
//! bond forces from its displacements with the Model's own stiffness, so a stiffness fault
//! reaches sigma11 only through the displacements.

use super::beam::{bond_fault, Geometry};
use super::files::{read_json, scale_json, scale_translations, write_json, Csv};
use super::log::{model_terms, Log, Skip};
use super::Fault;
use crate::engine::esys::TAG_Z;
use crate::measure::power::Term;
use std::collections::BTreeMap;
use std::path::Path;

/// How much the early-stop fault loosens the driver's tolerance.
pub const LOOSEN: f64 = 1e4;

/// The groups.csv column of a term (normal_k, shear_k, torsion_k, bending_k).
fn column(term: Term) -> usize {
    match term {
        Term::Shear => 2,
        Term::Twisting => 3,
        Term::Bending => 4,
        _ => 1,
    }
}

/// Multiplies columns `cols` of the groups of bonds `set` (rows of bonds.csv) by `factor`: in
/// place for a group all of whose bonds are in the set, by a new group for the others.
fn scale_bonds(
    bonds: &mut Csv,
    groups: &mut Csv,
    set: &[usize],
    cols: &[usize],
    factor: f64,
) -> Result<(), String> {
    let mut by_group: BTreeMap<String, Vec<usize>> = BTreeMap::new();
    for (k, r) in bonds.rows.iter().enumerate() {
        by_group.entry(r[3].clone()).or_default().push(k);
    }
    for (g, members) in by_group {
        let chosen: Vec<usize> = members
            .iter()
            .copied()
            .filter(|k| set.contains(k))
            .collect();
        if chosen.is_empty() {
            continue;
        }
        let row = groups
            .rows
            .iter()
            .position(|r| r[0] == g)
            .ok_or_else(|| format!("groups.csv has no group {g}"))?;
        let target = if chosen.len() == members.len() {
            row
        } else {
            let mut copy = groups.rows[row].clone();
            copy[0] = groups.rows.len().to_string();
            groups.rows.push(copy);
            for &b in &chosen {
                bonds.rows[b][3] = (groups.rows.len() - 1).to_string();
            }
            groups.rows.len() - 1
        };
        for &c in cols {
            groups.scale(target, c, factor)?;
        }
    }
    Ok(())
}

/// Plants `fault` in the inputs.
pub fn before(fault: &Fault, dir: &Path, log: &mut Log) -> Result<(), Skip> {
    let e = Skip::Error;
    let settings_path = dir.join("settings.json");
    let mut settings = read_json(&settings_path).map_err(e)?;
    let model = settings["model"].as_str().unwrap_or("").to_string();
    let (balls_path, bonds_path, groups_path) = (
        dir.join("balls.csv"),
        dir.join("bonds.csv"),
        dir.join("groups.csv"),
    );
    let mut balls = Csv::read(&balls_path).map_err(e)?;
    let mut bonds = Csv::read(&bonds_path).map_err(e)?;
    let mut groups = Csv::read(&groups_path).map_err(e)?;
    if bonds.rows.iter().any(|r| r.len() < 4) || balls.rows.iter().any(|r| r.len() < 7) {
        return Err(e("balls.csv or bonds.csv has a short row".into()));
    }
    let positions = balls.points([1, 2, 3]).map_err(e)?;
    log.particles = Some(positions.len());
    let pairs: Vec<(usize, usize)> = (0..bonds.rows.len())
        .map(|r| {
            let (i, j) = (bonds.number(r, 1)? as usize, bonds.number(r, 2)? as usize);
            Ok((i.min(j), i.max(j)))
        })
        .collect::<Result<_, String>>()
        .map_err(e)?;
    let geometry = Geometry {
        positions: &positions,
        bonds: &pairs,
    };
    let write_bonds = |bonds: &Csv, groups: &Csv| -> Result<(), Skip> {
        bonds.write(&bonds_path).map_err(Skip::Error)?;
        groups.write(&groups_path).map_err(Skip::Error)
    };
    match fault {
        Fault::None | Fault::Displacements { .. } => Ok(()),
        Fault::Stiffness { terms } => {
            let have = model_terms(&model)?;
            let shortest = geometry.spacing();
            let mut planted = false;
            for &(term, x) in terms.iter().filter(|(t, _)| have.contains(t)) {
                let set: Vec<usize> = (0..pairs.len())
                    .filter(|&k| match term {
                        Term::Axis | Term::Diagonal => {
                            let (i, j) = pairs[k];
                            let (a, b) = (positions[i], positions[j]);
                            let l = ((b[0] - a[0]).powi(2)
                                + (b[1] - a[1]).powi(2)
                                + (b[2] - a[2]).powi(2))
                            .sqrt();
                            (l < 1.2 * shortest) == (term == Term::Axis)
                        }
                        _ => true,
                    })
                    .collect();
                scale_bonds(&mut bonds, &mut groups, &set, &[column(term)], 1.0 + x).map_err(e)?;
                log.notes.push(format!(
                    "groups.csv: {} of {} bonds x (1 + {x:e})",
                    term.describe(),
                    set.len()
                ));
                planted = true;
            }
            if !planted {
                return Err(Skip::NotApplicable(format!(
                    "the {model} model has none of these families"
                )));
            }
            write_bonds(&bonds, &groups)
        }
        Fault::RemoveBond | Fault::HalveBond { .. } => {
            let (target, factor) = bond_fault(fault);
            let k = geometry
                .pick_bond(target)
                .ok_or_else(|| Skip::NotApplicable(format!("the beam has no {target:?} bond")))?;
            log.target = vec![pairs[k].0, pairs[k].1];
            scale_bonds(&mut bonds, &mut groups, &[k], &[1, 2, 3, 4], factor).map_err(e)?;
            log.notes.push(format!(
                "bond {k} (balls {}-{}) x {factor}: a group of its own in groups.csv",
                pairs[k].0, pairs[k].1
            ));
            write_bonds(&bonds, &groups)
        }
        Fault::Load { relative } => {
            let walls = settings["walls"]
                .as_array_mut()
                .ok_or_else(|| e("settings.json has no walls".into()))?;
            let wall = walls
                .iter_mut()
                .find(|w| w["name"] == "load")
                .ok_or_else(|| e("settings.json has no load wall".into()))?;
            scale_json(wall, "stiffness_n_per_m", 1.0 + relative).map_err(e)?;
            log.notes.push(format!(
                "settings.json: the load wall's springs x (1 + {relative:e})"
            ));
            write_json(&settings_path, &settings).map_err(e)
        }
        Fault::FreeSupport => {
            let tags: Vec<u32> = balls
                .rows
                .iter()
                .map(|r| r[6].parse().unwrap_or(0))
                .collect();
            let held_z: Vec<bool> = tags.iter().map(|t| t & TAG_Z != 0).collect();
            let p = geometry
                .pick_support(&held_z)
                .ok_or_else(|| Skip::NotApplicable("no support ball".into()))?;
            log.target = vec![p];
            balls.rows[p][6] = (tags[p] & !TAG_Z).to_string();
            log.notes.push(format!(
                "balls.csv: ball {p} no longer tagged for the support wall"
            ));
            balls.write(&balls_path).map_err(e)
        }
        Fault::EarlyStop => {
            let t = scale_json(&mut settings, "tolerance", LOOSEN).map_err(e)?;
            // The stop reads the distance to rest over a window of five e-folding times of the
            // first mode's decay, whatever its tolerance: the window shrunk to a step or two
            // too, so that it stops at its first checks.
            // and it checks every step (a small row is at rest by its first check of 500).
            let r = scale_json(&mut settings, "decay_rate_per_s", LOOSEN).map_err(e)?;
            settings["check_interval"] = serde_json::json!(1);
            log.notes.push(format!(
                "settings.json: tolerance x {LOOSEN:e} (now {t:e}), the decay rate its window is \
                 read over x {LOOSEN:e} (now {r:e} /s), a check every step: the driver stops \
                 early and says converged"
            ));
            write_json(&settings_path, &settings).map_err(e)
        }
        Fault::MoveBall => Err(Skip::NotApplicable(
            "ESyS takes each bond's rest length from the initial positions: a moved ball is \
             another beam, not an invisible fault"
                .into(),
        )),
    }
}

/// Edits what the driver wrote.
pub fn after(fault: &Fault, dir: &Path, log: &mut Log) -> Result<(), String> {
    if let Fault::Displacements { relative } = fault {
        scale_translations(&dir.join("displacements.csv"), *relative)?;
        log.notes.push(format!(
            "displacements.csv: translations x (1 + {relative:e})"
        ));
    }
    Ok(())
}
