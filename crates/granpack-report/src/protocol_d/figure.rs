//! The figure of the sweep: Φ and z* against the assembly cap I_max, one colour of the one
//! palette per (ζ, gas) family, mean ± r.m.s. bars, the published values dashed
//! ([`crate::chart::bars`]).

use super::{Setting, Summary, ZETA0};
use crate::Result;
use crate::chart::bars::{self, Family, Panel};
use crate::chart::palette;
use granpack_protocol::GasVelocities;
use plotters::style::RGBColor;
use std::collections::BTreeMap;

/// Legend, colour and x shift of a (ζ, gas) family; the x axis is I_max. The families are
/// drawn slightly apart along x so that the bars at I_max = 10⁻³ show.
fn family(s: &Setting) -> (String, RGBColor, f64) {
    let thermal = matches!(s.gas, GasVelocities::Thermal { .. });
    let name = format!(
        "ζ = {}, gas {}",
        s.zeta,
        if thermal { "thermal" } else { "at rest" }
    );
    let (c, shift) = match (s.zeta == ZETA0, s.zeta >= 0.2, thermal) {
        (true, _, false) => (palette::GREEN, 1.0),
        (true, _, true) => (palette::RED, 1.12),
        (false, true, false) => (palette::BLUE, 0.89),
        (false, false, false) => (palette::PURPLE, 0.8),
        (false, _, true) => (palette::ORANGE, 1.25),
    };
    (name, c, shift)
}

/// The families of one panel, in the order of their legends, each point (I_max, mean, r.m.s.).
fn families(sums: &[Summary], y: fn(&Summary) -> (f64, f64)) -> Vec<Family> {
    let mut fams: BTreeMap<String, Family> = BTreeMap::new();
    for s in sums.iter().filter(|s| s.n > 0) {
        let (label, color, x_shift) = family(&s.setting);
        let (m, r) = y(s);
        fams.entry(label.clone())
            .or_insert(Family {
                label,
                color,
                points: Vec::new(),
                x_shift,
            })
            .points
            .push((s.setting.cap, m, r));
    }
    fams.into_values()
        .map(|mut f| {
            f.points.sort_by(|a, b| a.0.total_cmp(&b.0));
            f
        })
        .collect()
}

/// The figure: Φ and z* against I_max, one colour per (ζ, gas), the published values dashed.
pub fn figure(sums: &[Summary], grains: usize) -> Result<String> {
    let x_label = "assembly inertia-number cap I_max";
    let x_range = (5e-5, 0.2);
    let phi_refs = [(0.606, "paper 2005: 0.606"), (0.593, "PRE 2007: 0.593")];
    let z_refs = [(4.62, "paper 2005: 4.62"), (4.5, "PRE 2007: 4.5")];
    let panels = [
        Panel {
            title: "packing fraction Φ",
            x_label,
            x_range,
            families: families(sums, |s| s.phi),
            references: &phi_refs,
        },
        Panel {
            title: "backbone coordination z*",
            x_label,
            x_range,
            families: families(sums, |s| s.z_star),
            references: &z_refs,
        },
    ];
    bars::figure(
        &format!(
            "protocol D at N = {grains}, 10 kPa: mean ± r.m.s. over seeds against the assembly cap"
        ),
        (1300, 560),
        &panels,
    )
}
