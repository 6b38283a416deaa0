//! A scene as commented TOML ([`Scene::to_toml`]): `granpack config --defaults` prints it for
//! the default scene (the paper), and every run writes it, resolved, as `scene.toml`. Each key
//! comes with what it is and its default; `grains`, `samples` and `threads`, when they fall
//! back to the preset or the machine, are written commented out with the value they take.

use crate::scene::{Preset, Scene};
use granpack_md::RateCap;
use serde::Serialize;

/// A float as TOML that reads back to the same bits: Rust's shortest round-trip digits,
/// in exponent form (`1e-5`, `7e10`) when the mantissa is a whole number and the exponent
/// at least 3 in size, else plain (`0.45`, `2500.0`).
pub fn float(x: f64) -> String {
    if !x.is_finite() {
        return if x.is_nan() {
            "nan"
        } else if x > 0.0 {
            "inf"
        } else {
            "-inf"
        }
        .to_string();
    }
    let e = format!("{x:e}");
    if let Some((mantissa, exp)) = e.split_once('e') {
        let exp: i32 = exp.parse().unwrap_or(0);
        if !mantissa.contains('.') && exp.abs() >= 3 {
            return e;
        }
    }
    let d = format!("{x:?}");
    if d.contains('.') || d.contains('e') {
        d
    } else {
        format!("{d}.0")
    }
}

/// A value that serializes as a TOML string or integer (names, paths, counts).
fn plain<T: Serialize>(v: &T) -> String {
    toml::Value::try_from(v)
        .map(|v| v.to_string())
        .unwrap_or_else(|e| format!("\"<{e}>\""))
}

fn rate_cap(r: &RateCap) -> String {
    match *r {
        RateCap::Fixed => "\"fixed\"".to_string(),
        RateCap::Proportional { band, far_inertia } => format!(
            "{{ proportional = {{ band = {}, far_inertia = {} }} }}",
            float(band),
            float(far_inertia)
        ),
    }
}

struct Writer(String);

impl Writer {
    fn comment(&mut self, text: &str) {
        for line in text.lines() {
            self.0.push_str(if line.is_empty() { "#" } else { "# " });
            self.0.push_str(line);
            self.0.push('\n');
        }
    }
    /// `key = value` under its comment; commented out when `set` is false.
    fn key(&mut self, doc: &str, key: &str, value: String, set: bool) {
        self.comment(doc);
        if !set {
            self.0.push_str("# ");
        }
        self.0.push_str(&format!("{key} = {value}\n\n"));
    }
    fn table(&mut self, doc: &str, name: &str) {
        self.comment(doc);
        self.0.push_str(&format!("[{name}]\n\n"));
    }
}

