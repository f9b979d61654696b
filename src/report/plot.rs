//! SVG charts (plotters, SVG backend only): line and point series on linear or log axes, with a
//! title, axis labels that carry their units, and a legend. One helper for every report.
//!
//! ```no_run
//! use bbr_dem::report::plot::Chart;
//! Chart::new("S(t)", "time t (s)", "stiffness S (MPa)")
//!     .log_x()
//!     .points("data", vec![(8.0, 350.0), (60.0, 190.0)])
//!     .line("fit", vec![(8.0, 352.0), (60.0, 191.0)])
//!     .write_svg(std::path::Path::new("s.svg"))
//!     .unwrap();
//! ```

use crate::error::{Error, Result};
use plotters::coord::ranged1d::{AsRangedCoord, Ranged, ValueFormatter};
use plotters::prelude::*;
use std::path::Path;

/// How a series is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mark {
    Line,
    DashedLine,
    Points,
    LineAndPoints,
}

#[derive(Debug, Clone)]
pub struct Series {
    pub label: String,
    pub points: Vec<(f64, f64)>,
    pub mark: Mark,
}

#[derive(Debug, Clone)]
pub struct Chart {
    pub title: String,
    /// Axis labels, with units, e.g. "time t (s)".
    pub x_label: String,
    pub y_label: String,
    pub x_log: bool,
    pub y_log: bool,
    pub series: Vec<Series>,
    pub size_px: (u32, u32),
    /// Fixed y range; points outside are left out (and counted in the legend).
    pub y_range: Option<(f64, f64)>,
    /// Where the legend goes.
    pub legend: SeriesLabelPosition,
}

const COLOURS: [RGBColor; 8] = [
    RGBColor(0, 0, 0),
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(23, 190, 207),
];

impl Chart {
    pub fn new(title: &str, x_label: &str, y_label: &str) -> Chart {
        Chart {
            title: crate::names::one_line(title),
            x_label: x_label.into(),
            y_label: y_label.into(),
            x_log: false,
            y_log: false,
            series: Vec::new(),
            size_px: (900, 600),
            y_range: None,
            legend: SeriesLabelPosition::UpperRight,
        }
    }
    pub fn log_x(mut self) -> Chart {
        self.x_log = true;
        self
    }
    pub fn log_y(mut self) -> Chart {
        self.y_log = true;
        self
    }
    pub fn series(mut self, label: &str, points: Vec<(f64, f64)>, mark: Mark) -> Chart {
        self.series.push(Series {
            label: label.into(),
            points,
            mark,
        });
        self
    }
    /// Puts the legend in the lower left corner (for falling curves).
    pub fn legend_lower_left(mut self) -> Chart {
        self.legend = SeriesLabelPosition::LowerLeft;
        self
    }
    /// Fixes the y range (points outside are not drawn).
    pub fn with_y_range(mut self, lo: f64, hi: f64) -> Chart {
        self.y_range = Some((lo, hi));
        self
    }
    pub fn line(self, label: &str, points: Vec<(f64, f64)>) -> Chart {
        self.series(label, points, Mark::Line)
    }
    pub fn points(self, label: &str, points: Vec<(f64, f64)>) -> Chart {
        self.series(label, points, Mark::Points)
    }

    /// Axis range over every finite point (positive ones only on a log axis), padded.
    fn range(&self, axis: usize, log: bool) -> Result<(f64, f64)> {
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for s in &self.series {
            for p in &s.points {
                let v = if axis == 0 { p.0 } else { p.1 };
                if !v.is_finite() {
                    continue;
                }
                if log && v <= 0.0 {
                    return Err(Error::Other(format!(
                        "chart \"{}\": series \"{}\" has {} <= 0 on a log axis",
                        self.title, s.label, v
                    )));
                }
                lo = lo.min(v);
                hi = hi.max(v);
            }
        }
        if !lo.is_finite() {
            return Err(Error::Other(format!(
                "chart \"{}\" has no finite point to draw",
                self.title
            )));
        }
        Ok(if log {
            let (a, b) = (lo.ln(), hi.ln().max(lo.ln() + 1e-9));
            let pad = 0.05 * (b - a).max(0.1);
            ((a - pad).exp(), (b + pad).exp())
        } else {
            let span = (hi - lo).max(1e-12 * hi.abs().max(1e-300));
            (lo - 0.05 * span, hi + 0.05 * span)
        })
    }

