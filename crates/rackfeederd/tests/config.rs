//! The daemon's config reads rf-control's settings types unchanged: every
//! key and default of `[controller]` and `[plant]` is the Rust schema's,
//! presets apply, errors name the key (or the file and position).

use rackfeederd::config::{ConfigError, DaemonConfig};
use rf_control::{ControllerConfig, PlantSettings};
use std::path::Path;

fn prepare(body: &str) -> Result<rackfeederd::config::Prepared, ConfigError> {
    DaemonConfig::from_toml_str(body, Path::new("."))?.prepare()
}

#[test]
fn every_controller_and_plant_key_is_read_with_the_rust_spelling() {
    // Non-default values in every field, written out by serde.
    let ctrl = ControllerConfig {
        horizon: 40,
        mu: 1e-6,
        eta: 0.7,
        armijo: true,
        iterations: 2,
        u_min: Some(-2.9),
        u_max: Some(2.9),
        penalty_weight: 2.0,
        scheduling: rf_control::Scheduling::Planned,
        discretization: rf_control::Discretization::Zoh,
        warm_start: rf_control::WarmStart::Shift,
        reference: rf_control::ReferenceMethod::Blended,
        cage_inertia: rf_model::CageInertia::FromEnergy,
        observer: rf_control::ObserverKind::Kalman,
        delay_steps: Some(2),
        K_R: 15.0,
        v_S_max: 2.9,
        v_K_max: 2.4,
        ..ControllerConfig::default()
    };
    let mut ctrl = ctrl;
    ctrl.kalman.q_d = 0.07;
    ctrl.law = rf_control::HorizontalLaw::LqrPreview;
    ctrl.lqr.r = 50.0;
    ctrl.flatness.k_v1 = 0.2;
    ctrl.qp_mpc.max_iter = 30;
    ctrl.adaptation.min_samples = 50;
    ctrl.drive_lag.settle = 0.3;
    let plant = PlantSettings {
        kind: rf_control::PlantModel::Truth,
        modes: 2,
        substeps: 12,
        noise: true,
        sigma: Some([1e-6; 6]),
        quantum: Some([2e-6; 6]),
        delay_steps: 2,
        seed: 9,
        disturbance_v_1: Some(1e-3),
        disturbance_t_on: Some(0.5),
        payload_waypoint: Some(1),
        payload_m_K: Some(7.0),
        payload_scheduled: false,
    };
    let doc = format!(
        "[controller]\n{}\n[plant]\n{}",
        toml::to_string(&ctrl)
            .unwrap()
            .replace("[kalman]", "[controller.kalman]")
            .replace("[lqr]", "[controller.lqr]")
            .replace("[flatness]", "[controller.flatness]")
            .replace("[qp_mpc]", "[controller.qp_mpc]")
            .replace("[adaptation]", "[controller.adaptation]")
            .replace("[drive_lag]", "[controller.drive_lag]"),
        toml::to_string(&plant).unwrap()
    );
    let cfg = DaemonConfig::from_toml_str(&doc, Path::new(".")).unwrap();
    assert_eq!(cfg.controller_config().unwrap(), ctrl);
    assert_eq!(cfg.plant, plant);
    let p = cfg.prepare().unwrap();
    assert_eq!(p.ctrl, ctrl);
    assert_eq!(p.sim, plant.sim_config(None).unwrap());
    assert_eq!(p.observer_delay, 2);
    // And nothing given: the defaults of the Rust types.
    let d = DaemonConfig::from_toml_str("", Path::new(".")).unwrap();
    assert_eq!(d.controller_config().unwrap(), ControllerConfig::default());
    assert_eq!(d.plant, PlantSettings::default());
}

#[test]
fn a_preset_is_the_base_and_keys_override_it() {
    let p = prepare("[controller]\npreset = \"robust\"\neta = 0.3\n").unwrap();
    assert_eq!(
        p.ctrl,
        ControllerConfig {
            eta: 0.3,
            ..ControllerConfig::robust()
        }
    );
    let e = prepare("[controller]\npreset = \"quick\"\n").unwrap_err();
    assert!(
        matches!(&e, ConfigError::Invalid { key, value, .. } if key == "controller.preset" && value.contains("quick")),
        "{e}"
    );
}

