//! BBR test data from CSV: either time and stiffness, or time, force and deflection as the
//! instruments export them (e.g. "Time (s)", "Force (mN)", "Deflection (mm)"), turned into
//! S(t) by Eq. 14 with the beam dimensions given. Lines starting with '#' are comments.
//!
//! Every column needs its unit in the header ("Name (unit)", "Name [unit]" or "name_unit"),
//! and every value is checked against what a BBR test can produce, so that data in the wrong
//! unit is refused with the row that shows it rather than fitted.

use crate::error::{Error, Result};
use crate::theory;
use serde::Serialize;
use std::path::Path;

/// Beam dimensions used in Eq. 14 (m). The default is the BBR standard specimen on its
/// 102 mm span: 102 x 12.5 x 6.25 mm.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct BeamDimensions {
    pub span_m: f64,
    pub width_m: f64,
    pub height_m: f64,
}

impl Default for BeamDimensions {
    fn default() -> Self {
        BeamDimensions {
            span_m: 0.102,
            width_m: 0.0125,
            height_m: 0.00625,
        }
    }
}

/// Fewest data points a file may hold.
pub const MIN_POINTS: usize = 3;
/// Longest plausible test (s): a BBR test lasts 240 s.
pub const MAX_TIME_S: f64 = 1e5;
/// Plausible BBR loads (N): the standard load is 980 +- 50 mN.
pub const FORCE_RANGE_N: (f64, f64) = (0.01, 50.0);
/// Largest plausible deflection (m): over three beam heights is no longer a bending test.
pub const MAX_DEFLECTION_M: f64 = 0.02;
/// Plausible stiffness of a binder beam (Pa).
pub const STIFFNESS_RANGE_PA: (f64, f64) = (1e5, 1e11);

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum StiffnessSource {
    /// A stiffness column, used as it is.
    StiffnessColumn,
    /// Eq. 14 from the force and deflection columns with the given beam dimensions.
    ForceDeflection,
}

/// S(t) read from a file, with where each point came from.
#[derive(Debug, Clone, Serialize)]
pub struct BbrData {
    pub file: String,
    pub source: StiffnessSource,
    /// The headers of the columns used.
    pub columns: Vec<String>,
    /// Dimensions Eq. 14 used (only for force and deflection data).
    pub dimensions: Option<BeamDimensions>,
    pub times_s: Vec<f64>,
    pub stiffness_pa: Vec<f64>,
    /// Line of the file each point came from (1-based).
    pub lines: Vec<usize>,
    /// Rows before `from_time_s` that were left out, and that time.
    pub dropped_rows: usize,
    pub from_time_s: Option<f64>,
}

#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum Quantity {
    Time,
    Stiffness,
    Force,
    Deflection,
}

impl Quantity {
    fn name(self) -> &'static str {
        match self {
            Quantity::Time => "time",
            Quantity::Stiffness => "stiffness",
            Quantity::Force => "force",
            Quantity::Deflection => "deflection",
        }
    }
    fn accepted_units(self) -> &'static str {
        match self {
            Quantity::Time => "s, ms, min",
            Quantity::Stiffness => "Pa, kPa, MPa, GPa",
            Quantity::Force => "N, mN, kN, gf",
            Quantity::Deflection => "m, mm, um",
        }
    }
    /// Factor to SI of a unit, if it is one of this quantity's.
    fn unit_factor(self, unit: &str) -> Option<f64> {
        let lower = unit.to_ascii_lowercase();
        match self {
            Quantity::Time => match lower.as_str() {
                "s" | "sec" => Some(1.0),
                "ms" => Some(1e-3),
                "min" => Some(60.0),
                _ => None,
            },
            // Nobody writes millipascal for a binder: "mpa" is MPa.
            Quantity::Stiffness => match lower.as_str() {
                "pa" => Some(1.0),
                "kpa" => Some(1e3),
                "mpa" => Some(1e6),
                "gpa" => Some(1e9),
                _ => None,
            },
            // Case matters here: mN and MN differ by 1e9.
            Quantity::Force => match unit {
                "N" => Some(1.0),
                "mN" => Some(1e-3),
                "kN" => Some(1e3),
                "gf" | "g" => Some(9.80665e-3),
                _ => None,
            },
            Quantity::Deflection => match lower.as_str() {
                "m" => Some(1.0),
                "mm" => Some(1e-3),
                "um" | "µm" | "μm" | "micron" => Some(1e-6),
                _ => None,
            },
        }
    }
    fn of_name(name: &str) -> Option<Quantity> {
        let n = name.trim().to_ascii_lowercase();
        if n == "t" || n.starts_with("time") {
            Some(Quantity::Time)
        } else if n == "s" || n == "s(t)" || n.contains("stiffness") {
            Some(Quantity::Stiffness)
        } else if n == "p" || n.contains("force") || n.contains("load") {
            Some(Quantity::Force)
        } else if n == "delta" || n.contains("deflection") || n.contains("displacement") {
            Some(Quantity::Deflection)
        } else {
            None
        }
    }
}

