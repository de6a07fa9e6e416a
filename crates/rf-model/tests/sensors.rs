//! The rig's sensors: noise statistics, quantisation, determinism for a
//! seed, the delay line, `SensedPlant` timing, errors, no allocation.
#![allow(non_snake_case)]

use alloc_counter::{count_allocations, CountingAlloc};
use rf_model::plant::Plant;
use rf_model::*;

#[global_allocator]
static ALLOC: CountingAlloc = CountingAlloc;

fn input(k: usize) -> SensorInput {
    let t = k as f64 * 1e-3;
    SensorInput {
        y_S: 0.3 * t.sin() + 0.1234567,
        x_K: 0.5 + 0.2 * (2.0 * t).cos(),
        v_1_gauge: 2e-3 * (7.0 * t).sin(),
    }
}

fn std_dev(e: &[f64]) -> (f64, f64) {
    let n = e.len() as f64;
    let mean = e.iter().sum::<f64>() / n;
    let var = e.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0);
    (mean, var.sqrt())
}

#[test]
fn noise_statistics_match_the_configuration() {
    let cfg = SensorConfig {
        delay_steps: 0,
        ..SensorConfig::default()
    };
    let mut s = Sensors::new(cfg, &input(0), 0.0).unwrap();
    let n = 40_000;
    let (mut ey, mut ex, mut eg) = (vec![], vec![], vec![]);
    for k in 1..=n {
        let u = input(k);
        let m = s.sample(&u, k as f64);
        ey.push(m.y_S - u.y_S);
        ex.push(m.x_K - u.x_K);
        eg.push(m.v_1_gauge - u.v_1_gauge);
        // Quantised to 10 µm.
        let r = m.y_S / 10e-6;
        assert!((r - r.round()).abs() < 1e-6, "{}", m.y_S);
    }
    // Quantisation adds q²/12 to the variance.
    let q_expected = (5e-6_f64.powi(2) + 10e-6_f64.powi(2) / 12.0).sqrt();
    for (e, want, name) in [
        (&ey, q_expected, "y_S"),
        (&ex, q_expected, "x_K"),
        (&eg, 20e-6, "gauge"),
    ] {
        let (mean, sd) = std_dev(e);
        assert!((sd / want - 1.0).abs() < 0.03, "{name}: std {sd} vs {want}");
        assert!(
            mean.abs() < 4.0 * want / (n as f64).sqrt(),
            "{name}: mean {mean}"
        );
    }
    // Without quantisation the std is σ.
    let mut cfg2 = cfg;
    cfg2.carriage.quantum = 0.0;
    let mut s2 = Sensors::new(cfg2, &input(0), 0.0).unwrap();
    let e: Vec<f64> = (1..=n)
        .map(|k| s2.sample(&input(k), 0.0).y_S - input(k).y_S)
        .collect();
    let (_, sd) = std_dev(&e);
    assert!((sd / 5e-6 - 1.0).abs() < 0.03, "std {sd}");
}

#[test]
fn deterministic_for_a_seed() {
    let cfg = SensorConfig::default();
    let run = |seed: u64| -> Vec<Measurement> {
        let mut s = Sensors::new(SensorConfig { seed, ..cfg }, &input(0), 0.0).unwrap();
        (1..200).map(|k| s.sample(&input(k), k as f64)).collect()
    };
    assert_eq!(run(7), run(7));
    assert_ne!(run(7), run(8));
    // reset() restarts the stream.
    let mut s = Sensors::new(cfg, &input(0), 0.0).unwrap();
    let a: Vec<_> = (1..50).map(|k| s.sample(&input(k), 0.0)).collect();
    s.reset(&input(0), 0.0);
    let b: Vec<_> = (1..50).map(|k| s.sample(&input(k), 0.0)).collect();
    assert_eq!(a, b);
}

