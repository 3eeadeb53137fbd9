//! The figures of the commands, drawn once for every front end: a grasp (`analyze --out`), a
//! grasp beside its disturbance scatter (`simulate --out`, the paper's Figs. 3, 4 and 7-10), a
//! plan's best grasp re-read, simulated and drawn (`plan --out`) and the map (`map --out`, as
//! Fig. 5). Without the `figures` feature the commands refuse to draw, saying so.

use std::path::Path;

use super::command::CommandError;
#[cfg(feature = "figures")]
use super::scatter::DisturbanceScatter;
use super::scatter::disturbance_scatter;
#[cfg(feature = "figures")]
use crate::analysis::AnalysisData;
use crate::sweep::{MapNode, SweepAxis};
use crate::system::SystemModel;

#[cfg(feature = "figures")]
impl DisturbanceScatter {
    /// Draw the grasp scene and the scatter of the grasp of `model` (the model this scatter was
    /// computed on) into `out` as `<stems.0>.{svg,png}` and `<stems.1>.{svg,png}`, titled
    /// `titles`; returns the four files written (SVG, PNG of the grasp, then of the scatter).
    ///
    /// # Errors
    /// The directory or a file cannot be written.
    ///
    /// A spatial model gets the 3-D figures instead: the four-view grasp figure
    /// (`<stems.0>.{svg,png}`), the scatter on the predicted covariance's principal planes
    /// (`<stems.1>.{svg,png}`) and the interactive view `<stems.0>.html`, in that order. Planar
    /// models get exactly the planar figures (the paper's Figs. 3, 4, 7-10).
    pub fn draw(
        &self,
        model: &SystemModel,
        out: &std::path::Path,
        stems: (&str, &str),
        titles: (&str, &str),
    ) -> Result<Vec<String>, crate::figures::FigureError> {
        if model.restriction.dimension == crate::space::Dimension::Spatial {
            return self.draw_spatial(model, out, stems, titles);
        }
        use crate::figures::from_analysis::{grasp_scene, scatter_data};
        use crate::figures::{grasp_figure, scatter_figure};
        let grasp = grasp_figure(&grasp_scene(model, &self.data, titles.0), out, stems.0)?;
        let scatter = scatter_figure(&scatter_data(model, &self.data, &self.monte_carlo, titles.1), out, stems.1)?;
        Ok([grasp.svg, grasp.png, scatter.svg, scatter.png].iter().map(|p| p.display().to_string()).collect())
    }

    /// The 3-D figures of a spatial model (see [`DisturbanceScatter::draw`]).
    fn draw_spatial(
        &self,
        model: &SystemModel,
        out: &std::path::Path,
        stems: (&str, &str),
        titles: (&str, &str),
    ) -> Result<Vec<String>, crate::figures::FigureError> {
        use crate::figures::from_analysis::scatter3_data;
        let mut files = draw_grasp(model, &self.data, out, stems.0, titles.0)?;
        let html = files.pop();
        if let Some(data) = scatter3_data(model, &self.monte_carlo, titles.1) {
            let scatter = crate::figures::scatter3d_figure(&data, out, stems.1)?;
            files.extend([scatter.svg, scatter.png].iter().map(|p| p.display().to_string()));
        }
        files.extend(html);
        Ok(files)
    }
}

/// Draw the grasp of an analysis (`dynshape analyze --out`) into `out`, titled `title`: for a
/// spatial model the four-view 3-D figure `<stem>.{svg,png}` and the interactive view
/// `<stem>.html`; for a planar one the planar grasp figure `<stem>.{svg,png}` (as Fig. 3(a)).
/// Returns the files written, in that order.
///
/// # Errors
/// The directory or a file cannot be written.
#[cfg(feature = "figures")]
pub fn draw_grasp(
    model: &SystemModel,
    data: &AnalysisData,
    out: &std::path::Path,
    stem: &str,
    title: &str,
) -> Result<Vec<String>, crate::figures::FigureError> {
    use crate::figures::from_analysis::{grasp_scene, spatial_scene};
    let show = |p: &std::path::Path| p.display().to_string();
    if model.restriction.dimension == crate::space::Dimension::Spatial {
        let scene = spatial_scene(model, data, title);
        let grasp = crate::figures::spatial_grasp_figure(&scene, out, stem)?;
        let html = crate::figures::html::html_view(&scene, out, stem)?;
        Ok(vec![show(&grasp.svg), show(&grasp.png), show(&html)])
    } else {
        let grasp = crate::figures::grasp_figure(&grasp_scene(model, data, title), out, stem)?;
        Ok(vec![show(&grasp.svg), show(&grasp.png)])
    }
}

