//! The `--set` settings of a LIGGGHTS or LAMMPS run and the plan (method, time step, damping,
//! chunks, line-search limit) derived from them and the model, in SI.

use super::*;

/// Keys accepted by `--set`.
pub const SETTING_KEYS: &[&str] = &[
    "method",
    "tolerance",
    "residual",
    "damping",
    "dt_factor",
    "chunk",
    "max_steps",
    "dmax_m",
];

/// The static method LIGGGHTS runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Method {
    /// Damped relaxation: `fix nve` + `fix viscous`.
    Relax,
    /// Conjugate-gradient energy minimisation: `minimize` with `min_style cg`.
    Minimize,
}

impl Method {
    pub fn name(self) -> &'static str {
        match self {
            Method::Relax => "relax",
            Method::Minimize => "minimize",
        }
    }
}

/// Validated `--set` values.
#[derive(Debug, Clone, PartialEq)]
pub struct Settings {
    pub method: Method,
    /// Stop when |change of the watched displacement over one chunk| / that displacement is
    /// below this for two chunks in a row (`model::loadcase::Watch`: the midspan deflection,
    /// or the loaded balls' mean displacement along their load).
    pub tolerance: f64,
    /// ... and fnorm / |load| is below this.
    pub residual_tolerance: f64,
    /// Viscous damping as a fraction of critical for the first bending mode (relax).
    pub damping_ratio: f64,
    /// Time step as a fraction of the critical step 2/omega_max (relax).
    pub dt_factor: f64,
    /// Steps (relax) or iterations (minimize) per convergence check; None: automatic.
    pub chunk: Option<u64>,
    /// Steps or iterations after which the run stops unconverged.
    pub max_steps: u64,
    /// Largest displacement of one line-search step (m, minimize); None: automatic.
    pub dmax_m: Option<f64>,
}

impl Settings {
    /// Reads and validates `--set` values for `engine` (named in errors); every rejection names
    /// the key and the accepted range.
    pub fn for_engine(engine: &str, opts: &RunOptions) -> Result<Settings> {
        opts.settings.check_keys(engine, SETTING_KEYS)?;
        let method = match opts
            .settings
            .choice("method", "relax", &["relax", "minimize"])?
            .as_str()
        {
            "minimize" => Method::Minimize,
            _ => Method::Relax,
        };
        let only_for = |key: &str, m: Method| -> Result<()> {
            if opts.settings.contains_key(key) && method != m {
                return Err(Error::input(
                    "--set",
                    key,
                    format!(
                        "applies only to method={} (this run: method={})",
                        m.name(),
                        method.name()
                    ),
                ));
            }
            Ok(())
        };
        only_for("damping", Method::Relax)?;
        only_for("dt_factor", Method::Relax)?;
        only_for("dmax_m", Method::Minimize)?;
        Ok(Settings {
            method,
            // CG runs into the round-off floor of the residual sooner than damped relaxation
            // and then creeps: its default change per chunk is looser.
            tolerance: opts.settings.real(
                "tolerance",
                match method {
                    Method::Relax => 1e-9,
                    Method::Minimize => 1e-8,
                },
                1e-15,
                0.1,
            )?,
            residual_tolerance: opts.settings.real("residual", 1e-3, 1e-15, 1.0)?,
            damping_ratio: opts.settings.real("damping", 0.9, 0.01, 10.0)?,
            dt_factor: opts.settings.real("dt_factor", 0.9, 0.01, 1.0)?,
            chunk: opts.settings.integer_opt("chunk", 1, 1_000_000_000)?,
            max_steps: opts
                .settings
                .integer("max_steps", 1_000_000, 1, 1_000_000_000_000)?,
            dmax_m: opts.settings.real_opt("dmax_m", 1e-15, 1.0)?,
        })
    }
}

/// The numbers a run is set up with, derived from the model and the settings.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    pub settings: Settings,
    /// Estimate of the first bending mode (rad/s), from a simply supported Timoshenko beam.
    pub first_mode_rad_s: f64,
    /// Power-iteration estimate of the highest mode of M^-1 K on the free DOFs (rad/s).
    pub highest_mode_rad_s: f64,
    /// Time step (s), relax only.
    pub dt_s: Option<f64>,
    /// `fix viscous` gamma for the reference mass (kg/s), relax only.
    pub gamma_kg_per_s: Option<f64>,
    /// Steps or iterations per convergence check.
    pub chunk: u64,
    /// Line-search limit (m), minimize only.
    pub dmax_m: Option<f64>,
    /// |load| = sqrt(sum over loaded balls of |F|^2) (N): the residual's denominator.
    pub load_norm_n: f64,
    /// [`residual_floor_estimate`] of this model and load.
    pub residual_floor: f64,
    /// The midspan deflection of the configuration the run starts from (m): 0 from rest, the
    /// warm start's otherwise. The deck's displacements are from its start, so its deflection
    /// adds this to stay the model's.
    pub start_deflection_m: f64,
}

