//! The cage-mass estimator against plants whose cage mass is known: the
//! design model (the estimator's own equations), the truth plant with N = 3
//! Ritz functions and sensor noise (a different model), and at rest.

mod common;

use alloc_counter::{count_allocations, CountingAlloc};
use common::edited;
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use rf_control::adaptation::{AdaptationSettings, CageMassEstimator};
use rf_control::ControlError;
use rf_model::plant::{DesignPlant, Plant};
use rf_model::{CageInertia, Params, TruthConfig, TruthPlant};

#[global_allocator]
static ALLOC: CountingAlloc = CountingAlloc;

const TS: f64 = 0.003;

/// Carriage velocity command of a smooth back-and-forth move: a sin² ramp
/// to `v` over `t_ramp`, hold, ramp down, pause, and back.
fn command(t: f64, v: f64) -> f64 {
    let period = 4.0;
    let tau = t % period;
    let sign = if (t / period) as i64 % 2 == 0 {
        1.0
    } else {
        -1.0
    };
    let ramp = |s: f64| {
        (0.5 * std::f64::consts::PI * s.clamp(0.0, 1.0))
            .sin()
            .powi(2)
    };
    sign * v * (ramp(tau / 0.4) - ramp((tau - 1.5) / 0.4))
}

/// Drives `plant` for `seconds`, the cage moving between 0.3 l and 0.8 l,
/// feeding the (noisy) measurements to `est`.
fn drive<P: Plant>(plant: &mut P, est: &mut CageMassEstimator, seconds: f64, noise: Option<u64>) {
    let l = plant.length();
    let mut rng = rand_pcg::Pcg64::seed_from_u64(noise.unwrap_or(0));
    let (n_y, n_v) = (
        Normal::new(0.0, 5e-6).unwrap(),
        Normal::new(0.0, 20e-6).unwrap(),
    );
    let steps = (seconds / TS) as usize;
    for k in 0..steps {
        let t = k as f64 * TS;
        let x_target = l * (0.55 + 0.25 * (0.3 * t).sin());
        let s = plant.state();
        let v_k = 2.0 * (x_target - s.x_K);
        plant.step(command(t, 1.5), v_k, TS).unwrap();
        let s = plant.state();
        let (ey, ev) = match noise {
            Some(_) => (n_y.sample(&mut rng), n_v.sample(&mut rng)),
            None => (0.0, 0.0),
        };
        est.update(s.y_S + ey, s.v_1 + ev, s.x_K / l);
    }
}

/// An estimator with the energy-consistent cage term and default settings.
fn energy_estimator(nominal: Params) -> CageMassEstimator {
    CageMassEstimator::new(nominal, CageInertia::FromEnergy, TS, Default::default()).unwrap()
}

#[test]
fn recovers_the_cage_mass_of_the_design_model() {
    let nominal = Params::lab_rig();
    for factor in [0.75, 1.0, 1.5, 2.0] {
        let plant_p = nominal.with("m_K", factor * nominal.m_K).unwrap();
        let mut plant = DesignPlant::new(plant_p, 0.0, 0.5 * nominal.l, 4).unwrap();
        let mut est = CageMassEstimator::new(
            nominal,
            CageInertia::AsPrinted,
            TS,
            AdaptationSettings {
                prior_weight: 0.0,
                ..AdaptationSettings::default()
            },
        )
        .unwrap();
        drive(&mut plant, &mut est, 8.0, None);
        let e = est.estimate();
        assert!(e.valid, "{factor}: {e:?}");
        let rel = (e.m_K - plant_p.m_K).abs() / plant_p.m_K;
        assert!(
            rel < 0.02,
            "m_K x {factor}: estimate {e:?}, true {}",
            plant_p.m_K
        );
    }
}

