//! A Kalman filter on a multi-mode beam model (beyond the paper), for plants
//! whose higher bending modes the foot strain gauge sees.
//!
//! The gauge measures the root curvature v″(0), in which the second and
//! third bending modes weigh several times more than in the tip deflection.
//! Fed to the one-mode design model (or to the one-mode observer), that
//! content is taken for first-mode motion, and the MPC's corrections excite
//! the higher modes further (spill-over). This observer estimates
//! [y_S, q_1..q_3, ẏ_S, q̇_1..q̇_3, d] with the truth plant's three-function
//! Ritz model (`rf_model::truth`) at the measured κ, measures y_S and the
//! gauge v″(0)/φ₁″(0), and hands the MPC only the first mode: the
//! coordinate of the lowest clamped-carriage mode, scaled to the tip
//! deflection v_1 of the one-mode model. The higher modes are left to the
//! material damping (as in the paper's Fig. 8 discussion).
//!
//! # Memory and work
//! The discretised models (exact ZOH) and the first-mode projections are
//! precomputed at construction on a grid of [`KAPPA_GRID`] values of κ and
//! interpolated linearly; a cycle allocates nothing.
//!
//! New design parameters (an online estimate of m_K, E or T_1y) are taken
//! lazily: [`ModalKalmanObserver::set_params`] only records them, and a grid
//! point is rebuilt for them when a cycle first needs it (the two around the
//! cage's κ). A cycle that takes an estimate thus rebuilds two grid points,
//! not all of them; every grid point is a function of the parameters alone,
//! so the estimates are bit for bit those of rebuilding the whole grid at
//! once ([`ModalKalmanObserver::prepare_all`], e.g. off the real-time
//! thread).

use crate::controller::StateMeasurement;
use crate::error::ControlError;
use crate::observer::{check_settings, DelayedKalman, HorizontalFilter, VerticalKalman};
use crate::settings::KalmanTuning;
use nalgebra::{SMatrix, SVector, Vector2};
use rf_model::discretize::exp_and_integral;
use rf_model::sensors::Measurement;
use rf_model::truth::{TruthConfig, TruthPlant};
use rf_model::Params;

/// Ritz functions of the observer's beam model.
pub const OBS_MODES: usize = 3;
/// Grid points of κ in \[0, 1\] for the precomputed models.
pub const KAPPA_GRID: usize = 51;

const NP: usize = 2 + 2 * OBS_MODES; // physical states
const NZ: usize = NP + 1; // + input disturbance

type Z = SVector<f64, NZ>;
type PZ = SMatrix<f64, NZ, NZ>;

#[derive(Debug, Clone, Copy)]
struct GridModel {
    f: PZ,
    g: Z,
    /// v_1 = r · q (first-mode tip deflection of the one-mode model).
    r: SVector<f64, OBS_MODES>,
}

type M3 = SMatrix<f64, OBS_MODES, OBS_MODES>;

/// The beam rows q̈ = −M⁻¹(M_qy ÿ_S + D q̇ + K q) at one κ, independent of
/// the drive lag (kept for recomputing the models for another T_1y in place).
#[derive(Debug, Clone, Copy)]
struct BeamRows {
    mi_my: SVector<f64, OBS_MODES>,
    mi_k: M3,
    mi_d: M3,
}

/// The discretised model (exact ZOH) of the physical states with the
/// carriage lag (9) T_1y, extended by the input disturbance.
fn discretise(beam: &BeamRows, T_1y: f64, ts: f64) -> (PZ, Z) {
    let n = OBS_MODES;
    let mut a = SMatrix::<f64, NP, NP>::zeros();
    let mut b = SVector::<f64, NP>::zeros();
    a[(0, n + 1)] = 1.0;
    for i in 0..n {
        a[(1 + i, n + 2 + i)] = 1.0;
    }
    // ÿ_S = (u − ẏ_S)/T
    a[(n + 1, n + 1)] = -1.0 / T_1y;
    b[n + 1] = 1.0 / T_1y;
    for i in 0..n {
        for j in 0..n {
            a[(n + 2 + i, 1 + j)] = -beam.mi_k[(i, j)];
            a[(n + 2 + i, n + 2 + j)] = -beam.mi_d[(i, j)];
        }
        a[(n + 2 + i, n + 1)] = beam.mi_my[i] / T_1y;
        b[n + 2 + i] = -beam.mi_my[i] / T_1y;
    }
    let (e, gi) = exp_and_integral(&a, ts);
    let gd = gi * b;
    let mut f = PZ::identity();
    f.fixed_view_mut::<NP, NP>(0, 0).copy_from(&e);
    f.fixed_view_mut::<NP, 1>(0, NP).copy_from(&gd);
    let mut g = Z::zeros();
    g.fixed_rows_mut::<NP>(0).copy_from(&gd);
    (f, g)
}

