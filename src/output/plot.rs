//! PNG plots on an embedded font (no system fonts needed): stacked panels of
//! lines, points and bars, a thin layer over plotters' bitmap backend. Each
//! plot is drawn into memory, encoded as PNG and written atomically.

use crate::storage::io::write_atomic;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use std::path::Path;
use std::sync::Once;

/// How a series is drawn.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Mark {
    Line,
    Dashed,
    Points,
    /// A line through the points, with each point marked.
    LinePoints,
    /// Vertical bars of the given width (in x units), from 0 to y.
    Bars(f64),
    /// A wide, light line: drawn first, it stays visible under a line that
    /// runs on top of it.
    Wide,
}

/// A legend's dashed swatch, 18 px long: dashes of `on` px, gaps of `off`.
fn dashes(x: i32, y: i32, on: u32, off: u32, style: ShapeStyle) -> DashedPathElement<std::vec::IntoIter<(i32, i32)>, u32> {
    DashedPathElement::new(vec![(x, y), (x + 18, y)], on, off, style)
}

const WIDE_ALPHA: f64 = 0.35;
const WIDE_WIDTH: u32 = 7;

/// The style of a panel's rules: horizontal ones dashed black, vertical ones
/// dotted grey, so that their legend entries differ.
const HLINE: (RGBColor, u32, u32) = (BLACK, 6, 4);
const VLINE: (RGBColor, u32, u32) = (RGBColor(110, 110, 110), 2, 3);

/// One labelled series of (x, y) values.
#[derive(Clone, Debug)]
pub(crate) struct Series {
    pub label: String,
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    pub color: RGBColor,
    pub mark: Mark,
}

impl Series {
    pub(crate) fn new(label: impl Into<String>, x: Vec<f64>, y: Vec<f64>, color: RGBColor, mark: Mark) -> Self {
        Self { label: label.into(), x, y, color, mark }
    }
}

/// One panel: axes, title and series. With `log_y` (or `log_x`) the values
/// are plotted as log10 and the ticks are labelled as powers of ten;
/// non-positive values are left out.
#[derive(Clone, Debug, Default)]
pub(crate) struct Panel {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub series: Vec<Series>,
    pub log_x: bool,
    pub log_y: bool,
    /// Horizontal reference lines (value, label).
    pub hlines: Vec<(f64, String)>,
    /// Vertical reference lines (value, label).
    pub vlines: Vec<(f64, String)>,
    /// The y range to show [default: the data's, with a margin].
    pub y_range: Option<(f64, f64)>,
}

/// Colors for series, in order.
pub(crate) const PALETTE: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(90, 90, 90),
];

static FONT: Once = Once::new();

fn register_embedded_font() {
    FONT.call_once(|| {
        // Ubuntu Light, shipped inside the epaint_default_fonts crate.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, epaint_default_fonts::UBUNTU_LIGHT);
    });
}

#[derive(Debug, thiserror::Error)]
#[error("cannot draw {path}: {reason}")]
pub struct PlotError {
    pub path: String,
    pub reason: String,
    /// Where writing the PNG failed: the file error, so that the command
    /// can tell a refused output (exit 2) from a failed write (exit 1).
    #[source]
    pub cause: Option<crate::storage::io::IoError>,
}

/// The label of a tick on a log axis at log10 value `v`: the value it
/// stands at, 10^v, exactly as far as two significant digits go ("1e-4" at
/// a decade, "3.2e-5" between decades), never a rounding of it that sits
/// elsewhere on the axis.
pub(crate) fn log_tick_label(v: f64) -> String {
    let decade = v.round();
    if (v - decade).abs() < 1e-9 {
        return format!("1e{}", decade as i64);
    }
    let x = 10f64.powf(v);
    let s = format!("{x:.1e}");
    // "3.0e-5" → "3e-5": a trailing zero digit says nothing.
    s.replace(".0e", "e")
}

fn transform(v: f64, log: bool) -> Option<f64> {
    if log {
        (v > 0.0 && v.is_finite()).then(|| v.log10())
    } else {
        v.is_finite().then_some(v)
    }
}

fn span(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    if hi - lo < 1e-300_f64.max(1e-12 * hi.abs()) {
        return (lo - 0.5 - lo.abs() * 0.05, hi + 0.5 + hi.abs() * 0.05);
    }
    let pad = 0.05 * (hi - lo);
    (lo - pad, hi + pad)
}

