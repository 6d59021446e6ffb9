//! The model: the right-hand side, the root functions, the samples and the mode decisions of
//! docs/model.md §7, evaluated on a fixed-size state. No integrator lives here.

use std::cell::Cell;

use crate::dynamics::{balance, Balance, DofMode, Loads, Modes, ReducedInertia};
use crate::forces::pow_scale;
use crate::forces::{
    drive_torque_n_m, mobilised_reaction_from_modulus, pipe_torque_scaled_n_m,
    rotation_capacity_from_drive_n_m, winkler_area_modulus_n_m, DepthScales, PlateCoefficients,
    SoilCoefficients, SoilForces,
};
use crate::params::{PlateReaction, RotationModel};
use crate::soil::{Layer, SIGMA_REF_PA};

use super::spec::{
    EventKind, Sample, SampleKind, StageSpec, State, MAX_DEFLECTION_RAD, NQ, NSTATES,
};

/// Number of root functions.
pub(crate) const NROOTS: usize = 6;

/// The hybrid part of the state: modes, soil epoch and current layer.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct Hybrid {
    pub(crate) modes: Modes,
    pub(crate) epoch: usize,
    pub(crate) layer: usize,
    /// With viscous rotation: |q| has exceeded the creep rate since the slide began, so the
    /// next downward crossing of q_ε is a creep stop.
    pub(crate) rotation_armed: bool,
}

/// Everything evaluated at one state.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Eval {
    depth_m: f64,
    forces: SoilForces,
    pipe_torque: f64,
    plate_normal_n: f64,
    loads: Loads,
    bal: Balance,
    /// Deflection rate q, rad/s (the state's, or the quasi-static rate).
    q_rad_s: f64,
}

/// Precomputed, immutable model context shared by the RHS and root closures.
pub(crate) struct Model<'a> {
    pub(crate) spec: &'a StageSpec,
    inertia: ReducedInertia,
    alpha: f64,
    /// F cos α, N.
    drive_force: f64,
    /// F sin α, N: the zero-offset channel constraint force.
    normal_force: f64,
    /// Plate coefficients of the force laws.
    plate: PlateCoefficients,
    /// The quasi-static (inertia-free) rotation model is in force.
    pub(crate) quasi_static: bool,
    /// Soil coefficients per epoch and layer (one allocation per stage, none per step).
    soils: Vec<Vec<SoilCoefficients>>,
    /// The last evaluation by the root function or a sample, keyed by the hybrid state and the
    /// bits of the continuous state: after an accepted step the root function and the summary
    /// sample evaluate the same end point. (The RHS does not fill it: copying an [`Eval`] out of
    /// every RHS call costs more than the two evaluations per step it would save.)
    cache: EvalCache,
    /// The soil-scaling factors of the last passive stress seen: up to five `powf` per
    /// evaluation otherwise, and the stress is constant while the translation is stuck.
    scales: Cell<Option<DepthScales>>,
}

/// A one-entry memo of [`Model::eval`].
pub(crate) struct EvalCache {
    hybrid: Cell<Option<Hybrid>>,
    key: Cell<[u64; NSTATES]>,
    eval: Cell<Option<Eval>>,
}

impl EvalCache {
    fn new() -> Self {
        Self {
            hybrid: Cell::new(None),
            key: Cell::new([0; NSTATES]),
            eval: Cell::new(None),
        }
    }

    #[inline]
    fn bits(y: &[f64; NSTATES]) -> [u64; NSTATES] {
        std::array::from_fn(|i| y[i].to_bits())
    }

    /// Whether `key` holds the bits of `y`: an OR of XORs, branch-free and inlined (an array
    /// `==` compiles to a call of the C library's `bcmp`, 2-3 % of a planner's run).
    #[inline]
    fn same_bits(key: &[u64; NSTATES], y: &[f64; NSTATES]) -> bool {
        key.iter()
            .zip(y)
            .fold(0u64, |acc, (k, v)| acc | (k ^ v.to_bits()))
            == 0
    }

    #[inline]
    fn get(&self, hy: &Hybrid, y: &[f64; NSTATES]) -> Option<Eval> {
        if self.hybrid.get() == Some(*hy) && Self::same_bits(&self.key.get(), y) {
            self.eval.get()
        } else {
            None
        }
    }

