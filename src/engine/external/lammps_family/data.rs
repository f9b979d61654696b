//! The input files of the LAMMPS family: the units values are written in, the atom and bond
//! types, the data file, the groups file and the filling of a deck template.

use super::*;

/// The units the deck's values are written in, each a power of two in SI so that converting
/// there and back is exact: a value is written as value / unit and read back as value x unit.
/// Time, energy and stiffness follow: time = sqrt(mass length / force), stiffness = force /
/// length.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Units {
    pub length_m: f64,
    pub force_n: f64,
    pub mass_kg: f64,
}

impl Units {
    /// SI itself (LIGGGHTS: `units si`).
    pub const SI: Units = Units {
        length_m: 1.0,
        force_n: 1.0,
        mass_kg: 1.0,
    };

    /// The power of two nearest to `v` (> 0, finite).
    pub fn power_of_two_near(v: f64) -> f64 {
        2f64.powi(v.log2().round() as i32)
    }

    /// The unit of time (s).
    pub fn time_s(&self) -> f64 {
        (self.mass_kg * self.length_m / self.force_n).sqrt()
    }

    /// The unit of stiffness (N/m).
    pub fn stiffness_n_per_m(&self) -> f64 {
        self.force_n / self.length_m
    }
}

/// What a ball is to the deck; balls alike share one atom type.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AtomKind {
    /// ux, uy, uz held at zero.
    pub held: [bool; 3],
    /// External force (N).
    pub load_n: [f64; 3],
    pub mass_kg: f64,
    /// Counted in the displacement the deck's stopping rule watches (`model::loadcase::Watch`:
    /// the midspan deflection, or the loaded balls along their load).
    pub deflection: bool,
}

/// Atom types (1-based in the deck) and bond types, each grouping exactly equal values, in SI;
/// the files carry them in `units`.
#[derive(Debug, Clone)]
pub struct Types {
    pub units: Units,
    pub atom_kinds: Vec<AtomKind>,
    /// Per particle, index into `atom_kinds` (atom type - 1).
    pub atom_type: Vec<usize>,
    /// Per bond type: (K = k/2 in J/m^2, r0 in m).
    pub bond_coeffs: Vec<(f64, f64)>,
    /// Per bond, index into `bond_coeffs`.
    pub bond_type: Vec<usize>,
}

impl Types {
    /// Groups balls by (held DOFs, load, mass, deflection ball) and bonds by (k, r0), both by
    /// exact equality: the coefficients the code gets are the Model's to the last bit. On a
    /// simple cubic lattice the rest lengths take a handful of distinct doubles (rounding of
    /// the positions), so exact grouping gives few types. Written in SI.
    pub fn of(model: &Model) -> Types {
        Types::in_units(model, Units::SI)
    }

    /// [`Types::of`], written into the files in `units`.
    pub fn in_units(model: &Model, units: Units) -> Types {
        // The deck's "deflection" group: the balls its stop rule watches.
        let in_deflection: std::collections::HashSet<usize> =
            crate::model::loadcase::Watch::of(model)
                .balls
                .into_iter()
                .collect();
        let mut load = vec![[0.0; 3]; model.particles.len()];
        for &(p, f) in &model.loads {
            load[p] = law::add(load[p], f);
        }
        type AtomKey = ([bool; 3], [u64; 3], u64, bool);
        let mut atom_index: HashMap<AtomKey, usize> = HashMap::new();
        let mut atom_kinds = Vec::new();
        let mut atom_type = Vec::with_capacity(model.particles.len());
        for (p, part) in model.particles.iter().enumerate() {
            let kind = AtomKind {
                held: [model.fixed[p][0], model.fixed[p][1], model.fixed[p][2]],
                load_n: load[p],
                mass_kg: part.mass_kg,
                deflection: in_deflection.contains(&p),
            };
            let key = (
                kind.held,
                kind.load_n.map(f64::to_bits),
                kind.mass_kg.to_bits(),
                kind.deflection,
            );
            let t = *atom_index.entry(key).or_insert_with(|| {
                atom_kinds.push(kind);
                atom_kinds.len() - 1
            });
            atom_type.push(t);
        }
        let mut bond_index: HashMap<(u64, u64), usize> = HashMap::new();
        let mut bond_coeffs = Vec::new();
        let mut bond_type = Vec::with_capacity(model.bonds.len());
        for b in &model.bonds {
            // Harmonic energy K (r - r0)^2 gives the force 2 K (r - r0): K = k/2 (exact in binary).
            let coeff = (0.5 * b.stiffness.kn_n_per_m, b.rest_length_m);
            let t = *bond_index
                .entry((coeff.0.to_bits(), coeff.1.to_bits()))
                .or_insert_with(|| {
                    bond_coeffs.push(coeff);
                    bond_coeffs.len() - 1
                });
            bond_type.push(t);
        }
        Types {
            units,
            atom_kinds,
            atom_type,
            bond_coeffs,
            bond_type,
        }
    }
}