/// An RGB image of `width` × `height` pixels drawn by `draw`, encoded as
/// PNG and written to `path` atomically.
fn draw_png(
    path: &Path,
    width: u32,
    height: u32,
    draw: impl FnOnce(&DrawingArea<BitMapBackend, plotters::coord::Shift>) -> Result<(), String>,
) -> Result<(), PlotError> {
    register_embedded_font();
    let err = |e: String| PlotError { path: path.display().to_string(), reason: e, cause: None };
    let mut pixels = vec![255u8; width as usize * height as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut pixels, (width, height)).into_drawing_area();
        draw(&root).map_err(err)?;
        root.present().map_err(|e| err(e.to_string()))?;
    }
    let mut png = Vec::new();
    {
        let mut encoder = png::Encoder::new(&mut png, width, height);
        encoder.set_color(png::ColorType::Rgb);
        encoder.set_depth(png::BitDepth::Eight);
        let mut w = encoder.write_header().map_err(|e| err(e.to_string()))?;
        w.write_image_data(&pixels).map_err(|e| err(e.to_string()))?;
    }
    write_atomic(path, &png, true).map_err(|e| PlotError {
        path: path.display().to_string(),
        reason: "it cannot be written".into(),
        cause: Some(e),
    })?;
    Ok(())
}

/// The characters of `text` that the embedded font has no glyph for (they
/// would be drawn as empty boxes).
pub(crate) fn missing_glyphs(text: &str) -> Vec<char> {
    use ab_glyph::Font;
    let font = ab_glyph::FontRef::try_from_slice(epaint_default_fonts::UBUNTU_LIGHT).expect("the embedded font parses");
    text.chars().filter(|c| !c.is_whitespace() && font.glyph_id(*c).0 == 0).collect()
}

/// Every text a panel draws.
fn panel_texts(p: &Panel) -> Vec<&str> {
    let mut v = vec![p.title.as_str(), p.x_label.as_str(), p.y_label.as_str()];
    v.extend(p.series.iter().map(|s| s.label.as_str()));
    v.extend(p.hlines.iter().chain(&p.vlines).map(|l| l.1.as_str()));
    v
}

/// Refuses a figure with a character the embedded font cannot draw.
fn check_glyphs<'a>(path: &Path, texts: impl IntoIterator<Item = &'a str>) -> Result<(), PlotError> {
    for t in texts {
        let missing = missing_glyphs(t);
        if !missing.is_empty() {
            return Err(PlotError {
                path: path.display().to_string(),
                reason: format!("the font has no glyph for {missing:?} in {t:?}"),
                cause: None,
            });
        }
    }
    Ok(())
}

/// Draws panels stacked vertically into a PNG of `width` × `height` pixels.
pub(crate) fn render(path: &Path, width: u32, height: u32, panels: &[Panel]) -> Result<(), PlotError> {
    check_glyphs(path, panels.iter().flat_map(panel_texts))?;
    draw_png(path, width, height, |root| {
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let areas = root.split_evenly((panels.len().max(1), 1));
        for (panel, area) in panels.iter().zip(areas.iter()) {
            draw_panel(panel, area)?;
        }
        Ok(())
    })
}

/// A panel's chart: the plotters context its series, rules and legend are
/// drawn on.
type PanelChart<'a, 'b> =
    ChartContext<'a, BitMapBackend<'b>, Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>>;

/// The points of each series on the panel's (possibly log) axes, and the
/// axes' extent: every point, the bars' full width down to 0, the rules, and
/// `y_range` where given, with room above for the legend when there is one
/// (`plot_height`: the plotting area's height in pixels). Returns the points, (x0, x1), (y0, y1) and whether there is a legend.
#[allow(clippy::type_complexity)]
fn panel_extent(panel: &Panel, plot_height: f64) -> (Vec<Vec<(f64, f64)>>, (f64, f64), (f64, f64), bool) {
    let pts: Vec<Vec<(f64, f64)>> = panel
        .series
        .iter()
        .map(|s| s.x.iter().zip(&s.y).filter_map(|(&x, &y)| Some((transform(x, panel.log_x)?, transform(y, panel.log_y)?))).collect())
        .collect();
    let mut xs: Vec<f64> = pts.iter().flatten().map(|p| p.0).collect();
    let mut ys: Vec<f64> = pts.iter().flatten().map(|p| p.1).collect();
    for (s, p) in panel.series.iter().zip(&pts) {
        if let Mark::Bars(w) = s.mark {
            xs.extend(p.iter().flat_map(|q| [q.0 - w / 2.0, q.0 + w / 2.0]));
            ys.push(0.0);
        }
    }
    ys.extend(panel.hlines.iter().filter_map(|h| transform(h.0, panel.log_y)));
    xs.extend(panel.vlines.iter().filter_map(|v| transform(v.0, panel.log_x)));
    let (x0, x1) = span(xs.into_iter());
    let (y0, y1) = match panel.y_range {
        Some((lo, hi)) => (transform(lo, panel.log_y).unwrap_or(lo), transform(hi, panel.log_y).unwrap_or(hi)),
        None => span(ys.into_iter()),
    };
    // Room above the curves for the legend (in the upper right corner), so
    // that it covers none of them: its entries' height as a fraction of the
    // plotting area's `plot_height` pixels.
    let entries = panel.series.iter().filter(|s| !s.label.is_empty()).count() + panel.hlines.len() + panel.vlines.len();
    let labelled = entries > 0;
    let legend = (LEGEND_ROW * entries as f64 + LEGEND_PAD) / plot_height.max(1.0);
    let y1 = if labelled { y1 + (y1 - y0) * legend.min(0.6) / (1.0 - legend.min(0.6)) } else { y1 };
    (pts, (x0, x1), (y0, y1), labelled)
}

