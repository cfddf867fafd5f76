//! Figures as SVG and PNG (plotters): line charts (learning curves, aircraft
//! airborne over time) and bar charts (LOS totals). Each is drawn in memory
//! and returned as a [`Figure`]; writing it is the caller's (`cargo xtask`
//! writes every file through one atomic write).
//!
//! Text is drawn with a font shipped in the crate (DejaVu Sans,
//! `eval/fonts/`, its licence beside it) through plotters' `ab_glyph`
//! backend: no system font library or font is needed.

use plotters::coord::Shift;
use plotters::prelude::*;

/// Figure size, px.
const SIZE: (u32, u32) = (900, 540);
/// Series colours (matplotlib's tab10), cycled.
const COLOURS: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(23, 190, 207),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
];

/// DejaVu Sans, registered as plotters' `sans-serif` on first use.
static FONT: &[u8] = include_bytes!("../fonts/DejaVuSans.ttf");

fn register_font() -> Result<(), String> {
    static REGISTERED: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    let ok = *REGISTERED
        .get_or_init(|| plotters::style::register_font("sans-serif", FontStyle::Normal, FONT).is_ok());
    ok.then_some(()).ok_or_else(|| "the shipped font eval/fonts/DejaVuSans.ttf does not parse".to_owned())
}

/// A figure that could not be drawn.
#[derive(Debug, thiserror::Error)]
#[error("cannot draw the figure: {message}")]
pub struct PlotError {
    /// Why.
    pub message: String,
}

/// A drawn figure: the same picture as SVG text and as PNG bytes.
pub struct Figure {
    /// The SVG document.
    pub svg: String,
    /// The PNG file's bytes (8-bit RGB).
    pub png: Vec<u8>,
}

/// One named series of (x, y) points.
pub struct Series<'a> {
    /// Legend label.
    pub name: &'a str,
    /// Points.
    pub points: Vec<(f64, f64)>,
}

fn both(
    draw: impl Fn(
        &DrawingArea<SVGBackend<'_>, Shift>,
        &DrawingArea<BitMapBackend<'_>, Shift>,
    ) -> Result<(), String>,
) -> Result<Figure, PlotError> {
    let err = |message: String| PlotError { message };
    register_font().map_err(err)?;
    let mut svg = String::new();
    let mut rgb = vec![0u8; SIZE.0 as usize * SIZE.1 as usize * 3];
    {
        let s = SVGBackend::with_string(&mut svg, SIZE).into_drawing_area();
        let b = BitMapBackend::with_buffer(&mut rgb, SIZE).into_drawing_area();
        draw(&s, &b).map_err(err)?;
        s.present().map_err(|e| err(e.to_string()))?;
        b.present().map_err(|e| err(e.to_string()))?;
    }
    let mut png = Vec::new();
    let mut encoder = png::Encoder::new(&mut png, SIZE.0, SIZE.1);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    encoder
        .write_header()
        .and_then(|mut w| w.write_image_data(&rgb))
        .map_err(|e| err(format!("PNG encoding: {e}")))?;
    Ok(Figure { svg, png })
}

/// A line chart of `series`.
pub fn line_chart(
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series<'_>],
) -> Result<Figure, PlotError> {
    let pts = series.iter().flat_map(|s| s.points.iter());
    let (mut x0, mut x1, mut y0, mut y1) =
        (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
    for &(x, y) in pts.filter(|p| p.0.is_finite() && p.1.is_finite()) {
        (x0, x1, y0, y1) = (x0.min(x), x1.max(x), y0.min(y), y1.max(y));
    }
    if !x0.is_finite() {
        (x0, x1, y0, y1) = (0.0, 1.0, 0.0, 1.0);
    }
    let pad = ((y1 - y0) * 0.05).max(0.5);
    let (y0, y1) = (y0 - pad, y1 + pad);
    let x1 = if x1 > x0 { x1 } else { x0 + 1.0 };
    fn draw<B: DrawingBackend>(
        area: &DrawingArea<B, Shift>,
        title: &str,
        labels: (&str, &str),
        range: (f64, f64, f64, f64),
        series: &[Series<'_>],
    ) -> Result<(), String> {
        area.fill(&WHITE).map_err(|e| e.to_string())?;
        let mut chart = ChartBuilder::on(area)
            .caption(title, ("sans-serif", 22))
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(60)
            .build_cartesian_2d(range.0..range.1, range.2..range.3)
            .map_err(|e| e.to_string())?;
        chart.configure_mesh().x_desc(labels.0).y_desc(labels.1).draw().map_err(|e| e.to_string())?;
        for (i, s) in series.iter().enumerate() {
            let c = COLOURS[i % COLOURS.len()];
            chart
                .draw_series(LineSeries::new(s.points.iter().copied(), c.stroke_width(2)))
                .map_err(|e| e.to_string())?
                .label(s.name)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(|e| e.to_string())
    }
    let range = (x0, x1, y0, y1);
    both(|s, b| {
        draw(s, title, (x_label, y_label), range, series)?;
        draw(b, title, (x_label, y_label), range, series)
    })
}

/// A bar chart of labelled values.
pub fn bar_chart(title: &str, y_label: &str, bars: &[(String, f64)]) -> Result<Figure, PlotError> {
    let top = bars.iter().map(|b| b.1).fold(0.0, f64::max).max(1.0) * 1.15;
    fn draw<B: DrawingBackend>(
        area: &DrawingArea<B, Shift>,
        title: &str,
        y_label: &str,
        top: f64,
        bars: &[(String, f64)],
    ) -> Result<(), String> {
        area.fill(&WHITE).map_err(|e| e.to_string())?;
        let n = bars.len().max(1);
        let mut chart = ChartBuilder::on(area)
            .caption(title, ("sans-serif", 22))
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(60)
            .build_cartesian_2d((0..n).into_segmented(), 0.0..top)
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .y_desc(y_label)
            .x_labels(n)
            .x_label_formatter(&|v| match v {
                SegmentValue::CenterOf(i) | SegmentValue::Exact(i) => {
                    bars.get(*i).map(|b| b.0.clone()).unwrap_or_default()
                }
                SegmentValue::Last => String::new(),
            })
            .draw()
            .map_err(|e| e.to_string())?;
        chart
            .draw_series(bars.iter().enumerate().map(|(i, (_, v))| {
                let c = COLOURS[i % COLOURS.len()];
                Rectangle::new([(SegmentValue::Exact(i), 0.0), (SegmentValue::Exact(i + 1), *v)], c.filled())
            }))
            .map_err(|e| e.to_string())?;
        Ok(())
    }
    both(|s, b| {
        draw(s, title, y_label, top, bars)?;
        draw(b, title, y_label, top, bars)
    })
}
