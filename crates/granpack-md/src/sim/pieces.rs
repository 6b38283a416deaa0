//! The per-grain passes of the parallel path (the opening kick and drift, the closing kick),
//! cut at the grain bounds of the force loop's thread ranges, so that every thread updates the
//! grains whose forces it summed: their velocities, forces and torques stay in its cache
//! instead of moving between cores at every pass.

use glam::DVec3;
use granpack_core::Cell;
use granpack_neighbors::DisplacementTest;
use rayon::prelude::*;

use super::SimulationState;
use super::forces::Partition;

/// The opening half of a velocity-Verlet step for the grains.
#[derive(Clone, Copy)]
pub(super) struct Drift<'a> {
    /// Half step (s) of the kick.
    pub(super) h: f64,
    /// Half step (s) of the last step's closing kick when it was left to this pass.
    pub(super) closing: Option<f64>,
    /// Step (s) of the drift.
    pub(super) dt: f64,
    /// The affine factor of the cell over the step, per axis.
    pub(super) scale: DVec3,
    /// The cell after the step (the positions are wrapped into it).
    pub(super) cell: Cell,
    /// Whether the spins take their kicks (rotations on).
    pub(super) rot: bool,
    /// The neighbour list's displacement test for the new cell (`None`: rebuild).
    pub(super) moved: Option<DisplacementTest<'a>>,
}

/// One thread's grains: the per-grain arrays from grain `first` on.
pub(super) struct GrainPiece<'a> {
    pub(super) first: usize,
    pub(super) positions: &'a mut [DVec3],
    pub(super) velocities: &'a mut [DVec3],
    pub(super) spins: &'a mut [DVec3],
    pub(super) forces: &'a mut [DVec3],
    pub(super) torques: &'a mut [DVec3],
    pub(super) inv_mass: &'a [f64],
    pub(super) inv_inertia: &'a [f64],
}

impl<'a> GrainPiece<'a> {
    /// The opening kick (after the pending closing one, each its own addition, so that the
    /// velocities take the same two kicks as in two passes), the drift (fluctuating motion,
    /// then the affine deformation, wrapped into the new cell), and the spins' kicks.
    ///
    /// The forces and torques are left at zero once read, for the force loop to add to.
    ///
    /// Returns whether some grain of the piece moved out of the neighbour list's allowance
    /// (`d.moved`: `None` counts as moved), tested on the new positions while they are warm.
    pub(super) fn kick_drift(self, d: &Drift<'_>) -> bool {
        let (first, positions) = (
            self.first,
            match d.closing {
                Some(hc) => self.kick_drift_with::<true>(d, hc),
                None => self.kick_drift_with::<false>(d, 0.0),
            },
        );
        d.moved.is_none_or(|t| t.any_moved(first, positions))
    }