/// A tick label: a power of ten on a log axis, else 0, a short decimal or
/// scientific notation for the very large and very small.
fn axis_label(log: bool, lo: f64, hi: f64) -> impl Fn(&f64) -> String {
    let tiny = 1e-9 * lo.abs().max(hi.abs());
    move |v: &f64| {
        if log {
            log_tick_label(*v)
        } else if v.abs() <= tiny {
            "0".to_string()
        } else if v.abs() >= 1e4 || (v.abs() < 1e-2 && *v != 0.0) {
            format!("{v:.1e}")
        } else {
            format!("{}", (*v * 1e4).round() / 1e4)
        }
    }
}

/// Draws each series with its mark, and its legend entry where it has a label.
fn draw_series(chart: &mut PanelChart, panel: &Panel, pts: Vec<Vec<(f64, f64)>>) -> Result<(), String> {
    for (s, p) in panel.series.iter().zip(pts) {
        let color = s.color;
        let drawn = match s.mark {
            Mark::Line => chart.draw_series(LineSeries::new(p, color.stroke_width(2))),
            Mark::Dashed => chart.draw_series(DashedLineSeries::new(p, 8, 5, color.stroke_width(2))),
            Mark::Points => chart.draw_series(p.into_iter().map(move |q| Circle::new(q, 2, color.filled()))),
            Mark::LinePoints => {
                chart.draw_series(p.iter().map(move |q| Circle::new(*q, 4, color.filled()))).map_err(|e| e.to_string())?;
                chart.draw_series(LineSeries::new(p, color.stroke_width(2)))
            }
            Mark::Bars(w) => chart.draw_series(p.into_iter().map(move |q| {
                let (a, b) = if q.1 >= 0.0 { (0.0, q.1) } else { (q.1, 0.0) };
                Rectangle::new([(q.0 - w / 2.0, a), (q.0 + w / 2.0, b)], color.mix(0.8).filled())
            })),
            Mark::Wide => chart.draw_series(LineSeries::new(p, color.mix(WIDE_ALPHA).stroke_width(WIDE_WIDTH))),
        }
        .map_err(|e| e.to_string())?;
        // The legend's swatch: what the series looks like (a line, a dashed
        // line, a dot, a bar). (A line with its point marks would need a
        // composed element: the line alone.)
        if !s.label.is_empty() {
            let entry = drawn.label(&s.label);
            match s.mark {
                Mark::Line | Mark::LinePoints => {
                    entry.legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(2)))
                }
                Mark::Dashed => entry.legend(move |(x, y)| dashes(x, y, 6, 4, color.stroke_width(2))),
                Mark::Points => entry.legend(move |(x, y)| Circle::new((x + 9, y), 3, color.filled())),
                Mark::Bars(_) => entry.legend(move |(x, y)| Rectangle::new([(x, y - 4), (x + 18, y + 4)], color.mix(0.8).filled())),
                Mark::Wide => {
                    entry.legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], color.mix(WIDE_ALPHA).stroke_width(WIDE_WIDTH)))
                }
            };
        }
    }
    Ok(())
}