    #[inline]
    fn put(&self, hy: &Hybrid, y: &[f64; NSTATES], e: Eval) {
        self.hybrid.set(Some(*hy));
        self.key.set(Self::bits(y));
        self.eval.set(Some(e));
    }
}

impl<'a> Model<'a> {
    pub(crate) fn new(spec: &'a StageSpec) -> Self {
        let alpha = spec.plate.guiding_angle_rad;
        Self {
            spec,
            inertia: ReducedInertia::new(&spec.constants, alpha),
            alpha,
            drive_force: spec.propulsion_n * alpha.cos(),
            normal_force: spec.propulsion_n * alpha.sin(),
            plate: PlateCoefficients::new(&spec.constants, &spec.plate),
            quasi_static: spec.constants.rotation_model == RotationModel::QuasiStatic,
            soils: (0..=spec.seabed.changes.len())
                .map(|epoch| {
                    spec.seabed
                        .layers_at(epoch)
                        .iter()
                        .map(|l| SoilCoefficients::new(&l.soil))
                        .collect()
                })
                .collect(),
            cache: EvalCache::new(),
            scales: Cell::new(None),
        }
    }

    /// The soil-scaling factors at passive stress `sigma_pa`, memoised on its bits.
    #[inline]
    fn scales(&self, sigma_pa: f64) -> DepthScales {
        match self.scales.get() {
            Some(s) if s.sigma_pa.to_bits() == sigma_pa.to_bits() => s,
            _ => {
                let s = DepthScales::new(&self.spec.constants, sigma_pa);
                self.scales.set(Some(s));
                s
            }
        }
    }

    /// [`Self::eval`], memoised on the last state evaluated.
    #[inline]
    pub(crate) fn eval_cached(&self, hy: &Hybrid, y: &[f64; NSTATES]) -> Eval {
        if let Some(e) = self.cache.get(hy, y) {
            return e;
        }
        let e = self.eval(hy, y);
        self.cache.put(hy, y, e);
        e
    }

