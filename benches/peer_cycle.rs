//! The cost of each horizontal law in one language (Rust), the estimator
//! timed apart: `Controller::cycle` (law + vertical channel (16)) at sample
//! 500 of the paper scenario on the robust preset's model (M = 50,
//! energy-consistent), per law, and one update of the modal Kalman observer
//! (with delay compensation, one sample) that every law shares.
//!
//! `cargo bench -p rf-benches --bench peer_cycle -- --measurement-time 2`

use criterion::{criterion_group, criterion_main, Criterion};
use rf_benches::closed_loop::{at_sample, bench_cycle, measure};
use rf_control::modal_observer::ModalKalmanObserver;
use rf_control::{ControllerConfig, HorizontalLaw, Measurement};
use std::hint::black_box;

fn law_cycle(c: &mut Criterion) {
    let mut g = c.benchmark_group("peer_law_cycle");
    let k = 500;
    for law in [
        HorizontalLaw::Mpc,
        HorizontalLaw::LqrPreview,
        HorizontalLaw::Flatness2Dof,
        HorizontalLaw::FeedforwardOnly,
        HorizontalLaw::QpMpc,
    ] {
        let cfg = ControllerConfig {
            law,
            // The robust preset's model, reference and horizon; the state
            // measured so that only the law (and (16)) is timed here.
            observer: rf_control::ObserverKind::State,
            ..ControllerConfig::robust()
        };
        bench_cycle(&mut g, &format!("{law:?}"), cfg, k);
    }
    g.finish();
}

fn estimator(c: &mut Criterion) {
    let mut g = c.benchmark_group("peer_estimator");
    let cfg = ControllerConfig::robust();
    let (_, plant, _) = at_sample(cfg, 0);
    let s = measure(&plant);
    let mut kf =
        ModalKalmanObserver::new(rf_model::Params::lab_rig(), cfg.ts, cfg.kalman, 1).expect("kf");
    let m = Measurement {
        y_S: s.y_S,
        x_K: s.x_K,
        v_1_gauge: s.v_1,
        t: 0.0,
    };
    for _ in 0..100 {
        kf.update(&m).expect("update");
        kf.record_input(0.0, 0.0);
    }
    g.bench_function("modal_kalman_update", |b| {
        b.iter(|| {
            let e = kf.update(black_box(&m)).expect("update");
            kf.record_input(0.0, 0.0);
            black_box(e)
        })
    });
    g.finish();
}

criterion_group!(benches, law_cycle, estimator);
criterion_main!(benches);
