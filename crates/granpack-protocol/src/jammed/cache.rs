//! [`jammed_cached`]: built states kept in a directory under a key of the
//! builder version, N, P, the seed and a hash of all parameters.

use super::*;

/// Where [`jammed_cached`] got its state.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CacheOutcome {
    /// Read from the cache.
    Hit,
    /// Built (and stored; a failed store is reported as `BuiltNotStored`).
    Built,
    /// Built, but the store failed (the state is still returned).
    BuiltNotStored,
}

/// What a cache store gives back: a saved state and its checkpoint metadata.
pub type CachedState = (SimulationState, BTreeMap<String, String>);

/// The cache file of `params` in `dir`: `<dir>/<cache_key>.ckpt`.
pub fn cache_path(params: &JammedParams, dir: &Path) -> PathBuf {
    dir.join(format!("{}.ckpt", params.cache_key()))
}

/// [`jammed_state_with`] behind a cache in `dir`.
///
/// `load(path)` returns the stored state and metadata (or `None`: missing, unreadable, other
/// format version); the state is used only if its metadata has `jammed.key` equal to
/// [`JammedParams::cache_key`], it restores as a [`Simulation`] and it has N grains at target P.
/// Otherwise the state is built and `save(path, built)` is called (it creates `dir` if needed
/// and stores `built.sim.state()` with `built.report.to_meta()`). With granpack-io:
/// `load = |p| read_checkpoint(p).ok().map(|c| (c.state, c.meta))`.
pub fn jammed_cached(
    params: &JammedParams,
    dir: &Path,
    load: &dyn Fn(&Path) -> Option<CachedState>,
    save: &dyn Fn(&Path, &Jammed) -> Result<(), String>,
    progress: &mut dyn FnMut(&Progress),
) -> Result<(Simulation, JammedReport, CacheOutcome), ProtocolError> {
    let path = cache_path(params, dir);
    let key = params.cache_key();
    if let Some((state, meta)) = load(&path)
        && meta.get("jammed.key") == Some(&key)
        && let Some(report) = JammedReport::from_meta(&meta)
        && let Ok(sim) = Simulation::from_state(state)
        && sim.grains().len() == params.grains
        && sim.target().pressure_scale == params.pressure
    {
        return Ok((sim, report, CacheOutcome::Hit));
    }
    params.validate()?;
    let built = if params.tiles > 1 {
        let (base, report, _) = jammed_cached(&params.base(), dir, load, save, progress)?;
        tile(&base, &report, Rng::new(params.seed), params, progress)?
    } else {
        build_untiled(params, progress)?
    };
    let outcome = match save(&path, &built) {
        Ok(()) => CacheOutcome::Built,
        Err(_) => CacheOutcome::BuiltNotStored,
    };
    Ok((built.sim, built.report, outcome))
}