/// The parameters a grid point was built for: (m_K \[kg\], E \[Pa\], T_1y \[s\]).
type Stamp = (f64, f64, f64);

/// The three-mode beam model of [`ModalKalmanObserver`]: z = \[y_S,
/// q_1..q_3, ẏ_S, q̇_1..q̇_3, d\], the models precomputed on the κ grid.
#[derive(Debug, Clone)]
pub struct ModalFilter {
    grid: Vec<GridModel>,
    /// The parameters each grid point's model and beam rows were built for
    /// (a point whose stamp differs from (`m_K_E`, `T_1y`) is stale).
    built: Vec<Stamp>,
    /// The lag-independent beam rows at each grid point.
    beams: Vec<BeamRows>,
    /// The beam matrices at each grid point, linear in (m_K, E).
    lin: Vec<BeamLinear>,
    /// The (m_K \[kg\], E \[Pa\]) at which `lin` is expanded.
    expanded_at: (f64, f64),
    /// The (m_K, E) the grid's models are for (built when first needed).
    m_K_E: (f64, f64),
    /// The Ritz functions at the tip.
    phi_l: V3,
    /// The carriage lag the grid's models are for \[s\].
    T_1y: f64,
    ts: f64,
    l: f64,
    h_gauge: SVector<f64, OBS_MODES>,
}

/// The multi-mode Kalman filter with delay compensation.
pub type ModalKalmanObserver = DelayedKalman<ModalFilter, NZ>;

type V3 = SVector<f64, OBS_MODES>;

/// The truth plant's beam matrices at one κ (mass M_qq, coupling M_qy,
/// stiffness K, damping D), all linear in m_K and E (eqs. 5-7 with N Ritz
/// functions): M_qq and M_qy in m_K, K in m_K (geometric stiffness) and E,
/// D = k_d K_el in E.
#[derive(Debug, Clone, Copy)]
struct Beam {
    m_qq: M3,
    m_qy: V3,
    k: M3,
    d: M3,
}

impl Beam {
    fn of(plant: &TruthPlant, kappa: f64) -> Result<Beam, ControlError> {
        let m = plant.matrices(kappa)?;
        Ok(Beam {
            m_qq: M3::from_fn(|i, j| m.m_qq[(i, j)]),
            m_qy: V3::from_fn(|i, _| m.m_qy[i]),
            k: M3::from_fn(|i, j| m.k[(i, j)]),
            d: M3::from_fn(|i, j| m.d[(i, j)]),
        })
    }

    fn axpy(&self, a: f64, other: &Beam) -> Beam {
        Beam {
            m_qq: self.m_qq + other.m_qq * a,
            m_qy: self.m_qy + other.m_qy * a,
            k: self.k + other.k * a,
            d: self.d + other.d * a,
        }
    }

    fn scaled(&self, a: f64) -> Beam {
        Beam {
            m_qq: self.m_qq * a,
            m_qy: self.m_qy * a,
            k: self.k * a,
            d: self.d * a,
        }
    }
}

/// The beam matrices at one κ as functions of (m_K, E): the value at the
/// design point and the slopes per kg and per Pa.
#[derive(Debug, Clone, Copy)]
struct BeamLinear {
    at: Beam,
    per_kg: Beam,
    per_pa: Beam,
}

