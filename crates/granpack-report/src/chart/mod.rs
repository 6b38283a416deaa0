//! The one chart module of the project (plotters, SVG backend, no font files: text is written
//! as SVG `<text>`), with the one palette every figure uses ([`palette`]).
//!
//! - [`pressure`]: quantities against the confining pressure, by protocol (Figures 1–4).
//! - [`cost`]: cost against error, log–log, with point labels and the Pareto front
//!   (speed-accuracy charts).
//! - [`xy`]: plain series against a linear x (stability maps).
//! - [`bars`]: means with error bars against a log x, panels side by side (protocol-D sweep).

pub mod bars;
pub mod cost;
pub mod pressure;
pub mod xy;

/// The colours of every figure: one place, so that a protocol or a series has the same colour
/// in every chart of the project.
pub mod palette {
    use granpack_protocol::Protocol;
    use plotters::style::RGBColor;

    /// Black (the first series of a cost chart: usually the reference).
    pub const BLACK: RGBColor = RGBColor(0, 0, 0);
    /// Blue (protocol A).
    pub const BLUE: RGBColor = RGBColor(31, 119, 180);
    /// Red (protocol C).
    pub const RED: RGBColor = RGBColor(214, 39, 40);
    /// Green (protocol D).
    pub const GREEN: RGBColor = RGBColor(44, 160, 44);
    /// Purple (protocol B).
    pub const PURPLE: RGBColor = RGBColor(148, 103, 189);
    /// Orange (Pareto fronts, a fifth family).
    pub const ORANGE: RGBColor = RGBColor(255, 127, 14);
    /// Cyan.
    pub const CYAN: RGBColor = RGBColor(23, 190, 207);
    /// Series colours in order of use (series k takes `SERIES[k % SERIES.len()]`).
    pub const SERIES: [RGBColor; 7] = [BLACK, BLUE, RED, GREEN, PURPLE, ORANGE, CYAN];
    /// Light grid lines.
    pub const GRID: RGBColor = RGBColor(235, 235, 235);
    /// The first reference power law of a panel.
    pub const GUIDE_LIGHT: RGBColor = RGBColor(150, 150, 150);
    /// The second reference power law of a panel.
    pub const GUIDE_DARK: RGBColor = RGBColor(40, 40, 40);
    /// Reference levels drawn as dashed lines with a label.
    pub const REFERENCE: RGBColor = RGBColor(90, 90, 90);

    /// The colour of a protocol, the same in every figure.
    pub fn protocol(p: Protocol) -> RGBColor {
        match p {
            Protocol::A => BLUE,
            Protocol::B => PURPLE,
            Protocol::C => RED,
            Protocol::D => GREEN,
        }
    }

    /// A lighter tint of `c` (two thirds of the way to white), for bounds drawn beside a curve.
    pub fn tint(c: RGBColor) -> RGBColor {
        let l = |v: u8| ((v as u16 + 2 * 255) / 3) as u8;
        RGBColor(l(c.0), l(c.1), l(c.2))
    }
}
