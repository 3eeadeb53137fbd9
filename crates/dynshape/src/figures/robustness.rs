//! The distributions of a robustness run (`dynshape robustness --out`): one histogram per
//! quantity over the feasible draws, the nominal model's value marked.

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use super::util::{self, Mark};
use super::{Figure, FigureError, FigurePaths, write_figure_sized};

/// Size of the robustness figure, pixels (width, height): three stacked histograms.
pub const ROBUSTNESS_FIGURE_SIZE_PX: (u32, u32) = (1200, 1350);

/// One histogram.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct HistogramPanel {
    /// The quantity with its unit, e.g. `condition number c`.
    pub label: String,
    /// The values over the draws (non-finite ones are skipped).
    pub values: Vec<f64>,
    /// The nominal model's value, drawn as a dashed line.
    pub nominal: Option<f64>,
}

/// The distributions of a robustness run.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RobustnessData {
    /// Figure title.
    pub title: String,
    /// The histograms, top to bottom.
    pub panels: Vec<HistogramPanel>,
    /// Lines for the side panel (draws, feasible share, seed).
    pub notes: Vec<String>,
}

/// Draws the histograms into `<dir>/<stem>.svg` and `<dir>/<stem>.png`.
///
/// Errors with [`FigureError::InvalidInput`] without a panel.
pub fn robustness_figure(data: &RobustnessData, dir: &Path, stem: &str) -> Result<FigurePaths, FigureError> {
    if data.panels.is_empty() {
        return Err(FigureError::InvalidInput { reason: "a robustness figure needs at least one histogram".into() });
    }
    write_figure_sized(data, dir, stem, ROBUSTNESS_FIGURE_SIZE_PX)
}

/// The bins of `values` (finite): their lower edges' range, width and counts.
fn bins(values: &[f64]) -> Option<(f64, f64, Vec<u32>)> {
    let v: Vec<f64> = values.iter().copied().filter(|x| util::ok(*x)).collect();
    let lo = v.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if v.is_empty() || !(lo.is_finite() && hi.is_finite()) {
        return None;
    }
    let n = ((v.len() as f64).sqrt().ceil() as usize).clamp(5, 40);
    let span = if hi - lo > 1e-12 * hi.abs().max(1.0) { hi - lo } else { 0.1 * hi.abs().max(1e-9) };
    let (lo, width) =
        if hi - lo > 1e-12 * hi.abs().max(1.0) { (lo, span / n as f64) } else { (lo - 0.5 * span, span / n as f64) };
    let mut counts = vec![0u32; n];
    for x in v {
        let k = (((x - lo) / width).floor() as usize).min(n - 1);
        counts[k] += 1;
    }
    Some((lo, width, counts))
}

impl Figure for RobustnessData {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), FigureError> {
        let (area, panel) = util::layout(root, &self.title)?;
        let rows = area.split_evenly((self.panels.len(), 1));
        let fill = RGBColor(0, 90, 170);
        for (h, row) in self.panels.iter().zip(rows.iter()) {
            let Some((lo, width, counts)) = bins(&h.values) else {
                let mut chart = util::build_chart(row, 0.0..1.0, 0.0..1.0)?;
                util::draw_mesh(&mut chart, &format!("{} (no feasible draw)", h.label), "draws")?;
                continue;
            };
            let hi = lo + width * counts.len() as f64;
            let (mut x0, mut x1) = (lo - 0.5 * width, hi + 0.5 * width);
            if let Some(n) = h.nominal.filter(|n| util::ok(*n)) {
                x0 = x0.min(n - 0.5 * width);
                x1 = x1.max(n + 0.5 * width);
            }
            let top = f64::from(counts.iter().copied().max().unwrap_or(1).max(1)) * 1.12;
            let mut chart = util::build_chart(row, x0..x1, 0.0..top)?;
            util::draw_mesh(&mut chart, &h.label, "draws")?;
            chart.draw_series(counts.iter().enumerate().filter(|(_, c)| **c > 0).map(|(k, c)| {
                let a = lo + width * k as f64;
                Rectangle::new([(a, 0.0), (a + width, f64::from(*c))], fill.mix(0.55).filled())
            }))?;
            chart.draw_series(counts.iter().enumerate().filter(|(_, c)| **c > 0).map(|(k, c)| {
                let a = lo + width * k as f64;
                Rectangle::new([(a, 0.0), (a + width, f64::from(*c))], fill.stroke_width(1))
            }))?;
            if let Some(n) = h.nominal.filter(|n| util::ok(*n)) {
                chart.draw_series(std::iter::once(plotters::element::DashedPathElement::new(
                    vec![(n, 0.0), (n, top)],
                    12,
                    7,
                    util::CONTACT.stroke_width(3),
                )))?;
            }
        }
        let legend = [
            (Mark::Patch { fill: fill.mix(0.55), edge: fill }, "perturbed models"),
            (Mark::Line { color: util::CONTACT, width: 3, dashed: true }, "nominal model"),
        ];
        let y = util::draw_legend(&panel, 24, &legend)? + 24;
        util::draw_notes(&panel, y, &self.notes)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bins_count_every_finite_value_once() {
        let (lo, width, counts) = bins(&[1.0, 2.0, 2.5, f64::NAN, 3.0]).unwrap();
        assert_eq!(counts.iter().sum::<u32>(), 4);
        assert!((lo - 1.0).abs() < 1e-15 && (width - 0.4).abs() < 1e-12, "{lo} {width}");
        // Equal values still get a range.
        let (_, width, counts) = bins(&[2.0, 2.0]).unwrap();
        assert!(width > 0.0 && counts.iter().sum::<u32>() == 2);
        assert!(bins(&[]).is_none());
    }

    #[test]
    fn the_figure_is_written() {
        let dir = std::env::temp_dir().join(format!("dynshape-robustness-figure-{}", std::process::id()));
        let data = RobustnessData {
            title: "robustness".into(),
            panels: vec![
                HistogramPanel { label: "c".into(), values: vec![1.0, 1.1, 1.2, 1.15], nominal: Some(1.1) },
                HistogramPanel { label: "angle [deg]".into(), values: Vec::new(), nominal: None },
            ],
            notes: vec!["4 of 4 feasible".into()],
        };
        let paths = robustness_figure(&data, &dir, "robustness").unwrap();
        assert!(std::fs::read_to_string(&paths.svg).unwrap().contains("<svg"));
        assert!(std::fs::metadata(&paths.png).unwrap().len() > 1000);
        assert!(robustness_figure(&RobustnessData::default(), &dir, "x").is_err());
        let _ = std::fs::remove_dir_all(&dir);
    }
}