impl BeamLinear {
    fn beam(&self, d_m: f64, d_e: f64) -> Beam {
        self.at.axpy(d_m, &self.per_kg).axpy(d_e, &self.per_pa)
    }
}

fn singular(what: &'static str) -> ControlError {
    ControlError::Model(rf_model::ModelError::Singular(what))
}

/// The observer's model at one κ from the beam matrices: the beam rows and
/// their discretisation with the carriage lag T_1y, and the projection on the
/// lowest clamped-carriage mode scaled to the one-mode tip deflection.
/// Fixed-size arithmetic: allocates nothing.
fn model_at(
    b: &Beam,
    phi_l: &V3,
    T_1y: f64,
    ts: f64,
) -> Result<(GridModel, BeamRows), ControlError> {
    let mqq_inv = b
        .m_qq
        .try_inverse()
        .ok_or_else(|| singular("beam mass matrix"))?;
    let beam = BeamRows {
        mi_my: mqq_inv * b.m_qy,
        mi_k: mqq_inv * b.k,
        mi_d: mqq_inv * b.d,
    };
    let (f, g) = discretise(&beam, T_1y, ts);
    // Lowest clamped-carriage mode ψ of (K, M_qq) by a Cholesky reduction.
    let chol = b
        .m_qq
        .cholesky()
        .ok_or_else(|| singular("beam mass matrix (Cholesky)"))?;
    let l_inv = chol
        .l()
        .try_inverse()
        .ok_or_else(|| singular("Cholesky factor"))?;
    let c = l_inv * b.k * l_inv.transpose();
    let eig = nalgebra::SymmetricEigen::new(c);
    let imin = (0..OBS_MODES)
        .min_by(|&i, &j| eig.eigenvalues[i].total_cmp(&eig.eigenvalues[j]))
        .unwrap_or(0);
    let psi: V3 = l_inv.transpose() * eig.eigenvectors.column(imin);
    let tip = psi.dot(phi_l);
    let m_psi = b.m_qq * psi;
    let norm = psi.dot(&m_psi);
    let r = m_psi * (tip / norm);
    Ok((GridModel { f, g, r }, beam))
}

impl ModalKalmanObserver {
    /// A filter for the design parameters `p` (its beam model is built with
    /// [`OBS_MODES`] Ritz functions), sampling time `ts`, measurement delay
    /// `delay` samples.
    pub fn new(
        p: Params,
        ts: f64,
        tuning: KalmanTuning,
        delay: usize,
    ) -> Result<Self, ControlError> {
        check_settings(&tuning, delay)?;
        let vertical = VerticalKalman::new(&p, ts, &tuning)?;
        let plant_for = |q: Params| {
            TruthPlant::new(
                q,
                TruthConfig {
                    modes: OBS_MODES,
                    ..TruthConfig::default()
                },
                0.0,
                0.0,
            )
        };
        // The beam matrices are linear in m_K and E: two more plants give the slopes.
        let (d_m, d_e) = (-0.5 * p.m_K, 0.1 * p.E);
        let plant = plant_for(p)?;
        let lighter = plant_for(p.with("m_K", p.m_K + d_m)?)?;
        let stiffer = plant_for(p.with("E", p.E + d_e)?)?;
        let phi_l_d = plant.basis().eval(0, p.l);
        let phi_l = V3::from_fn(|i, _| phi_l_d[i]);
        let mut lin = Vec::with_capacity(KAPPA_GRID);
        let mut grid = Vec::with_capacity(KAPPA_GRID);
        let mut beams = Vec::with_capacity(KAPPA_GRID);
        for j in 0..KAPPA_GRID {
            let kappa = j as f64 / (KAPPA_GRID - 1) as f64;
            let at = Beam::of(&plant, kappa)?;
            let slope = |b: Beam, d: f64| b.axpy(-1.0, &at).scaled(1.0 / d);
            lin.push(BeamLinear {
                at,
                per_kg: slope(Beam::of(&lighter, kappa)?, d_m),
                per_pa: slope(Beam::of(&stiffer, kappa)?, d_e),
            });
            let (g, b) = model_at(&at, &phi_l, p.T_1y, ts)?;
            grid.push(g);
            beams.push(b);
        }
        let c2 = plant.basis().eval(2, 0.0);
        let h_gauge = SVector::<f64, OBS_MODES>::from_fn(|i, _| c2[i] / c2[0]);
        let model = ModalFilter {
            grid,
            built: vec![(p.m_K, p.E, p.T_1y); KAPPA_GRID],
            beams,
            lin,
            expanded_at: (p.m_K, p.E),
            m_K_E: (p.m_K, p.E),
            phi_l,
            T_1y: p.T_1y,
            ts,
            l: p.l,
            h_gauge,
        };
        Ok(DelayedKalman::on(model, ts, tuning, delay, vertical))
    }

