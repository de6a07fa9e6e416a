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
/// feeding the (noisy) measurements to `est`; returns the κ fed.
fn drive<P: Plant>(
    plant: &mut P,
    est: &mut CageMassEstimator,
    seconds: f64,
    noise: Option<u64>,
) -> Vec<f64> {
    let l = plant.length();
    let mut rng = rand_pcg::Pcg64::seed_from_u64(noise.unwrap_or(0));
    let (n_y, n_v) = (
        Normal::new(0.0, 5e-6).unwrap(),
        Normal::new(0.0, 20e-6).unwrap(),
    );
    let steps = (seconds / TS) as usize;
    let mut kappas = Vec::with_capacity(steps);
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
        kappas.push(s.x_K / l);
    }
    kappas
}

/// Runs the `command` profile on `plant` for 3 s (one move window of
/// [0, 2] s closing at 2.5 s), feeding `ad`.
fn drive_adapter(plant: &mut DesignPlant, ad: &mut rf_control::adaptation::MoveAdapter) {
    let l = plant.length();
    for k in 0..(3.0 / TS) as usize {
        let t = k as f64 * TS;
        plant.step(command(t, 1.5), 0.0, TS).unwrap();
        let s = plant.state();
        ad.sample(t, s.y_S, s.v_1, s.x_K / l);
    }
}