/// Splits "Name (unit)", "Name [unit]" or "name_unit" into (name, unit).
fn split_header(h: &str) -> (String, Option<String>) {
    let h = h.trim();
    for (open, close) in [('(', ')'), ('[', ']')] {
        if h.ends_with(close) {
            if let Some(i) = h.rfind(open) {
                let unit = h[i + 1..h.len() - 1].trim().to_string();
                return (h[..i].trim().to_string(), Some(unit));
            }
        }
    }
    if let Some(i) = h.rfind('_') {
        return (h[..i].to_string(), Some(h[i + 1..].to_string()));
    }
    (h.to_string(), None)
}

struct Column {
    index: usize,
    header: String,
    quantity: Quantity,
    factor: f64,
}

/// Reads a BBR data file; see [`parse`].
pub fn read(path: &Path, dims: BeamDimensions, from_time_s: Option<f64>) -> Result<BbrData> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    parse(&text, &path.display().to_string(), dims, from_time_s)
}

/// Parses BBR data. Rows before `from_time_s` are left out (counted in `dropped_rows`); every
/// row kept must have t > 0, increasing, and a stiffness or deflection a BBR test can produce.
pub fn parse(
    text: &str,
    file: &str,
    dims: BeamDimensions,
    from_time_s: Option<f64>,
) -> Result<BbrData> {
    check_dimensions(dims)?;
    let mut reader = csv::ReaderBuilder::new()
        .comment(Some(b'#'))
        .trim(csv::Trim::All)
        .from_reader(text.as_bytes());
    let headers = reader
        .headers()
        .map_err(|e| Error::input(file, "(header)", format!("cannot read the header: {e}")))?
        .clone();
    check_delimiter(file, &headers)?;
    let columns = read_columns(file, &headers)?;
    let (source, used) = pick_columns(file, &headers, &columns)?;
    let mut data = BbrData {
        file: file.to_string(),
        source,
        columns: used.iter().map(|c| c.header.clone()).collect(),
        dimensions: (source == StiffnessSource::ForceDeflection).then_some(dims),
        times_s: Vec::new(),
        stiffness_pa: Vec::new(),
        lines: Vec::new(),
        dropped_rows: 0,
        from_time_s,
    };
    let rows = Rows {
        file,
        used: &used,
        source,
        dims,
        from_time_s,
    };
    let mut previous_t: Option<f64> = None;
    for (k, record) in reader.records().enumerate() {
        let record = record.map_err(|e| {
            Error::input(
                file,
                format!("row {}", k + 1),
                format!("cannot read the row: {e}"),
            )
        })?;
        match rows.read(k + 1, &record, &mut previous_t)? {
            Some((t, s, line)) => {
                data.times_s.push(t);
                data.stiffness_pa.push(s);
                data.lines.push(line);
            }
            None => data.dropped_rows += 1,
        }
    }
    check_count(file, &data)?;
    Ok(data)
}

fn check_dimensions(dims: BeamDimensions) -> Result<()> {
    for (field, v) in [
        ("span_m", dims.span_m),
        ("width_m", dims.width_m),
        ("height_m", dims.height_m),
    ] {
        if !v.is_finite() || v <= 0.0 || v > 1.0 {
            return Err(Error::input(
                "beam dimensions",
                field,
                format!("{v} is out of range (accepted: 0 < {field} <= 1 m)"),
            ));
        }
    }
    Ok(())
}

