//! A parameter update recomputes the reference lazily (one horizon at once,
//! each later sample when a cycle needs it): every sample gets the values
//! of the reference built for the new parameters, bit for bit, without
//! allocating; the controller's commands are those of an update that
//! recomputes everything at once.

use alloc_counter::{count_allocations, CountingAlloc};
use rf_control::reference::Reference;
use rf_control::{ControlError, Controller, ControllerConfig, Scheduling, StateMeasurement};
use rf_model::plant::{DesignPlant, Plant};
use rf_model::Params;

#[global_allocator]
static ALLOC: CountingAlloc = CountingAlloc;

fn heavier() -> Params {
    let p = Params::lab_rig();
    p.with("m_K", 1.6 * p.m_K)
        .and_then(|q| q.with("E", 0.95 * q.E))
        .and_then(|q| q.with("T_1y", 1.1 * q.T_1y))
        .unwrap()
}

/// The bits of sample k's parameter-dependent values.
fn sample(r: &Reference, k: usize) -> Vec<u64> {
    let mut v = vec![r.kappa[k].to_bits(), r.u_d[k].to_bits()];
    v.extend(r.x_d[k].iter().map(|x| x.to_bits()));
    if !r.a_d.is_empty() {
        v.extend(r.a_d[k].iter().chain(r.b_d[k].iter()).map(|x| x.to_bits()));
    }
    v
}

#[test]
fn a_lazy_recompute_gives_each_sample_the_full_recomputes_bits_when_first_needed() {
    let (p, q) = (Params::lab_rig(), heavier());
    let traj = rf_traj::paper_scenario(p.l, 0.003).unwrap();
    for scheduling in [Scheduling::Frozen, Scheduling::Planned] {
        let cfg = ControllerConfig {
            scheduling,
            ..ControllerConfig::default()
        };
        let m = cfg.horizon;
        let (old, new) = (
            Reference::new(&traj, &p, &cfg).unwrap(),
            Reference::new(&traj, &q, &cfg).unwrap(),
        );
        let mut r = old.clone();
        // From inside the first move, where u_d depends on the parameters.
        let from = (0..r.samples).find(|&k| r.y[k][1] != 0.0).unwrap() + 100;
        let (res, n) = count_allocations(|| r.retarget(&q, &cfg, from, from + m));
        res.unwrap();
        assert_eq!(n, 0, "{n} allocations in retarget");
        for k in from..=from + m {
            assert_eq!(sample(&r, k), sample(&new, k), "sample {k}");
        }
        // Lazy: the next sample still holds the old values.
        assert_ne!(sample(&old, from + m + 1), sample(&new, from + m + 1));
        assert_eq!(sample(&r, from + m + 1), sample(&old, from + m + 1));
        let (res, n) =
            count_allocations(|| (from + 1..r.len()).try_for_each(|k| r.prepare(k, k + m)));
        res.unwrap();
        assert_eq!(n, 0, "{n} allocations in prepare");
        for k in 0..r.len() {
            let want = if k < from { &old } else { &new };
            assert_eq!(sample(&r, k), sample(want, k), "sample {k}");
        }
        // Looking back before the update's first sample computes those too.
        r.prepare(from - 50, from).unwrap();
        for k in from - 50..from {
            assert_eq!(sample(&r, k), sample(&new, k), "sample {k}");
        }
    }
}

#[test]
fn a_lazy_recompute_refuses_a_beam_shorter_than_the_plan_as_the_full_one() {
    let p = Params::lab_rig();
    let traj = rf_traj::paper_scenario(p.l, 0.003).unwrap();
    let cfg = ControllerConfig::default();
    let mut r = Reference::new(&traj, &p, &cfg).unwrap();
    let top = r.x.iter().map(|x| x[0]).fold(0.0, f64::max);
    let short = p.with("l", 0.9 * top).unwrap();
    let lazy = r.clone().retarget(&short, &cfg, 10, 10 + cfg.horizon);
    let full = r.recompute(&short, &cfg);
    match (lazy, full) {
        (
            Err(ControlError::PlannedHeightOutsideBeam { t, x_K, l }),
            Err(ControlError::PlannedHeightOutsideBeam {
                t: t2,
                x_K: x2,
                l: l2,
            }),
        ) => assert_eq!((t, x_K, l), (t2, x2, l2)),
        other => panic!("{other:?}"),
    }
}

/// The closed-loop commands on the design plant of a controller for the
/// nominal parameters that takes `heavier()` at sample `at`; with `eager`,
/// the whole reference is computed right after the update.
fn commands(eager: bool, at: usize) -> Vec<(u64, u64)> {
    let p = Params::lab_rig();
    let traj = rf_traj::paper_scenario(p.l, 0.003).unwrap();
    let mut ctrl = Controller::new(p, ControllerConfig::default(), &traj).unwrap();
    let mut plant = DesignPlant::new(heavier(), 0.0, traj.x[0][0], 4).unwrap();
    (0..traj.len())
        .map(|k| {
            if k == at {
                ctrl.set_params(heavier()).unwrap();
                if eager {
                    for j in (0..ctrl.reference().len()).step_by(10) {
                        ctrl.prepare_reference(j).unwrap();
                    }
                }
            }
            let m = StateMeasurement::from_plant(&plant.state());
            let c = ctrl.cycle(k, &m).unwrap();
            plant.step(c.v_S, c.v_K, 0.003).unwrap();
            (c.v_S.to_bits(), c.v_K.to_bits())
        })
        .collect()
}

#[test]
fn a_controller_updated_lazily_commands_bit_for_bit_like_one_updated_at_once() {
    for at in [0, 400, 1500] {
        assert_eq!(commands(false, at), commands(true, at), "update at {at}");
    }
    // The update matters.
    assert_ne!(commands(false, 400), commands(false, 1500));
}