impl Scene {
    /// This scene as commented TOML that [`Scene::from_toml`] reads back to an equal scene.
    pub fn to_toml(&self) -> String {
        let (pg, ps) = self.preset.size();
        let sizes = Preset::ALL
            .iter()
            .map(|p| format!("{} for \"{}\"", p.size().0, p.name()))
            .collect::<Vec<_>>()
            .join(", ");
        let samples = Preset::ALL
            .iter()
            .map(|p| format!("{} for \"{}\"", p.size().1, p.name()))
            .collect::<Vec<_>>()
            .join(", ");
        let mut w = Writer(String::new());
        w.comment(
            "granpack scene: run it with `granpack run scene.toml` (docs/scene.md).\n\
             Every key but `version` may be left out; it then takes the default in its comment\n\
             (the paper: Agnolin & Roux 2005 at published size). Command-line flags override\n\
             the file: built-in defaults < this file < flags.",
        );
        w.0.push('\n');
        w.key(
            "Format version of this file; this granpack reads 1 (required).",
            "version",
            self.version.to_string(),
            true,
        );
        w.key(
            "Size preset that `grains` and `samples` fall back to: \"paper\" (N = 4000, 5\n\
             samples) or \"quick\" (N = 400, 3 samples). (default: \"paper\")",
            "preset",
            plain(&self.preset),
            true,
        );
        w.key(
            "Protocols, any of \"A\", \"B\", \"C\", \"D\", each at most once; C is made from A's\n\
             assembled state. (default: [\"A\", \"B\", \"C\", \"D\"])",
            "protocols",
            plain(&self.protocols),
            true,
        );
        w.key(
            &format!("Grains N per sample, at least 60. (default: the preset's: {sizes})"),
            "grains",
            self.grains.unwrap_or(pg).to_string(),
            self.grains.is_some(),
        );
        w.key(
            &format!("Samples per protocol, at least 1. (default: the preset's: {samples})"),
            "samples",
            self.samples.unwrap_or(ps).to_string(),
            self.samples.is_some(),
        );
        w.key(
            "Seed of sample 0; sample k uses seed + k. (default: 1)",
            "seed",
            self.seed.to_string(),
            true,
        );
        w.key(
            "Worker threads, in [1, 4096]; the results do not depend on it.\n\
             (default: the available cores)",
            "threads",
            self.threads.unwrap_or(1).to_string(),
            self.threads.is_some(),
        );
        let m = &self.material;
        w.table(
            "The beads: monodisperse spheres (default: the paper's glass).",
            "material",
        );
        w.key(
            "Young modulus E (Pa), > 0. (default: 7e10)",
            "young_modulus",
            float(m.young_modulus),
            true,
        );
        w.key(
            "Poisson ratio, in (-1, 0.5). (default: 0.3)",
            "poisson_ratio",
            float(m.poisson_ratio),
            true,
        );
        w.key(
            "Density (kg/m^3), > 0; only time scales depend on it. (default: 2500.0)",
            "density",
            float(m.density),
            true,
        );
        w.key(
            "Coulomb friction coefficient after the assembly (and during it for C and D),\n\
             in [0, 10]. (default: 0.3)",
            "friction",
            float(m.friction),
            true,
        );
        w.key(
            "Normal damping as a fraction of the critical damping of a contact, in [0, 1000].\n\
             (default: 0.98)",
            "damping_ratio",
            float(m.damping_ratio),
            true,
        );
        w.key(
            "Grain diameter (m), > 0. (default: 1e-3)",
            "diameter",
            float(m.diameter),
            true,
        );
        let a = &self.assembly;
        w.table(
            "The assembly: a gas grown to a packing fraction, compressed to `pressure`.",
            "assembly",
        );
        w.key(
            "Confining pressure of the assembled state (Pa), > 0. (default: 1e4)",
            "pressure",
            float(a.pressure),
            true,
        );
        w.key(
            "Packing fraction of the initial gas, in [0.001, 0.7]. (default: 0.45)",
            "gas_packing_fraction",
            float(a.gas_packing_fraction),
            true,
        );
        w.key(
            "Friction coefficient during the assembly of protocol B, in [0, 10]. (default: 0.02)",
            "lubricated_friction",
            float(a.lubricated_friction),
            true,
        );
        w.key(
            "Inertia-number cap while the gas is compressed, in [1e-9, 1]. (default: 1e-3)",
            "max_inertia",
            float(a.max_inertia),
            true,
        );
        w.key(
            "Protocol C: dilation factor of the A state, in [1, 2]. (default: 1.005)",
            "dilation",
            float(a.dilation),
            true,
        );
        w.key(
            "Protocol C: mean collisions per grain of the event-driven mixing, in [0, 1e6].\n\
             (default: 50.0)",
            "mixing_collisions",
            float(a.mixing_collisions),
            true,
        );
        w.key(
            "Protocol C: inertia-number cap of the dissipative recompression of the mixed\n\
             state, in [1e-9, 1]. (default: 1e-4)",
            "recompression_max_inertia",
            float(a.recompression_max_inertia),
            true,
        );
        w.key(
            "Step budget of each equilibration stage, >= 1. (default: 20000000)",
            "max_steps",
            a.max_steps.to_string(),
            true,
        );
        let c = &self.cycle;
        w.table(
            "The pressure cycle p_min -> p_max -> p_min, one equilibrium state per pressure\n\
             (default: the paper's, 17 states).",
            "cycle",
        );
        w.key(
            "Lowest pressure (Pa), start and end of the cycle, in [1e-3, 1e12]. (default: 1e4)",
            "p_min",
            float(c.p_min),
            true,
        );
        w.key(
            "Highest pressure (Pa), in [p_min, 1e12]; 1e5 gives a 5-state cycle for quick looks.\n\
             (default: 1e8)",
            "p_max",
            float(c.p_max),
            true,
        );
        w.key(
            "Pressure steps per decade, in [1, 100]; 2 is the paper's ratio sqrt(10). (default: 2)",
            "steps_per_decade",
            c.steps_per_decade.to_string(),
            true,
        );
        w.key(
            "Inertia-number cap on the loading branch, in [1e-9, 1]. (default: 1e-4)",
            "max_inertia",
            float(c.max_inertia),
            true,
        );
        w.key(
            "Inertia-number cap on the unloading branch, in [1e-9, 1]. (default: 1e-5)",
            "unloading_max_inertia",
            float(c.unloading_max_inertia),
            true,
        );
        w.key(
            "Rate control: \"fixed\" (the branch's cap at all times) or\n\
             { proportional = { band = B, far_inertia = F } } (the cap raised in proportion to\n\
             the relative stress error beyond B, at most to the inertia number F; B in [1e-6, 10],\n\
             F in [1e-9, 10]). (default: { proportional = { band = 0.1, far_inertia = 1e-4 } })",
            "rate_cap",
            rate_cap(&c.rate_cap),
            true,
        );
        w.key(
            "Step budget per pressure stage, >= 1. (default: 20000000)",
            "max_steps",
            c.max_steps.to_string(),
            true,
        );
        w.key(
            "When the stiffness-matrix moduli are computed: \"never\", \"ascending\" (the loading\n\
             branch, the paper's Figure 2) or \"always\". (default: \"ascending\")",
            "moduli",
            plain(&c.moduli),
            true,
        );
        let o = &self.outputs;
        w.table(
            "What is written, and where. run.json, scene.toml (this scene, resolved) and jobs/\n\
             (checkpoints: rerunning into the directory resumes the run) are always written.",
            "outputs",
        );
        w.key(
            "Output directory, relative to the working directory. (default: \"granpack-run\")",
            "directory",
            plain(&o.directory.to_string_lossy()),
            true,
        );
        w.key(
            "Files: any of \"table\" (table1.md, table1.csv), \"figures\" (fig1-fig4 SVG),\n\
             \"records\" (records.csv, records.json), \"report\" (REPORT.md).\n\
             (default: [\"table\", \"figures\", \"records\", \"report\"])",
            "write",
            plain(&o.write),
            true,
        );
        while w.0.ends_with("\n\n") {
            w.0.pop();
        }
        w.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::Overrides;
    use granpack_protocol::{ModuliWhen, Protocol};
    use granpack_report::Output;

    #[test]
    fn floats_read_back_to_the_same_bits() {
        for x in [
            70e9,
            0.3,
            2500.0,
            0.98,
            1e-3,
            1e4,
            0.45,
            0.02,
            1.005,
            50.0,
            1e8,
            1e-4,
            1e-5,
            0.1,
            31622.776601683792,
            1.0 / 3.0,
            5e-324,
            1.7976931348623157e308,
            123456789.0,
        ] {
            let s = float(x);
            let back: f64 = toml::from_str::<toml::Table>(&format!("x = {s}")).unwrap()["x"]
                .as_float()
                .unwrap_or_else(|| panic!("{s} is not a TOML float"));
            assert_eq!(back.to_bits(), x.to_bits(), "{x} written as {s}");
        }
        assert_eq!(float(70e9), "7e10");
        assert_eq!(float(2500.0), "2500.0");
    }

    /// The template of each preset reads back to that preset's scene, and a scene with every
    /// field changed reads back to itself.
    #[test]
    fn templates_and_resolved_scenes_round_trip() {
        for p in Preset::ALL {
            let s = Scene::preset(p);
            assert_eq!(Scene::from_toml(&s.to_toml(), "t").unwrap(), s, "{p:?}");
        }
        let mut s = Scene::preset(Preset::Quick)
            .with(&Overrides {
                out: Some("some dir/with \"quotes\"".into()),
                threads: Some(3),
                samples: Some(2),
                grains: Some(123),
                seed: Some(77),
                protocols: Some(vec![Protocol::D, Protocol::A]),
                p_max: Some(31622.776601683792),
                rate_cap: Some(RateCap::Fixed),
            })
            .unwrap();
        s.material.young_modulus = 1.5e9;
        s.material.poisson_ratio = 0.25;
        s.material.density = 1000.5;
        s.material.friction = 0.5;
        s.material.damping_ratio = 0.5;
        s.material.diameter = 2e-3;
        s.assembly.pressure = 2e4;
        s.assembly.gas_packing_fraction = 0.4;
        s.assembly.lubricated_friction = 0.01;
        s.assembly.max_inertia = 2e-3;
        s.assembly.dilation = 1.01;
        s.assembly.mixing_collisions = 10.0;
        s.assembly.max_steps = 1000;
        s.cycle.p_min = 2e4;
        s.cycle.steps_per_decade = 3;
        s.cycle.max_inertia = 3e-4;
        s.cycle.unloading_max_inertia = 3e-5;
        s.cycle.max_steps = 999;
        s.cycle.moduli = ModuliWhen::Always;
        s.outputs.write = vec![Output::Records];
        let text = s.to_toml();
        assert_eq!(Scene::from_toml(&text, "t").unwrap(), s, "{text}");
        s.cycle.rate_cap = RateCap::Proportional {
            band: 0.2,
            far_inertia: 3e-4,
        };
        assert_eq!(Scene::from_toml(&s.to_toml(), "t").unwrap(), s);
    }

    /// Every key of a scene (from serde, so a new field cannot be forgotten) is in the template
    /// with a "(default: …)" comment above it (`version`: "(required)").
    #[test]
    fn the_template_documents_every_key_with_its_default() {
        let mut s = Scene::default();
        (s.grains, s.samples, s.threads) = (Some(1), Some(1), Some(1));
        let table: toml::Table = toml::Table::try_from(&s).unwrap();
        let text = Scene::default().to_toml();
        let mut keys = Vec::new();
        for (k, v) in &table {
            match v.as_table() {
                Some(t) => keys.extend(t.keys().map(|inner| (Some(k.clone()), inner.clone()))),
                None => keys.push((None, k.clone())),
            }
        }
        assert!(keys.len() >= 30, "{keys:?}");
        for (section, key) in keys {
            let body = match &section {
                Some(sec) => text
                    .split(&format!("[{sec}]\n"))
                    .nth(1)
                    .unwrap()
                    .split("\n[")
                    .next()
                    .unwrap(),
                None => text.split("\n[").next().unwrap(),
            };
            let at = body
                .find(&format!("\n{key} = "))
                .or_else(|| body.find(&format!("\n# {key} = ")))
                .unwrap_or_else(|| panic!("{section:?}.{key} not in the template"));
            let comment = body[..at].rsplit("\n\n").next().unwrap();
            let documented = comment.contains("(default: ")
                || (key == "version" && comment.contains("(required)"));
            assert!(documented, "{key}: {comment}");
        }
    }
}