/// Refuses a header that is one column holding another delimiter (a semicolon- or
/// tab-separated export read as CSV): its cells would be read as one column's name and unit.
fn check_delimiter(file: &str, headers: &csv::StringRecord) -> Result<()> {
    if headers.len() != 1 {
        return Ok(());
    }
    let h = &headers[0];
    let Some((delimiter, name)) = [(';', "`;` (semicolons)"), ('\t', "tabs"), ('|', "`|`")]
        .into_iter()
        .find(|(c, _)| h.contains(*c))
    else {
        return Ok(());
    };
    Err(Error::input(
        file,
        "(header)",
        format!(
            "the columns are separated by {name}, not commas: the header \"{h}\" reads as one \
             column (accepted: comma-separated values, e.g. \"Time (s),Stiffness (MPa)\", with \
             a point as the decimal mark; {} columns here)",
            h.split(delimiter).count()
        ),
    ))
}

/// The columns this parser reads (time, stiffness, force, deflection), each with its unit.
fn read_columns(file: &str, headers: &csv::StringRecord) -> Result<Vec<Column>> {
    let mut columns: Vec<Column> = Vec::new();
    for (index, h) in headers.iter().enumerate() {
        let (name, unit) = split_header(h);
        let Some(quantity) = Quantity::of_name(&name) else {
            continue; // other columns (temperature, notes) are not ours to judge
        };
        let Some(unit) = unit else {
            return Err(Error::input(
                file,
                h,
                format!(
                    "the {} column has no unit (write it as \"{} (unit)\"; accepted: {})",
                    quantity.name(),
                    name,
                    quantity.accepted_units()
                ),
            ));
        };
        let Some(factor) = quantity.unit_factor(&unit) else {
            return Err(Error::input(
                file,
                h,
                format!(
                    "unknown {} unit \"{unit}\" (accepted: {})",
                    quantity.name(),
                    quantity.accepted_units()
                ),
            ));
        };
        if let Some(prev) = columns.iter().find(|c| c.quantity == quantity) {
            return Err(Error::input(
                file,
                h,
                format!(
                    "a second {} column (the first is \"{}\")",
                    quantity.name(),
                    prev.header
                ),
            ));
        }
        columns.push(Column {
            index,
            header: h.to_string(),
            quantity,
            factor,
        });
    }
    Ok(columns)
}

/// Where S(t) comes from and the columns it is read from: time and stiffness, or time, force
/// and deflection.
fn pick_columns<'a>(
    file: &str,
    headers: &csv::StringRecord,
    columns: &'a [Column],
) -> Result<(StiffnessSource, Vec<&'a Column>)> {
    let find = |q: Quantity| columns.iter().find(|c| c.quantity == q);
    let listed = || headers.iter().collect::<Vec<_>>().join(", ");
    let time = find(Quantity::Time).ok_or_else(|| {
        Error::input(
            file,
            "(header)",
            format!(
                "no time column (headers: {}; accepted: \"Time (s)\" and either \"Stiffness (MPa)\" or \"Force (mN)\" and \"Deflection (mm)\")",
                listed()
            ),
        )
    })?;
    match (
        find(Quantity::Stiffness),
        find(Quantity::Force),
        find(Quantity::Deflection),
    ) {
        (Some(s), _, _) => Ok((StiffnessSource::StiffnessColumn, vec![time, s])),
        (None, Some(f), Some(d)) => Ok((StiffnessSource::ForceDeflection, vec![time, f, d])),
        _ => Err(Error::input(
            file,
            "(header)",
            format!(
                "needs a stiffness column, or both force and deflection (headers: {})",
                listed()
            ),
        )),
    }
}

/// What every row is read and checked with.
struct Rows<'a> {
    file: &'a str,
    /// Time first, then stiffness, or force and deflection.
    used: &'a [&'a Column],
    source: StiffnessSource,
    dims: BeamDimensions,
    from_time_s: Option<f64>,
}