/// A plan's best grasp, the scenario `(origin, text)` with `overrides` and then the grasp's own
/// (`grasp_overrides`), simulated under the scenario's disturbance and drawn into `dir` as
/// `best_grasp` and `best_scatter` (in 3-D for a spatial scenario), titled `<name>: <label>`;
/// returns the files written.
///
/// # Errors
/// The grasp's scenario does not build or simulate (a bug: the planner analysed it), or a figure
/// cannot be written.
pub fn best_grasp(
    (origin, text, overrides): (&str, &str, &[String]),
    grasp_overrides: &[String],
    (name, label): (&str, &str),
    dir: &Path,
) -> Result<Vec<String>, CommandError> {
    let all: Vec<String> = overrides.iter().chain(grasp_overrides).cloned().collect();
    let (_, built) = super::command::load_text(origin, text, &all)?;
    let pair = disturbance_scatter(&built, crate::progress::SILENT)
        .map_err(|e| CommandError::Refused(format!("{origin}: the best grasp: {e}")))?;
    let titles = (
        format!("{name}: {label}"),
        format!("{name}: task point after the disturbance, {} runs", pair.monte_carlo.completed_runs),
    );
    scatter_figures(&pair, &built.model, dir, ("best_grasp", "best_scatter"), (&titles.0, &titles.1))
}

/// [`DisturbanceScatter::draw`], or the refusal of a build without figures.
pub fn scatter_figures(
    pair: &super::scatter::DisturbanceScatter,
    model: &SystemModel,
    dir: &Path,
    stems: (&str, &str),
    titles: (&str, &str),
) -> Result<Vec<String>, CommandError> {
    #[cfg(feature = "figures")]
    return Ok(pair.draw(model, dir, stems, titles)?);
    #[cfg(not(feature = "figures"))]
    return Err(no_figures((pair, model, dir, stems, titles)));
}

/// The grasp of an analysis, from its intermediate results `data`, drawn into `dir` as `grasp`
/// ([`draw_grasp`]), titled `<name>: grasp`.
pub fn analysis_figures(
    built: &crate::scenario::BuiltScenario,
    data: &crate::analysis::AnalysisData,
    dir: &Path,
) -> Result<Vec<String>, CommandError> {
    let title = format!("{}: grasp", built.resolved.name);
    #[cfg(feature = "figures")]
    return Ok(draw_grasp(&built.model, data, dir, "grasp", &title)?);
    #[cfg(not(feature = "figures"))]
    return Err(no_figures((data, dir, title)));
}

/// The map figure (`map.{svg,png}` in `dir`): the max singular vector and c at every node,
/// titled `<name>: max singular vector and c`.
pub fn map_figures(
    nodes: &[MapNode],
    [x, y]: [&SweepAxis; 2],
    name: &str,
    dir: &Path,
) -> Result<Vec<String>, CommandError> {
    #[cfg(feature = "figures")]
    {
        let labels = (format!("{} [m]", x.field), format!("{} [m]", y.field));
        let title = format!("{name}: max singular vector and c");
        let md = crate::figures::from_analysis::map_data(nodes, x, y, (&labels.0, &labels.1), 1.0, &title);
        let p = crate::figures::map_figure(&md, dir, "map")?;
        Ok(vec![p.svg.display().to_string(), p.png.display().to_string()])
    }
    #[cfg(not(feature = "figures"))]
    Err(no_figures((nodes, x, y, name, dir)))
}

/// The refusal to draw of a build without the `figures` feature (what it would have drawn is
/// dropped).
#[cfg(not(feature = "figures"))]
pub(super) fn no_figures<T>(_unused: T) -> CommandError {
    CommandError::Refused("this build of dynshape draws no figures: build it with its `figures` feature".into())
}

#[cfg(all(test, feature = "figures"))]
mod tests {
    use crate::pipeline::scatter::disturbance_scatter;
    use crate::scenario;

    #[test]
    fn a_spatial_scenario_gets_the_three_dimensional_figures() {
        let o: Vec<String> =
            ["disturbance.runs=40", "disturbance.horizon_s=0.002"].iter().map(|s| s.to_string()).collect();
        let loaded = scenario::load("three_finger_prism", &o).unwrap();
        let built = scenario::build(&loaded.scenario).unwrap();
        let ds = disturbance_scatter(&built, crate::progress::SILENT).unwrap();
        let dir = std::env::temp_dir().join(format!("dynshape-pipeline-spatial-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let files = ds.draw(&built.model, &dir, ("grasp", "scatter"), ("prism grasp", "prism scatter")).unwrap();
        let names: Vec<String> =
            files.iter().map(|f| std::path::Path::new(f).file_name().unwrap().to_string_lossy().into_owned()).collect();
        assert_eq!(names, ["grasp.svg", "grasp.png", "scatter.svg", "scatter.png", "grasp.html"]);
        let size = |f: &str| {
            let img = image::open(dir.join(f)).unwrap();
            (img.width(), img.height())
        };
        assert_eq!(size("grasp.png"), crate::figures::SPATIAL_FIGURE_SIZE_PX);
        assert_eq!(size("scatter.png"), crate::figures::SCATTER3_FIGURE_SIZE_PX);
        for f in &files {
            assert!(std::fs::metadata(f).unwrap().len() > 1000, "{f}");
        }
        let svg = std::fs::read_to_string(dir.join("scatter.svg")).unwrap();
        assert!(svg.contains("principal plane (e1, e2)") && svg.contains("principal plane (e2, e3)"));
        // DYNSHAPE_KEEP_FIGURES keeps the files to look at.
        if std::env::var_os("DYNSHAPE_KEEP_FIGURES").is_none() {
            let _ = std::fs::remove_dir_all(&dir);
        }
    }
}
