//! Reading and rewriting the plain files of a run directory: comma tables with a header line
//! (YADE's and ESyS's inputs and outputs) and JSON settings. Numbers are written in Rust's
//! shortest round-trip form, which python's float() and the codes' atof read back exactly.

use std::path::Path;

/// A comma-separated table: its header line and its rows, cells as text.
pub struct Csv {
    pub header: String,
    pub rows: Vec<Vec<String>>,
}

impl Csv {
    pub fn read(path: &Path) -> Result<Csv, String> {
        let text = read(path)?;
        let mut lines = text.lines();
        let header = lines
            .next()
            .ok_or_else(|| format!("{} is empty", path.display()))?
            .to_string();
        let rows = lines
            .filter(|l| !l.trim().is_empty())
            .map(|l| l.split(',').map(|c| c.trim().to_string()).collect())
            .collect();
        Ok(Csv { header, rows })
    }

    pub fn write(&self, path: &Path) -> Result<(), String> {
        let mut s = self.header.clone();
        s.push('\n');
        for r in &self.rows {
            s += &r.join(",");
            s.push('\n');
        }
        write(path, &s)
    }

    /// The index of column `name` of the header.
    pub fn column(&self, name: &str, path: &Path) -> Result<usize, String> {
        self.header
            .split(',')
            .position(|c| c.trim() == name)
            .ok_or_else(|| format!("{} has no column {name}", path.display()))
    }

    /// Cell (row, col) as a number.
    pub fn number(&self, row: usize, col: usize) -> Result<f64, String> {
        let cell = self
            .rows
            .get(row)
            .and_then(|r| r.get(col))
            .ok_or_else(|| format!("no cell ({row}, {col})"))?;
        cell.parse()
            .map_err(|_| format!("cell ({row}, {col}) \"{cell}\" is not a number"))
    }

    /// Multiplies cell (row, col) by `factor`.
    pub fn scale(&mut self, row: usize, col: usize, factor: f64) -> Result<(), String> {
        let v = self.number(row, col)? * factor;
        self.rows[row][col] = num(v);
        Ok(())
    }

    /// Per row, the three numbers of columns `cols` (positions).
    pub fn points(&self, cols: [usize; 3]) -> Result<Vec<[f64; 3]>, String> {
        (0..self.rows.len())
            .map(|r| {
                Ok([
                    self.number(r, cols[0])?,
                    self.number(r, cols[1])?,
                    self.number(r, cols[2])?,
                ])
            })
            .collect()
    }
}

pub fn num(v: f64) -> String {
    format!("{v:?}")
}

pub fn read(path: &Path) -> Result<String, String> {
    std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))
}

pub fn write(path: &Path, text: &str) -> Result<(), String> {
    std::fs::write(path, text).map_err(|e| format!("{}: {e}", path.display()))
}

pub fn read_json(path: &Path) -> Result<serde_json::Value, String> {
    serde_json::from_str(&read(path)?).map_err(|e| format!("{}: {e}", path.display()))
}

pub fn write_json(path: &Path, v: &serde_json::Value) -> Result<(), String> {
    let text = serde_json::to_string_pretty(v).map_err(|e| e.to_string())?;
    write(path, &text)
}

/// Multiplies the number at `key` of a JSON object by `factor`.
pub fn scale_json(v: &mut serde_json::Value, key: &str, factor: f64) -> Result<f64, String> {
    let x = v
        .get(key)
        .and_then(|x| x.as_f64())
        .ok_or_else(|| format!("settings have no number \"{key}\""))?;
    v[key] = serde_json::json!(x * factor);
    Ok(x * factor)
}

/// Multiplies the translations (columns 1-3 after the id) of a displacements table
/// (`id,ux_m,uy_m,uz_m,rx_rad,ry_rad,rz_rad`, as YADE's and ESyS's drivers write it).
pub fn scale_translations(path: &Path, relative: f64) -> Result<(), String> {
    let mut d = Csv::read(path)?;
    for r in 0..d.rows.len() {
        for c in 1..4 {
            d.scale(r, c, 1.0 + relative)?;
        }
    }
    d.write(path)
}