impl Rows<'_> {
    /// Row `row` (1-based): (t, S, line), or None when it comes before `from_time_s`.
    fn read(
        &self,
        row: usize,
        record: &csv::StringRecord,
        previous_t: &mut Option<f64>,
    ) -> Result<Option<(f64, f64, usize)>> {
        let file = self.file;
        let line = record.position().map(|p| p.line() as usize).unwrap_or(0);
        let at = format!("row {row} (line {line})");
        let value = |c: &Column| -> Result<f64> {
            let cell = record.get(c.index).unwrap_or("");
            let v: f64 = cell.parse().map_err(|_| {
                Error::input(file, &c.header, format!("{at}: \"{cell}\" is not a number"))
            })?;
            if !v.is_finite() {
                return Err(Error::input(
                    file,
                    &c.header,
                    format!("{at}: {cell} is not finite"),
                ));
            }
            Ok(v * c.factor)
        };
        let time = self.used[0];
        let t = value(time)?;
        if let Some(tp) = *previous_t {
            if t <= tp {
                return Err(Error::input(
                    file,
                    &time.header,
                    format!(
                        "{at}: time {t} s does not come after the previous row's {tp} s (times must increase)"
                    ),
                ));
            }
        }
        *previous_t = Some(t);
        if t > MAX_TIME_S {
            return Err(Error::input(
                file,
                &time.header,
                format!(
                    "{at}: time {t} s is longer than any BBR test (accepted: <= {MAX_TIME_S:e} s); is the unit right?"
                ),
            ));
        }
        if self.from_time_s.is_some_and(|t0| t < t0) {
            return Ok(None);
        }
        if t <= 0.0 {
            return Err(Error::input(
                file,
                &time.header,
                format!(
                    "{at}: time {t} s: S(t) is defined for t > 0 only (leave such rows out with --from-time)"
                ),
            ));
        }
        let s = match self.source {
            StiffnessSource::StiffnessColumn => value(self.used[1])?,
            StiffnessSource::ForceDeflection => {
                let (fc, dc) = (self.used[1], self.used[2]);
                let p = self.force(value(fc)?, fc, &at)?;
                let d = self.deflection(value(dc)?, t, dc, &at)?;
                let dims = self.dims;
                theory::stiffness_eq14_pa(p, dims.span_m, dims.width_m, dims.height_m, d)
            }
        };
        if s < STIFFNESS_RANGE_PA.0 || s > STIFFNESS_RANGE_PA.1 {
            let c = self.used[self.used.len() - 1];
            return Err(Error::input(
                file,
                &c.header,
                format!(
                    "{at}: stiffness {s:.4e} Pa is outside what a binder beam shows ({:e} to {:e} Pa); is the unit (or a beam dimension) right?",
                    STIFFNESS_RANGE_PA.0,
                    STIFFNESS_RANGE_PA.1
                ),
            ));
        }
        Ok(Some((t, s, line)))
    }

    /// A force a BBR applies (N).
    fn force(&self, p: f64, fc: &Column, at: &str) -> Result<f64> {
        if p < FORCE_RANGE_N.0 || p > FORCE_RANGE_N.1 {
            return Err(Error::input(
                self.file,
                &fc.header,
                format!(
                    "{at}: force {p} N is outside what a BBR applies ({} to {} N; the standard load is 0.98 N); is the unit right?",
                    FORCE_RANGE_N.0, FORCE_RANGE_N.1
                ),
            ));
        }
        Ok(p)
    }

    /// A deflection a bending beam can show at time `t` (m).
    fn deflection(&self, d: f64, t: f64, dc: &Column, at: &str) -> Result<f64> {
        let why = if d < 0.0 {
            format!("{at}: deflection {d} m is negative (the beam must bend down under load)")
        } else if d == 0.0 {
            format!(
                "{at}: deflection 0 at t = {t} s gives no stiffness (leave the row out with --from-time)"
            )
        } else if d > MAX_DEFLECTION_M {
            format!(
                "{at}: deflection {} mm is more than a bending beam can take (accepted: <= {} mm); is the unit right?",
                d * 1e3,
                MAX_DEFLECTION_M * 1e3
            )
        } else {
            return Ok(d);
        };
        Err(Error::input(self.file, &dc.header, why))
    }
}