/// Shortest decimal that reads back to the same double (Rust's `{:e}`), which the codes' atof
/// reads exactly; a deck's own variables would keep only 15 digits.
pub fn num(v: f64) -> String {
    format!("{v:e}")
}

/// The data file: atoms `id mol type x y z` (LIGGGHTS's atom_style molecular, LAMMPS's bond),
/// ids 1-based, all balls in molecule 1, every value in `types.units`; the atoms at the model's
/// positions.
pub fn data_file(model: &Model, types: &Types) -> String {
    data_file_from(model, types, None)
}

/// [`data_file`] with the atoms at the model's positions plus `start` (m, one per ball: a warm
/// start) when given. The bond coefficients are the same either way: r0 per bond type is the
/// undeformed lattice's, whatever the atoms' positions.
pub fn data_file_from(model: &Model, types: &Types, start: Option<&[[f64; 3]]>) -> String {
    let position = |p: usize| -> [f64; 3] {
        let x = model.particles[p].position_m;
        match start {
            Some(u) => law::add(x, u[p]),
            None => x,
        }
    };
    let u = types.units;
    let n = model.particles.len();
    let mut out = String::with_capacity(80 * (n + model.bonds.len()) + 1024);
    let _ = writeln!(
        out,
        "bbr-dem beam \"{}\": central-force lattice (lengths in units of {} m, forces {} N, \
         masses {} kg)\n",
        model.name.replace('\n', " "),
        num(u.length_m),
        num(u.force_n),
        num(u.mass_kg)
    );
    let _ = writeln!(out, "{n} atoms");
    let _ = writeln!(out, "{} bonds", model.bonds.len());
    let _ = writeln!(out, "{} atom types", types.atom_kinds.len());
    let _ = writeln!(out, "{} bond types\n", types.bond_coeffs.len());
    let d = model.lattice.spacing_m;
    for (a, name) in ["x", "y", "z"].iter().enumerate() {
        let lo = (0..n).map(|p| position(p)[a]).fold(f64::INFINITY, f64::min);
        let hi = (0..n)
            .map(|p| position(p)[a])
            .fold(f64::NEG_INFINITY, f64::max);
        let _ = writeln!(
            out,
            "{} {} {name}lo {name}hi",
            num((lo - d) / u.length_m),
            num((hi + d) / u.length_m)
        );
    }
    out += "\nMasses\n\n";
    for (t, k) in types.atom_kinds.iter().enumerate() {
        let _ = writeln!(out, "{} {}", t + 1, num(k.mass_kg / u.mass_kg));
    }
    out += "\nBond Coeffs\n\n";
    for (t, (k, r0)) in types.bond_coeffs.iter().enumerate() {
        let _ = writeln!(
            out,
            "{} {} {}",
            t + 1,
            num(*k / u.stiffness_n_per_m()),
            num(*r0 / u.length_m)
        );
    }
    out += "\nAtoms\n\n";
    for p in 0..n {
        let x = position(p);
        let _ = writeln!(
            out,
            "{} 1 {} {} {} {}",
            p + 1,
            types.atom_type[p] + 1,
            num(x[0] / u.length_m),
            num(x[1] / u.length_m),
            num(x[2] / u.length_m)
        );
    }
    out += "\nBonds\n\n";
    for (k, b) in model.bonds.iter().enumerate() {
        let _ = writeln!(
            out,
            "{} {} {} {}",
            k + 1,
            types.bond_type[k] + 1,
            b.i + 1,
            b.j + 1
        );
    }
    out
}