    #[inline]
    pub(crate) fn layers(&self, hy: &Hybrid) -> &'a [Layer] {
        self.spec.seabed.layers_at(hy.epoch)
    }

    #[inline]
    pub(crate) fn depth(&self, xi: f64, zeta: f64) -> f64 {
        self.raw_depth(xi, zeta).max(0.0)
    }

    /// H0 + g_ξ ξ + g_ζ ζ, negative once G is above the seabed.
    #[inline]
    pub(crate) fn raw_depth(&self, xi: f64, zeta: f64) -> f64 {
        let [gx, gz] = self.spec.depth_gradient;
        self.spec.initial_depth_m + gx * xi + gz * zeta
    }

    #[inline]
    pub(crate) fn eval(&self, hy: &Hybrid, y: &[f64; NSTATES]) -> Eval {
        self.eval_inline(hy, y)
    }

    /// [`Self::eval`], forced inline: in the right-hand side, which reads three of its values,
    /// the rest is not stored.
    #[inline(always)]
    fn eval_inline(&self, hy: &Hybrid, y: &[f64; NSTATES]) -> Eval {
        let c = &self.spec.constants;
        let depth = self.depth(y[0], y[1]);
        let soil = &self.soils[hy.epoch][hy.layer];
        let scales = self.scales(soil.passive_stress_pa(depth));
        let forces = SoilForces::from_scales(soil, c, &self.plate, depth, &scales, y[2], y[4]);
        let pipe = pipe_torque_scaled_n_m(c, &self.spec.plate, scales.pipe, y[2], y[4]);
        let stuck = hy.modes.translation == DofMode::Stuck;
        let capacity = |normal: f64| {
            rotation_capacity_from_drive_n_m(&forces, c, self.drive_force, normal, stuck)
        };
        let mut loads = Loads {
            drive_force_n: self.drive_force,
            drive_torque_n_m: drive_torque_n_m(c, self.spec.propulsion_n, pipe),
            translation_capacity_n: forces.translation_capacity_n(),
            rotation_capacity_n_m: capacity(forces.p1_n),
            rotation_viscosity_n_m_s_rad: if c.rotation_viscosity_n_m_s_rad > 0.0 {
                c.rotation_viscosity_n_m_s_rad * scales.viscosity
            } else {
                0.0
            },
        };
        // The deflection rate: the state's q, or in the quasi-static rotation model the rate
        // at which the viscous resistance balances the drive (two fixed-point passes, since
        // the mobilised reaction depends on q through λ).
        let sliding_qs = self.quasi_static && hy.modes.rotation != DofMode::Stuck;
        let mut q = y[5];
        let winkler = winkler_area_modulus_n_m(c, &self.spec.plate, scales.winkler);
        // (A pass that only feeds the next one needs the capacity, not the balance.)
        let mut out = self.balance_at(
            hy,
            &forces,
            winkler,
            &mut loads,
            y,
            q,
            &capacity,
            !sliding_qs,
        );
        if sliding_qs {
            let sigma = hy.modes.rotation.sign();
            for pass in 0..2 {
                q = (out.1.drive_torque_n_m - sigma * out.1.rotation_capacity_n_m)
                    / loads.rotation_viscosity_n_m_s_rad;
                out = self.balance_at(hy, &forces, winkler, &mut loads, y, q, &capacity, pass == 1);
            }
        }
        let (plate_normal, loads, bal) = out;
        Eval {
            depth_m: depth,
            forces,
            pipe_torque: pipe,
            plate_normal_n: plate_normal,
            loads,
            bal,
            q_rad_s: q,
        }
    }

    /// The plate-normal load, the loads and the balance at deflection rate `q`; `winkler` is
    /// the mobilised reaction's k_s r^nks A at this depth, N/m. Without `with_balance` the
    /// balance returned is zero (the plate-normal load and the loads are computed all the same).
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn balance_at(
        &self,
        hy: &Hybrid,
        forces: &SoilForces,
        winkler: f64,
        loads: &mut Loads,
        y: &[f64; NSTATES],
        q: f64,
        capacity: &impl Fn(f64) -> f64,
        with_balance: bool,
    ) -> (f64, Loads, Balance) {
        let c = &self.spec.constants;
        let sd = y[3];
        match c.plate_reaction {
            PlateReaction::Rankine => {
                loads.rotation_capacity_n_m = capacity(forces.p1_n);
                (
                    forces.p1_n,
                    *loads,
                    self.balance_if(hy, loads, sd, q, with_balance),
                )
            }
            PlateReaction::Mobilised => {
                // λ from the plate-normal projection of Eq. (21):
                // λ = F sin α + m (q Ṡ − c1 q² + c2 q̇). The q̇ term needs the balance, so it
                // is added in one correction pass (exact when c2 = 0).
                let ReducedInertia { m, c1, c2, .. } = self.inertia;
                let lambda0 = self.normal_force + m * (q * sd - c1 * q * q);
                let mut normal = mobilised_reaction_from_modulus(forces, c, winkler, lambda0, y[4]);
                loads.rotation_capacity_n_m = capacity(normal);
                let mut bal = self.balance_if(hy, loads, sd, q, with_balance || c2 != 0.0);
                if c2 != 0.0 {
                    let lambda1 = lambda0 + m * c2 * bal.q_dot;
                    normal = mobilised_reaction_from_modulus(forces, c, winkler, lambda1, y[4]);
                    loads.rotation_capacity_n_m = capacity(normal);
                    bal = self.balance_if(hy, loads, sd, q, with_balance);
                }
                (normal, *loads, bal)
            }
        }
    }

    /// The balance at `s_dot`, `q`, or zero without `with`.
    #[inline(always)]
    fn balance_if(&self, hy: &Hybrid, loads: &Loads, s_dot: f64, q: f64, with: bool) -> Balance {
        if with {
            balance(&self.inertia, hy.modes, loads, s_dot, q)
        } else {
            Balance::default()
        }
    }

    /// The torque a stuck rotation must exceed to start: T_cap, plus c_q q_ε with viscous
    /// rotation (its quasi-static creep rate must exceed q_ε).
    #[inline]
    pub(crate) fn rotation_start_threshold(&self, e: &Eval) -> f64 {
        e.loads.rotation_capacity_n_m
            + e.loads.rotation_viscosity_n_m_s_rad * self.spec.constants.creep_rate_rad_s
    }

    #[inline]
    pub(crate) fn viscous_rotation(&self) -> bool {
        self.spec.constants.rotation_viscosity_n_m_s_rad > 0.0
    }

    #[inline]
    pub(crate) fn rhs(&self, hy: &Hybrid, y: &[f64; NSTATES], dy: &mut [f64; NSTATES]) {
        let e = self.eval_inline(hy, y);
        self.rhs_from(&e, y, dy);
    }

    /// [`Self::rhs`], leaving its evaluation in the memo of [`Self::eval_cached`]: for the
    /// stepper's last stage, which is the step's end, where the root functions and the summary
    /// sample evaluate next, and for the state after an event, where the sample does. (Every
    /// other stage's evaluation is not kept: the copy would cost more than it saves.)
    #[inline]
    pub(crate) fn rhs_memo(&self, hy: &Hybrid, y: &[f64; NSTATES], dy: &mut [f64; NSTATES]) {
        let e = self.eval(hy, y);
        self.cache.put(hy, y, e);
        self.rhs_from(&e, y, dy);
    }

    /// [`Self::rhs_rotation`], memoised as [`Self::rhs_memo`] is.
    #[inline]
    pub(crate) fn rhs_rotation_memo(
        &self,
        hy: &Hybrid,
        y: &[f64; NSTATES],
        dy: &mut [f64; NSTATES],
    ) {
        let e = self.eval(hy, y);
        self.cache.put(hy, y, e);
        dy[4] = e.q_rad_s;
        dy[5] = if self.quasi_static { 0.0 } else { e.bal.q_dot };
    }

    /// The right-hand side from the evaluation `e` at `y`.
    #[inline(always)]
    fn rhs_from(&self, e: &Eval, y: &[f64; NSTATES], dy: &mut [f64; NSTATES]) {
        let beta = self.alpha + y[4];
        let (sb, cb) = beta.sin_cos();
        dy[0] = y[3] * cb;
        dy[1] = y[3] * sb;
        dy[2] = y[3];
        dy[3] = e.bal.s_ddot;
        dy[4] = e.q_rad_s;
        dy[5] = if self.quasi_static { 0.0 } else { e.bal.q_dot };
    }

    /// θ̇ and q̇ of [`Self::rhs`], for the reduced phase (the translation at rest); the other
    /// components of `dy` are left as they were.
    #[inline]
    pub(crate) fn rhs_rotation(&self, hy: &Hybrid, y: &[f64; NSTATES], dy: &mut [f64; NSTATES]) {
        let e = self.eval_inline(hy, y);
        dy[4] = e.q_rad_s;
        dy[5] = if self.quasi_static { 0.0 } else { e.bal.q_dot };
    }

    #[inline]
    pub(crate) fn roots(&self, hy: &Hybrid, y: &[f64; NSTATES], g: &mut [f64; NROOTS]) {
        self.roots_some(hy, y, g, &[true; NROOTS]);
    }

    /// The root functions `need` names, at `y`; the others in `g` are left as they were.
    ///
    /// While a crossing is located, only the roots that changed sign over the step (or reached
    /// zero) are needed: a root that kept a strict sign is not evaluated, so a stuck DOF's force
    /// balance is skipped while the other DOF's stop is located.
    #[inline]
    pub(crate) fn roots_some(
        &self,
        hy: &Hybrid,
        y: &[f64; NSTATES],
        g: &mut [f64; NROOTS],
        need: &[bool; NROOTS],
    ) {
        // Sliding DOFs cross zero on a state component: the force balance is needed only for
        // a stuck DOF (break-out) or the quasi-static rate.
        let t_stuck = hy.modes.translation == DofMode::Stuck;
        let r_stuck = hy.modes.rotation == DofMode::Stuck;
        let balance_needed = (need[0] && t_stuck) || (need[1] && (r_stuck || self.quasi_static));
        let e = balance_needed.then(|| self.eval_cached(hy, y));
        if need[0] {
            g[0] = self.root_translation(hy, y, &e);
        }
        if need[1] {
            g[1] = self.root_rotation(hy, y, &e);
        }
        if need[2] || need[3] {
            let depth = match &e {
                Some(e) => e.depth_m,
                None => self.depth(y[0], y[1]),
            };
            let layers = self.layers(hy);
            if need[2] {
                g[2] = if hy.layer > 0 {
                    depth - layers[hy.layer].top_depth_m
                } else {
                    1.0
                };
            }
            if need[3] {
                g[3] = match layers.get(hy.layer + 1) {
                    Some(next) => next.top_depth_m - depth,
                    None => 1.0,
                };
            }
        }
        // leaving the model's validity: G reaches the seabed from below, or |θ| a right angle
        if need[4] {
            g[4] = self.raw_depth(y[0], y[1]);
        }
        if need[5] {
            g[5] = MAX_DEFLECTION_RAD - y[4].abs();
        }
    }

    /// Root g0: a sliding translation's rate, or a stuck one's |reaction| − capacity (`e` is
    /// the evaluation at `y` when the translation is stuck).
    #[inline]
    fn root_translation(&self, hy: &Hybrid, y: &[f64; NSTATES], e: &Option<Eval>) -> f64 {
        match (hy.modes.translation, e) {
            (DofMode::Stuck, Some(e)) => {
                e.bal.translation_resistance_n.abs() - e.loads.translation_capacity_n
            }
            _ => y[3],
        }
    }

    /// Root g1: a sliding rotation's rate (less q_ε with viscous or quasi-static rotation),
    /// or a stuck one's |reaction| − start threshold.
    #[inline]
    fn root_rotation(&self, hy: &Hybrid, y: &[f64; NSTATES], e: &Option<Eval>) -> f64 {
        match (hy.modes.rotation, e) {
            (DofMode::Stuck, Some(e)) => {
                e.bal.rotation_resistance_n_m.abs() - self.rotation_start_threshold(e)
            }
            (mode, Some(e)) if self.quasi_static => {
                mode.sign() * e.q_rad_s - self.spec.constants.creep_rate_rad_s
            }
            (mode, _) if self.viscous_rotation() => {
                mode.sign() * y[5] - self.spec.constants.creep_rate_rad_s
            }
            _ => y[5],
        }
    }

    /// The tracked quantities of the summary's maxima ([`super::peaks::quantities`] of
    /// [`Self::sample`]) at `y`, bit for bit, without the loads and the balance that a sample
    /// carries (they are needed only for the quasi-static rate).
    #[inline]
    pub(crate) fn quantities(&self, hy: &Hybrid, y: &[f64; NSTATES]) -> [f64; NQ] {
        let (forces, pipe, q) = if self.quasi_static_rate(hy) {
            let e = self.eval_cached(hy, y);
            (e.forces, e.pipe_torque, e.q_rad_s)
        } else {
            let (forces, scales) = self.forces(hy, y);
            let pipe = pipe_torque_scaled_n_m(
                &self.spec.constants,
                &self.spec.plate,
                scales.pipe,
                y[2],
                y[4],
            );
            (forces, pipe, y[5])
        };
        let beta = self.alpha + y[4];
        [
            (y[3] * beta.cos()).abs(),
            (y[3] * beta.sin()).abs(),
            q.abs(),
            forces.p1_n.abs(),
            forces.p2_n.abs(),
            forces.p3_n.abs(),
            forces.p4_n.abs(),
            forces.p5_n.abs(),
            pipe.abs(),
        ]
    }

    /// Tracked quantity `j` of [`Self::quantities`] alone, bit for bit: what a search for its
    /// maximum evaluates (the velocities need no soil force, the forces no balance).
    #[inline]
    pub(crate) fn quantity(&self, hy: &Hybrid, y: &[f64; NSTATES], j: usize) -> f64 {
        match j {
            0 => (y[3] * (self.alpha + y[4]).cos()).abs(),
            1 => (y[3] * (self.alpha + y[4]).sin()).abs(),
            2 if self.quasi_static_rate(hy) => self.eval_cached(hy, y).q_rad_s.abs(),
            2 => y[5].abs(),
            3..=7 => {
                let f = self.forces_for(hy, y, j).0;
                [f.p1_n, f.p2_n, f.p3_n, f.p4_n, f.p5_n][j - 3].abs()
            }
            _ => {
                let scales = self.forces_for(hy, y, j).1;
                let c = &self.spec.constants;
                pipe_torque_scaled_n_m(c, &self.spec.plate, scales.pipe, y[2], y[4]).abs()
            }
        }
    }

    /// [`Self::forces`] for quantity `j` alone: unless the depth's scaling factors are
    /// memoised, only the one factor quantity `j` scales with is computed (P1-P3 need none,
    /// P4 r^n4, P5 r^n5, the pipe torque r^nM: one `powf` instead of four in general), and the
    /// other forces and factors are not valid.
    #[inline(always)]
    fn forces_for(&self, hy: &Hybrid, y: &[f64; NSTATES], j: usize) -> (SoilForces, DepthScales) {
        let c = &self.spec.constants;
        let depth = self.depth(y[0], y[1]);
        let soil = &self.soils[hy.epoch][hy.layer];
        let sigma_pa = soil.passive_stress_pa(depth);
        let scales = match self.scales.get() {
            Some(s) if s.sigma_pa.to_bits() == sigma_pa.to_bits() => s,
            _ => {
                // DepthScales::new's r and factors, the one needed only
                let r = sigma_pa / SIGMA_REF_PA;
                let one = |n: f64| pow_scale(r, n);
                let nan = f64::NAN;
                DepthScales {
                    sigma_pa,
                    r,
                    p4: if j == 6 { one(c.n4) } else { nan },
                    p5: if j == 7 { one(c.n5) } else { nan },
                    pipe: if j == 8 { one(c.n_m) } else { nan },
                    viscosity: nan,
                    winkler: nan,
                }
            }
        };
        let forces = SoilForces::from_scales(soil, c, &self.plate, depth, &scales, y[2], y[4]);
        (forces, scales)
    }

    /// The state components [`Self::quantity`] reads for quantity `j`: ζ̇ and ξ̇ need Ṡ and
    /// θ; q needs q, or everything for the quasi-static rate; the forces and the pipe torque
    /// need the depth (ξ, ζ), S and θ.
    #[inline]
    pub(crate) fn quantity_reads(&self, hy: &Hybrid, j: usize) -> [bool; NSTATES] {
        match j {
            0 | 1 => [false, false, false, true, true, false],
            2 if self.quasi_static_rate(hy) => [true; NSTATES],
            2 => [false, false, false, false, false, true],
            _ => [true, true, true, false, true, false],
        }
    }

    /// The deflection rate is the quasi-static one (not the state's q): a sliding rotation in
    /// the quasi-static model.
    #[inline]
    fn quasi_static_rate(&self, hy: &Hybrid) -> bool {
        self.quasi_static && hy.modes.rotation != DofMode::Stuck
    }

    /// The soil forces at `y` and the depth's scaling factors, as [`Self::eval`] computes them.
    #[inline(always)]
    fn forces(&self, hy: &Hybrid, y: &[f64; NSTATES]) -> (SoilForces, DepthScales) {
        let c = &self.spec.constants;
        let depth = self.depth(y[0], y[1]);
        let soil = &self.soils[hy.epoch][hy.layer];
        let scales = self.scales(soil.passive_stress_pa(depth));
        let forces = SoilForces::from_scales(soil, c, &self.plate, depth, &scales, y[2], y[4]);
        (forces, scales)
    }

    pub(crate) fn sample(
        &self,
        hy: &Hybrid,
        t: f64,
        y: &[f64; NSTATES],
        kind: SampleKind,
    ) -> Sample {
        let e = self.eval_cached(hy, y);
        let beta = self.alpha + y[4];
        Sample {
            t_s: t,
            state: State {
                q_rad_s: e.q_rad_s,
                ..State::from_slice(y)
            },
            depth_m: e.depth_m,
            forces: e.forces,
            pipe_torque_n_m: e.pipe_torque,
            drive_torque_n_m: e.loads.drive_torque_n_m,
            resistance_n: e.bal.translation_resistance_n,
            resisting_torque_n_m: e.bal.rotation_resistance_n_m,
            translation_capacity_n: e.loads.translation_capacity_n,
            rotation_capacity_n_m: e.loads.rotation_capacity_n_m,
            plate_normal_n: e.plate_normal_n,
            v_xi_m_s: y[3] * beta.cos(),
            v_zeta_m_s: y[3] * beta.sin(),
            modes: hy.modes,
            layer: hy.layer,
            kind,
        }
    }

    /// Decides the stuck DOFs in turn until neither changes (docs/model.md §7). Returns the starts.
    ///
    /// `crossed[k]`: DOF k's start function (g0 or g1, |reaction| − threshold) was located
    /// crossing zero upward here, so DOF k starts if its reaction reaches the threshold, not
    /// only if it exceeds it. The root finder may land where the function is exactly 0; a
    /// strict test would then leave the DOF stuck, and the next step, whose lower bracket is
    /// that 0, could not see the crossing again (0 · g > 0 is no sign change): the start
    /// would be lost for the rest of the stage.
    pub(crate) fn decide(
        &self,
        hy: &mut Hybrid,
        y: &[f64; NSTATES],
        crossed: [bool; 2],
    ) -> [Option<EventKind>; 2] {
        let exceeds = |req: f64, threshold: f64, crossed: bool| {
            req.abs() > threshold || (crossed && req.abs() >= threshold)
        };
        let mut started = [None, None];
        for _pass in 0..3 {
            let mut changed = false;
            if hy.modes.translation == DofMode::Stuck {
                let e = self.eval_cached(hy, y);
                let req = e.bal.translation_resistance_n;
                if exceeds(req, e.loads.translation_capacity_n, crossed[0]) {
                    let mode = DofMode::sliding_towards(req);
                    hy.modes.translation = mode;
                    started[0] = Some(EventKind::TranslationStart(mode));
                    changed = true;
                }
            }
            if hy.modes.rotation == DofMode::Stuck {
                let e = self.eval_cached(hy, y);
                let req = e.bal.rotation_resistance_n_m;
                if exceeds(req, self.rotation_start_threshold(&e), crossed[1]) {
                    let mode = DofMode::sliding_towards(req);
                    hy.modes.rotation = mode;
                    // the quasi-static rate starts above q_ε: the creep stop is armed at once
                    hy.rotation_armed = self.quasi_static;
                    started[1] = Some(EventKind::RotationStart(mode));
                    changed = true;
                }
            }
            if !changed {
                break;
            }
        }
        started
    }
}