/// Draws the panel's horizontal, then vertical, dashed rules across the
/// whole chart, each with its legend entry.
fn draw_rules(chart: &mut PanelChart, panel: &Panel, (x0, x1): (f64, f64), (y0, y1): (f64, f64)) -> Result<(), String> {
    let (hc, h_on, h_off) = HLINE;
    for (v, label) in &panel.hlines {
        if let Some(v) = transform(*v, panel.log_y) {
            chart
                .draw_series(DashedLineSeries::new([(x0, v), (x1, v)], h_on, h_off, hc.stroke_width(1)))
                .map_err(|e| e.to_string())?
                .label(label)
                .legend(move |(x, y)| dashes(x, y, h_on, h_off, hc.stroke_width(1)));
        }
    }
    let (vc, v_on, v_off) = VLINE;
    for (v, label) in &panel.vlines {
        if let Some(v) = transform(*v, panel.log_x) {
            chart
                .draw_series(DashedLineSeries::new([(v, y0), (v, y1)], v_on, v_off, vc.stroke_width(2)))
                .map_err(|e| e.to_string())?
                .label(label)
                .legend(move |(x, y)| dashes(x, y, v_on, v_off, vc.stroke_width(2)));
        }
    }
    Ok(())
}

/// A panel's layout in pixels: its caption (20 px type), margins and x
/// label area, and one legend row (14 px type) and the legend's padding.
const CAPTION_HEIGHT: f64 = 30.0;
const MARGIN: f64 = 12.0;
const X_LABELS: f64 = 42.0;
const LEGEND_ROW: f64 = 21.0;
const LEGEND_PAD: f64 = 24.0;

/// One panel in `area`: the axes fitted to its contents, the mesh, the
/// series, the rules and, when anything is labelled, the legend.
fn draw_panel(panel: &Panel, area: &DrawingArea<BitMapBackend, plotters::coord::Shift>) -> Result<(), String> {
    // The area less the caption, the margins and the x labels.
    let plot_height = area.dim_in_pixel().1 as f64 - (CAPTION_HEIGHT + 2.0 * MARGIN + X_LABELS);
    let (pts, (x0, x1), (y0, y1), labelled) = panel_extent(panel, plot_height);
    let mut chart = ChartBuilder::on(area)
        .caption(&panel.title, ("sans-serif", 20))
        .margin(MARGIN as u32)
        .x_label_area_size(X_LABELS as u32)
        .y_label_area_size(72)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|e| e.to_string())?;
    let fx = axis_label(panel.log_x, x0, x1);
    let fy_all = axis_label(panel.log_y, y0, y1);
    // A fixed range (a percentage) is labelled within it only: above it is
    // the legend's room, not more of the scale.
    let label_top = panel.y_range.map_or(f64::INFINITY, |(lo, hi)| {
        let top = transform(hi, panel.log_y).unwrap_or(hi);
        top + 1e-9 * (top - transform(lo, panel.log_y).unwrap_or(lo)).abs()
    });
    let fy = |v: &f64| if *v > label_top { String::new() } else { fy_all(v) };
    chart
        .configure_mesh()
        .x_desc(&panel.x_label)
        .y_desc(&panel.y_label)
        .x_label_formatter(&fx)
        .y_label_formatter(&fy)
        .label_style(("sans-serif", 14))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .map_err(|e| e.to_string())?;
    draw_series(&mut chart, panel, pts)?;
    draw_rules(&mut chart, panel, (x0, x1), (y0, y1))?;
    if labelled {
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(RGBColor(180, 180, 180))
            .label_font(("sans-serif", 14))
            .draw()
            .map_err(|e| e.to_string())?;
    }
    Ok(())
}

/// Grouped horizontal bars, one row per named category (names on the y
/// axis, so long lists stay readable).
pub(crate) fn render_categories(
    path: &Path,
    width: u32,
    title: &str,
    names: &[String],
    groups: &[(&str, Vec<f64>)],
) -> Result<(), PlotError> {
    check_glyphs(path, std::iter::once(title).chain(names.iter().map(String::as_str)).chain(groups.iter().map(|g| g.0)))?;
    let n = names.len().max(1);
    let height = (26 * n as u32 + 140).max(400);
    draw_png(path, width, height, |root| draw_categories(root, title, names, groups))
}

