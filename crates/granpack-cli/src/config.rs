//! `granpack config --defaults [--preset quick]`: the commented scene template (every field,
//! what it is, its default), which `granpack run` reads back to the default scene.

use granpack_scene::{Preset, Scene};

/// Arguments of `granpack config`.
#[derive(clap::Args, Debug)]
pub struct ConfigArgs {
    /// Print the scene of the built-in defaults (the paper) as a commented TOML template.
    #[arg(long, required = true)]
    defaults: bool,
    /// The preset whose template to print: paper or quick.
    #[arg(long, default_value = "paper", value_parser = parse_preset)]
    preset: Preset,
}

fn parse_preset(s: &str) -> Result<Preset, String> {
    s.parse()
        .map_err(|e: granpack_core::ParamError| e.to_string())
}

/// Print the template.
pub fn run(a: &ConfigArgs) {
    debug_assert!(a.defaults);
    println!("{}", Scene::preset(a.preset).to_toml());
}