#[cfg(test)]
mod tests {
    /// The memo's key test is the bitwise equality of the states: ±0 and NaN payloads differ.
    #[test]
    fn the_memo_key_is_the_states_bits() {
        let y = [0.1, -2.5, 0.0, 1e-300, f64::NAN, 7.0];
        let key = super::EvalCache::bits(&y);
        assert!(super::EvalCache::same_bits(&key, &y));
        for i in 0..y.len() {
            for other in [
                -0.0,
                0.0,
                f64::NAN,
                -f64::NAN,
                f64::from_bits(y[i].to_bits() ^ 1),
            ] {
                let mut z = y;
                z[i] = other;
                let equal = z[i].to_bits() == y[i].to_bits();
                assert_eq!(super::EvalCache::same_bits(&key, &z), equal, "{i} {other}");
            }
        }
    }

    use super::*;

    /// The root functions as first written: every component from [`Model::eval`] on a fresh
    /// model (empty memos).
    fn roots_reference(model: &Model<'_>, hy: &Hybrid, y: &[f64; NSTATES]) -> [f64; NROOTS] {
        let model = &Model::new(model.spec);
        let e = model.eval(hy, y);
        let g0 = match hy.modes.translation {
            DofMode::Stuck => e.bal.translation_resistance_n.abs() - e.loads.translation_capacity_n,
            _ => y[3],
        };
        let g1 = match hy.modes.rotation {
            DofMode::Stuck => {
                e.bal.rotation_resistance_n_m.abs() - model.rotation_start_threshold(&e)
            }
            mode if model.quasi_static => {
                mode.sign() * e.q_rad_s - model.spec.constants.creep_rate_rad_s
            }
            mode if model.viscous_rotation() => {
                mode.sign() * y[5] - model.spec.constants.creep_rate_rad_s
            }
            _ => y[5],
        };
        let layers = model.layers(hy);
        let g2 = if hy.layer > 0 {
            e.depth_m - layers[hy.layer].top_depth_m
        } else {
            1.0
        };
        let g3 = layers
            .get(hy.layer + 1)
            .map_or(1.0, |next| next.top_depth_m - e.depth_m);
        let [gx, gz] = model.spec.depth_gradient;
        let g4 = model.spec.initial_depth_m + gx * y[0] + gz * y[1];
        [g0, g1, g2, g3, g4, MAX_DEFLECTION_RAD - y[4].abs()]
    }