#[test]
fn noise_off_is_quantisation_only_and_ideal_is_exact() {
    let cfg = SensorConfig {
        noise: false,
        delay_steps: 0,
        ..SensorConfig::default()
    };
    let mut s = Sensors::new(cfg, &input(0), 0.0).unwrap();
    for k in 1..100 {
        let u = input(k);
        let m = s.sample(&u, 0.0);
        assert_eq!(m.y_S, (u.y_S / 10e-6).round() * 10e-6);
        assert_eq!(m.v_1_gauge, u.v_1_gauge);
    }
    let mut s = Sensors::new(SensorConfig::ideal(0), &input(0), 0.0).unwrap();
    let u = input(3);
    let m = s.sample(&u, 0.5);
    assert_eq!(
        (m.y_S, m.x_K, m.v_1_gauge, m.t),
        (u.y_S, u.x_K, u.v_1_gauge, 0.5)
    );
}

#[test]
fn delay_is_exactly_delay_steps_samples() {
    for d in [0usize, 1, 3] {
        let mut s = Sensors::new(SensorConfig::ideal(d), &input(0), 0.0).unwrap();
        assert_eq!(s.latest().y_S, input(0).y_S);
        for k in 1..50 {
            let m = s.sample(&input(k), k as f64);
            let src = k.saturating_sub(d);
            assert_eq!(m.y_S, input(src).y_S, "d={d} k={k}");
            assert_eq!(m.t, src as f64);
            assert_eq!(s.latest(), m);
        }
    }
}

#[test]
fn sensed_plant_steps_and_delays() {
    let p = Params::lab_rig();
    let tp = TruthPlant::new(p, TruthConfig::default(), 0.0, 0.45).unwrap();
    let mut sp = SensedPlant::new(tp, SensorConfig::ideal(2), TS_DEFAULT).unwrap();
    let mut truth = vec![sp.truth().state().y_S];
    for k in 1..=100usize {
        let m = sp.step(1.0, 0.2).unwrap();
        truth.push(sp.truth().state().y_S);
        let src = k.saturating_sub(2);
        assert_eq!(m.y_S, truth[src]);
        assert!((m.t - src as f64 * TS_DEFAULT).abs() < 1e-15);
    }
    assert_eq!(sp.steps(), 100);
    assert!((sp.time() - 0.3).abs() < 1e-12);
    // A state jump shows up exactly delay_steps later.
    let mut s = sp.truth().truth_state();
    s.y_S += 0.1;
    sp.truth_mut().set_state(&s).unwrap();
    let before = sp.measurement().y_S;
    let m1 = sp.step(0.0, 0.0).unwrap();
    assert!((m1.y_S - before).abs() < 0.01);
    let m2 = sp.step(0.0, 0.0).unwrap();
    assert!((m2.y_S - before).abs() < 0.01);
    let m3 = sp.step(0.0, 0.0).unwrap();
    assert!(m3.y_S - before > 0.09, "the jump arrives after 2 samples");
    // The gauge sees the bending.
    sp.truth_mut()
        .set_tip_deflection(0.01, DeflectionShape::FirstRitzOnly)
        .unwrap();
    for _ in 0..3 {
        sp.step(0.0, 0.0).unwrap();
    }
    assert!(sp.measurement().v_1_gauge.abs() > 1e-3);
}

#[test]
fn invalid_configuration_is_an_error() {
    let mut cfg = SensorConfig::default();
    cfg.gauge.sigma = -1.0;
    let e = Sensors::new(cfg, &input(0), 0.0).unwrap_err();
    assert!(e.to_string().contains("gauge sigma"), "{e}");
    let mut cfg = SensorConfig::default();
    cfg.carriage.quantum = f64::NAN;
    assert!(Sensors::new(cfg, &input(0), 0.0).is_err());
    let tp = TruthPlant::new(Params::lab_rig(), TruthConfig::default(), 0.0, 0.45).unwrap();
    let e = SensedPlant::new(tp, SensorConfig::default(), 0.0).unwrap_err();
    assert!(e.to_string().contains("ts"), "{e}");
}

