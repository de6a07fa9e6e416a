//! The settings schema: spellings, defaults, presets, unknown keys and rules.

mod common;

use common::config;
use rf_control::settings::{choice_names, controller_from_table, from_table, Choices};
use rf_control::{
    ControllerConfig, HorizontalLaw, ObserverKind, PlantModel, PlantSettings, Preset,
    ReferenceMethod,
};
use rf_model::CageInertia;

fn table(s: &str) -> toml::Table {
    toml::from_str(s).unwrap()
}

#[test]
fn every_choice_is_spelled_snake_case_and_reads_back() {
    assert_eq!(
        ObserverKind::names(),
        ["state", "finite_difference", "kalman", "kalman_modal"]
    );
    assert_eq!(CageInertia::names(), ["paper", "energy"]);
    assert_eq!(ReferenceMethod::names(), ["paper", "blended"]);
    assert_eq!(Preset::names(), ["paper", "robust"]);
    assert_eq!(PlantModel::names(), ["design", "truth"]);
    assert_eq!(
        HorizontalLaw::names(),
        [
            "mpc",
            "lqr_preview",
            "flatness",
            "feedforward_only",
            "qp_mpc"
        ]
    );
    for (field, names) in choice_names() {
        let key = field.rsplit('.').next().unwrap();
        for name in &names {
            assert!(
                name.chars().all(|c| c.is_ascii_lowercase() || c == '_'),
                "{field}: {name}"
            );
            // Every spelling is accepted by the table of its own section.
            let doc = format!("{key} = {name:?}");
            if field.starts_with("controller.") {
                controller_from_table(table(&doc)).unwrap_or_else(|e| panic!("{doc}: {e}"));
            } else {
                toml::from_str::<PlantSettings>(&doc).unwrap_or_else(|e| panic!("{doc}: {e}"));
            }
        }
    }
}

#[test]
fn defaults_round_trip_through_toml_and_an_empty_table_is_the_paper() {
    let d = ControllerConfig::default();
    let s = toml::to_string(&d).unwrap();
    assert_eq!(toml::from_str::<ControllerConfig>(&s).unwrap(), d);
    assert_eq!(controller_from_table(toml::Table::new()).unwrap(), d);
    assert_eq!(ControllerConfig::paper(), d);
    let r = ControllerConfig::robust();
    let s = toml::to_string(&r).unwrap();
    assert_eq!(toml::from_str::<ControllerConfig>(&s).unwrap(), r);
    let p = PlantSettings::default();
    assert_eq!(
        toml::from_str::<PlantSettings>(&toml::to_string(&p).unwrap()).unwrap(),
        p
    );
    // The MPC's defaults other than mu are mpc-core's own.
    let m = d.mpc_config();
    let md = mpc_core::MpcConfig::default();
    assert_eq!(
        (m.eta, m.iterations, m.armijo),
        (md.eta, md.iterations, md.armijo)
    );
    assert_eq!(m.penalty_weight, md.penalty_weight);
}

#[test]
fn a_preset_is_the_base_and_the_other_keys_override_it() {
    let c = controller_from_table(table(
        "preset = \"robust\"\nhorizon = 60\n[kalman]\nq_d = 0.1\n",
    ))
    .unwrap();
    let r = ControllerConfig::robust();
    assert_eq!(c.horizon, 60);
    assert_eq!(c.kalman.q_d, 0.1);
    assert_eq!(c.kalman.q_higher_modes, r.kalman.q_higher_modes);
    assert_eq!(
        ControllerConfig {
            horizon: r.horizon,
            kalman: r.kalman,
            ..c
        },
        r
    );
    assert_eq!(r.observer, ObserverKind::KalmanModal);
    assert_eq!(r.cage_inertia, CageInertia::FromEnergy);
    assert_eq!((r.horizon, r.eta, r.mu), (50, 0.5, 1e-5));
    assert_eq!(r.reference, ReferenceMethod::Blended);
    r.validate().unwrap();
    let e = controller_from_table(table("preset = \"fast\"")).unwrap_err();
    assert!(e.to_string().contains("fast"), "{e}");
}

