//! Faults planted in the run directory of LIGGGHTS and LAMMPS (the files of
//! `engine::external::lammps_family`): the data file (bond types and their coefficients, atoms
//! and their types), the groups file (holds and loads), the deck's stopping rule, and after the
//! run the position and bond dumps.
//!
//! Both codes take a bond's rest length from its type's coefficient, not from the atoms'
//! positions, so a moved initial position changes nothing the static answer depends on.
//! A bond whose stiffness changes alone gets a type of its own; after the run its dump rows get
//! their type back, as a code that misread the coefficient would still report the type it was
//! given.

use super::beam::Geometry;
use super::files::{read, write};
use super::log::{Log, Skip};
use super::Fault;
use crate::engine::external::lammps_family::{
    BONDS_FILE, DATA_FILE, DECK_FILE, GROUPS_FILE, POSITIONS_FILE,
};
use crate::measure::power::Term;
use std::collections::BTreeMap;
use std::path::Path;

/// The shift of a moved ball, in units of the shortest bond.
pub const MOVE_SHARE: f64 = 1e-3;

/// The data file as its sections.
struct Data {
    /// Lines before the first section (title, counts, box).
    head: Vec<String>,
    masses: Vec<Vec<String>>,
    coeffs: Vec<Vec<String>>,
    atoms: Vec<Vec<String>>,
    bonds: Vec<Vec<String>>,
}

const SECTIONS: [&str; 4] = ["Masses", "Bond Coeffs", "Atoms", "Bonds"];

impl Data {
    fn read(dir: &Path) -> Result<Data, String> {
        let text = read(&dir.join(DATA_FILE))?;
        let lines: Vec<&str> = text.lines().collect();
        let first = lines
            .iter()
            .position(|l| SECTIONS.contains(&l.trim()))
            .ok_or_else(|| format!("{DATA_FILE} has no section"))?;
        let mut d = Data {
            head: lines[..first].iter().map(|l| l.to_string()).collect(),
            masses: Vec::new(),
            coeffs: Vec::new(),
            atoms: Vec::new(),
            bonds: Vec::new(),
        };
        let mut current: Option<&str> = None;
        for l in &lines[first..] {
            let t = l.trim();
            if t.is_empty() {
                continue;
            }
            if let Some(s) = SECTIONS.iter().find(|s| **s == t) {
                current = Some(s);
                continue;
            }
            let row: Vec<String> = t.split_whitespace().map(String::from).collect();
            match current {
                Some("Masses") => d.masses.push(row),
                Some("Bond Coeffs") => d.coeffs.push(row),
                Some("Atoms") => d.atoms.push(row),
                Some("Bonds") => d.bonds.push(row),
                _ => return Err(format!("{DATA_FILE}: unexpected line \"{t}\"")),
            }
        }
        if d.atoms.iter().any(|r| r.len() < 6) || d.bonds.iter().any(|r| r.len() < 4) {
            return Err(format!("{DATA_FILE}: an Atoms or Bonds line is short"));
        }
        Ok(d)
    }

    fn write(&self, dir: &Path) -> Result<(), String> {
        let mut head = self.head.clone();
        for l in &mut head {
            let w: Vec<&str> = l.split_whitespace().collect();
            if w.len() == 3 && w[1] == "atom" && w[2] == "types" {
                *l = format!("{} atom types", self.masses.len());
            } else if w.len() == 3 && w[1] == "bond" && w[2] == "types" {
                *l = format!("{} bond types", self.coeffs.len());
            }
        }
        let mut s = head.join("\n");
        s.push('\n');
        for (name, rows) in
            SECTIONS
                .iter()
                .zip([&self.masses, &self.coeffs, &self.atoms, &self.bonds])
        {
            s += &format!("\n{name}\n\n");
            for r in rows {
                s += &r.join(" ");
                s.push('\n');
            }
        }
        write(&dir.join(DATA_FILE), &s)
    }

