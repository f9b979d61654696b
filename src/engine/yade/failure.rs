//! The YADE side of the failure cross-check: the same beam, with CohFrict's fragile cohesion
//! (normalAdhesion, shearAdhesion as forces on the whole interaction) in place of bbr-dem's
//! contact bond strengths, driven down at the load balls like `bbr-dem fail`; YADE reports the
//! first interaction that loses its cohesion, the load and the step (`bbr_yade_failure.py`).
//!
//! Equivalence: bbr-dem's contact bond carries kn_c / kn of the bond's normal force and ks_c / ks
//! of its shear force while the bond is intact (parallel springs on the same kinematics), so its
//! strengths s_n, s_s are reached when the whole interaction carries s_n kn / kn_c and
//! s_s ks / ks_c: those are YADE's adhesions. YADE has no moment-based (parallel bond) strength:
//! the cross-check scene sets contact bond strengths only. Up to the first break both runs are the
//! same model (law, local damping, masses, dt, drive), so the first break should agree to the step.

use super::Yade;
use crate::engine::external::{self, Launch, OutsideCode};
use crate::engine::{Capabilities, RunOptions};
use crate::error::{Error, Result};
use crate::model::spec::{BondSpec, LoadControl};
use crate::model::{BondModel, Model};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

const SCRIPT: &str = include_str!("../../../yade_scripts/bbr_yade_failure.py");
const SCRIPT_FILE: &str = "bbr_yade_failure.py";
const RESULT_FILE: &str = "first_break.json";
/// Wall-clock limit of one failure run (s).
const TIME_LIMIT_S: f64 = 3600.0;

#[derive(Serialize)]
struct Config {
    model: String,
    dt_s: f64,
    damping: f64,
    max_steps: u64,
    load_ids: Vec<usize>,
    deflection_ids: Vec<usize>,
    rate_m_per_s: f64,
    start_s: f64,
    tan_friction: f64,
}

/// What YADE reports.
#[derive(Debug, Clone, Deserialize)]
pub struct YadeBreak {
    pub step: u64,
    /// (bond index, i, j, "tension" | "shear") of each interaction broken at that step.
    pub bonds: Vec<(usize, usize, usize, String)>,
    pub load_n: f64,
    pub deflection_m: f64,
}

#[derive(Debug, Clone, Deserialize)]
pub struct YadeFailure {
    pub interactions_created: usize,
    pub first_break: Option<YadeBreak>,
    pub steps: u64,
    pub wall_s: f64,
}

/// Runs the model's failure history in YADE up to the first break (or `max_steps`), with local
/// damping `damping`, step `dt_s` and the drive's start-up time `start_s`, in `dir` (kept), on
/// the same runner as every outside run (`engine::external::execute`).
pub fn first_break(
    model: &Model,
    dt_s: f64,
    damping: f64,
    start_s: f64,
    max_steps: u64,
    dir: &Path,
) -> Result<YadeFailure> {
    let run = FailureRun {
        yade: Yade::from_env(),
        dt_s,
        damping,
        start_s,
        max_steps,
    };
    let opts = RunOptions {
        run_dir: Some(dir.to_path_buf()),
        keep: true,
        time_limit_s: TIME_LIMIT_S,
        ..Default::default()
    };
    external::execute(&run, model, &opts)
}

/// The failure driver as an outside code: what [`first_break`] was asked.
struct FailureRun {
    yade: Yade,
    dt_s: f64,
    damping: f64,
    start_s: f64,
    max_steps: u64,
}

/// What the failure driver is given.
struct Job {
    /// The model with its load balls driven (blocked in z, moved by their velocity).
    driven: Model,
    settings: super::Settings,
    /// adhesion.csv: each interaction's normal and shear adhesion (N).
    adhesion_csv: String,
    config: Config,
    lib_dir: PathBuf,
}

impl OutsideCode for FailureRun {
    type Job = Job;
    type Output = YadeFailure;