#[test]
fn unknown_keys_and_spellings_are_errors_naming_them() {
    let e = controller_from_table(table("horizn = 3")).unwrap_err();
    assert_eq!(e.key, "horizn", "{e}");
    let e = controller_from_table(table("observer = \"none\"")).unwrap_err();
    assert_eq!(e.key, "observer", "{e}");
    assert!(
        e.message.contains("none") && e.message.contains("kalman_modal"),
        "{e}"
    );
    let e = controller_from_table(table("horizon = \"long\"")).unwrap_err();
    assert_eq!(e.key, "horizon", "{e}");
    let e = controller_from_table(table("[kalman]\nq = 1.0")).unwrap_err();
    assert_eq!(e.key, "kalman.q", "{e}");
    let e = controller_from_table(table("[kalman]\nq_d = \"x\"")).unwrap_err();
    assert_eq!(e.key, "kalman.q_d", "{e}");
    let e = from_table::<PlantSettings>(&table("seed = 1\nnoise = 1")).unwrap_err();
    assert_eq!(e.key, "noise", "{e}");
    let e = from_table::<PlantSettings>(&table("sigma = [1.0]")).unwrap_err();
    assert_eq!(e.key, "sigma", "{e}");
}

#[test]
fn validate_names_the_field_and_the_value() {
    for (cfg, field) in [
        (config(|c| c.horizon = 0), "horizon"),
        (config(|c| c.eta = 1.5), "eta"),
        (config(|c| c.delay_steps = Some(17)), "delay_steps"),
    ] {
        let e = cfg.validate().unwrap_err().to_string();
        assert!(e.contains(field), "{e}");
    }
    let mut k = ControllerConfig::default();
    k.kalman.q_d = f64::NAN;
    assert!(k.validate().unwrap_err().to_string().contains("kalman.q_d"));
    for (doc, field) in [
        ("kind = \"truth\"\nmodes = 9", "modes"),
        ("substeps = 0", "substeps"),
        ("sigma = [0.0, 0.0, -1.0, 0.0, 0.0, 0.0]", "sigma"),
        ("disturbance_t_on = 1.0", "disturbance_t_on"),
        ("payload_waypoint = 1", "payload_waypoint"),
        ("payload_m_K = 9.0", "payload_m_K"),
    ] {
        let s: PlantSettings = toml::from_str(doc).unwrap();
        let e = s.validate().unwrap_err().to_string();
        assert!(e.contains(field), "{doc}: {e}");
    }
}

#[test]
fn plant_settings_resolve_to_the_run_description() {
    let s: PlantSettings = toml::from_str(
        "kind = \"truth\"\nmodes = 2\nnoise = true\ndelay_steps = 1\nseed = 7\n\
         disturbance_v_1 = 0.01\npayload_waypoint = 1\npayload_m_K = 9.0\n",
    )
    .unwrap();
    let sim = s.sim_config(None).unwrap();
    match sim.plant {
        rf_control::PlantKind::Truth(t) => assert_eq!(
            (t.modes, t.substeps),
            (2, rf_model::truth::TruthConfig::default().substeps)
        ),
        other => panic!("{other:?}"),
    }
    assert_eq!(sim.sensors, rf_control::SensorConfig::RIG);
    assert!(sim.rig_noise);
    assert_eq!((sim.delay_steps, sim.seed), (1, 7));
    assert_eq!(sim.disturbance.unwrap().t_on, 0.0);
    let pc = sim.payload.unwrap();
    assert_eq!((pc.waypoint, pc.m_K, pc.scheduled), (1, 9.0, true));
    let ideal = PlantSettings::default().sim_config(None).unwrap();
    assert_eq!(ideal, rf_control::SimConfig::default());
}