    fn positions(&self) -> Result<Vec<[f64; 3]>, String> {
        let mut out = vec![[f64::NAN; 3]; self.atoms.len()];
        for r in &self.atoms {
            let id: usize = r[0].parse().map_err(|_| bad(&r[0]))?;
            let slot = out
                .get_mut(id.wrapping_sub(1))
                .ok_or_else(|| format!("{DATA_FILE}: atom id {id} out of range"))?;
            for a in 0..3 {
                slot[a] = r[3 + a].parse().map_err(|_| bad(&r[3 + a]))?;
            }
        }
        Ok(out)
    }

    /// Bond pairs (0-based atoms) in the order of the Bonds section.
    fn pairs(&self) -> Result<Vec<(usize, usize)>, String> {
        self.bonds
            .iter()
            .map(|r| {
                let i: usize = r[2].parse().map_err(|_| bad(&r[2]))?;
                let j: usize = r[3].parse().map_err(|_| bad(&r[3]))?;
                Ok((i.min(j) - 1, i.max(j) - 1))
            })
            .collect()
    }

    /// r0 of each bond type, by type (1-based).
    fn rest_lengths(&self) -> Result<BTreeMap<String, f64>, String> {
        self.coeffs
            .iter()
            .map(|r| Ok((r[0].clone(), r[2].parse().map_err(|_| bad(&r[2]))?)))
            .collect()
    }

    /// Multiplies the stiffness of the bonds `set` (indices into Bonds) by `factor`: in place for
    /// a type all of whose bonds are in the set, by a new type for the others. Returns the new
    /// types with the ones they stand for.
    fn scale_bonds(&mut self, set: &[usize], factor: f64) -> Result<Vec<(String, String)>, String> {
        let mut by_type: BTreeMap<String, Vec<usize>> = BTreeMap::new();
        for (k, r) in self.bonds.iter().enumerate() {
            by_type.entry(r[1].clone()).or_default().push(k);
        }
        let mut new_types = Vec::new();
        for (t, members) in by_type {
            let chosen: Vec<usize> = members
                .iter()
                .copied()
                .filter(|k| set.contains(k))
                .collect();
            if chosen.is_empty() {
                continue;
            }
            let row = self
                .coeffs
                .iter()
                .position(|r| r[0] == t)
                .ok_or_else(|| format!("{DATA_FILE}: bond type {t} has no coefficients"))?;
            let k: f64 = self.coeffs[row][1].parse().map_err(|_| bad(&t))?;
            let scaled = format!("{:e}", k * factor);
            if chosen.len() == members.len() {
                self.coeffs[row][1] = scaled;
            } else {
                let nt = (self.coeffs.len() + 1).to_string();
                let mut c = self.coeffs[row].clone();
                c[0] = nt.clone();
                c[1] = scaled;
                self.coeffs.push(c);
                for b in chosen {
                    self.bonds[b][1] = nt.clone();
                }
                new_types.push((nt, t));
            }
        }
        Ok(new_types)
    }
}

fn bad(cell: &str) -> String {
    format!("{DATA_FILE}: cannot read \"{cell}\"")
}

/// Atom types (as written) of the groups file's groups: (held in z, held in any DOF, loaded,
/// in the deflection group).
struct Groups {
    held_z: Vec<String>,
    held: Vec<String>,
    loaded: Vec<String>,
    deflection: Vec<String>,
}

fn groups(dir: &Path) -> Result<(String, Groups), String> {
    let text = read(&dir.join(GROUPS_FILE))?;
    let mut g = Groups {
        held_z: Vec::new(),
        held: Vec::new(),
        loaded: Vec::new(),
        deflection: Vec::new(),
    };
    for l in text.lines() {
        let w: Vec<&str> = l.split_whitespace().collect();
        if w.len() < 4 || w[0] != "group" || w[2] != "type" {
            continue;
        }
        let types = w[3..].iter().map(|t| t.to_string());
        if let Some(axes) = w[1].strip_prefix("held_") {
            if axes.contains('z') {
                g.held_z.extend(types.clone());
            }
            g.held.extend(types);
        } else if w[1].starts_with("load_") {
            g.loaded.extend(types);
        } else if w[1] == "deflection" {
            g.deflection.extend(types);
        }
    }
    Ok((text, g))
}