    /// Takes the models of `other` (built off the real-time thread for new
    /// design parameters, e.g. a payload in m_K) and keeps this filter's
    /// estimate; `other` gets the old models. Allocation-free: the grids
    /// change hands.
    pub fn swap_models(&mut self, other: &mut ModalKalmanObserver) {
        let (mine, theirs) = (&mut self.model, &mut other.model);
        std::mem::swap(&mut mine.grid, &mut theirs.grid);
        std::mem::swap(&mut mine.built, &mut theirs.built);
        std::mem::swap(&mut mine.beams, &mut theirs.beams);
        std::mem::swap(&mut mine.lin, &mut theirs.lin);
        std::mem::swap(&mut mine.expanded_at, &mut theirs.expanded_at);
        std::mem::swap(&mut mine.m_K_E, &mut theirs.m_K_E);
        std::mem::swap(&mut mine.phi_l, &mut theirs.phi_l);
        std::mem::swap(&mut mine.T_1y, &mut theirs.T_1y);
        std::mem::swap(&mut mine.h_gauge, &mut theirs.h_gauge);
        std::mem::swap(&mut mine.l, &mut theirs.l);
    }

    /// Takes the drive lags of `p` (T_1y for the beam models, T_1x for the
    /// vertical filter), e.g. online estimates; keeps the estimate. The grid
    /// points are re-discretised for a new T_1y when a cycle first needs
    /// them (see the module docs). Allocation-free.
    pub fn set_lags(&mut self, p: &Params) -> Result<(), ControlError> {
        self.set_vertical_lag(p)?;
        self.model.T_1y = p.T_1y;
        Ok(())
    }

    /// Takes the design parameters `p`: the cage mass m_K and Young's
    /// modulus E (e.g. online estimates) for the beam models, the drive lags
    /// as in [`ModalKalmanObserver::set_lags`]; keeps the estimate. A grid
    /// point is rebuilt for a new m_K or E from the matrices' linear
    /// expansion (a fixed-size inverse, eigenproblem and matrix exponential)
    /// when a cycle first needs it (a point that cannot be built, a singular
    /// mass matrix, which validated parameters do not give, is that cycle's
    /// error); the other parameters stay those the filter was built for.
    /// Allocation-free; on error nothing changes.
    pub fn set_params(&mut self, p: &Params) -> Result<(), ControlError> {
        self.set_vertical_lag(p)?;
        self.model.m_K_E = (p.m_K, p.E);
        self.model.T_1y = p.T_1y;
        Ok(())
    }

    /// Rebuilds every stale grid point now, as the cycles would when they
    /// reach it (the same models bit for bit), e.g. off the real-time thread
    /// before a swap. Allocation-free.
    pub fn prepare_all(&mut self) -> Result<(), ControlError> {
        (0..KAPPA_GRID).try_for_each(|j| self.model.build(j))
    }

    /// The grid points not yet rebuilt for the present parameters.
    pub fn stale_points(&self) -> usize {
        let m = &self.model;
        let now = m.stamp();
        m.built.iter().filter(|&&b| !same(b, now)).count()
    }
}

/// Whether two stamps hold the same values bit for bit (a parameter is
/// either the value a point was built for or a new one).
fn same(a: Stamp, b: Stamp) -> bool {
    (a.0.to_bits(), a.1.to_bits(), a.2.to_bits()) == (b.0.to_bits(), b.1.to_bits(), b.2.to_bits())
}