    fn capabilities(&self) -> &'static Capabilities {
        &super::CAPABILITIES
    }
    fn label(&self) -> &'static str {
        "YADE"
    }
    fn install_hint(&self) -> &'static str {
        super::INSTALL
    }
    fn outputs(&self) -> &'static [&'static str] {
        &[RESULT_FILE]
    }

    fn prepare(&self, model: &Model, _opts: &RunOptions) -> Result<Launch<Job>> {
        let strength = model
            .strength
            .ok_or_else(|| Error::Other("the YADE failure cross-check needs [strength]".into()))?;
        if strength.parallel_normal_pa.is_some() || strength.parallel_shear_pa.is_some() {
            return Err(Error::Other(
                "YADE's CohFrict has no moment-based strength: the cross-check takes contact \
                 bond strengths only"
                    .into(),
            ));
        }
        let rate = match model.history.map(|h| h.control) {
            Some(LoadControl::Displacement { rate_m_per_s }) => rate_m_per_s,
            _ => {
                return Err(Error::Other(
                    "the YADE failure cross-check drives the load balls: it needs control = \
                     \"displacement\""
                        .into(),
                ))
            }
        };
        let (_, lib_dir) = self.yade.check_installed()?;
        // The load balls are driven in z: blocked there, moved by their velocity.
        let mut driven = model.clone();
        for &p in &model.groups.load {
            driven.fixed[p][2] = true;
        }
        // Local damping on the physical masses: the failure driver's own NewtonIntegrator.
        let settings = super::Settings {
            damping: self.damping,
            scheme: super::Scheme::Local,
            mass_scaling: false,
            ..Default::default()
        };
        let mut adhesion_csv = String::from("bond,normal_adhesion_n,shear_adhesion_n\n");
        let huge = 1e100;
        for (k, b) in model.bonds.iter().enumerate() {
            let (kn_c, ks_c) = contact_share(model, k)?;
            let st = &b.stiffness;
            let na = strength
                .contact_normal_n
                .map_or(huge, |v| v * st.kn_n_per_m / kn_c);
            let sa = match (strength.contact_shear_n, model.bond_model) {
                (Some(v), BondModel::ParallelBond) => v * st.ks_n_per_m / ks_c,
                _ => huge,
            };
            adhesion_csv += &format!("{k},{na:?},{sa:?}\n");
        }
        let config = Config {
            model: model.bond_model.name().into(),
            dt_s: self.dt_s,
            damping: self.damping,
            max_steps: self.max_steps,
            load_ids: model.groups.load.clone(),
            deflection_ids: model.groups.deflection.clone(),
            rate_m_per_s: rate,
            start_s: self.start_s,
            tan_friction: strength.friction,
        };
        let job = Job {
            driven,
            settings,
            adhesion_csv,
            config,
            lib_dir,
        };
        self.yade.launch(SCRIPT_FILE, job, 1, TIME_LIMIT_S, None)
    }

    fn write_inputs(&self, job: &Job, _model: &Model, dir: &Path) -> Result<()> {
        let step = super::Step::physical(&job.driven, self.dt_s);
        super::export(&job.driven, &job.settings, &step, 0.0, dir)?;
        let write = |name: &str, text: &str| {
            let p = dir.join(name);
            std::fs::write(&p, text).map_err(|e| Error::io(&p, e))
        };
        write("adhesion.csv", &job.adhesion_csv)?;
        let json =
            serde_json::to_string_pretty(&job.config).map_err(|e| Error::Other(e.to_string()))?;
        write("failure.json", &json)?;
        super::write_driver(dir, SCRIPT_FILE, SCRIPT)
    }

    fn classify_exit(
        &self,
        job: &Job,
        status: std::process::ExitStatus,
        dir: &Path,
    ) -> std::result::Result<(), String> {
        super::driver_exit(status, dir, &job.lib_dir)
    }

    fn read(
        &self,
        _job: &Job,
        model: &Model,
        dir: &Path,
        _ended: &external::Finished,
    ) -> Result<YadeFailure> {
        let fail = |m: String| external::engine_error("yade", m);
        let path = dir.join(RESULT_FILE);
        let text = std::fs::read_to_string(&path).map_err(|e| Error::io(&path, e))?;
        let r: YadeFailure =
            serde_json::from_str(&text).map_err(|e| fail(format!("{RESULT_FILE}: {e}")))?;
        if r.interactions_created != model.bonds.len() {
            return Err(fail(format!(
                "YADE made {} interactions for {} bonds",
                r.interactions_created,
                model.bonds.len()
            )));
        }
        Ok(r)
    }
}

/// Contact part (kn_c, ks_c) of bond k (N/m): Eq. 4 for the parallel-bond model, the whole
/// spring for the central one.
fn contact_share(model: &Model, k: usize) -> Result<(f64, f64)> {
    let b = &model.bonds[k];
    match model.spec {
        BondSpec::ParallelBond { alpha, .. } => {
            let (fa, fb) = (model.modulus_factor[b.i], model.modulus_factor[b.j]);
            let e = model.youngs_modulus_pa * 2.0 * fa * fb / (fa + fb);
            let (ec, _) = crate::model::stiffness::split_modulus(e, alpha);
            let k = crate::model::stiffness::contact_bond_stiffness(
                ec,
                model.particles[b.i].radius_m,
                model.particles[b.j].radius_m,
            );
            Ok((k, k))
        }
        BondSpec::Central { .. } => Ok((b.stiffness.kn_n_per_m, 1.0)),
    }
}