/// Plants `fault` in the inputs.
pub fn before(fault: &Fault, dir: &Path, log: &mut Log) -> Result<(), Skip> {
    let mut data = Data::read(dir).map_err(Skip::Error)?;
    let positions = data.positions().map_err(Skip::Error)?;
    let pairs = data.pairs().map_err(Skip::Error)?;
    log.particles = Some(positions.len());
    let geometry = Geometry {
        positions: &positions,
        bonds: &pairs,
    };
    match fault {
        Fault::None => Ok(()),
        Fault::Stiffness { terms } => {
            let r0 = data.rest_lengths().map_err(Skip::Error)?;
            let shortest = r0.values().copied().fold(f64::INFINITY, f64::min);
            let mut planted = false;
            for &(term, e) in terms {
                let axis = match term {
                    Term::Axis => true,
                    Term::Diagonal => false,
                    _ => continue,
                };
                let set: Vec<usize> = (0..data.bonds.len())
                    .filter(|&k| (r0[&data.bonds[k][1]] < 1.2 * shortest) == axis)
                    .collect();
                data.scale_bonds(&set, 1.0 + e).map_err(Skip::Error)?;
                log.notes.push(format!(
                    "{} of {} bonds x (1 + {e:e}) in {DATA_FILE}",
                    term.describe(),
                    set.len()
                ));
                planted = true;
            }
            if !planted {
                return Err(Skip::NotApplicable(
                    "the central lattice has none of these families".into(),
                ));
            }
            data.write(dir).map_err(Skip::Error)
        }
        Fault::Load { relative } => plant_load(dir, *relative, log),
        Fault::RemoveBond | Fault::HalveBond { .. } => {
            let (target, factor) = super::beam::bond_fault(fault);
            let k = geometry
                .pick_bond(target)
                .ok_or_else(|| Skip::NotApplicable(format!("the beam has no {target:?} bond")))?;
            log.target = vec![pairs[k].0, pairs[k].1];
            let new_types = data.scale_bonds(&[k], factor).map_err(Skip::Error)?;
            log.notes.push(format!(
                "bond {} (atoms {}-{}) x {factor} in {DATA_FILE}",
                k + 1,
                pairs[k].0 + 1,
                pairs[k].1 + 1
            ));
            log.type_map = new_types;
            data.write(dir).map_err(Skip::Error)
        }
        Fault::FreeSupport => {
            let (_, g) = groups(dir).map_err(Skip::Error)?;
            let held_z: Vec<bool> = type_flags(&data, &g.held_z);
            let p = geometry
                .pick_support(&held_z)
                .ok_or_else(|| Skip::NotApplicable("no support ball".into()))?;
            log.target = vec![p];
            let row = atom_row(&data, p)?;
            let old = data.atoms[row][2].clone();
            let mass = data
                .masses
                .iter()
                .find(|m| m[0] == old)
                .map(|m| m[1].clone())
                .ok_or_else(|| Skip::Error(format!("atom type {old} has no mass")))?;
            let nt = (data.masses.len() + 1).to_string();
            data.masses.push(vec![nt.clone(), mass]);
            data.atoms[row][2] = nt.clone();
            log.notes.push(format!(
                "atom {} moved from type {old} to a new type {nt} that no hold names",
                p + 1
            ));
            data.write(dir).map_err(Skip::Error)
        }
        Fault::MoveBall => {
            let (_, g) = groups(dir).map_err(Skip::Error)?;
            let roles: Vec<String> = g
                .held
                .iter()
                .chain(&g.loaded)
                .chain(&g.deflection)
                .cloned()
                .collect();
            let excluded = type_flags(&data, &roles);
            let p = geometry
                .pick_interior(&excluded)
                .ok_or_else(|| Skip::NotApplicable("no interior ball".into()))?;
            log.target = vec![p];
            let shift = MOVE_SHARE * geometry.spacing();
            let row = atom_row(&data, p)?;
            let x: f64 = data.atoms[row][3]
                .parse()
                .map_err(|_| Skip::Error(bad("x")))?;
            data.atoms[row][3] = format!("{:e}", x + shift);
            log.notes.push(format!(
                "atom {} moved by {shift:e} along x in {DATA_FILE} (rest lengths stay the \
                 bond types')",
                p + 1
            ));
            data.write(dir).map_err(Skip::Error)
        }
        Fault::Displacements { .. } => Ok(()),
        Fault::EarlyStop => plant_early_stop(dir, log),
    }
}

