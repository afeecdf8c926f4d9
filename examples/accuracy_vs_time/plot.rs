//! `accuracy.svg`: error against wall time on the Cornell box and the level (each setting a
//! point, the presets labelled, the Pareto front drawn), form-factor error against CPU time
//! per method, and the paper's figure redone (time per hemicube and memory against
//! resolution, the four methods). Legends sit in a strip under each plot, clear of the data.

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

/// Ticks for a log axis over `range`: 1, 2, 5 times the powers of ten within it, or the
/// powers alone where those would be too many to label, or 1 to 9 times them where the
/// range holds fewer than three.
fn ticks(range: std::ops::Range<f64>) -> Vec<f64> {
    let (lo, hi) = (
        range.start.log10().floor() as i32,
        range.end.log10().ceil() as i32,
    );
    let within = |mantissas: &[f64]| -> Vec<f64> {
        (lo..=hi)
            .flat_map(|k| mantissas.iter().map(move |m| m * 10f64.powi(k)))
            .filter(|v| range.contains(v))
            .collect()
    };
    let ticks = within(&[1.0, 2.0, 5.0]);
    if ticks.len() > 8 {
        within(&[1.0])
    } else if ticks.len() < 3 {
        within(&[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0])
    } else {
        ticks
    }
}

/// A tick label as a reader writes it: 0.1, 1, 10, 1000; powers of ten beyond (1e5).
fn plain(v: f64) -> String {
    if (1e-3..1e5).contains(&v.abs()) {
        // The shortest of a few significant digits, without trailing zeros.
        let s = format!("{v:.3}");
        let s = s.trim_end_matches('0').trim_end_matches('.');
        s.to_string()
    } else {
        format!("{v:.0e}")
    }
}

/// How a series is drawn: points alone (settings, which no order joins), or a line through
/// them (a quantity along N).
#[derive(Clone, Copy, PartialEq)]
enum Draw {
    Points,
    Line,
}

/// A legend entry: its name, colour and how it is drawn (`None`: the Pareto front's ring).
type Entry = (String, RGBColor, Option<Draw>);

/// The legend in its own strip under the plot, clear of the data.
fn legend(
    strip: &DrawingArea<SVGBackend<'_>, plotters::coord::Shift>,
    entries: &[Entry],
) -> Result<(), Box<dyn std::error::Error>> {
    let font = ("sans-serif", 13).into_font();
    let (width, _) = strip.dim_in_pixel();
    let (left, mut x, mut y) = (56i32, 56i32, 10i32);
    for (name, colour, draw) in entries {
        let (w, _) = strip.estimate_text_size(name, &TextStyle::from(font.clone()))?;
        if x > left && x + 24 + w as i32 > width as i32 - 8 {
            // The next row.
            (x, y) = (left, y + 18);
        }
        match draw {
            Some(Draw::Line) => {
                strip.draw(&PathElement::new(
                    vec![(x, y), (x + 18, y)],
                    colour.stroke_width(2),
                ))?;
                strip.draw(&Circle::new((x + 9, y), 3, colour.filled()))?;
            }
            Some(Draw::Points) => {
                strip.draw(&Circle::new((x + 9, y), 4, colour.filled()))?;
            }
            None => {
                strip.draw(&PathElement::new(vec![(x, y), (x + 18, y)], BLACK))?;
                strip.draw(&Circle::new((x + 9, y), 6, BLACK.stroke_width(1)))?;
            }
        }
        strip.draw(&Text::new(name.clone(), (x + 24, y - 7), font.clone()))?;
        x += 24 + w as i32 + 16;
    }
    Ok(())
}

