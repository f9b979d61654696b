//! Reading the output of the LAMMPS family: the screen (chunks, errors, counts, loop times) and
//! the position and bond-force dumps.

use super::*;

/// One line `BBR-CHUNK step deflection residual change` of the deck's loop.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Chunk {
    pub step: u64,
    pub deflection_m: f64,
    pub residual: f64,
    pub change: f64,
}

/// What the screen output says.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Screen {
    pub version: Option<String>,
    /// Lines starting with ERROR, in order.
    pub errors: Vec<String>,
    pub warnings: usize,
    pub chunks: Vec<Chunk>,
    /// (how the loop stopped, step) of `BBR-DONE converged|max-steps|stalled STEP`.
    pub done: Option<(Stop, u64)>,
    /// `BBR-END`: the deck ran to its last line.
    pub ended: bool,
    /// Counts read_data reports.
    pub atoms: Option<usize>,
    pub bonds: Option<usize>,
    /// Sum of the `Loop time of T on P procs for N steps` lines.
    pub loop_time_s: f64,
    pub loop_steps: u64,
    pub procs: Option<usize>,
    /// Sum of the minimizer's `Iterations, force evaluations = I E`.
    pub force_evaluations: u64,
}

/// A number as the codes print it, non-finite ones included (`nan`, `-nan`, `inf`).
pub fn number(token: &str) -> Option<f64> {
    let t = token.to_ascii_lowercase();
    if t.contains("nan") {
        return Some(f64::NAN);
    }
    if t.contains("inf") {
        return Some(if t.starts_with('-') {
            f64::NEG_INFINITY
        } else {
            f64::INFINITY
        });
    }
    t.parse().ok()
}

impl Screen {
    /// The screen a run left in `dir` ([`SCREEN_FILE`]); None when there is none.
    pub fn read(dir: &Path) -> Option<Screen> {
        std::fs::read_to_string(dir.join(SCREEN_FILE))
            .ok()
            .map(|t| Screen::parse(&t))
    }

    /// The code's own time per bond update (ns): its summed loop time over the steps it ran
    /// and the `bonds`; None when no loop finished (or there are no bonds).
    pub fn ns_per_bond_step(&self, bonds: usize) -> Option<f64> {
        (self.loop_steps > 0 && bonds > 0)
            .then(|| self.loop_time_s * 1e9 / (self.loop_steps as f64 * bonds as f64))
    }

    pub fn parse(text: &str) -> Screen {
        let mut s = Screen::default();
        for line in text.lines() {
            let t = line.trim();
            if t.starts_with("ERROR") {
                s.errors.push(t.to_string());
            } else if t.starts_with("WARNING") {
                s.warnings += 1;
            } else if let Some(chunk) = parse_chunk(t) {
                s.chunks.push(chunk);
            } else if let Some(rest) = t.strip_prefix("BBR-DONE ") {
                let mut w = rest.split_whitespace();
                let stop = match w.next() {
                    Some("converged") => Some(Stop::Converged),
                    Some("max-steps") => Some(Stop::MaxSteps),
                    Some("stalled") => Some(Stop::Stalled),
                    _ => None,
                };
                if let (Some(stop), Some(step)) = (stop, w.next().and_then(|v| v.parse().ok())) {
                    s.done = Some((stop, step));
                }
            } else if t == "BBR-END" {
                s.ended = true;
            } else if (t.starts_with("LIGGGHTS (") || t.starts_with("LAMMPS ("))
                && s.version.is_none()
            {
                s.version = Some(t.to_string());
            } else if let Some(rest) = t.strip_prefix("Loop time of ") {
                // "Loop time of T on P procs for N steps with A atoms ..."
                let w: Vec<&str> = rest.split_whitespace().collect();
                if w.len() >= 6 && w[1] == "on" && w[3] == "procs" && w[4] == "for" {
                    if let (Ok(time), Ok(procs), Ok(steps)) =
                        (w[0].parse::<f64>(), w[2].parse(), w[5].parse::<u64>())
                    {
                        s.loop_time_s += time;
                        s.loop_steps += steps;
                        s.procs = Some(procs);
                    }
                }
            } else if let Some(rest) = t.strip_prefix("Iterations, force evaluations =") {
                if let Some(e) = rest
                    .split_whitespace()
                    .nth(1)
                    .and_then(|v| v.parse::<u64>().ok())
                {
                    s.force_evaluations += e;
                }
            } else {
                let w: Vec<&str> = t.split_whitespace().collect();
                if w.len() == 2 {
                    if let Ok(n) = w[0].parse::<usize>() {
                        match w[1] {
                            "atoms" if s.atoms.is_none() => s.atoms = Some(n),
                            "bonds" if s.bonds.is_none() => s.bonds = Some(n),
                            _ => {}
                        }
                    }
                }
            }
        }
        s
    }
}

/// `BBR-CHUNK step deflection residual change`; the echoed `print "BBR-CHUNK ${...}"` command
/// does not start with the marker and is skipped.
pub fn parse_chunk(line: &str) -> Option<Chunk> {
    let rest = line.trim().strip_prefix("BBR-CHUNK ")?;
    let w: Vec<&str> = rest.split_whitespace().collect();
    if w.len() != 4 {
        return None;
    }
    Some(Chunk {
        step: w[0].parse().ok()?,
        deflection_m: number(w[1])?,
        residual: number(w[2])?,
        change: number(w[3])?,
    })
}