impl ModalFilter {
    fn stamp(&self) -> Stamp {
        (self.m_K_E.0, self.m_K_E.1, self.T_1y)
    }

    /// Brings grid point j up to the present parameters: the full model for
    /// a new m_K or E, the discretisation alone for a new T_1y.
    fn build(&mut self, j: usize) -> Result<(), ControlError> {
        let now = self.stamp();
        let was = self.built[j];
        if same(was, now) {
            return Ok(());
        }
        let (m_K, E, T_1y) = now;
        if same(was, (m_K, E, was.2)) {
            let g = &mut self.grid[j];
            (g.f, g.g) = discretise(&self.beams[j], T_1y, self.ts);
        } else {
            let (m0, e0) = self.expanded_at;
            let beam = self.lin[j].beam(m_K - m0, E - e0);
            (self.grid[j], self.beams[j]) = model_at(&beam, &self.phi_l, T_1y, self.ts)?;
        }
        self.built[j] = now;
        Ok(())
    }

    /// The model at the cage height `x_K` \[m\], interpolated between the
    /// two grid points around κ (rebuilt first if stale).
    #[inline]
    fn model(&mut self, x_K: f64) -> Result<GridModel, ControlError> {
        let s = (x_K / self.l).clamp(0.0, 1.0) * (KAPPA_GRID - 1) as f64;
        let j = (s.floor() as usize).min(KAPPA_GRID - 2);
        let w = s - j as f64;
        self.build(j)?;
        self.build(j + 1)?;
        let (a, b) = (&self.grid[j], &self.grid[j + 1]);
        Ok(GridModel {
            f: a.f * (1.0 - w) + b.f * w,
            g: a.g * (1.0 - w) + b.g * w,
            r: a.r * (1.0 - w) + b.r * w,
        })
    }
}

impl HorizontalFilter<NZ> for ModalFilter {
    #[inline]
    fn transition(&mut self, x_K: f64) -> Result<(PZ, Z), ControlError> {
        let m = self.model(x_K)?;
        Ok((m.f, m.g))
    }

    #[inline]
    fn process_noise(&self, t: &KalmanTuning, ts: f64) -> Z {
        let n = OBS_MODES;
        let mut q = Z::zeros();
        q[n + 1] = (t.q_y_S_ddot * ts).powi(2);
        q[n + 2] = (t.q_v_1_ddot * ts).powi(2);
        for i in 1..n {
            q[n + 2 + i] = (t.q_higher_modes * ts).powi(2);
        }
        q[NP] = t.q_d.powi(2) * ts;
        q
    }

    #[inline]
    fn start(&self, meas: &Measurement, t: &KalmanTuning) -> (Z, PZ) {
        let mut z = Z::zeros();
        z[0] = meas.y_S;
        z[1] = meas.v_1_gauge;
        let mut d = Z::repeat(1e-4);
        d[0] = t.r_y_S.powi(2);
        d[1] = t.r_v_1.powi(2);
        for i in 1..OBS_MODES {
            d[1 + i] = t.r_v_1.powi(2);
        }
        (z, PZ::from_diagonal(&d))
    }

    #[inline]
    fn measurement_rows(&self) -> SMatrix<f64, 2, NZ> {
        let mut h = SMatrix::<f64, 2, NZ>::zeros();
        h[(0, 0)] = 1.0;
        for i in 0..OBS_MODES {
            h[(1, 1 + i)] = self.h_gauge[i];
        }
        h
    }

    #[inline]
    /// The present state with the first mode only.
    fn present(&mut self, z: &Z, xv: &Vector2<f64>) -> Result<StateMeasurement, ControlError> {
        let n = OBS_MODES;
        let m = self.model(xv[0])?;
        let q = z.fixed_rows::<OBS_MODES>(1);
        let q_dot = z.fixed_rows::<OBS_MODES>(n + 2);
        Ok(StateMeasurement {
            y_S: z[0],
            v_1: m.r.dot(&q),
            y_S_dot: z[n + 1],
            v_1_dot: m.r.dot(&q_dot),
            x_K: xv[0],
            x_K_dot: xv[1],
        })
    }
}