/// A log–log panel: `series` drawn as points or lines, the `front` (if any) as a ringed
/// line, `labels` written beside their points; the legend in a strip below.
#[allow(clippy::too_many_arguments)]
fn panel(
    area: &DrawingArea<SVGBackend<'_>, plotters::coord::Shift>,
    title: &str,
    x_desc: &str,
    y_desc: &str,
    series: &[(String, Series)],
    draw: Draw,
    front: Option<&Series>,
    labels: &[(String, (f64, f64))],
) -> Result<(), Box<dyn std::error::Error>> {
    let (_, height) = area.dim_in_pixel();
    let (chart_area, strip) = area.split_vertically(height as i32 - 40);
    let mut xs = range(series.iter().flat_map(|s| s.1.iter().map(|p| p.0)));
    if !labels.is_empty() {
        // Room on the right for the last point's label.
        xs.end *= 2.0;
    }
    let ys = range(series.iter().flat_map(|s| s.1.iter().map(|p| p.1)));
    let mut chart = ChartBuilder::on(&chart_area)
        .caption(title, ("sans-serif", 16))
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(56)
        .build_cartesian_2d(
            xs.clone().log_scale().with_key_points(ticks(xs)),
            ys.clone().log_scale().with_key_points(ticks(ys)),
        )?;
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .x_labels(6)
        .y_labels(6)
        .max_light_lines(1)
        .x_label_formatter(&|v| plain(*v))
        .y_label_formatter(&|v| plain(*v))
        .draw()?;
    let mut entries: Vec<Entry> = Vec::new();
    for (k, (name, points)) in series.iter().enumerate() {
        let colour = COLOURS[k % COLOURS.len()];
        if draw == Draw::Line {
            chart.draw_series(LineSeries::new(points.clone(), colour.stroke_width(2)))?;
        }
        let radius = if draw == Draw::Line { 3 } else { 4 };
        chart.draw_series(
            points
                .iter()
                .map(|&p| Circle::new(p, radius, colour.filled())),
        )?;
        entries.push((name.clone(), colour, Some(draw)));
    }
    if let Some(front) = front {
        chart.draw_series(LineSeries::new(front.clone(), BLACK.stroke_width(1)))?;
        chart.draw_series(
            front
                .iter()
                .map(|&p| Circle::new(p, 7, BLACK.stroke_width(1))),
        )?;
        entries.push(("Pareto front".into(), BLACK, None));
    }
    let font = ("sans-serif", 13).into_font();
    chart.draw_series(
        labels.iter().map(|(text, p)| {
            EmptyElement::at(*p) + Text::new(text.clone(), (9, -16), font.clone())
        }),
    )?;
    legend(&strip, &entries)?;
    Ok(())
}

/// One study's points: the presets (labelled) and the settings around them.
pub struct StudyPlot {
    pub title: String,
    pub y_desc: String,
    /// (preset name, (seconds, error)).
    pub presets: Vec<(String, (f64, f64))>,
    pub others: Series,
    pub front: Series,
}

/// Per method: (seconds, error) of every setting; the front over all of them.
pub struct Figure {
    /// Error against wall time on the Cornell box and the level.
    pub studies: Vec<StudyPlot>,
    pub error_vs_time: Vec<(Method, Series)>,
    pub front: Series,
    /// Per method: (N, ms per hemicube).
    pub time_vs_n: Vec<(Method, Series)>,
    /// Per method: (N, bytes).
    pub bytes_vs_n: Vec<(Method, Series)>,
}

pub fn write(path: &std::path::Path, fig: &Figure) -> Result<(), Box<dyn std::error::Error>> {
    let root = SVGBackend::new(path, (1500, 960)).into_drawing_area();
    root.fill(&WHITE)?;
    let (top, bottom) = root.split_vertically(480);
    let top = top.split_evenly((1, 3));
    let bottom = bottom.split_evenly((1, 2));
    let named = |s: &[(Method, Series)]| -> Vec<(String, Series)> {
        s.iter()
            .map(|(m, p)| (m.name().to_string(), p.clone()))
            .collect()
    };
    for (area, study) in top.iter().zip(&fig.studies) {
        let presets: Series = study.presets.iter().map(|p| p.1).collect();
        panel(
            area,
            &study.title,
            "wall seconds (2 threads)",
            &study.y_desc,
            &[
                ("presets".into(), presets),
                ("one parameter changed".into(), study.others.clone()),
            ],
            Draw::Points,
            Some(&study.front),
            &study.presets,
        )?;
    }
    panel(
        &top[2],
        "Form-factor error vs CPU time (analytic cases)",
        "CPU seconds (three cases)",
        "worst relative error",
        &named(&fig.error_vs_time),
        Draw::Points,
        Some(&fig.front),
        &[],
    )?;
    panel(
        &bottom[0],
        "Time per hemicube (Cornell box, 1 thread)",
        "resolution N",
        "ms per hemicube",
        &named(&fig.time_vs_n),
        Draw::Line,
        None,
        &[],
    )?;
    panel(
        &bottom[1],
        "Hemicube buffer memory",
        "resolution N",
        "bytes",
        &named(&fig.bytes_vs_n),
        Draw::Line,
        None,
        &[],
    )?;
    root.present()?;
    Ok(())
}
