//! A map of a sector as SVG, like the paper's Fig. 3: routes with direction
//! arrows and ids, intersections marked by kind, and a scale bar in nmi.

use crate::scenario::Scenario;
use airspace::units::nmi;
use airspace::{IntersectionKind, Sector};
use glam::DVec2;
use svg::node::element::{
    path::Data, Circle, Definitions, Group, Line, Marker, Path, Polygon, Rectangle as Rect, Text,
};
use svg::Document;

/// Drawing width in pixels; the height follows the sector's aspect ratio.
const WIDTH: f64 = 900.0;
/// Blank border around the routes, px.
const MARGIN: f64 = 60.0;
/// Route colours, cycled.
const PALETTE: [&str; 8] =
    ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#17becf", "#8c564b", "#e377c2"];

/// Maps the planar frame (m, y north) to the drawing (px, y down):
/// `(margin + (x − west)·scale, margin + (north − y)·scale)`. The map, the
/// still replay and the replay page's script all place things through it.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct MapFrame {
    /// The blank border, px.
    pub margin: f64,
    /// The planar x drawn at the left margin, m.
    pub west: f64,
    /// The planar y drawn at the top margin, m.
    pub north: f64,
    /// Pixels per metre.
    pub scale: f64,
    /// The drawing's height, px (its width is 900).
    pub height: f64,
}

impl MapFrame {
    /// The frame of `scenario`'s map: its routes fill the width less the
    /// margins, north up.
    ///
    /// ```
    /// let a = scenarios::Scenario::builtin("a")?;
    /// let f = scenarios::MapFrame::of(&a);
    /// // Every waypoint lands inside the drawing.
    /// for p in a.sector.routes().iter().flat_map(|r| r.waypoints()) {
    ///     let (x, y) = f.px(*p);
    ///     assert!((59.9..=840.1).contains(&x) && (59.9..f.height).contains(&y));
    /// }
    /// # Ok::<(), scenarios::ScenarioError>(())
    /// ```
    pub fn of(scenario: &Scenario) -> Self {
        let (mut min, mut max) = (DVec2::INFINITY, DVec2::NEG_INFINITY);
        for p in scenario.sector.routes().iter().flat_map(|r| r.waypoints()) {
            min = min.min(*p);
            max = max.max(*p);
        }
        let extent = (max - min).max(DVec2::splat(1.0));
        let scale = (WIDTH - 2.0 * MARGIN) / extent.x.max(extent.y);
        Self {
            margin: MARGIN,
            west: min.x,
            north: max.y,
            scale,
            height: extent.y * scale + 2.0 * MARGIN + 40.0,
        }
    }

    /// Where planar point `p` (m) is drawn, px.
    pub fn px(&self, p: DVec2) -> (f64, f64) {
        (self.margin + (p.x - self.west) * self.scale, self.margin + (self.north - p.y) * self.scale)
    }
}

/// The SVG text of a map of the scenario's sector.
pub fn draw_svg(scenario: &Scenario) -> String {
    draw_svg_with(scenario, |_| String::new())
}

/// The map with extra SVG drawn on top: `overlay` gets the mapping from the
/// planar frame (m) to drawing coordinates (px) and returns SVG elements.
pub fn draw_svg_with(
    scenario: &Scenario,
    overlay: impl FnOnce(&dyn Fn(DVec2) -> (f64, f64)) -> String,
) -> String {
    let frame = MapFrame::of(scenario);
    let y = frame.height - 25.0;
    let svg = page(scenario, &frame)
        .add(routes(&scenario.sector, &frame))
        .add(intersections(&scenario.sector, &frame))
        .add(scale_bar(&frame, y))
        .add(legend(y))
        .to_string();
    let extra = overlay(&|p| frame.px(p));
    match svg.trim_end().strip_suffix("</svg>") {
        Some(body) if !extra.is_empty() => format!("{body}{extra}\n</svg>"),
        _ => svg,
    }
}

/// The page: its size, the arrowhead marker, a white ground and the title.
fn page(scenario: &Scenario, frame: &MapFrame) -> Document {
    let arrowhead = Marker::new()
        .set("id", "arrowhead")
        .set("viewBox", "0 0 10 10")
        .set("refX", 9)
        .set("refY", 5)
        .set("markerWidth", 7)
        .set("markerHeight", 7)
        .set("orient", "auto-start-reverse")
        .add(Polygon::new().set("points", "0,0 10,5 0,10").set("fill", "context-stroke"));
    Document::new()
        .set("viewBox", (0, 0, WIDTH, frame.height))
        .set("width", WIDTH)
        .set("height", frame.height)
        .set("font-family", "sans-serif")
        .add(Definitions::new().add(arrowhead))
        .add(Rect::new().set("width", "100%").set("height", "100%").set("fill", "white"))
        .add(
            Text::new(format!("Sector {} — {}", scenario.name, scenario.description))
                .set("x", MARGIN)
                .set("y", 30)
                .set("font-size", 16),
        )
}

