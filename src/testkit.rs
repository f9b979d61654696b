//! Test beams, one builder for the unit and the integration tests: a scene written as TOML and
//! read through the scene check, as a user's would be.

use crate::model::spec::Scene;
use crate::model::Model;

/// A simple cubic test beam; `paper` and `unit` give the two material sets the tests use.
#[derive(Debug, Clone)]
pub struct Beam {
    nx: usize,
    ny: usize,
    nz: usize,
    spacing_m: f64,
    youngs_modulus_pa: f64,
    density_kg_m3: Option<f64>,
    force_n: f64,
    bond: String,
    name: Option<String>,
    file: String,
    extra: String,
}

/// The `[bond]` table of a bond model by name ("central", or "parallel-bond" with `alpha`).
pub fn bond_table(model: &str, alpha: f64) -> String {
    if model == "central" {
        "model = \"central\"".to_string()
    } else {
        format!("model = \"parallel-bond\"\nalpha = {alpha:?}")
    }
}

impl Beam {
    /// The paper's material at R = 0.25 mm: d = 0.5 mm, E = 192.8 MPa, 0.98 N; the parallel
    /// bond at the paper's alpha = 1.0941.
    pub fn paper(model: &str, nx: usize, ny: usize, nz: usize) -> Beam {
        Beam {
            nx,
            ny,
            nz,
            spacing_m: 0.0005,
            youngs_modulus_pa: 192.8e6,
            density_kg_m3: None,
            force_n: 0.98,
            bond: bond_table(model, 1.0941),
            name: None,
            file: "test".into(),
            extra: String::new(),
        }
    }

    /// Round numbers: d = 1 mm, E = 100 MPa, 1 N; alpha = 1.0941.
    pub fn unit(model: &str, nx: usize, ny: usize, nz: usize) -> Beam {
        Beam {
            spacing_m: 0.001,
            youngs_modulus_pa: 1e8,
            force_n: 1.0,
            ..Beam::paper(model, nx, ny, nz)
        }
    }

    /// The `[bond]` table as written (e.g. `model = "central"\ndiagonal_ratio = 0.5`).
    pub fn bond_toml(mut self, table: &str) -> Beam {
        self.bond = table.to_string();
        self
    }

    pub fn spacing_m(mut self, d: f64) -> Beam {
        self.spacing_m = d;
        self
    }

    pub fn youngs_modulus_pa(mut self, e: f64) -> Beam {
        self.youngs_modulus_pa = e;
        self
    }

    pub fn density_kg_m3(mut self, rho: f64) -> Beam {
        self.density_kg_m3 = Some(rho);
        self
    }

    pub fn force_n(mut self, f: f64) -> Beam {
        self.force_n = f;
        self
    }

    /// The scene's `name`; without one the scene is named after its file.
    pub fn name(mut self, name: &str) -> Beam {
        self.name = Some(name.to_string());
        self
    }

    /// The file name errors and an unnamed scene are given.
    pub fn file(mut self, file: &str) -> Beam {
        self.file = file.to_string();
        self
    }

    /// More TOML after the `[load]` table's force (more keys of `[load]`, or further tables).
    pub fn extra(mut self, toml: &str) -> Beam {
        self.extra = toml.to_string();
        self
    }

    pub fn toml(&self) -> String {
        let name = self
            .name
            .as_ref()
            .map(|n| format!("name = \"{n}\"\n"))
            .unwrap_or_default();
        let density = self
            .density_kg_m3
            .map(|r| format!("density_kg_m3 = {r:?}\n"))
            .unwrap_or_default();
        format!(
            "{name}[lattice]\nnx = {}\nny = {}\nnz = {}\nspacing_m = {:?}\n[material]\n\
             youngs_modulus_pa = {:?}\n{density}[bond]\n{}\n[load]\ntotal_force_n = {:?}\n{}",
            self.nx,
            self.ny,
            self.nz,
            self.spacing_m,
            self.youngs_modulus_pa,
            self.bond,
            self.force_n,
            self.extra
        )
    }

    pub fn scene(&self) -> Scene {
        Scene::from_toml(&self.toml(), &self.file)
            .unwrap_or_else(|e| panic!("test beam {}: {e}", self.toml()))
    }

    pub fn model(&self) -> Model {
        Model::from_scene(&self.scene()).unwrap_or_else(|e| panic!("test beam: {e}"))
    }
}
