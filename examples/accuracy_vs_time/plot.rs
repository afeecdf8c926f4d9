//! `accuracy.svg`: error against time per method with the Pareto front, and the paper's
//! figure redone (time per hemicube and memory against resolution, the four methods).

use plotters::prelude::*;

use hemibake::params::Method;

const COLOURS: [RGBColor; 4] = [
    RGBColor(0, 114, 178),
    RGBColor(213, 94, 0),
    RGBColor(0, 158, 115),
    RGBColor(204, 121, 167),
];

type Series = Vec<(f64, f64)>;

fn range(points: impl Iterator<Item = f64>) -> std::ops::Range<f64> {
    let (lo, hi) = points.fold((f64::INFINITY, 0.0f64), |(l, h), v| (l.min(v), h.max(v)));
    (lo / 1.5).max(1e-12)..(hi * 1.5).max(lo * 2.0)
}

/// A tick label as a reader writes it: 0.1, 1, 10, 1000; powers of ten beyond.
fn plain(v: f64) -> String {
    if (1e-3..1e6).contains(&v.abs()) {
        // The shortest of a few significant digits, without trailing zeros.
        let s = format!("{v:.3}");
        let s = s.trim_end_matches('0').trim_end_matches('.');
        s.to_string()
    } else {
        format!("{v:.0e}")
    }
}

fn panel(
    area: &DrawingArea<SVGBackend<'_>, plotters::coord::Shift>,
    title: &str,
    x_desc: &str,
    y_desc: &str,
    series: &[(String, Series)],
    front: Option<&Series>,
) -> Result<(), Box<dyn std::error::Error>> {
    let xs = range(series.iter().flat_map(|s| s.1.iter().map(|p| p.0)));
    let ys = range(series.iter().flat_map(|s| s.1.iter().map(|p| p.1)));
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 16))
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(56)
        .build_cartesian_2d(xs.log_scale(), ys.log_scale())?;
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .x_labels(6)
        .y_labels(6)
        .max_light_lines(1)
        .x_label_formatter(&|v| plain(*v))
        .y_label_formatter(&|v| format!("{v:.0e}"))
        .draw()?;
    for (k, (name, points)) in series.iter().enumerate() {
        let colour = COLOURS[k % COLOURS.len()];
        chart
            .draw_series(LineSeries::new(points.clone(), colour.stroke_width(2)))?
            .label(name.as_str())
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 18, y)], colour.stroke_width(2))
            });
        chart.draw_series(points.iter().map(|&p| Circle::new(p, 3, colour.filled())))?;
    }
    if let Some(front) = front {
        chart
            .draw_series(LineSeries::new(front.clone(), BLACK.stroke_width(1)))?
            .label("Pareto front")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], BLACK));
        chart.draw_series(
            front
                .iter()
                .map(|&p| Circle::new(p, 6, BLACK.stroke_width(1))),
        )?;
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()?;
    Ok(())
}

/// Per method: (seconds, error) of every setting; the front over all of them.
pub struct Figure {
    pub error_vs_time: Vec<(Method, Series)>,
    pub front: Series,
    /// Per method: (N, ms per hemicube).
    pub time_vs_n: Vec<(Method, Series)>,
    /// Per method: (N, bytes).
    pub bytes_vs_n: Vec<(Method, Series)>,
}

pub fn write(path: &std::path::Path, fig: &Figure) -> Result<(), Box<dyn std::error::Error>> {
    let root = SVGBackend::new(path, (1500, 480)).into_drawing_area();
    root.fill(&WHITE)?;
    let panels = root.split_evenly((1, 3));
    let named = |s: &[(Method, Series)]| -> Vec<(String, Series)> {
        s.iter()
            .map(|(m, p)| (m.name().to_string(), p.clone()))
            .collect()
    };
    panel(
        &panels[0],
        "Form-factor error vs CPU time (analytic cases)",
        "CPU seconds (three cases)",
        "worst relative error",
        &named(&fig.error_vs_time),
        Some(&fig.front),
    )?;
    panel(
        &panels[1],
        "Time per hemicube (Cornell box, 1 thread)",
        "resolution N",
        "ms per hemicube",
        &named(&fig.time_vs_n),
        None,
    )?;
    panel(
        &panels[2],
        "Hemicube buffer memory",
        "resolution N",
        "bytes",
        &named(&fig.bytes_vs_n),
        None,
    )?;
    root.present()?;
    Ok(())
}