/// An estimator with settings `s` after `seconds` of `drive` on the design
/// plant of `truth` (no noise).
fn fitted(s: AdaptationSettings, truth: Params, seconds: f64) -> CageMassEstimator {
    let nominal = Params::lab_rig();
    let mut est = CageMassEstimator::new(nominal, CageInertia::AsPrinted, TS, s).unwrap();
    drive(
        &mut DesignPlant::new(truth, 0.0, 0.5 * nominal.l, 4).unwrap(),
        &mut est,
        seconds,
        None,
    );
    est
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
    let cases: [(Edit, &str); 19] = [
        (|s| s.min_excitation = -1.0, "adaptation.min_excitation"),
        (
            |s| s.announced_weight_factor = 0.5,
            "adaptation.announced_weight_factor",
        ),
        (
            |s| s.announced_weight_factor = f64::INFINITY,
            "adaptation.announced_weight_factor",
        ),
        (|s| s.prior_factor = 0.49, "adaptation.prior_factor"),
        (|s| s.prior_factor = f64::NAN, "adaptation.prior_factor"),
        (
            |s| s.stiffness_prior_factor = -1.0,
            "adaptation.stiffness_prior_factor",
        ),
        (
            |s| s.stiffness_prior_factor = f64::INFINITY,
            "adaptation.stiffness_prior_factor",
        ),
        (
            |s| s.min_stiffness_factor = 0.0,
            "adaptation.min_stiffness_factor",
        ),
        (
            |s| s.min_stiffness_factor = 1.0,
            "adaptation.min_stiffness_factor",
        ),
        (
            |s| s.max_stiffness_factor = 1.0,
            "adaptation.max_stiffness_factor",
        ),
        (
            |s| s.max_stiffness_factor = f64::INFINITY,
            "adaptation.max_stiffness_factor",
        ),
        (|s| s.max_kappa = 0.0, "adaptation.max_kappa"),
        (|s| s.max_kappa = 1.01, "adaptation.max_kappa"),
        (|s| s.max_kappa = f64::NAN, "adaptation.max_kappa"),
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
    // The ends of the new fields' ranges that are allowed.
    let edits: [Edit; 5] = [
        |s| s.prior_factor = 3.0,
        |s| s.stiffness_prior_factor = 0.0,
        |s| s.max_kappa = 1.0,
        |s| s.max_kappa = 1e-3,
        |s| (s.min_stiffness_factor, s.max_stiffness_factor) = (0.99, 1.01),
    ];
    for edit in edits {
        let s = edited(edit);
        assert!(
            CageMassEstimator::new(p, CageInertia::FromEnergy, TS, s).is_ok(),
            "{s:?}"
        );
    }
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
                applied.push((t, p.0));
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
    drive_adapter(&mut plant, &mut ad);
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

/// The lab rig with m_K × `fm` and E × `fe`.
#[allow(non_snake_case)]
fn with_m_K_E(fm: f64, fe: f64) -> Params {
    let p = Params::lab_rig();
    p.with("m_K", fm * p.m_K)
        .and_then(|q| q.with("E", fe * q.E))
        .unwrap()
}

/// Settings with the stiffness estimate on or off.
fn joint(stiffness: bool) -> AdaptationSettings {
    AdaptationSettings {
        stiffness,
        ..AdaptationSettings::default()
    }
}

/// The relative errors of the estimate `e` in m_K and E against `truth`.
fn errors(e: &rf_control::adaptation::CageMassEstimate, truth: &Params) -> (f64, f64) {
    ((e.m_K / truth.m_K - 1.0).abs(), (e.E / truth.E - 1.0).abs())
}

#[test]
fn the_joint_fit_recovers_cage_mass_and_stiffness_of_the_design_model() {
    let nominal = Params::lab_rig();
    let truth = with_m_K_E(1.5, 0.9);
    let new_plant = || DesignPlant::new(truth, 0.0, 0.5 * nominal.l, 4).unwrap();
    let new_est = |s| CageMassEstimator::new(nominal, CageInertia::AsPrinted, TS, s).unwrap();
    // The cage parked at half height: measured 0.32 % in m_K, 0.17 % in E.
    let mut plant = new_plant();
    let mut est = new_est(joint(true));
    for k in 0..(8.0 / TS) as usize {
        plant.step(command(k as f64 * TS, 1.5), 0.0, TS).unwrap();
        let s = plant.state();
        est.update(s.y_S, s.v_1, s.x_K / nominal.l);
    }
    let e = est.estimate();
    let (em, ee) = errors(&e, &truth);
    assert!(e.valid && em < 0.006 && ee < 0.003, "parked: {e:?}");
    // The moving cage (`drive`): within 1 % (κ filtered like the signals).
    let mut est = new_est(joint(true));
    drive(&mut new_plant(), &mut est, 8.0, None);
    let e = est.estimate();
    let (em, ee) = errors(&e, &truth);
    println!(
        "joint, moving cage: m_K {:+.3} %, E {:+.3} %",
        100.0 * em,
        100.0 * ee
    );
    assert!(e.valid && em < 0.01 && ee < 0.01, "moving: {e:?}");
    assert_eq!((e.m_K, e.E), (e.raw, e.raw_E));
    assert!(e.std_error > 0.0 && e.std_error_E > 0.0, "{e:?}");
    // With sensor noise (measured within 2 % / 1.3 % for these seeds).
    for seed in [1, 2, 3] {
        let mut est = new_est(joint(true));
        drive(&mut new_plant(), &mut est, 8.0, Some(seed));
        let e = est.estimate();
        let (en, een) = errors(&e, &truth);
        assert!(e.valid && en < 0.03 && een < 0.02, "seed {seed}: {e:?}");
    }
    // m_K alone with E held at the nominal value absorbs the 10 % of E
    // (measured +18 %): the joint fit is what removes that bias.
    let mut est = new_est(joint(false));
    drive(&mut new_plant(), &mut est, 8.0, None);
    let m = est.estimate();
    let (em_only, _) = errors(&m, &truth);
    assert!(m.valid && m.E == nominal.E && m.std_error_E == 0.0, "{m:?}");
    assert!(
        em_only > 0.1 && em_only > 5.0 * em,
        "m_K only {m:?}, joint {e:?}"
    );
}

#[test]
fn an_implausible_stiffness_falls_back_to_the_priors() {
    let nominal = Params::lab_rig();
    let truth = with_m_K_E(1.5, 1.3);
    let run = |max_stiffness_factor: f64| {
        let s = AdaptationSettings {
            max_stiffness_factor,
            ..joint(true)
        };
        fitted(s, truth, 8.0)
    };
    // Within the default range (× 1.4) the estimate is taken.
    let e = run(1.4).estimate();
    assert!(e.valid && (e.E / truth.E - 1.0).abs() < 0.025, "{e:?}");
    // Above × 1.2: the raw values are reported, the priors used.
    let est = run(1.2);
    let e = est.estimate();
    assert!(!e.valid, "{e:?}");
    assert!(e.raw_E > est.stiffness_range().1, "{e:?}");
    assert!((e.raw_E / truth.E - 1.0).abs() < 0.025, "{e:?}");
    assert!((e.raw / truth.m_K - 1.0).abs() < 0.04, "{e:?}");
    assert_eq!((e.m_K, e.E), (nominal.m_K, nominal.E));
    assert_eq!(est.params(), nominal);
    assert_eq!(est.stiffness_range(), (0.7 * nominal.E, 1.2 * nominal.E));
}

#[test]
fn samples_above_max_kappa_are_not_used() {
    let nominal = Params::lab_rig();
    let truth = with_m_K_E(1.5, 1.0);
    let run = |max_kappa: f64| {
        let s = AdaptationSettings {
            max_kappa,
            ..AdaptationSettings::default()
        };
        let mut est = CageMassEstimator::new(nominal, CageInertia::AsPrinted, TS, s).unwrap();
        let mut plant = DesignPlant::new(truth, 0.0, 0.5 * nominal.l, 4).unwrap();
        let kappas = drive(&mut plant, &mut est, 8.0, None);
        (est.estimate(), kappas)
    };
    let (all, kappas) = run(1.0);
    let lowest = kappas.iter().copied().fold(f64::INFINITY, f64::min);
    assert!(all.valid && all.samples == kappas.len(), "{all:?}");
    // Below the cage's whole range: no sample, the prior.
    let (none, _) = run(0.9 * lowest);
    assert_eq!(none.samples, 0);
    assert!(!none.valid && none.m_K == nominal.m_K, "{none:?}");
    assert_eq!(none.excitation, 0.0);
    // Within the range: about the samples at or below it (the estimator's κ
    // is low-passed like the signals, so its crossings lag by a few samples).
    let (part, _) = run(0.55);
    let below = kappas.iter().filter(|&&k| k <= 0.55).count();
    assert!(part.samples > 0 && part.samples < kappas.len(), "{part:?}");
    assert!(
        part.samples.abs_diff(below) * 10 <= below,
        "{} vs {below}",
        part.samples
    );
    assert!(part.excitation < all.excitation);
    assert_ne!(part.raw, all.raw);
}

#[test]
#[allow(non_snake_case)]
fn in_motion_the_move_adapter_applies_before_arrival_without_allocating() {
    use rf_control::adaptation::MoveAdapter;
    let nominal = Params::lab_rig();
    let truth = with_m_K_E(1.5, 1.0);
    // Two moves of the `command` profile: [0, 2] s and [4, 6] s, 0.5 s settling.
    let moves = [(0.0, 2.0), (4.0, 6.0)];
    for in_motion in [0, 1, 2] {
        let s = AdaptationSettings {
            in_motion,
            ..AdaptationSettings::default()
        };
        let est = CageMassEstimator::new(nominal, CageInertia::AsPrinted, TS, s).unwrap();
        let mut ad = MoveAdapter::new(est, moves, 0.5).unwrap();
        let mut plant = DesignPlant::new(truth, 0.0, 0.5 * nominal.l, 4).unwrap();
        let mut applied = Vec::with_capacity(8);
        let (_, n) = count_allocations(|| {
            for k in 0..(8.0 / TS) as usize {
                let t = k as f64 * TS;
                plant.step(command(t, 1.5), 0.0, TS).unwrap();
                let s = plant.state();
                if let Some(u) = ad.sample(t, s.y_S, s.v_1, s.x_K / nominal.l) {
                    applied.push((t, u));
                }
            }
        });
        assert_eq!(n, 0, "in_motion {in_motion}: {n} allocations");
        for &(_, (m_K, E)) in &applied {
            assert!((m_K / truth.m_K - 1.0).abs() < 0.05, "{applied:?}");
            assert_eq!(E, nominal.E, "stiffness off: E stays");
        }
        let at_end = |t: f64, w: (f64, f64)| (t - (w.1 + 0.5)).abs() < TS + 1e-12;
        if in_motion > 0 {
            // Per window: `in_motion` updates during the move, at least
            // `min_samples` apart, then the window's own.
            let per = in_motion + 1;
            assert_eq!(applied.len(), 2 * per, "{applied:?}");
            for (i, w) in moves.iter().enumerate() {
                let ts: Vec<f64> = applied[per * i..per * (i + 1)]
                    .iter()
                    .map(|a| a.0)
                    .collect();
                for (j, &mid) in ts[..in_motion].iter().enumerate() {
                    assert!(mid >= w.0 && mid < w.1, "window {i}: {applied:?}");
                    if j > 0 {
                        assert!(mid - ts[j - 1] >= s.min_samples as f64 * TS - 1e-9);
                    }
                }
                assert!(at_end(ts[in_motion], *w), "window {i}: {applied:?}");
            }
            // The window's estimate (all its data) is the closer one.
            let err = |m: f64| (m - truth.m_K).abs();
            assert!(
                err(applied[per - 1].1 .0) <= err(applied[0].1 .0),
                "{applied:?}"
            );
        } else {
            assert_eq!(applied.len(), 2, "{applied:?}");
            for (&(t, _), w) in applied.iter().zip(&moves) {
                assert!(at_end(t, *w), "{applied:?}");
            }
        }
        assert_eq!(ad.counts(), (2, 0));
        let &(_, (m_K, E)) = applied.last().unwrap();
        assert_eq!((ad.applied_m_K(), ad.applied_E()), (m_K, E));
    }
}

#[test]
#[allow(non_snake_case)]
fn the_prior_factor_is_the_model_until_a_payload_is_told_or_an_estimate_applied() {
    use rf_control::adaptation::MoveAdapter;
    let nominal = Params::lab_rig();
    let s = AdaptationSettings {
        prior_factor: 1.35,
        ..AdaptationSettings::default()
    };
    let new_adapter = || {
        let est = CageMassEstimator::new(nominal, CageInertia::AsPrinted, TS, s).unwrap();
        MoveAdapter::new(est, [(0.0, 2.0)], 0.5).unwrap()
    };
    let shifted = 1.35 * nominal.m_K;
    let mut ad = new_adapter();
    // Before data: the prior is the fallback and the value applied.
    let e = ad.estimator().estimate();
    assert!(!e.valid && e.m_K == shifted && e.E == nominal.E, "{e:?}");
    assert_eq!(ad.applied_m_K(), shifted);
    // The plausible range stays the nominal m_K's.
    assert_eq!(
        ad.estimator().range(),
        (0.5 * nominal.m_K, 3.0 * nominal.m_K)
    );
    // No payload told (the nominal m_K again) keeps the prior; a payload
    // told replaces it; told no payload again, the prior is back.
    assert_eq!(ad.announce(nominal.m_K), shifted);
    assert_eq!(ad.announce(nominal.m_K + 2.0), nominal.m_K + 2.0);
    assert_eq!(ad.estimator().estimate().m_K, nominal.m_K + 2.0);
    assert_eq!(ad.announce(nominal.m_K), shifted);
    // Once an estimate is applied, a told payload gets the learned correction.
    let plant_p = nominal.with("m_K", 2.0 * nominal.m_K).unwrap();
    let mut plant = DesignPlant::new(plant_p, 0.0, 0.5 * nominal.l, 4).unwrap();
    let mut ad = new_adapter();
    drive_adapter(&mut plant, &mut ad);
    let learned = ad.applied_m_K();
    assert!((learned / plant_p.m_K - 1.0).abs() < 0.02, "{learned}");
    let told = nominal.m_K + 1.0;
    assert!((ad.announce(told) - (told + learned - nominal.m_K)).abs() < 1e-12);
}

#[test]
#[allow(non_snake_case)]
fn the_loop_starts_on_the_prior_factor() {
    use rf_control::{ControlLoop, ControllerConfig};
    let nominal = Params::lab_rig();
    let traj =
        rf_traj::plan_moves(&[[0.2, 0.3], [1.0, 1.2]], &rf_traj::Limits::PAPER, 1.0, TS).unwrap();
    let cfg = |prior_factor: f64, enabled: bool| ControllerConfig {
        adaptation: AdaptationSettings {
            enabled,
            prior_factor,
            ..AdaptationSettings::default()
        },
        ..ControllerConfig::robust()
    };
    let m_K = |c| {
        *ControlLoop::new(nominal, c, &traj, 1)
            .unwrap()
            .controller()
            .params()
    };
    assert_eq!(m_K(cfg(1.35, true)).m_K, 1.35 * nominal.m_K);
    assert_eq!(m_K(cfg(1.0, true)), nominal);
    // The prior belongs to the adaptation: off, the model is the nominal one.
    assert_eq!(m_K(cfg(1.35, false)), nominal);
    // The daemon's orders: a plan for the nominal parameters (no payload)
    // keeps the prior, one with a payload takes the told m_K.
    use rf_control::LoopUpdate;
    let c = cfg(1.35, true);
    let mut lp = ControlLoop::new(nominal, c, &traj, 1).unwrap();
    let mut u = LoopUpdate::new(&traj, nominal, &c, 1).unwrap();
    lp.apply_update(&mut u).unwrap();
    assert_eq!(lp.controller().params().m_K, 1.35 * nominal.m_K);
    let told = nominal.with("m_K", nominal.m_K + 3.0).unwrap();
    let mut u = LoopUpdate::new(&traj, told, &c, 1).unwrap();
    lp.apply_update(&mut u).unwrap();
    assert_eq!(*lp.controller().params(), told);
}

#[test]
fn e_prior_is_the_nominal_e_every_move_and_its_weight_pulls_towards_it() {
    use rf_control::adaptation::MoveAdapter;
    let nominal = Params::lab_rig();
    let truth = with_m_K_E(1.5, 0.9);
    let fit = |stiffness_prior_factor: f64, stiffness: bool| {
        let s = AdaptationSettings {
            stiffness_prior_factor,
            prior_weight: 1e3,
            ..joint(stiffness)
        };
        fitted(s, truth, 4.0).estimate()
    };
    // A heavier prior on E keeps the estimate of E nearer the nominal E.
    let e_off = |e: &rf_control::adaptation::CageMassEstimate| (e.raw_E / nominal.E - 1.0).abs();
    let (light, heavy) = (fit(1.0, true), fit(30.0, true));
    assert!(e_off(&heavy) < 0.5 * e_off(&light), "{light:?} {heavy:?}");
    // In the limit, the joint fit is the fit of m_K alone (E held nominal).
    let (stiff, m_only) = (fit(1e12, true), fit(1.0, false));
    assert!(e_off(&stiff) < 1e-6, "{stiff:?}");
    assert!(
        (stiff.raw / m_only.raw - 1.0).abs() < 1e-6,
        "{stiff:?} {m_only:?}"
    );
    // After a window with a valid estimate of E, the next window's prior of
    // E is the nominal value again; the model keeps the applied E.
    let est = CageMassEstimator::new(nominal, CageInertia::AsPrinted, TS, joint(true)).unwrap();
    let mut ad = MoveAdapter::new(est, [(0.0, 2.0), (4.0, 6.0)], 0.5).unwrap();
    let mut plant = DesignPlant::new(truth, 0.0, 0.5 * nominal.l, 4).unwrap();
    drive_adapter(&mut plant, &mut ad);
    assert!(
        (ad.applied_E() / truth.E - 1.0).abs() < 0.01,
        "{}",
        ad.applied_E()
    );
    let next = ad.estimator().estimate();
    assert!(!next.valid && next.E == nominal.E, "{next:?}");
}

/// A told payload's prior weighs `announced_weight_factor` times more: the
/// same estimate as m_K's prior weight scaled by it with E's kept (the
/// weights of the regularised least squares, module docs), only while the
/// m_K is told; `payload_known` makes the design m_K told from the start,
/// without the `prior_factor` shift.
#[test]
#[allow(non_snake_case)]
fn a_told_payload_weighs_the_announced_factor_times_and_only_while_told() {
    use rf_control::adaptation::MoveAdapter;
    let nominal = Params::lab_rig();
    let truth = with_m_K_E(1.5, 0.9);
    let base = AdaptationSettings {
        announced_weight_factor: 30.0,
        stiffness_prior_factor: 30.0,
        prior_weight: 100.0,
        ..joint(true)
    };
    let fit = |s: AdaptationSettings, told: bool| {
        let mut est = CageMassEstimator::new(nominal, CageInertia::AsPrinted, TS, s).unwrap();
        est.set_told(told);
        drive(
            &mut DesignPlant::new(truth, 0.0, 0.5 * nominal.l, 4).unwrap(),
            &mut est,
            2.0,
            None,
        );
        est.estimate()
    };
    let told = fit(base, true);
    let scaled = fit(
        AdaptationSettings {
            prior_weight: 30.0 * 100.0,
            stiffness_prior_factor: 30.0 / 30.0,
            announced_weight_factor: 1.0,
            ..base
        },
        false,
    );
    let rel = |a: f64, b: f64| (a / b - 1.0).abs();
    assert!(rel(told.m_K, scaled.m_K) < 1e-9, "{told:?} {scaled:?}");
    assert!(rel(told.E, scaled.E) < 1e-9, "{told:?} {scaled:?}");
    // The heavier m_K prior holds m_K nearer the prior (the nominal m_K
    // here) and leaves E, under its own heavy prior, freer to follow the
    // softer beam.
    let untold = fit(base, false);
    let off = |e: &rf_control::adaptation::CageMassEstimate| rel(e.raw, nominal.m_K);
    assert!(off(&told) < 0.7 * off(&untold), "{told:?} {untold:?}");
    assert!(
        rel(told.E, truth.E) < 0.5 * rel(untold.E, truth.E),
        "{told:?} {untold:?}"
    );
    // Not told, the factor does nothing: the default factor's bits.
    let default = fit(
        AdaptationSettings {
            announced_weight_factor: 1.0,
            ..base
        },
        false,
    );
    assert_eq!(untold, default);
    // The adapter: a payload announced is told, the nominal m_K is not.
    let s = AdaptationSettings {
        prior_factor: 1.35,
        ..base
    };
    let adapter = |s: AdaptationSettings| {
        let est = CageMassEstimator::new(nominal, CageInertia::AsPrinted, TS, s).unwrap();
        MoveAdapter::new(est, [(0.0, 2.0)], 0.5).unwrap()
    };
    let moved = |mut ad: MoveAdapter, m: f64| {
        ad.announce(m);
        let mut plant = DesignPlant::new(truth, 0.0, 0.5 * nominal.l, 4).unwrap();
        drive_adapter(&mut plant, &mut ad);
        ad.applied_m_K()
    };
    let m_told = nominal.m_K + 2.0;
    let strong = moved(adapter(s), m_told);
    let weak = moved(
        adapter(AdaptationSettings {
            announced_weight_factor: 1.0,
            ..s
        }),
        m_told,
    );
    assert!(
        rel(strong, m_told) < 0.5 * rel(weak, m_told),
        "{strong} {weak}"
    );
    // Told the nominal m_K again (no payload): the factor does nothing.
    let a = moved(adapter(s), nominal.m_K);
    let b = moved(
        adapter(AdaptationSettings {
            announced_weight_factor: 1.0,
            ..s
        }),
        nominal.m_K,
    );
    assert_eq!(a.to_bits(), b.to_bits());
    // payload_known: the design m_K is told from the start, unshifted, and
    // its prior weighs the factor more.
    let known = |f: f64| {
        adapter(AdaptationSettings {
            payload_known: true,
            announced_weight_factor: f,
            ..s
        })
    };
    assert_eq!(known(30.0).applied_m_K(), nominal.m_K);
    let run = |mut ad: MoveAdapter| {
        let mut plant = DesignPlant::new(truth, 0.0, 0.5 * nominal.l, 4).unwrap();
        drive_adapter(&mut plant, &mut ad);
        ad.applied_m_K()
    };
    let (strong, weak) = (run(known(30.0)), run(known(1.0)));
    assert!(
        rel(strong, nominal.m_K) < 0.5 * rel(weak, nominal.m_K),
        "{strong} {weak}"
    );
    // Told the nominal m_K with payload_known, it stays told.
    assert_eq!(moved(known(30.0), nominal.m_K).to_bits(), strong.to_bits());
}