/// The load: every `addforce` of the groups file x (1 + relative).
fn plant_load(dir: &Path, relative: f64, log: &mut Log) -> Result<(), Skip> {
    let path = dir.join(GROUPS_FILE);
    let text = read(&path).map_err(Skip::Error)?;
    let mut n = 0;
    let out: Vec<String> = text
        .lines()
        .map(|l| {
            let w: Vec<&str> = l.split_whitespace().collect();
            if w.len() == 7 && w[0] == "fix" && w[3] == "addforce" {
                n += 1;
                let f: Vec<String> = w[4..]
                    .iter()
                    .map(|v| {
                        v.parse::<f64>()
                            .map(|x| format!("{:e}", x * (1.0 + relative)))
                            .unwrap_or_else(|_| v.to_string())
                    })
                    .collect();
                format!("{} {}", w[..4].join(" "), f.join(" "))
            } else {
                l.to_string()
            }
        })
        .collect();
    if n == 0 {
        return Err(Skip::Error(format!("{GROUPS_FILE} has no addforce")));
    }
    log.notes.push(format!(
        "{n} addforce lines x (1 + {relative:e}) in {GROUPS_FILE}"
    ));
    write(&path, &(out.join("\n") + "\n")).map_err(Skip::Error)
}

/// The stopping rule: its change and residual tolerances set to 1e300, so that the deck stops at
/// its second check and says converged.
fn plant_early_stop(dir: &Path, log: &mut Log) -> Result<(), Skip> {
    let path = dir.join(DECK_FILE);
    let text = read(&path).map_err(Skip::Error)?;
    let mut n = 0;
    let out: Vec<String> = text
        .lines()
        .map(|l| {
            let t = l.trim_start();
            let converged = t.contains("jump SELF converged");
            if t.starts_with("if") && (t.contains("${change} < ") || converged) {
                n += 1;
                let l = loosen(l, "${change} < ");
                if converged {
                    loosen(&l, "${residual} < ")
                } else {
                    l
                }
            } else {
                l.to_string()
            }
        })
        .collect();
    if n < 2 {
        return Err(Skip::Error(format!(
            "{DECK_FILE}: the stopping rule's lines were not found"
        )));
    }
    log.notes.push(format!(
        "{DECK_FILE}: the change and residual tolerances of the stopping rule set to \
         1e300 (it stops at its second check and says converged)"
    ));
    write(&path, &(out.join("\n") + "\n")).map_err(Skip::Error)
}

/// `line` with the number after `marker` (up to the closing quote) replaced by 1e300.
fn loosen(line: &str, marker: &str) -> String {
    match line.find(marker) {
        Some(at) => {
            let start = at + marker.len();
            let end = line[start..]
                .find(['"', ' '])
                .map_or(line.len(), |k| start + k);
            format!("{}1e300{}", &line[..start], &line[end..])
        }
        None => line.to_string(),
    }
}

/// Per atom (0-based), whether its type is one of `types`.
fn type_flags(data: &Data, types: &[String]) -> Vec<bool> {
    let mut out = vec![false; data.atoms.len()];
    for r in &data.atoms {
        if let Ok(id) = r[0].parse::<usize>() {
            if let Some(slot) = out.get_mut(id.wrapping_sub(1)) {
                *slot = types.contains(&r[2]);
            }
        }
    }
    out
}