    /// The kicks and the drift; returns the new positions.
    #[inline(always)]
    fn kick_drift_with<const CLOSING: bool>(self, d: &Drift<'_>, hc: f64) -> &'a [DVec3] {
        let (h, dt, scale, cell) = (d.h, d.dt, d.scale, d.cell);
        let translate = |r: &mut DVec3, v: &mut DVec3, f: &mut DVec3, im: f64| {
            if CLOSING {
                *v += *f * (hc * im);
            }
            *v += *f * (h * im);
            *f = DVec3::ZERO;
            *r = cell.wrap((*r + *v * dt) * scale);
        };
        let translation = self
            .positions
            .iter_mut()
            .zip(self.velocities.iter_mut())
            .zip(self.forces.iter_mut().zip(self.inv_mass));
        if d.rot {
            // Each grain's translation and spin in one loop.
            let spin = self
                .spins
                .iter_mut()
                .zip(self.torques.iter_mut().zip(self.inv_inertia));
            for (((r, v), (f, im)), (w, (t, ii))) in translation.zip(spin) {
                translate(r, v, f, *im);
                if CLOSING {
                    *w += *t * (hc * *ii);
                }
                *w += *t * (h * *ii);
                *t = DVec3::ZERO;
            }
        } else {
            for ((r, v), (f, im)) in translation {
                translate(r, v, f, *im);
            }
            self.torques.fill(DVec3::ZERO);
        }
        self.positions
    }

    /// A closing half kick over `h` (s) of the velocities and, with `rot`, the spins.
    pub(super) fn kick(self, h: f64, rot: bool) {
        for (v, (f, im)) in self
            .velocities
            .iter_mut()
            .zip(self.forces.iter().zip(self.inv_mass))
        {
            *v += *f * (h * *im);
        }
        if rot {
            let spin = self
                .spins
                .iter_mut()
                .zip(self.torques.iter().zip(self.inv_inertia));
            for (w, (t, ii)) in spin {
                *w += *t * (h * *ii);
            }
        }
    }

    /// All the grains of `s` (with the per-grain inverse masses and inertias) as one piece.
    pub(super) fn all(
        s: &'a mut SimulationState,
        inv_mass: &'a [f64],
        inv_inertia: &'a [f64],
    ) -> Self {
        GrainPiece {
            first: 0,
            positions: &mut s.grains.positions,
            velocities: &mut s.grains.velocities,
            spins: &mut s.grains.spins,
            forces: &mut s.forces,
            torques: &mut s.torques,
            inv_mass,
            inv_inertia,
        }
    }

    /// Run `op` on the pieces between consecutive `bounds` (ascending, from this piece's
    /// first grain to its end), one rayon task each, the first on the calling thread (as the
    /// force loop's ranges are run), and return whether it returned true for any (every piece
    /// runs).
    pub(super) fn any_piece(
        self,
        bounds: &[usize],
        op: impl Fn(GrainPiece) -> bool + Sync + Send,
    ) -> bool {
        let mut rest = self;
        let mut pieces = Vec::with_capacity(bounds.len().saturating_sub(1));
        for w in bounds.windows(2) {
            let (piece, tail) = rest.split_at(w[1] - w[0]);
            pieces.push(piece);
            rest = tail;
        }
        pieces
            .into_par_iter()
            .map(op)
            .reduce(|| false, |a, b| a | b)
    }

    /// The first `len` grains, and the rest.
    fn split_at(self, len: usize) -> (GrainPiece<'a>, GrainPiece<'a>) {
        let (r, r2) = self.positions.split_at_mut(len);
        let (v, v2) = self.velocities.split_at_mut(len);
        let (w, w2) = self.spins.split_at_mut(len);
        let (f, f2) = self.forces.split_at_mut(len);
        let (t, t2) = self.torques.split_at_mut(len);
        let (im, im2) = self.inv_mass.split_at(len);
        let (ii, ii2) = self.inv_inertia.split_at(len);
        let piece =
            |first, positions, velocities, spins, forces, torques, inv_mass, inv_inertia| {
                GrainPiece {
                    first,
                    positions,
                    velocities,
                    spins,
                    forces,
                    torques,
                    inv_mass,
                    inv_inertia,
                }
            };
        (
            piece(self.first, r, v, w, f, t, im, ii),
            piece(self.first + len, r2, v2, w2, f2, t2, im2, ii2),
        )
    }
}

/// Run `op` on each thread's piece of the grains of `s`: the grain ranges of the force loop's
/// split `partition` when it was made for the current pool, else equal pieces; true if `op`
/// returned true for any piece.
pub(super) fn any_thread_piece(
    s: &mut SimulationState,
    inv_mass: &[f64],
    inv_inertia: &[f64],
    partition: Option<&Partition>,
    op: impl Fn(GrainPiece) -> bool + Sync + Send,
) -> bool {
    let n = s.grains.len();
    let threads = rayon::current_num_threads();
    let even;
    let bounds = match partition {
        Some(p) if p.is_for(threads) => p.grain_bounds(),
        _ => {
            even = even_bounds(n, threads);
            &even
        }
    };
    GrainPiece::all(s, inv_mass, inv_inertia).any_piece(bounds, op)
}

/// Grain bounds of `threads` equal pieces of `n` grains (before the force loop has made its
/// ranges).
fn even_bounds(n: usize, threads: usize) -> Vec<usize> {
    let t = threads.max(1);
    (0..=t).map(|k| n * k / t).collect()
}