fn check_count(file: &str, data: &BbrData) -> Result<()> {
    if data.times_s.len() < MIN_POINTS {
        return Err(Error::input(
            file,
            "(rows)",
            format!(
                "{} data point(s) after the header{} (accepted: at least {MIN_POINTS})",
                data.times_s.len(),
                if data.dropped_rows > 0 {
                    format!(" and {} row(s) left out by --from-time", data.dropped_rows)
                } else {
                    String::new()
                }
            ),
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    const GOOD: &str = "# synthetic\nTime (s),Force (mN),Deflection (mm)\n8,980,0.2\n15,980,0.25\n30,980,0.3\n60,980,0.35\n";

    fn err(text: &str) -> (String, String) {
        let e = parse(text, "d.csv", BeamDimensions::default(), None).unwrap_err();
        (e.field().unwrap_or("").to_string(), e.to_string())
    }

    #[test]
    fn force_and_deflection_give_eq14() {
        let d = parse(GOOD, "d.csv", BeamDimensions::default(), None).unwrap();
        assert_eq!(d.source, StiffnessSource::ForceDeflection);
        assert_eq!(d.lines, vec![3, 4, 5, 6]);
        // Eq. 14 by hand: P l^3 / (4 b h^3 delta), P = 0.98 N, delta = 0.2 mm.
        let s = 0.98 * 0.102f64.powi(3) / (4.0 * 0.0125 * 0.00625f64.powi(3) * 0.2e-3);
        assert_relative_eq!(d.stiffness_pa[0], s, max_relative = 1e-12);
    }

    #[test]
    fn stiffness_column_in_any_unit() {
        let mpa = parse(
            "t_s,S(t) (MPa)\n8,400\n15,300\n30,250\n",
            "d.csv",
            BeamDimensions::default(),
            None,
        )
        .unwrap();
        let gpa = parse(
            "Time [ms],Stiffness [GPa]\n8000,0.4\n15000,0.3\n30000,0.25\n",
            "d.csv",
            BeamDimensions::default(),
            None,
        )
        .unwrap();
        assert_eq!(mpa.times_s, gpa.times_s);
        for (a, b) in mpa.stiffness_pa.iter().zip(&gpa.stiffness_pa) {
            assert_relative_eq!(a, b, max_relative = 1e-12);
        }
        assert!(mpa.dimensions.is_none());
    }

    #[test]
    fn bad_rows_are_named() {
        let cases = [
            (
                GOOD.replace("30,980", "15,980"),
                "Time (s)",
                "row 3 (line 5)",
            ),
            (
                GOOD.replace("0.3\n", "-0.3\n"),
                "Deflection (mm)",
                "negative",
            ),
            (
                GOOD.replace("Deflection (mm)", "Deflection (m)"),
                "Deflection (m)",
                "row 1",
            ),
            (
                GOOD.replace("Force (mN)", "Force (N)"),
                "Force (N)",
                "is the unit right",
            ),
            (GOOD.replace("Time (s)", "Time"), "Time", "no unit"),
            (
                GOOD.replace("Time (s)", "Time (h)"),
                "Time (h)",
                "unknown time unit",
            ),
            (GOOD.replace("0.25", "abc"), "Deflection (mm)", "row 2"),
            (
                GOOD.replace("8,980,0.2", "0,980,0.0"),
                "Time (s)",
                "--from-time",
            ),
            (
                "Time (s),Stiffness (Pa)\n8,400\n15,300\n30,250\n".into(),
                "Stiffness (Pa)",
                "is the unit",
            ),
            (
                "Time (s),Force (mN),Deflection (mm)\n8,980,0.2\n15,980,0.25\n".into(),
                "(rows)",
                "at least 3",
            ),
            (
                "Time (s),Force (mN)\n8,980\n".into(),
                "(header)",
                "deflection",
            ),
        ];
        for (text, field, needle) in cases {
            let (f, msg) = err(&text);
            assert_eq!(f, field, "{msg}");
            assert!(msg.contains(needle), "{msg} lacks {needle}");
        }
    }

    #[test]
    fn from_time_leaves_out_the_start() {
        let text = GOOD.replace("8,980,0.2", "0,980,0.0\n0.5,980,0.1");
        let d = parse(&text, "d.csv", BeamDimensions::default(), Some(1.0)).unwrap();
        assert_eq!(d.dropped_rows, 2);
        assert_eq!(d.times_s, vec![15.0, 30.0, 60.0]);
    }
}