fn atom_row(data: &Data, p: usize) -> Result<usize, Skip> {
    let id = (p + 1).to_string();
    data.atoms
        .iter()
        .position(|r| r[0] == id)
        .ok_or_else(|| Skip::Error(format!("{DATA_FILE}: no atom {id}")))
}

/// Whether `fault` (as planted, `log`) edits what the code wrote.
pub fn edits_outputs(fault: &Fault, log: &Log) -> bool {
    matches!(fault, Fault::Displacements { .. }) || !log.type_map.is_empty()
}

/// The rows of a dump after its `ITEM: <section>` line, and the lines up to it.
fn dump(dir: &Path, name: &str, section: &str) -> Result<(Vec<String>, Vec<Vec<String>>), String> {
    let text = read(&dir.join(name))?;
    let mut head = Vec::new();
    let mut lines = text.lines();
    for l in lines.by_ref() {
        head.push(l.to_string());
        if l.starts_with(&format!("ITEM: {section}")) {
            let rows = lines
                .filter(|l| !l.trim().is_empty())
                .map(|l| l.split_whitespace().map(String::from).collect())
                .collect();
            return Ok((head, rows));
        }
    }
    Err(format!("{name} has no ITEM: {section}"))
}

fn write_dump(dir: &Path, name: &str, head: &[String], rows: &[Vec<String>]) -> Result<(), String> {
    let mut s = head.join("\n");
    s.push('\n');
    for r in rows {
        s += &r.join(" ");
        s.push('\n');
    }
    write(&dir.join(name), &s)
}

/// Edits what the code wrote: displacements scaled (positions, and the bond lengths that must
/// agree with them), new bond types given back their old numbers.
pub fn after(fault: &Fault, dir: &Path, log: &mut Log) -> Result<(), String> {
    let (bhead, mut brows) = dump(dir, BONDS_FILE, "ENTRIES")?;
    if let Fault::Displacements { relative } = fault {
        let x0 = Data::read(dir)?.positions()?;
        let (phead, mut prows) = dump(dir, POSITIONS_FILE, "ATOMS")?;
        let mut x = x0.clone();
        for r in &mut prows {
            let id: usize = r[0]
                .parse()
                .map_err(|_| format!("{POSITIONS_FILE}: {r:?}"))?;
            let p = id.wrapping_sub(1);
            let start = *x0
                .get(p)
                .ok_or_else(|| format!("{POSITIONS_FILE}: atom {id}"))?;
            for a in 0..3 {
                let v: f64 = r[1 + a]
                    .parse()
                    .map_err(|_| format!("{POSITIONS_FILE}: {r:?}"))?;
                x[p][a] = start[a] + (1.0 + relative) * (v - start[a]);
                r[1 + a] = format!("{:e}", x[p][a]);
            }
        }
        write_dump(dir, POSITIONS_FILE, &phead, &prows)?;
        for r in &mut brows {
            let i: usize = r[0].parse().map_err(|_| format!("{BONDS_FILE}: {r:?}"))?;
            let j: usize = r[1].parse().map_err(|_| format!("{BONDS_FILE}: {r:?}"))?;
            let (a, b) = (x[i - 1], x[j - 1]);
            let d = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2) + (b[2] - a[2]).powi(2)).sqrt();
            r[3] = format!("{d:e}");
        }
        log.notes.push(format!(
            "{POSITIONS_FILE}: displacements x (1 + {relative:e}); {BONDS_FILE}: lengths to match"
        ));
    }
    if !log.type_map.is_empty() {
        for r in &mut brows {
            if let Some((_, old)) = log.type_map.iter().find(|(new, _)| *new == r[2]) {
                r[2] = old.clone();
            }
        }
        log.notes.push(format!(
            "{BONDS_FILE}: the new bond types given back their old numbers"
        ));
    }
    write_dump(dir, BONDS_FILE, &bhead, &brows)
}