#[test]
fn the_sampling_time_is_the_period_and_a_different_controller_ts_is_an_error() {
    let p = prepare("[rt]\nperiod_us = 2000\n").unwrap();
    assert_eq!(p.ctrl.ts, 0.002);
    prepare("[rt]\nperiod_us = 2000\n[controller]\nts = 0.002\n").unwrap();
    let e = prepare("[rt]\nperiod_us = 2000\n[controller]\nts = 0.003\n").unwrap_err();
    assert_eq!(e.key(), "controller.ts", "{e}");
}

#[test]
fn errors_are_typed_and_name_the_key_and_value() {
    for (body, key, value) in [
        ("[controller]\nhorizn = 3\n", "controller.horizn", "3"),
        (
            "[controller]\nobserver = \"none\"\n",
            "controller.observer",
            "\"none\"",
        ),
        ("[controller]\nhorizon = 0\n", "controller.horizon", "0"),
        ("[controller]\neta = 2.0\n", "controller.eta", "2"),
        (
            "[controller.kalman]\nq_d = -1.0\n",
            "controller.kalman.q_d",
            "-1",
        ),
        ("[plant]\nsubsteps = 0\n", "plant.substeps", "0"),
        (
            "[plant]\nsigma = [0.0, 0.0, -1.0, 0.0, 0.0, 0.0]\n",
            "plant.sigma",
            "-1",
        ),
        (
            "[plant]\ndisturbance_t_on = 1.0\n",
            "plant.disturbance_t_on",
            "1",
        ),
    ] {
        match prepare(body) {
            Err(ConfigError::Invalid {
                key: k, value: v, ..
            }) => {
                assert_eq!((k.as_str(), v.as_str()), (key, value), "{body}")
            }
            other => panic!("{body}: {other:?}"),
        }
    }
    // A misspelt plant key: the file and the position.
    match prepare("[plant]\nnoize = true\n") {
        Err(ConfigError::Parse {
            line,
            column,
            message,
            ..
        }) => {
            assert_eq!((line, column), (2, 1));
            assert!(message.contains("noize"), "{message}");
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn a_params_file_that_does_not_parse_is_named_by_path_and_position_only() {
    let dir = std::env::temp_dir().join(format!("rfd-config-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let f = dir.join("bad_params.toml");
    std::fs::write(&f, "m_S = 1.0\nthis line is not toml SECRET_CONTENT\n").unwrap();
    let doc = format!("[params]\nfile = {:?}\n", f.display().to_string());
    let e = prepare(&doc).unwrap_err();
    match &e {
        ConfigError::Parse { path, line, .. } => {
            assert_eq!(path, &f);
            assert_eq!(*line, 2);
        }
        other => panic!("{other:?}"),
    }
    let msg = e.to_string();
    assert!(msg.contains("bad_params.toml:2:"), "{msg}");
    assert!(!msg.contains("SECRET_CONTENT"), "{msg}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn online_adaptation_is_read_and_run_by_the_daemon_and_bad_settings_name_the_key() {
    let body = "[controller]\npreset = \"robust\"\n[controller.adaptation]\nenabled = true\n";
    let cfg = DaemonConfig::from_toml_str(body, Path::new(".")).unwrap();
    let p = cfg.prepare().unwrap();
    assert!(p.ctrl.adaptation.enabled);
    let ctrl = rf_control::ControlLoop::new(p.params, p.ctrl, &p.traj, p.observer_delay).unwrap();
    assert!(ctrl.adapter().is_some());
    let bad = format!("{body}min_factor = 1.5\n");
    let cfg = DaemonConfig::from_toml_str(&bad, Path::new(".")).unwrap();
    match cfg.prepare() {
        Err(e @ ConfigError::Invalid { .. }) => {
            assert!(e.to_string().contains("adaptation.min_factor"), "{e}")
        }
        other => panic!("{:?}", other.err()),
    }
}

#[test]
fn drive_lag_estimation_needs_the_udp_links_delay_stated() {
    let body = "[controller]\npreset = \"robust\"\n[controller.drive_lag]\nenabled = true\n";
    // The sim backend: the plant's delay is known.
    let sim = DaemonConfig::from_toml_str(body, Path::new(".")).unwrap();
    let p = sim.prepare().unwrap();
    assert!(p.ctrl.drive_lag.enabled);
    // The udp backend: refused unless controller.delay_steps states it.
    let udp = format!("[io]\nbackend = \"udp\"\n{body}");
    let refused = DaemonConfig::from_toml_str(&udp, Path::new("."))
        .unwrap()
        .prepare()
        .err();
    assert!(
        matches!(&refused, Some(ConfigError::Invalid { key, .. }) if key == "controller.delay_steps"),
        "{refused:?}"
    );
    let stated = udp.replace("\"robust\"\n", "\"robust\"\ndelay_steps = 1\n");
    let p = DaemonConfig::from_toml_str(&stated, Path::new("."))
        .unwrap()
        .prepare()
        .unwrap();
    assert_eq!((p.ctrl.drive_lag.enabled, p.observer_delay), (true, 1));
}

#[test]
fn a_shaper_shapes_the_configured_plan_and_needs_one() {
    // The paper scenario's four moves, each ZVD-shaped: the plan lasts longer
    // by the shapers' added time, and every move ends where it did.
    let plain = prepare("[controller]\nlaw = \"flatness\"\n").unwrap();
    let p = prepare("[controller]\nlaw = \"flatness\"\nshaper = \"zvd\"\n").unwrap();
    assert!(rf_control::shaping::is_shaped(&p.traj));
    let added: f64 = p.traj.moves().iter().map(|m| m.added_time()).sum();
    assert!(added > 4.0 * 0.2, "{added}");
    let (d0, d1) = (plain.traj.duration(), p.traj.duration());
    assert!(
        (d1 - d0 - added).abs() <= 2.0 * p.ctrl.ts,
        "{d0} + {added} vs {d1}"
    );
    for (a, b) in plain.traj.moves().iter().zip(p.traj.moves()) {
        assert_eq!((a.from, a.to), (b.from, b.to));
    }
    // A trajectory without its plan cannot be shaped: the error names the key.
    let dir = std::env::temp_dir().join(format!("rf-shaper-csv-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let csv = dir.join("plain.csv");
    let mut text = Vec::new();
    rf_traj::write_csv(&plain.traj, &mut text).unwrap();
    let no_plan: String = String::from_utf8(text)
        .unwrap()
        .lines()
        .filter(|l| !(l.starts_with("# start") || l.starts_with("# move")))
        .map(|l| format!("{l}\n"))
        .collect();
    std::fs::write(&csv, no_plan).unwrap();
    let body = format!(
        "[controller]\nlaw = \"flatness\"\nshaper = \"zvd\"\n[trajectory]\nsource = \"csv\"\ncsv = \"{}\"\n",
        csv.display()
    );
    let e = prepare(&body).unwrap_err().to_string();
    assert!(e.contains("shaper"), "{e}");
}

#[test]
fn the_industrial_source_is_the_industrial_scenario_for_the_configured_mast() {
    let p = rf_model::Params::industrial_mast();
    let body = format!(
        "{}\n[trajectory]\nsource = \"industrial\"\n",
        params_toml(&p)
    );
    let got = prepare(&body).unwrap().traj;
    let want = rf_traj::industrial_scenario(p.l, got.ts).unwrap();
    assert_eq!(got.len(), want.len());
    for k in 0..want.len() {
        assert_eq!(got.y_at_index(k), want.y_at_index(k), "sample {k}");
        assert_eq!(got.x_at_index(k), want.x_at_index(k), "sample {k}");
    }
    // Its own limits, not the paper's: the carriage moves faster than 2 m/s.
    let v_y = (0..got.len())
        .map(|k| got.y_at_index(k)[1].abs())
        .fold(0.0, f64::max);
    assert!(v_y > rf_traj::Limits::PAPER.v_y, "{v_y}");
    // The first move only, and the moves key's error.
    let one = format!(
        "{}\n[trajectory]\nsource = \"industrial\"\nmoves = 1\n",
        params_toml(&p)
    );
    assert_eq!(prepare(&one).unwrap().traj.moves().len(), 1);
    let bad = format!(
        "{}\n[trajectory]\nsource = \"industrial\"\nmoves = 9\n",
        params_toml(&p)
    );
    let e = prepare(&bad).unwrap_err().to_string();
    assert!(e.contains("trajectory.moves") && e.contains('9'), "{e}");
}

/// `[params]` of `p` as a TOML table.
fn params_toml(p: &rf_model::Params) -> String {
    let body = p.to_toml_string();
    format!(
        "[params]\n{}",
        body.lines().skip(1).collect::<Vec<_>>().join("\n")
    )
}