#[test]
fn recovers_the_cage_mass_of_the_noisy_truth_plant() {
    // The truth plant is not the estimator's model (N = 3 Ritz functions, the
    // moving cage's coupling): a bias remains, larger where the cage is a
    // small share of the beam's mass (the industrial mast: 15 %).
    for (nominal, factor, seed, tol) in [
        (Params::lab_rig(), 0.75, 1, 0.05),
        (Params::lab_rig(), 1.5, 2, 0.05),
        (Params::lab_rig(), 2.0, 3, 0.05),
        (Params::industrial_mast(), 0.75, 4, 0.15),
        (Params::industrial_mast(), 2.0, 5, 0.15),
    ] {
        let plant_p = nominal.with("m_K", factor * nominal.m_K).unwrap();
        let mut plant =
            TruthPlant::new(plant_p, TruthConfig::default(), 0.0, 0.5 * nominal.l).unwrap();
        let mut est = energy_estimator(nominal);
        drive(&mut plant, &mut est, 16.0, Some(seed));
        let e = est.estimate();
        println!("truth plant m_K x {factor}: {e:?} (true {})", plant_p.m_K);
        assert!(e.valid, "{factor}: {e:?}");
        let rel = (e.m_K - plant_p.m_K).abs() / plant_p.m_K;
        assert!(rel < tol, "m_K x {factor}: {e:?}, true {}", plant_p.m_K);
        // Closer than the prior (the nominal m_K) by at least a factor of two.
        assert!((e.m_K - plant_p.m_K).abs() < 0.5 * (nominal.m_K - plant_p.m_K).abs());
    }
}

#[test]
fn falls_back_to_the_prior_when_unexcited_and_takes_an_announced_payload() {
    let nominal = Params::lab_rig();
    let mut est = energy_estimator(nominal);
    assert!(!est.estimate().valid);
    assert_eq!(est.estimate().m_K, nominal.m_K);
    // At rest with noise only: no excitation, the prior stays.
    let mut rng = rand_pcg::Pcg64::seed_from_u64(7);
    let n = Normal::new(0.0, 20e-6).unwrap();
    for _ in 0..2000 {
        est.update(0.0, n.sample(&mut rng), 0.5);
    }
    let e = est.estimate();
    assert!(!e.valid && e.m_K == nominal.m_K, "{e:?}");
    assert_eq!(est.params(), nominal);
    // An announced payload becomes the prior.
    est.reset_with_prior(9.0).unwrap();
    assert_eq!(est.estimate().m_K, 9.0);
    assert_eq!(est.params().m_K, 9.0);
    // Implausible priors are errors naming the field, and change nothing.
    for bad in [f64::NAN, 0.1, 100.0] {
        match est.reset_with_prior(bad) {
            Err(ControlError::InvalidConfig { field, .. }) => assert_eq!(field, "adaptation.prior"),
            other => panic!("{other:?}"),
        }
    }
    assert_eq!(est.estimate().m_K, 9.0);
    // Non-finite samples are skipped.
    est.update(f64::NAN, 0.0, 0.5);
    assert_eq!(est.estimate().samples, 0);
}

#[test]
fn settings_are_validated_by_field() {
    let p = Params::lab_rig();
    type Edit = fn(&mut AdaptationSettings);
    let cases: [(Edit, &str); 6] = [
        (|s| s.min_excitation = -1.0, "adaptation.min_excitation"),
        (|s| s.filter_factor = 0.0, "adaptation.filter_factor"),
        (|s| s.min_factor = 1.2, "adaptation.min_factor"),
        (|s| s.max_factor = 0.9, "adaptation.max_factor"),
        (|s| s.prior_weight = -1.0, "adaptation.prior_weight"),
        (
            |s| s.max_rel_std_error = f64::NAN,
            "adaptation.max_rel_std_error",
        ),
    ];
    for (edit, name) in cases {
        match CageMassEstimator::new(p, CageInertia::FromEnergy, TS, edited(edit)) {
            Err(ControlError::InvalidConfig { field, .. }) => assert_eq!(field, name),
            other => panic!("{name}: {other:?}"),
        }
    }
    assert!(CageMassEstimator::new(p, CageInertia::FromEnergy, 0.0, Default::default()).is_err());
}

#[test]
fn update_and_estimate_allocate_nothing_and_are_deterministic() {
    let p = Params::lab_rig();
    let run = || {
        let mut est =
            CageMassEstimator::new(p, CageInertia::FromEnergy, TS, Default::default()).unwrap();
        let (_, n) = count_allocations(|| {
            for k in 0..3000 {
                let t = k as f64 * TS;
                est.update(0.1 * (3.0 * t).sin(), 1e-3 * (20.0 * t).sin(), 0.5);
                std::hint::black_box(est.estimate());
            }
            est.reset(None);
        });
        assert_eq!(n, 0, "allocations in update/estimate/reset");
        for k in 0..3000 {
            let t = k as f64 * TS;
            est.update(0.1 * (3.0 * t).sin(), 1e-3 * (20.0 * t).sin(), 0.5);
        }
        est.estimate()
    };
    let (a, b) = (run(), run());
    assert_eq!(a.raw.to_bits(), b.raw.to_bits());
}