    /// The chart as SVG text.
    pub fn to_svg(&self) -> Result<String> {
        let (x0, x1) = self.range(0, self.x_log)?;
        let (y0, y1) = match self.y_range {
            Some(r) => r,
            None => self.range(1, self.y_log)?,
        };
        let mut text = String::new();
        {
            let root = SVGBackend::with_string(&mut text, self.size_px).into_drawing_area();
            let drawn = match (self.x_log, self.y_log) {
                (false, false) => self.draw(&root, x0..x1, y0..y1),
                (true, false) => self.draw(&root, (x0..x1).log_scale(), y0..y1),
                (false, true) => self.draw(&root, x0..x1, (y0..y1).log_scale()),
                (true, true) => self.draw(&root, (x0..x1).log_scale(), (y0..y1).log_scale()),
            };
            drawn.map_err(|e| Error::Other(format!("chart \"{}\": {e}", self.title)))?;
            root.present()
                .map_err(|e| Error::Other(format!("chart \"{}\": {e}", self.title)))?;
        }
        Ok(text)
    }

    pub fn write_svg(&self, path: &Path) -> Result<()> {
        let text = self.to_svg()?;
        std::fs::write(path, text).map_err(|e| Error::io(path, e))
    }

    fn draw<X, Y>(
        &self,
        root: &DrawingArea<SVGBackend, plotters::coord::Shift>,
        x: X,
        y: Y,
    ) -> std::result::Result<(), Box<dyn std::error::Error + '_>>
    where
        X: AsRangedCoord<Value = f64>,
        Y: AsRangedCoord<Value = f64>,
        X::CoordDescType: Ranged<ValueType = f64> + ValueFormatter<f64>,
        Y::CoordDescType: Ranged<ValueType = f64> + ValueFormatter<f64>,
    {
        root.fill(&WHITE)?;
        let mut chart = ChartBuilder::on(root)
            .caption(&self.title, ("sans-serif", 22))
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(70)
            .build_cartesian_2d(x, y)?;
        let (x_log, y_log) = (self.x_log, self.y_log);
        let fx = move |v: &f64| tick(*v, x_log);
        let fy = move |v: &f64| tick(*v, y_log);
        chart
            .configure_mesh()
            .x_desc(&self.x_label)
            .y_desc(&self.y_label)
            .x_label_formatter(&fx)
            .y_label_formatter(&fy)
            // plotters' minor lines on log axes bunch up into grey bands
            .max_light_lines(if x_log || y_log { 0 } else { 4 })
            .label_style(("sans-serif", 14))
            .axis_desc_style(("sans-serif", 16))
            .draw()?;
        for (k, s) in self.series.iter().enumerate() {
            let colour = COLOURS[k % COLOURS.len()];
            let in_range = |y: f64| self.y_range.is_none_or(|(lo, hi)| y >= lo && y <= hi);
            let pts: Vec<(f64, f64)> = s
                .points
                .iter()
                .copied()
                .filter(|p| p.0.is_finite() && p.1.is_finite() && in_range(p.1))
                .collect();
            let off = s.points.len() - pts.len();
            let label = if off > 0 {
                format!("{} ({off} off the chart)", s.label)
            } else {
                s.label.clone()
            };
            let line_style = ShapeStyle::from(&colour).stroke_width(2);
            match s.mark {
                Mark::Line | Mark::LineAndPoints => {
                    chart
                        .draw_series(LineSeries::new(pts.clone(), line_style))?
                        .label(&label)
                        .legend(move |(x, y)| {
                            PathElement::new(vec![(x, y), (x + 20, y)], line_style)
                        });
                }
                Mark::DashedLine => {
                    chart
                        .draw_series(DashedLineSeries::new(pts.clone(), 8, 5, line_style))?
                        .label(&label)
                        .legend(move |(x, y)| {
                            PathElement::new(vec![(x, y), (x + 20, y)], line_style)
                        });
                }
                Mark::Points => {}
            }
            if matches!(s.mark, Mark::Points | Mark::LineAndPoints) {
                let drawn = chart.draw_series(
                    pts.iter()
                        .map(|&p| Circle::new(p, 3, ShapeStyle::from(&colour).filled())),
                )?;
                if s.mark == Mark::Points {
                    drawn.label(&label).legend(move |(x, y)| {
                        Circle::new((x + 10, y), 3, ShapeStyle::from(&colour).filled())
                    });
                }
            }
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 14))
            .position(self.legend.clone())
            .draw()?;
        Ok(())
    }
}