fn draw_categories(
    root: &DrawingArea<BitMapBackend, plotters::coord::Shift>,
    title: &str,
    names: &[String],
    groups: &[(&str, Vec<f64>)],
) -> Result<(), String> {
    let err = |e: String| e;
    let n = names.len().max(1);
    root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
    let (mut lo, mut hi) = (0.0f64, 0.0f64);
    for (_, v) in groups {
        for x in v.iter().filter(|x| x.is_finite()) {
            lo = lo.min(*x);
            hi = hi.max(*x);
        }
    }
    let pad = 0.05 * (hi - lo).max(1e-9);
    let mut chart = ChartBuilder::on(root)
        .caption(title, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(110)
        .build_cartesian_2d((lo - pad)..(hi + pad), -0.5..(n as f64 - 0.5))
        .map_err(|e| err(e.to_string()))?;
    let label = |v: &f64| {
        let i = v.round();
        if (v - i).abs() < 1e-6 && i >= 0.0 && (i as usize) < names.len() {
            names[names.len() - 1 - i as usize].clone()
        } else {
            String::new()
        }
    };
    // Two decimals, and no "-0.0" for a tick a rounding below zero.
    let x_label = |v: &f64| {
        let r = (v * 100.0).round() / 100.0;
        format!("{}", if r == 0.0 { 0.0 } else { r })
    };
    chart
        .configure_mesh()
        .y_labels(n)
        .y_label_formatter(&label)
        .x_label_formatter(&x_label)
        .label_style(("sans-serif", 14))
        .disable_y_mesh()
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .map_err(|e| err(e.to_string()))?;
    let g = groups.len().max(1) as f64;
    let bar = 0.8 / g;
    for (k, (name, values)) in groups.iter().enumerate() {
        let color = PALETTE[k % PALETTE.len()];
        let rows = names.len();
        chart
            .draw_series(values.iter().enumerate().filter(|(_, v)| v.is_finite()).map(move |(i, v)| {
                // The first name is drawn at the top.
                let y0 = (rows - 1 - i) as f64 + 0.4 - (k as f64 + 1.0) * bar;
                let (a, b) = if *v >= 0.0 { (0.0, *v) } else { (*v, 0.0) };
                Rectangle::new([(a, y0), (b, y0 + bar)], color.filled())
            }))
            .map_err(|e| err(e.to_string()))?
            .label(*name)
            .legend(move |(x, y)| Rectangle::new([(x, y - 4), (x + 18, y + 4)], color.filled()));
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerRight)
        .background_style(WHITE.mix(0.85))
        .border_style(RGBColor(180, 180, 180))
        .label_font(("sans-serif", 14))
        .draw()
        .map_err(|e| err(e.to_string()))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn log_tick_labels_name_the_value_they_stand_at() {
        assert_eq!(log_tick_label(-4.0), "1e-4");
        assert_eq!(log_tick_label(2.0), "1e2");
        // Between decades: the value there to two digits, never a rounding
        // that belongs elsewhere on the axis (10^-3.8 is 1.58e-4, not "2e-4").
        assert_eq!(log_tick_label(-3.8), "1.6e-4");
        assert_eq!(log_tick_label(-3.5), "3.2e-4");
        assert_eq!(log_tick_label(1.4), "2.5e1");
        for k in 0..200 {
            let v = -6.0 + k as f64 * 0.05;
            let label: f64 = log_tick_label(v).parse().unwrap();
            let at = 10f64.powf(v);
            assert!((label - at).abs() <= 0.051 * at, "tick at {at:e} labelled {label:e}");
        }
    }

    /// The legend (upper right, one row per entry) sits above every curve:
    /// between the data's top and the plotting area's top edge there are at
    /// least the legend's pixels, for up to six entries on a plotting area
    /// of 300 px or more (the report's panels; a legend of more than 60% of
    /// the area is capped there and overlaps).
    #[test]
    fn the_legend_has_room_above_the_curves() {
        for entries in 1..=6 {
            for height in [300.0, 500.0, 800.0] {
                let series = (0..entries)
                    .map(|k| Series::new(format!("s{k}"), vec![0.0, 1.0], vec![1.0, 10.0 + k as f64], PALETTE[k % 6], Mark::Line))
                    .collect();
                let panel = Panel { series, ..Default::default() };
                let (_, _, (y0, y1), labelled) = panel_extent(&panel, height);
                assert!(labelled);
                let data_top = 10.0 + (entries - 1) as f64;
                let pixels_above_data = (y1 - data_top) / (y1 - y0) * height;
                let legend_pixels = LEGEND_ROW * entries as f64 + LEGEND_PAD;
                assert!(
                    pixels_above_data >= legend_pixels - 1e-9,
                    "{entries} entries at {height} px: {pixels_above_data} px above the data for a legend of {legend_pixels} px"
                );
            }
        }
    }

    #[test]
    fn the_embedded_font_draws_the_figures_characters_and_the_check_sees_a_missing_one() {
        for text in ["ė1 ė2 τ1 u_E [V] √A λ ε η ρ_E ≤ |w_E|/ρ_E |r| (log) t_hyp ± × ½ ² ·", "(47) from some t_hyp on"] {
            assert_eq!(missing_glyphs(text), Vec::<char>::new(), "{text}");
        }
        assert_eq!(missing_glyphs("a\u{2016}b"), ['\u{2016}'], "‖ has no glyph in Ubuntu Light");
        assert!(check_glyphs(Path::new("x.png"), ["‖r‖"]).is_err());
    }
}