#[test]
fn the_move_adapter_applies_an_estimate_per_move_without_allocating() {
    use rf_control::adaptation::MoveAdapter;
    let nominal = Params::lab_rig();
    let plant_p = nominal.with("m_K", 1.5 * nominal.m_K).unwrap();
    let mut plant = DesignPlant::new(plant_p, 0.0, 0.5 * nominal.l, 4).unwrap();
    let est =
        CageMassEstimator::new(nominal, CageInertia::AsPrinted, TS, Default::default()).unwrap();
    // Two moves of the `command` profile: [0, 2] s and [4, 6] s, 0.5 s settling.
    let mut ad = MoveAdapter::new(est, [(0.0, 2.0), (4.0, 6.0)], 0.5).unwrap();
    let mut applied = Vec::with_capacity(4);
    let (_, n) = count_allocations(|| {
        for k in 0..(8.0 / TS) as usize {
            let t = k as f64 * TS;
            plant.step(command(t, 1.5), 0.0, TS).unwrap();
            let s = plant.state();
            if let Some(p) = ad.sample(t, s.y_S, s.v_1, s.x_K / nominal.l) {
                applied.push((t, p.m_K));
            }
        }
    });
    assert_eq!(n, 0);
    assert_eq!(applied.len(), 2, "{applied:?}");
    assert!((applied[0].0 - 2.5).abs() < TS + 1e-12);
    for (_, m) in &applied {
        assert!((m - plant_p.m_K).abs() < 0.02 * plant_p.m_K, "{applied:?}");
    }
    assert_eq!(ad.applied_m_K(), applied[1].1);
    assert!(MoveAdapter::new(ad.estimator().clone(), [], f64::NAN).is_err());
    // Both windows closed with an accepted estimate; the last is the applied one.
    assert_eq!(ad.counts(), (2, 0));
    let last = ad.last_estimate().unwrap();
    assert!(last.valid && last.raw == applied[1].1, "{last:?}");
}

#[test]
#[allow(non_snake_case)]
fn an_announced_cage_mass_is_the_prior_with_the_learned_correction() {
    use rf_control::adaptation::MoveAdapter;
    let nominal = Params::lab_rig();
    let est =
        CageMassEstimator::new(nominal, CageInertia::AsPrinted, TS, Default::default()).unwrap();
    let mut ad = MoveAdapter::new(est, [(0.0, 2.0)], 0.5).unwrap();
    // Nothing learned yet: the announced value itself.
    assert_eq!(ad.announce(nominal.m_K + 2.0), nominal.m_K + 2.0);
    assert_eq!(ad.estimator().estimate().m_K, nominal.m_K + 2.0);
    // One move on a plant 1 kg heavier than announced: the estimate is
    // applied at the window's end; the next announcement (3 kg more) keeps
    // the learned correction of about +1 kg.
    let plant_p = nominal.with("m_K", nominal.m_K + 3.0).unwrap();
    let mut plant = DesignPlant::new(plant_p, 0.0, 0.5 * nominal.l, 4).unwrap();
    for k in 0..(3.0 / TS) as usize {
        let t = k as f64 * TS;
        plant.step(command(t, 1.5), 0.0, TS).unwrap();
        let s = plant.state();
        ad.sample(t, s.y_S, s.v_1, s.x_K / nominal.l);
    }
    let learned = ad.applied_m_K();
    assert!(
        (learned - plant_p.m_K).abs() < 0.02 * plant_p.m_K,
        "{learned}"
    );
    let told = nominal.m_K + 5.0;
    let m = ad.announce(told);
    assert_eq!(m, told + (learned - (nominal.m_K + 2.0)));
    assert_eq!((ad.applied_m_K(), ad.estimator().estimate().m_K), (m, m));
    assert_eq!(
        ad.estimator().estimate().samples,
        0,
        "the data are forgotten"
    );
    // A corrected value outside the plausible range: the announced one alone.
    let (_, hi) = ad.estimator().range();
    assert_eq!(ad.announce(hi - 0.1), hi - 0.1);
    // Rewinding keeps the applied value as the prior.
    ad.rewind();
    assert_eq!(ad.estimator().estimate().m_K, hi - 0.1);
}