/// A tick label: on a log axis only 1, 2 and 5 times a power of ten (the others stay blank so
/// that labels never crowd), elsewhere the value with trailing zeros trimmed.
fn tick(v: f64, log: bool) -> String {
    if !v.is_finite() {
        return String::new();
    }
    if log {
        let e = v.log10().floor();
        let mantissa = v / 10f64.powf(e);
        let nice = [1.0, 2.0, 5.0, 10.0]
            .iter()
            .any(|m| (mantissa - m).abs() < 1e-6 * m);
        if !nice {
            return String::new();
        }
    }
    let a = v.abs();
    if a != 0.0 && !(1e-3..1e5).contains(&a) {
        return format!("{v:.0e}");
    }
    let text = format!("{v:.4}");
    let text = text.trim_end_matches('0').trim_end_matches('.');
    if text == "-0" {
        "0".into()
    } else {
        text.to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn draws_every_series_with_its_legend_on_log_axes() {
        let svg = Chart::new("S(t)", "time t (s)", "stiffness S (MPa)")
            .log_x()
            .log_y()
            .points("data", vec![(8.0, 350.0), (60.0, 190.0), (240.0, 180.0)])
            .line("gm5 fit", vec![(8.0, 352.0), (60.0, 191.0), (240.0, 179.0)])
            .series(
                "limit",
                vec![(8.0, 300.0), (240.0, 300.0)],
                Mark::DashedLine,
            )
            .to_svg()
            .unwrap();
        assert!(svg.starts_with("<svg"), "{}", &svg[..80.min(svg.len())]);
        for label in [
            "S(t)",
            "time t (s)",
            "stiffness S (MPa)",
            "data",
            "gm5 fit",
            "limit",
        ] {
            assert!(svg.contains(label), "missing {label}");
        }
        // Three data circles plus one in the legend.
        assert_eq!(svg.matches("<circle").count(), 4);
    }

    #[test]
    fn tick_labels() {
        assert_eq!(tick(200.0, true), "200");
        assert_eq!(tick(300.0, true), "");
        assert_eq!(tick(0.05, true), "0.05");
        assert_eq!(tick(1e-11, true), "1e-11");
        assert_eq!(tick(0.30000000000000004, false), "0.3");
        assert_eq!(tick(120.0, false), "120");
    }

    #[test]
    fn refuses_what_it_cannot_draw() {
        let e = Chart::new("t", "x (s)", "y (Pa)")
            .log_y()
            .line("bad", vec![(1.0, -1.0)])
            .to_svg()
            .unwrap_err();
        assert!(e.to_string().contains("log axis"), "{e}");
        let e = Chart::new("t", "x (s)", "y (Pa)").to_svg().unwrap_err();
        assert!(e.to_string().contains("no finite point"), "{e}");
    }
}