impl Plan {
    pub fn of(model: &Model, settings: &Settings) -> Result<Plan> {
        let omega1 = first_bending_mode_rad_s(model);
        // A 5 % margin over the power-iteration estimate, which approaches omega_max from below.
        let omega_max = 1.05 * highest_mode_rad_s(model);
        let load_norm_n = model
            .loads
            .iter()
            .map(|(_, f)| law::dot(*f, *f))
            .sum::<f64>()
            .sqrt();
        let reference_mass = reference_mass_kg(model);
        let residual_floor = residual_floor_estimate(model, load_norm_n);
        match settings.method {
            Method::Relax => {
                let drag_rate = 2.0 * settings.damping_ratio * omega1;
                let dt = settings.dt_factor * critical_time_step_s(omega_max, drag_rate);
                // A quarter of the first period: the change over a chunk is then ~3/4 of the
                // remaining error of the slowest mode. At least 20 steps, so that tiny beams do
                // not spend their time between chunks.
                let auto_chunk = (2.0 * std::f64::consts::PI / omega1 / (4.0 * dt)).ceil();
                Ok(Plan {
                    settings: settings.clone(),
                    first_mode_rad_s: omega1,
                    highest_mode_rad_s: omega_max,
                    dt_s: Some(dt),
                    gamma_kg_per_s: Some(drag_rate * reference_mass),
                    chunk: settings.chunk.unwrap_or(auto_chunk.max(20.0) as u64),
                    dmax_m: None,
                    load_norm_n,
                    residual_floor,
                    start_deflection_m: 0.0,
                })
            }
            Method::Minimize => {
                // A line-search step of the order of the expected deflection, and well inside
                // half the neighbour skin (larger steps left LAMMPS's CG stuck, making no
                // progress at all, on a beam whose deflection was 0.2 d).
                let d = model.lattice.spacing_m;
                let limit = 0.5 * SKIN_OVER_SPACING * d;
                let expected = Theory::of(model).timoshenko_discrete_m;
                let auto_dmax = if expected.is_finite() && expected > 0.0 {
                    expected.min(0.2 * limit)
                } else {
                    0.2 * limit
                };
                if let Some(v) = settings.dmax_m.filter(|&v| v > limit) {
                    return Err(Error::input(
                        "--set",
                        "dmax_m",
                        format!(
                            "{v} m is out of range (accepted: 0 < dmax_m <= {limit:e} m, half the \
                             neighbour skin of this lattice)"
                        ),
                    ));
                }
                // CG needs of the order of omega_max/omega_1 iterations; a chunk restarts it.
                let auto_chunk = (omega_max / omega1).ceil().max(MIN_CG_CHUNK as f64);
                Ok(Plan {
                    settings: settings.clone(),
                    first_mode_rad_s: omega1,
                    highest_mode_rad_s: omega_max,
                    dt_s: None,
                    gamma_kg_per_s: None,
                    chunk: settings.chunk.unwrap_or(auto_chunk as u64),
                    dmax_m: Some(settings.dmax_m.unwrap_or(auto_dmax)),
                    load_norm_n,
                    residual_floor,
                    start_deflection_m: 0.0,
                })
            }
        }
    }
}

/// The fewest CG iterations per chunk (each chunk restarts CG).
pub const MIN_CG_CHUNK: u64 = 200;

impl Plan {
    /// The plan of a run that starts at a configuration whose midspan deflection is
    /// `deflection_m` (a warm start). The deck's displacements are from its start, so its
    /// deflection adds this back. CG's chunk, unless set, is the least one: a chunk of
    /// omega_max/omega_1 iterations is what CG needs to cross the beam from rest, while a start
    /// at the equilibrium of a total law has nothing to cross. The stop is unchanged (two calm
    /// chunks and fnorm/|load| below its tolerance, checked on the state reached), and the
    /// verdict's tolerance is built from the residual the run ends at. The damped relaxation
    /// keeps its quarter-period chunk: its calm test reads the slowest mode's oscillation.
    pub fn started_at(mut self, deflection_m: f64) -> Plan {
        self.start_deflection_m = deflection_m;
        if self.settings.method == Method::Minimize && self.settings.chunk.is_none() {
            self.chunk = MIN_CG_CHUNK;
        }
        self
    }
}

/// Neighbour skin of the deck in lattice spacings.
pub const SKIN_OVER_SPACING: f64 = 0.1;