/// The rows of a LAMMPS-style dump after `ITEM: <section>`, with the count given after
/// `ITEM: NUMBER OF <count_item>`.
pub fn dump_rows<'a>(
    text: &'a str,
    file: &str,
    count_item: &str,
    section: &str,
) -> std::result::Result<(usize, Vec<&'a str>), String> {
    let mut lines = text.lines();
    let mut count = None;
    while let Some(line) = lines.next() {
        if line.starts_with(&format!("ITEM: NUMBER OF {count_item}")) {
            count = lines.next().and_then(|l| l.trim().parse::<usize>().ok());
        } else if line.starts_with(&format!("ITEM: {section}")) {
            let count = count.ok_or_else(|| {
                format!("{file} is malformed: no number of {count_item} before its rows")
            })?;
            let rows: Vec<&str> = lines.filter(|l| !l.trim().is_empty()).collect();
            return Ok((count, rows));
        }
    }
    Err(format!(
        "{file} is truncated or malformed: no `ITEM: {section}` section"
    ))
}

/// Final positions in model order from the `id x y z` dump, in the dump's units (m for SI).
pub fn parse_positions(text: &str, model: &Model) -> std::result::Result<Vec<[f64; 3]>, String> {
    let n = model.particles.len();
    let (count, rows) = dump_rows(text, POSITIONS_FILE, "ATOMS", "ATOMS")?;
    if count != n {
        return Err(format!(
            "atom count differs: the dump has {count} atoms, the model has {n}"
        ));
    }
    if rows.len() < count {
        return Err(format!(
            "{POSITIONS_FILE} is truncated: {} of {count} atom rows",
            rows.len()
        ));
    }
    let mut x = vec![[f64::NAN; 3]; n];
    let mut seen = vec![false; n];
    for (k, row) in rows.iter().enumerate() {
        let w: Vec<&str> = row.split_whitespace().collect();
        let bad = || format!("{POSITIONS_FILE} row {}: cannot read `{row}`", k + 1);
        if w.len() != 4 {
            return Err(bad());
        }
        let id: usize = w[0].parse().map_err(|_| bad())?;
        if id == 0 || id > n || seen[id - 1] {
            return Err(format!(
                "{POSITIONS_FILE} row {}: atom id {id} is out of range or repeated",
                k + 1
            ));
        }
        seen[id - 1] = true;
        for a in 0..3 {
            let v = number(w[1 + a]).ok_or_else(bad)?;
            if !v.is_finite() {
                return Err(format!(
                    "non-finite position in {POSITIONS_FILE} ({} = {}) of {}: the run blew up",
                    ["x", "y", "z"][a],
                    w[1 + a],
                    model.describe_particle(id - 1)
                ));
            }
            x[id - 1][a] = v;
        }
    }
    Ok(x)
}

/// Per-bond forces (N) in model order from the `batom1 batom2 btype dist force` dump (in
/// `types.units`), with the BondForce convention of `bond_law`: the force on particle i (the
/// lower id), tension pulling i toward j along the current bond direction. The dumped force is
/// -dE/dr, negative in tension. `positions` are the final ones in m.
pub fn parse_bond_forces(
    text: &str,
    model: &Model,
    types: &Types,
    positions: &[[f64; 3]],
) -> std::result::Result<Vec<BondForce>, String> {
    let nb = model.bonds.len();
    let (count, rows) = dump_rows(text, BONDS_FILE, "ENTRIES", "ENTRIES")?;
    if count != nb {
        return Err(format!(
            "bond count differs: the dump has {count} bonds, the model has {nb}"
        ));
    }
    if rows.len() < count {
        return Err(format!(
            "{BONDS_FILE} is truncated: {} of {count} bond rows",
            rows.len()
        ));
    }
    let index: HashMap<(usize, usize), usize> = model
        .bonds
        .iter()
        .enumerate()
        .map(|(k, b)| ((b.i, b.j), k))
        .collect();
    let mut forces = vec![BondForce::default(); nb];
    let mut seen = vec![false; nb];
    for (row_no, row) in rows.iter().enumerate() {
        let w: Vec<&str> = row.split_whitespace().collect();
        let bad = || format!("{BONDS_FILE} row {}: cannot read `{row}`", row_no + 1);
        if w.len() != 5 {
            return Err(bad());
        }
        let a: usize = w[0].parse().map_err(|_| bad())?;
        let b: usize = w[1].parse().map_err(|_| bad())?;
        let btype: usize = w[2].parse().map_err(|_| bad())?;
        let (i, j) = (a.min(b).wrapping_sub(1), a.max(b).wrapping_sub(1));
        let k = *index.get(&(i, j)).ok_or_else(|| {
            format!(
                "{BONDS_FILE} row {}: the dump has a bond {a}-{b} that the model does not",
                row_no + 1
            )
        })?;
        if seen[k] {
            return Err(format!(
                "{BONDS_FILE}: bond {a}-{b} appears twice (the model has it once)"
            ));
        }
        seen[k] = true;
        if btype != types.bond_type[k] + 1 {
            return Err(format!(
                "{BONDS_FILE}: bond {a}-{b} has type {btype} in the dump, {} in the data file",
                types.bond_type[k] + 1
            ));
        }
        let dist = number(w[3]).ok_or_else(bad)? * types.units.length_m;
        let force = number(w[4]).ok_or_else(bad)? * types.units.force_n;
        if !dist.is_finite() || !force.is_finite() {
            return Err(format!(
                "non-finite value in {BONDS_FILE} (length {}, force {}) of bond {a}-{b}: the run blew up",
                w[3], w[4]
            ));
        }
        let rij = law::sub(positions[j], positions[i]);
        let len = law::dot(rij, rij).sqrt();
        if (len - dist).abs() > 1e-9 * model.bonds[k].rest_length_m {
            return Err(format!(
                "{BONDS_FILE}: bond {a}-{b} is {dist} m long there but {len} m from {POSITIONS_FILE}"
            ));
        }
        let tension = -force;
        forces[k].force_on_i_n = law::scale(rij, tension / len);
    }
    Ok(forces)
}
