//! Cell control and the time step: the Δt rule and its stability limit, the strain-rate
//! cap, the cell's acceleration and half kick.

use super::{Simulation, TIME_STEP_LIMIT};
use glam::DVec3;
use granpack_contact::hertz_stiffness;

impl Simulation {
    /// Time step Δt = c_Δt √(m_min / K_N,max) (s); see the crate docs for K_N,max.
    pub fn time_step(&self) -> f64 {
        self.time_step_and_ratio().0
    }

    /// The Δt rule, and Δt √(K_N,max/m_min) for the stiffest *current* contact (0 without
    /// contacts), which the stability guard compares with [`TIME_STEP_LIMIT`].
    pub(super) fn time_step_and_ratio(&self) -> (f64, f64) {
        let mut k_now: f64 = 0.0;
        for (p, (o, hist)) in self.s.outputs.iter().zip(&self.s.histories).enumerate() {
            if o.active {
                k_now = k_now.max(self.normal_stiffness(p, hist.deflection));
            }
        }
        let dt = if let Some(dt) = self.s.params.fixed_time_step {
            dt
        } else {
            let p = self.s.target.pressure_scale;
            let a = self.mean_diameter;
            // Mean force π a² P/(z Φ) with z Φ ≈ 6·0.6 (a loose, low-coordination estimate).
            let f_expected =
                self.s.params.stiff_force_factor * std::f64::consts::PI * a * a * p / 3.6;
            let e_star = self.contact.effective_modulus;
            let r_star = a / 4.0;
            // Invert Hertz: F = (4/3) E* √R* h^{3/2}.
            let h = (f_expected / (4.0 / 3.0 * e_star * r_star.sqrt())).powf(2.0 / 3.0);
            let k_max = hertz_stiffness(e_star, r_star, h).max(k_now);
            self.s.params.time_step_factor * (self.min_mass / k_max).sqrt()
        };
        (dt, dt * (k_now / self.min_mass).sqrt())
    }

    pub(super) fn update_time_step(&mut self) {
        let (dt, ratio) = self.time_step_and_ratio();
        self.s.dt = dt;
        self.s.time_step_ratio = ratio;
    }

    /// The largest stable Δt √(K_N,max/m_min) for the current damping (dimensionless).
    pub(super) fn time_step_limit(&self) -> f64 {
        TIME_STEP_LIMIT / (1.0 + self.contact.damping_ratio)
    }

    pub(super) fn rotations(&self) -> bool {
        self.contact.tangential_active()
    }

    pub(super) fn strain_rate_cap(&self) -> f64 {
        let p = self.s.target.pressure_scale;
        granpack_core::strain_rate_for_inertia(
            self.s.params.max_inertia,
            self.mean_mass,
            self.mean_diameter,
            p,
        )
    }

    pub(super) fn cell_mass(&self, axis: usize) -> f64 {
        self.s.params.cell_mass_factor * self.total_mass * self.s.cell.lengths[axis]
    }

    pub(super) fn cell_acceleration(&self) -> DVec3 {
        let mut acc = DVec3::ZERO;
        let t_ref = (self.mean_mass / (self.mean_diameter * self.s.target.pressure_scale)).sqrt();
        for a in 0..3 {
            if self.s.target.controlled[a] {
                let sigma = self.s.stress.col(a)[a];
                let f = (self.s.target.stress[a] - sigma) * self.s.cell.face_area(a);
                acc[a] = f / self.cell_mass(a)
                    - self.s.params.cell_damping * self.s.strain_rate[a] / t_ref;
            }
        }
        acc
    }

    /// Half kick of the cell, the strain rate of each controlled axis then capped at
    /// `strain_rate_cap()` times the [`crate::RateCap`] factor of the axis's current stress error.
    pub(super) fn kick_cell(&mut self, half_dt: f64) {
        let cap = self.strain_rate_cap();
        let p = self.s.target.pressure_scale;
        let rule = self.s.params.rate_cap;
        for a in 0..3 {
            if self.s.target.controlled[a] {
                let error = (self.s.target.stress[a] - self.s.stress.col(a)[a]).abs() / p;
                let cap = cap * rule.factor(error, self.s.params.max_inertia);
                let r = self.s.strain_rate[a] + half_dt * self.s.strain_accel[a];
                self.s.strain_rate[a] = r.clamp(-cap, cap);
            }
        }
    }
}