/// Distinct values of `key` over the atom kinds, each with the (1-based) types that have it.
pub fn types_by<K: PartialEq + Copy>(
    types: &Types,
    key: impl Fn(&AtomKind) -> K,
) -> Vec<(K, String)> {
    let mut out: Vec<(K, Vec<usize>)> = Vec::new();
    for (t, kind) in types.atom_kinds.iter().enumerate() {
        let k = key(kind);
        match out.iter_mut().find(|(v, _)| *v == k) {
            Some((_, list)) => list.push(t + 1),
            None => out.push((k, vec![t + 1])),
        }
    }
    out.into_iter()
        .map(|(k, list)| {
            let list: Vec<String> = list.iter().map(|t| t.to_string()).collect();
            (k, list.join(" "))
        })
        .collect()
}

/// The groups file: the deflection group, one `fix setforce` per pattern of held DOFs and one
/// `fix addforce` per distinct load, in `types.units`, with its energy when `load_energy` (the
/// minimizer sees the load only through it).
pub fn groups_file(types: &Types, load_energy: bool) -> String {
    let u = types.units;
    let mut out = String::new();
    out += "# Written by bbr-dem. Atom types and what they stand for:\n";
    for (t, k) in types.atom_kinds.iter().enumerate() {
        let held: String = ["x", "y", "z"]
            .iter()
            .zip(k.held)
            .filter(|(_, h)| *h)
            .map(|(a, _)| *a)
            .collect();
        let _ = writeln!(
            out,
            "#   type {}: held {}, load ({}, {}, {}) N, mass {} kg (in SI){}",
            t + 1,
            if held.is_empty() { "-" } else { &held },
            num(k.load_n[0]),
            num(k.load_n[1]),
            num(k.load_n[2]),
            num(k.mass_kg),
            if k.deflection {
                ", deflection ball"
            } else {
                ""
            }
        );
    }
    let deflection: Vec<String> = types
        .atom_kinds
        .iter()
        .enumerate()
        .filter(|(_, k)| k.deflection)
        .map(|(t, _)| (t + 1).to_string())
        .collect();
    let _ = writeln!(out, "group deflection type {}", deflection.join(" "));
    out += "# Supports: the force on a held DOF is zeroed (the balls start at rest).\n";
    for (held, list) in types_by(types, |k| k.held) {
        if !held.iter().any(|&h| h) {
            continue;
        }
        let name: String = ["x", "y", "z"]
            .iter()
            .zip(held)
            .filter(|(_, h)| *h)
            .map(|(a, _)| *a)
            .collect();
        let comp = held.map(|h| if h { "0.0" } else { "NULL" });
        let _ = writeln!(out, "group held_{name} type {list}");
        let _ = writeln!(
            out,
            "fix hold_{name} held_{name} setforce {} {} {}",
            comp[0], comp[1], comp[2]
        );
    }
    out += "# Loads, written at full precision.\n";
    let mut n = 0;
    for (load, list) in types_by(types, |k| k.load_n.map(f64::to_bits)) {
        if load.iter().all(|&b| f64::from_bits(b) == 0.0) {
            continue;
        }
        n += 1;
        let f = load.map(|b| f64::from_bits(b) / u.force_n);
        let _ = writeln!(out, "group load_{n} type {list}");
        let _ = writeln!(
            out,
            "fix load_{n} load_{n} addforce {} {} {}",
            num(f[0]),
            num(f[1]),
            num(f[2])
        );
        if load_energy {
            let _ = writeln!(out, "fix_modify load_{n} energy yes");
        }
    }
    out
}

/// `template` with every `{{key}}` filled in from `values`; a placeholder left over is an error
/// naming the template (`name`).
pub fn fill_template(template: &str, name: &str, values: &[(&str, String)]) -> Result<String> {
    let mut text = template.to_string();
    for (key, value) in values {
        text = text.replace(&format!("{{{{{key}}}}}"), value);
    }
    if let Some(at) = text.find("{{") {
        let rest: String = text[at..].chars().take(40).collect();
        return Err(Error::Other(format!(
            "{name} has a placeholder bbr-dem does not fill: {rest}"
        )));
    }
    Ok(text)
}