#[test]
fn sampling_and_stepping_allocate_nothing() {
    let tp = TruthPlant::new(Params::lab_rig(), TruthConfig::default(), 0.0, 0.45).unwrap();
    let mut sp = SensedPlant::new(tp, SensorConfig::default(), TS_DEFAULT).unwrap();
    sp.step(0.5, 0.1).unwrap();
    let (_, n) = count_allocations(|| {
        for _ in 0..100 {
            let _ = sp.step(0.5, 0.1).unwrap();
        }
    });
    assert_eq!(n, 0);
}

/// The full-state chain against an independent reference: per sample one
/// N(0, σ) draw of a Pcg64 per channel with σ > 0 in channel order
/// \[y_S, v_1, ẏ_S, v̇_1, x_K, ẋ_K\], quantisation, then a FIFO of
/// `delay_steps` samples that repeats the first sample until it is full.
#[test]
fn state_sensors_match_a_fifo_of_gaussian_draws_in_channel_order() {
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};
    use rf_model::plant::PlantState;
    use rf_model::sensors::{DelayLine, StateSensors};
    use std::collections::VecDeque;

    let sigma = [5e-6, 20e-6, 1e-3, 0.0, 5e-6, 1e-3];
    let quantum = [10e-6, 0.0, 0.0, 1e-4, 10e-6, 0.0];
    let channels = std::array::from_fn(|i| ChannelNoise {
        sigma: sigma[i],
        quantum: quantum[i],
    });
    for delay in [0, 1, 3] {
        let mut chain = StateSensors::new(channels, delay, 42);
        let mut rng = rand_pcg::Pcg64::seed_from_u64(42);
        let mut fifo: VecDeque<[f64; 6]> = VecDeque::new();
        for k in 0..200 {
            let u = input(k);
            let s = PlantState {
                y_S: u.y_S,
                v_1: u.v_1_gauge,
                y_S_dot: 0.3 * (k as f64 * 1e-3).cos(),
                v_1_dot: -1e-3 * k as f64,
                x_K: u.x_K,
                x_K_dot: 0.01,
                y_K: f64::NAN,
            };
            let truth = [s.y_S, s.v_1, s.y_S_dot, s.v_1_dot, s.x_K, s.x_K_dot];
            let mut want = truth;
            for i in 0..6 {
                if sigma[i] > 0.0 {
                    want[i] += Normal::new(0.0, sigma[i]).unwrap().sample(&mut rng);
                }
                if quantum[i] > 0.0 {
                    want[i] = (want[i] / quantum[i]).round() * quantum[i];
                }
            }
            fifo.push_back(want);
            let due = if fifo.len() > delay {
                fifo.pop_front().unwrap()
            } else {
                fifo[0]
            };
            let got = chain.sample(&s);
            for i in 0..6 {
                assert_eq!(got[i].to_bits(), due[i].to_bits(), "d {delay} k {k} ch {i}");
            }
        }
    }
    // The delay line alone: d = 2 repeats the first value twice.
    let mut line = DelayLine::<u32>::new(2);
    let out: Vec<u32> = (1..=5).map(|v| line.push(v)).collect();
    assert_eq!(out, [1, 1, 1, 2, 3]);
    assert_eq!(line.delay_steps(), 2);
}

#[test]
fn state_sensors_sample_allocation_free() {
    use rf_model::plant::PlantState;
    use rf_model::sensors::StateSensors;
    let c = ChannelNoise {
        sigma: 1e-5,
        quantum: 1e-5,
    };
    let mut chain = StateSensors::new([c; 6], 4, 1);
    let s = PlantState::default();
    chain.sample(&s);
    let (_, n) = count_allocations(|| {
        for _ in 0..100 {
            let _ = chain.sample(&s);
        }
    });
    assert_eq!(n, 0);
}