/// Each route: its polyline with an arrowhead at the exit, a direction
/// arrow halfway along and its name at the entry, in its colour.
fn routes(sector: &Sector, frame: &MapFrame) -> Group {
    let mut routes = Group::new().set("id", "routes");
    for (i, r) in sector.routes().iter().enumerate() {
        let colour = PALETTE[i % PALETTE.len()];
        let mut data = Data::new().move_to(frame.px(r.entry()));
        for p in &r.waypoints()[1..] {
            data = data.line_to(frame.px(*p));
        }
        routes = routes.add(
            Path::new()
                .set("class", "route")
                .set("data-route", r.id())
                .set("d", data)
                .set("fill", "none")
                .set("stroke", colour)
                .set("stroke-width", 2.5)
                .set("marker-end", "url(#arrowhead)"),
        );
        // A direction arrow halfway along, for routes whose exit is off the reader's eye.
        let mid = r.length() / 2.0;
        let (cx, cy) = frame.px(r.position_at(mid));
        let deg = r.heading_at(mid).to_degrees();
        routes = routes.add(
            Polygon::new()
                .set("class", "arrow")
                .set("points", "-6,6 0,-8 6,6")
                .set("fill", colour)
                .set("transform", format!("translate({cx:.1},{cy:.1}) rotate({deg:.1})")),
        );
        let (ex, ey) = frame.px(r.entry());
        routes = routes.add(
            Text::new(r.id())
                .set("class", "route-label")
                .set("x", ex + 6.0)
                .set("y", ey - 6.0)
                .set("font-size", 14)
                .set("font-weight", "bold")
                .set("fill", colour),
        );
    }
    routes
}

/// A ring at each crossing, a diamond at each merge.
fn intersections(sector: &Sector, frame: &MapFrame) -> Group {
    let mut marks = Group::new().set("id", "intersections");
    for x in sector.intersections() {
        let (cx, cy) = frame.px(x.point);
        marks = match x.kind {
            IntersectionKind::Crossing => marks.add(
                Circle::new()
                    .set("class", "intersection crossing")
                    .set("cx", cx)
                    .set("cy", cy)
                    .set("r", 6)
                    .set("fill", "none")
                    .set("stroke", "black")
                    .set("stroke-width", 2),
            ),
            IntersectionKind::Merge => marks.add(
                Rect::new()
                    .set("class", "intersection merge")
                    .set("x", -6)
                    .set("y", -6)
                    .set("width", 12)
                    .set("height", 12)
                    .set("fill", "black")
                    .set("transform", format!("translate({cx:.1},{cy:.1}) rotate(45)")),
            ),
        };
    }
    marks
}

/// A scale bar at height `y`: the round number of nmi nearest a fifth of
/// the drawing's width.
fn scale_bar(frame: &MapFrame, y: f64) -> Group {
    let target_nmi = (WIDTH - 2.0 * MARGIN) / 5.0 / (frame.scale * nmi(1.0));
    let bar_nmi = [1.0, 2.0, 5.0, 10.0, 20.0, 25.0, 50.0, 100.0, 200.0, 500.0]
        .into_iter()
        .min_by(|a, b| (a - target_nmi).abs().total_cmp(&(b - target_nmi).abs()))
        .expect("non-empty");
    let bar_px = bar_nmi * nmi(1.0) * frame.scale;
    let tick = |x: f64| {
        Line::new().set("x1", x).set("y1", y - 6.0).set("x2", x).set("y2", y + 6.0).set("stroke", "black")
    };
    Group::new()
        .set("id", "scale-bar")
        .add(
            Line::new()
                .set("x1", MARGIN)
                .set("y1", y)
                .set("x2", MARGIN + bar_px)
                .set("y2", y)
                .set("stroke", "black")
                .set("stroke-width", 3),
        )
        .add(tick(MARGIN))
        .add(tick(MARGIN + bar_px))
        .add(
            Text::new(format!("{bar_nmi} nmi"))
                .set("x", MARGIN + bar_px + 8.0)
                .set("y", y + 5.0)
                .set("font-size", 13),
        )
}

/// The legend of the intersection marks, at height `y`.
fn legend(y: f64) -> Group {
    Group::new()
        .set("id", "legend")
        .add(
            Circle::new()
                .set("cx", WIDTH - 230.0)
                .set("cy", y)
                .set("r", 6)
                .set("fill", "none")
                .set("stroke", "black")
                .set("stroke-width", 2),
        )
        .add(Text::new("crossing").set("x", WIDTH - 218.0).set("y", y + 5.0).set("font-size", 13))
        .add(
            Rect::new()
                .set("x", -6)
                .set("y", -6)
                .set("width", 12)
                .set("height", 12)
                .set("transform", format!("translate({},{y}) rotate(45)", WIDTH - 130.0)),
        )
        .add(Text::new("merge").set("x", WIDTH - 116.0).set("y", y + 5.0).set("font-size", 13))
}