    /// The closures of [`crate::stage::testing::closures`] but the uniform geology change.
    fn specs() -> Vec<StageSpec> {
        crate::stage::testing::closures_except(&["geology change"])
            .into_iter()
            .map(|(_, spec)| spec)
            .collect()
    }

    /// The memoised, lazily evaluated root functions, and the maxima's quantities, agree bit
    /// for bit with fresh evaluations, in every mode pair and layer, whatever was evaluated
    /// (and cached) before.
    #[test]
    fn memoised_roots_match_fresh_evaluations() {
        let modes = [DofMode::Stuck, DofMode::Forward, DofMode::Backward];
        let next = |m: DofMode| match m {
            DofMode::Stuck => DofMode::Forward,
            DofMode::Forward => DofMode::Backward,
            DofMode::Backward => DofMode::Stuck,
        };
        let states = [
            [0.0; NSTATES],
            [0.05, 0.03, 0.06, 0.4, 0.05, 0.2],
            [0.14, 0.08, 0.16, 0.0, 0.19, -0.1],
        ];
        let mut checked = 0;
        for spec in specs() {
            spec.validate().unwrap();
            let model = Model::new(&spec);
            for epoch in 0..=spec.seabed.changes.len() {
                for layer in 0..spec.seabed.layers_at(epoch).len() {
                    for &translation in &modes {
                        for &rotation in &modes {
                            let hy = Hybrid {
                                modes: Modes {
                                    translation,
                                    rotation,
                                },
                                epoch,
                                layer,
                                rotation_armed: false,
                            };
                            for y in &states {
                                // poison the cache at the same state with another mode pair,
                                // and the depth-scale memo with another depth
                                let other = Hybrid {
                                    modes: Modes {
                                        translation: next(translation),
                                        rotation,
                                    },
                                    ..hy
                                };
                                let _ = model.eval_cached(&other, y);
                                let _ = model.eval(&hy, &[1.0, 2.0, 0.1, 0.0, 0.0, 0.0]);
                                let mut g = [0.0; NROOTS];
                                model.roots(&hy, y, &mut g);
                                let want = roots_reference(&model, &hy, y);
                                assert_eq!(
                                    g.map(f64::to_bits),
                                    want.map(f64::to_bits),
                                    "{hy:?} at {y:?}: {g:?} vs {want:?}"
                                );
                                // any subset: the named roots as fresh, the others untouched
                                for m in 0u32..(1 << NROOTS) {
                                    let need = std::array::from_fn(|k| m & (1 << k) != 0);
                                    let _ = model.eval_cached(&other, y);
                                    let mut g = [f64::NAN; NROOTS];
                                    model.roots_some(&hy, y, &mut g, &need);
                                    for k in 0..NROOTS {
                                        if need[k] {
                                            assert_eq!(
                                                g[k].to_bits(),
                                                want[k].to_bits(),
                                                "{hy:?} {m:b}"
                                            );
                                        } else {
                                            assert!(g[k].is_nan());
                                        }
                                    }
                                }
                                let s = model.sample(&hy, 0.0, y, SampleKind::Step);
                                // the maxima's quantities, all at once and one at a time, on a
                                // fresh model (empty memos) and on this one, as the sample's
                                let want = crate::stage::peaks::quantities(&s).map(f64::to_bits);
                                let fresh = Model::new(&spec);
                                assert_eq!(fresh.quantities(&hy, y).map(f64::to_bits), want);
                                assert_eq!(model.quantities(&hy, y).map(f64::to_bits), want);
                                for (j, w) in want.iter().enumerate() {
                                    let fresh = Model::new(&spec);
                                    assert_eq!(fresh.quantity(&hy, y, j).to_bits(), *w, "{j}");
                                    let _ = model.eval(&hy, &[1.0, 2.0, 0.1, 0.0, 0.0, 0.0]);
                                    assert_eq!(model.quantity(&hy, y, j).to_bits(), *w, "{j}");
                                    // only the components it says it reads
                                    let need = model.quantity_reads(&hy, j);
                                    let masked =
                                        std::array::from_fn(
                                            |i| {
                                                if need[i] {
                                                    y[i]
                                                } else {
                                                    f64::NAN
                                                }
                                            },
                                        );
                                    let fresh = Model::new(&spec);
                                    assert_eq!(fresh.quantity(&hy, &masked, j).to_bits(), *w);
                                }
                                let e = Model::new(&spec).eval(&hy, y);
                                assert_eq!(s.forces, e.forces);
                                assert_eq!(
                                    s.resistance_n.to_bits(),
                                    e.bal.translation_resistance_n.to_bits()
                                );
                                assert_eq!(s.plate_normal_n.to_bits(), e.plate_normal_n.to_bits());
                                checked += 1;
                            }
                        }
                    }
                }
            }
        }
        assert_eq!(checked, 3 * 9 * (1 + 2 + 1 + 1 + (2 + 1)));
    }
}
