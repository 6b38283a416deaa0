//! Measurements of the current state: equilibrium residuals, rattlers, contacts, overlap and
//! energy.

use super::{ContactView, Simulation};
use crate::equilibrium::Residuals;

impl Simulation {
    /// Largest deflection relative to the pair's radius sum, h/(R_i + R_j), at the last step
    /// (0 without contacts).
    pub fn max_overlap(&self) -> f64 {
        let r = &self.s.grains.radii;
        let mut worst: f64 = 0.0;
        for ((p, o), hist) in self
            .s
            .pairs
            .iter()
            .zip(&self.s.outputs)
            .zip(&self.s.histories)
        {
            if o.active {
                worst = worst.max(hist.deflection / (r[p[0] as usize] + r[p[1] as usize]));
            }
        }
        worst
    }

    /// Normal stiffness K_N (N/m) of pair `p` at deflection `h` (m): the expression of the law.
    #[inline]
    pub(super) fn normal_stiffness(&self, p: usize, h: f64) -> f64 {
        self.constants[p].stiffness_coefficient * h.sqrt()
    }

    /// The equilibrium residuals of the current state (SPEC §4). Rattlers are excluded from
    /// all four: a rattler carries no force, and one that spins or drifts freely in its cage
    /// (no contact, so nothing damps it) does not disturb the mechanical equilibrium of the
    /// force-carrying structure. The kinetic criterion counts the *translational* kinetic energy
    /// of non-rattlers, divided by N (the stated equivalent of SPEC §4): rotational equilibrium is
    /// the torque criterion's job, and a grain held by two frictional contacts can spin freely
    /// about the line through them (a floppy mode: no force, no torque, and nothing in the
    /// paper's model damps it), so its spin would otherwise block equilibrium forever. The
    /// rotational part is still reported in [`Residuals::rotational_kinetic`].
    pub fn residuals(&self) -> Residuals {
        let p = self.s.target.pressure_scale;
        let a = self.mean_diameter;
        let tol = self.s.params.tolerances;
        let rattler = self.rattlers(tol.force * a * a * p);
        let mut fmax: f64 = 0.0;
        let mut tmax: f64 = 0.0;
        let (mut kinetic, mut rotational) = (0.0, 0.0);
        let g = &self.s.grains;
        for i in 0..g.len() {
            if !rattler[i] {
                fmax = fmax.max(self.s.forces[i].length());
                tmax = tmax.max(self.s.torques[i].length());
                kinetic += 0.5 * g.masses[i] * g.velocities[i].length_squared();
                rotational += 0.5 * g.inertia[i] * g.spins[i].length_squared();
            }
        }
        let mut smax: f64 = 0.0;
        for ax in 0..3 {
            if self.s.target.controlled[ax] {
                smax = smax.max((self.s.stress.col(ax)[ax] - self.s.target.stress[ax]).abs());
            }
        }
        let n = self.s.grains.len() as f64;
        Residuals {
            force: fmax / (a * a * p),
            torque: tmax / (a * a * a * p),
            stress: smax / p,
            kinetic: kinetic / n / (p * a * a * a),
            rotational_kinetic: rotational / n / (p * a * a * a),
        }
    }

    /// Rattlers: grains left without enough force-carrying contacts (normal force above
    /// `force_threshold`, N) after recursive removal; 2 contacts with friction, 4 without.
    pub fn rattlers(&self, force_threshold: f64) -> Vec<bool> {
        let pairs: Vec<(usize, usize)> = self
            .s
            .pairs
            .iter()
            .zip(&self.s.outputs)
            .filter(|(_, o)| o.active && o.normal_force > force_threshold)
            .map(|(p, _)| (p[0] as usize, p[1] as usize))
            .collect();
        let min = if self.contact.friction > 0.0 { 2 } else { 4 };
        granpack_core::rattlers(self.s.grains.len(), &pairs, min)
    }

    /// Number of contacts (pairs with h > 0) at the last evaluation.
    pub fn contact_count(&self) -> usize {
        self.s.outputs.iter().filter(|o| o.active).count()
    }

    /// The contacts (h > 0) of the current state.
    pub fn contacts(&self) -> Vec<ContactView> {
        let cell = &self.s.cell;
        let pos = &self.s.grains.positions;
        let alpha = self.contact.stiffness_ratio;
        self.s
            .pairs
            .iter()
            .zip(&self.s.outputs)
            .zip(&self.s.histories)
            .enumerate()
            .filter(|(_, ((_, o), _))| o.active)
            .map(|(k, ((p, o), hist))| {
                let (i, j) = (p[0] as usize, p[1] as usize);
                let (_, shift) = cell.minimum_image(pos[j] - pos[i]);
                let h = hist.deflection;
                let kn = self.normal_stiffness(k, h);
                let branch = cell.branch_wrapped(pos[j] - pos[i]);
                ContactView {
                    i,
                    j,
                    shift,
                    branch,
                    // n = r_ij / d, as the law computes it
                    normal: branch * (1.0 / branch.length()),
                    deflection: h,
                    normal_force: o.normal_force,
                    elastic_normal_force: (2.0 / 3.0) * kn * h,
                    tangential_force: hist.tangential_force,
                    normal_stiffness: kn,
                    tangential_stiffness: alpha * kn,
                    sliding: o.sliding,
                }
            })
            .collect()
    }

    /// Total energy: kinetic (fluctuating) + Hertz elastic + tangential elastic
    /// (|F_T|²/(2K_T)) (J). Meaningful without damping and with a fixed cell.
    pub fn total_energy(&self) -> f64 {
        let mut e = self.s.grains.kinetic_energy();
        let alpha = self.contact.stiffness_ratio;
        for (k, (o, hist)) in self.s.outputs.iter().zip(&self.s.histories).enumerate() {
            if o.active {
                let h = hist.deflection;
                let kn = self.normal_stiffness(k, h);
                e += 0.4 * ((2.0 / 3.0) * kn * h) * h;
                let kt = alpha * kn;
                if kt > 0.0 {
                    e += hist.tangential_force.length_squared() / (2.0 * kt);
                }
            }
        }
        e
    }
}
