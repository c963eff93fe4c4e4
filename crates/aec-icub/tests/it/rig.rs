//! Eye-rig kinematics, joint semantics, limits and the gaze reset.

use aec_icub::{
    Bounds, Eye, EyeCommand, EyeRig, EyeRigParams, EyeRigValidParams, IcubError, IcubParamsError,
    RigState, VergenceLimit, azimuth_elevation_deg, direction, fixation_vergence_deg,
};
use glam::{DVec2, DVec3};
use proptest::prelude::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn icub() -> EyeRigValidParams {
    EyeRigParams::default().check().unwrap()
}

const CENTRE: DVec2 = DVec2::new(160.0, 120.0);

#[test]
fn desired_vergence_is_eq_15() {
    // 2 atan(0.034 / 1) = 3.8946 deg; the paper's reset range [0.3, 3] m maps to
    // [1.2986, 12.9319] deg, inside [0.2, 16.3].
    assert!((fixation_vergence_deg(0.068, 1.0) - 3.894_612_7).abs() < 1e-6);
    assert!((fixation_vergence_deg(0.068, 0.3) - 12.931_864).abs() < 1e-5);
    assert!((fixation_vergence_deg(0.068, 3.0) - 1.298_649).abs() < 1e-5);
}

#[test]
fn fixating_straight_ahead_projects_to_the_exact_image_centre() {
    let mut rig = EyeRig::new(icub(), 1.0).unwrap();
    for k in 0..=27 {
        let d = 0.3 + 0.1 * f64::from(k);
        rig.look_straight_ahead(d).unwrap();
        let target = DVec3::new(0.0, 0.0, d);
        for eye in [Eye::Left, Eye::Right] {
            let p = rig.eye_pose(eye).project(target, rig.params()).unwrap();
            assert!((p - CENTRE).length() < 0.01, "d {d} {eye:?}: {p}");
        }
        let fixation = rig.fixation_point().unwrap();
        assert!((fixation - target).length() < 1e-9 * d);
    }
}

#[test]
fn positive_vergence_converges_and_positive_pan_tilt_look_right_and_up() {
    let mut rig = EyeRig::new(icub(), 1.0).unwrap();
    let left = rig.eye_pose(Eye::Left);
    let right = rig.eye_pose(Eye::Right);
    assert!(left.position.x < 0.0 && right.position.x > 0.0);
    // Converging: the left eye looks right (+x), the right eye left.
    assert!((left.rotation * DVec3::Z).x > 0.0);
    assert!((right.rotation * DVec3::Z).x < 0.0);
    rig.set_state(RigState {
        pan: 10.0,
        tilt: 5.0,
        vergence: 2.0,
        pan_velocity: 0.0,
        tilt_velocity: 0.0,
    })
    .unwrap();
    let gaze = rig.gaze_direction();
    assert!(
        gaze.x > 0.0 && gaze.y < 0.0,
        "right is +x, up is -y: {gaze}"
    );
    assert!((rig.eye_azimuth_deg(Eye::Left) - 11.0).abs() < 1e-12);
    assert!((rig.eye_azimuth_deg(Eye::Right) - 9.0).abs() < 1e-12);
    // Tilt turns about the eye axis: the eye centres stay at (+-d_E/2, 0, 0).
    assert_eq!(
        rig.eye_pose(Eye::Left).position,
        DVec3::new(-0.034, 0.0, 0.0)
    );
}

#[test]
fn action_semantics_velocity_for_pan_tilt_angle_for_vergence() {
    let params = EyeRigParams {
        pan_tilt_gain: 0.5,
        ..EyeRigParams::default()
    }
    .check()
    .unwrap();
    let mut rig = EyeRig::new(params, 1.0).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let v0 = rig.state().vergence;
    let cmd = EyeCommand {
        pan: 4.0,
        tilt: -2.0,
        vergence: 0.5,
    };
    let outcome = rig.step(cmd, &mut rng);
    assert!(!outcome.gaze_reset());
    let s = rig.state();
    assert_eq!(s.pan_velocity, 2.0);
    assert_eq!(s.tilt_velocity, -1.0);
    assert!((s.pan - 0.2).abs() < 1e-12);
    assert!((s.tilt + 0.1).abs() < 1e-12);
    assert!((s.vergence - v0 - 0.5).abs() < 1e-12);
    // A zero action keeps the velocity: the eyes keep moving.
    rig.step(EyeCommand::default(), &mut rng);
    let s = rig.state();
    assert_eq!(s.pan_velocity, 2.0);
    assert!((s.pan - 0.4).abs() < 1e-12);
    assert!((s.tilt + 0.2).abs() < 1e-12);
    assert!((s.vergence - v0 - 0.5).abs() < 1e-12);
}

#[test]
fn reaching_a_limit_exactly_is_not_leaving_it() {
    let mut rig = EyeRig::new(icub(), 1.0).unwrap();
    let mut state = rig.state();
    state.pan = 14.0;
    state.pan_velocity = 10.0;
    rig.set_state(state).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let outcome = rig.step(EyeCommand::default(), &mut rng);
    assert!(!outcome.gaze_reset());
    assert!((rig.state().pan - 15.0).abs() < 1e-12);
    let outcome = rig.step(EyeCommand::default(), &mut rng);
    assert!(outcome.gaze_reset() && outcome.out_of_range.pan);
    assert!(!outcome.out_of_range.tilt && !outcome.out_of_range.vergence);
}

#[test]
fn a_non_finite_action_resets_instead_of_poisoning_the_state() {
    let mut rig = EyeRig::new(icub(), 1.0).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    for cmd in [
        EyeCommand {
            pan: f64::NAN,
            ..EyeCommand::default()
        },
        EyeCommand {
            tilt: f64::INFINITY,
            ..EyeCommand::default()
        },
        EyeCommand {
            vergence: f64::NAN,
            ..EyeCommand::default()
        },
    ] {
        assert!(rig.step(cmd, &mut rng).gaze_reset());
        let s = rig.state();
        assert!(s.pan == 0.0 && s.tilt == 0.0 && s.pan_velocity == 0.0 && s.tilt_velocity == 0.0);
        assert!(s.vergence.is_finite());
    }
}

fn rig_state() -> impl Strategy<Value = RigState> {
    (
        -15.0..=15.0f64,
        -15.0..=15.0f64,
        0.2..=16.3f64,
        -40.0..=40.0f64,
        -40.0..=40.0f64,
    )
        .prop_map(
            |(pan, tilt, vergence, pan_velocity, tilt_velocity)| RigState {
                pan,
                tilt,
                vergence,
                pan_velocity,
                tilt_velocity,
            },
        )
}

fn command() -> impl Strategy<Value = EyeCommand> {
    let action = prop::sample::select(vec![
        -16.0, -8.0, -4.0, -2.0, -1.0, -0.5, 0.0, 0.5, 1.0, 2.0, 4.0, 8.0, 16.0,
    ]);
    (action.clone(), action.clone(), action).prop_map(|(pan, tilt, vergence)| EyeCommand {
        pan,
        tilt,
        vergence,
    })
}

proptest! {
    #[test]
    fn aiming_at_a_point_projects_it_to_both_image_centres(
        azimuth in -14.0..14.0f64,
        elevation in -14.0..14.0f64,
        distance in 0.3..3.0f64,
    ) {
        let mut rig = EyeRig::new(icub(), 1.0).unwrap();
        let target = distance * direction(azimuth, elevation);
        rig.aim_at(target).unwrap();
        for eye in [Eye::Left, Eye::Right] {
            let p = rig.eye_pose(eye).project(target, rig.params()).unwrap();
            prop_assert!((p - CENTRE).length() < 0.01, "{eye:?}: {p}");
        }
        let s = rig.state();
        // Tilt is the target's elevation; pan is close to its azimuth: the mean of the two eye
        // azimuths differs from the cyclopean azimuth by parallax only, about
        // (d_E / 2d)^2 sin(2 azimuth) / 2 rad, i.e. 0.17 deg at 0.3 m and 14 deg.
        prop_assert!((s.tilt - elevation).abs() < 1e-9);
        prop_assert!((s.pan - azimuth).abs() < 0.2);
        let fixation = rig.fixation_point().unwrap();
        prop_assert!((fixation - target).length() < 1e-9);
    }

    #[test]
    fn direction_and_azimuth_elevation_are_inverse(
        azimuth in -80.0..80.0f64,
        elevation in -80.0..80.0f64,
        length in 0.1..10.0f64,
    ) {
        let (a, e) = azimuth_elevation_deg(length * direction(azimuth, elevation));
        prop_assert!((a - azimuth).abs() < 1e-9 && (e - elevation).abs() < 1e-9);
    }

    #[test]
    fn leaving_any_range_triggers_exactly_the_documented_reset(
        state in rig_state(),
        cmd in command(),
        seed in any::<u64>(),
    ) {
        let params = icub();
        let mut rig = EyeRig::new(params.clone(), 1.0).unwrap();
        rig.set_state(state).unwrap();
        // The documented order: actions change velocities/vergence, then integration.
        let pan_velocity = state.pan_velocity + cmd.pan;
        let tilt_velocity = state.tilt_velocity + cmd.tilt;
        let pan = state.pan + pan_velocity * 0.1;
        let tilt = state.tilt + tilt_velocity * 0.1;
        let vergence = state.vergence + cmd.vergence;
        let out_pan = !(-15.0..=15.0).contains(&pan);
        let out_tilt = !(-15.0..=15.0).contains(&tilt);
        let out_vergence = !(0.2..=16.3).contains(&vergence);
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut twin = rng.clone();
        let outcome = rig.step(cmd, &mut rng);
        prop_assert_eq!(outcome.out_of_range.pan, out_pan);
        prop_assert_eq!(outcome.out_of_range.tilt, out_tilt);
        prop_assert_eq!(outcome.out_of_range.vergence, out_vergence);
        let s = rig.state();
        if out_pan || out_tilt || out_vergence {
            let d = outcome.reset_fixation_distance.unwrap();
            prop_assert!((0.3..=3.0).contains(&d));
            // The reset draw is the next value of the rig's random stream...
            let expected = {
                let mut other = EyeRig::new(params, 1.0).unwrap();
                other.reset_gaze(&mut twin)
            };
            prop_assert_eq!(d, expected);
            // ...and the gaze is straight ahead, still, fixating that distance.
            prop_assert_eq!((s.pan, s.tilt, s.pan_velocity, s.tilt_velocity), (0.0, 0.0, 0.0, 0.0));
            prop_assert!((s.vergence - fixation_vergence_deg(0.068, d)).abs() < 1e-12);
            let fixation = rig.fixation_point().unwrap();
            prop_assert!((fixation - DVec3::new(0.0, 0.0, d)).length() < 1e-9);
        } else {
            prop_assert!(outcome.reset_fixation_distance.is_none());
            prop_assert_eq!(s.pan_velocity, pan_velocity);
            prop_assert_eq!(s.tilt_velocity, tilt_velocity);
            prop_assert_eq!(s.pan, pan);
            prop_assert_eq!(s.tilt, tilt);
            prop_assert_eq!(s.vergence, vergence);
            // No reset: the random stream is untouched.
            prop_assert_eq!(rng, twin);
        }
    }

    /// `vergence_limit = clamp`: a vergence past a bound stops at it without a reset, and pan
    /// and tilt still reset exactly as with the paper's rule.
    #[test]
    fn clamped_vergence_stops_at_its_bound_without_a_reset(
        state in rig_state(),
        cmd in command(),
        seed in any::<u64>(),
    ) {
        let clamped = EyeRigParams { vergence_limit: VergenceLimit::Clamp, ..Default::default() }
            .check()
            .unwrap();
        let mut rig = EyeRig::new(clamped, 1.0).unwrap();
        let mut paper = EyeRig::new(icub(), 1.0).unwrap();
        rig.set_state(state).unwrap();
        paper.set_state(state).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let outcome = rig.step(cmd, &mut rng);
        let paper_outcome = paper.step(cmd, &mut ChaCha8Rng::seed_from_u64(seed));
        let out_pan_tilt = paper_outcome.out_of_range.pan || paper_outcome.out_of_range.tilt;
        prop_assert!(!outcome.out_of_range.vergence);
        prop_assert_eq!(outcome.gaze_reset(), out_pan_tilt);
        if out_pan_tilt {
            prop_assert_eq!(rig.state(), paper.state());
        } else {
            let want = (state.vergence + cmd.vergence).clamp(0.2, 16.3);
            prop_assert_eq!(rig.state().vergence, want);
            let pan_velocity = state.pan_velocity + cmd.pan;
            prop_assert_eq!(rig.state().pan_velocity, pan_velocity);
            prop_assert_eq!(rig.state().pan, state.pan + pan_velocity * 0.1);
        }
    }
}

#[test]
fn bad_parameters_are_typed_errors_naming_the_value() {
    let base = EyeRigParams::default();
    let err = |p: EyeRigParams| p.check().unwrap_err();
    assert!(matches!(
        err(EyeRigParams {
            width: 0,
            ..base.clone()
        }),
        IcubParamsError::ZeroImageSize { width: 0, .. }
    ));
    assert!(matches!(
        err(EyeRigParams {
            horizontal_fov_deg: 180.0,
            ..base.clone()
        }),
        IcubParamsError::OutOfRange {
            name: "horizontal_fov_deg",
            ..
        }
    ));
    assert!(matches!(
        err(EyeRigParams {
            baseline: -0.068,
            ..base.clone()
        }),
        IcubParamsError::NotPositive {
            name: "baseline",
            ..
        }
    ));
    assert!(matches!(
        err(EyeRigParams {
            iteration_s: f64::NAN,
            ..base.clone()
        }),
        IcubParamsError::NotFinite {
            name: "iteration_s",
            ..
        }
    ));
    assert!(matches!(
        err(EyeRigParams {
            pan_range_deg: Bounds::new(15.0, -15.0),
            ..base.clone()
        }),
        IcubParamsError::EmptyRange {
            name: "pan_range_deg",
            ..
        }
    ));
    assert!(matches!(
        err(EyeRigParams {
            tilt_range_deg: Bounds::new(1.0, 15.0),
            ..base.clone()
        }),
        IcubParamsError::RangeExcludesStraightAhead {
            name: "tilt_range_deg",
            ..
        }
    ));
    // Fixating 0.2 m needs 19.3 deg of vergence, beyond 16.3.
    assert!(matches!(
        err(EyeRigParams {
            reset_fixation_range: Bounds::new(0.2, 3.0),
            ..base.clone()
        }),
        IcubParamsError::ResetOutsideVergenceRange { .. }
    ));
    assert!(matches!(
        err(EyeRigParams {
            vergence_range_deg: Bounds::new(-1.0, 16.3),
            ..base.clone()
        }),
        IcubParamsError::OutOfRange {
            name: "vergence_range_deg",
            ..
        }
    ));
    assert!(base.check().is_ok());
}

#[test]
fn states_outside_the_ranges_are_rejected_and_leave_the_rig_unchanged() {
    let mut rig = EyeRig::new(icub(), 1.0).unwrap();
    let before = rig.state();
    let mut bad = before;
    bad.vergence = 20.0;
    assert!(matches!(
        rig.set_state(bad),
        Err(IcubError::RigStateOutOfRange {
            joint: "vergence",
            ..
        })
    ));
    assert_eq!(rig.state(), before);
    // 0.1 m straight ahead needs 37.6 deg of vergence.
    assert!(EyeRig::new(icub(), 0.1).is_err());
    assert!(rig.aim_at(DVec3::new(0.0, 0.0, -1.0)).is_err());
}

#[test]
fn params_round_trip_through_serde_with_defaults_for_missing_fields() {
    let json = r#"{ "baseline": 0.07, "pan_range_deg": { "min": -10.0, "max": 10.0 } }"#;
    let params: EyeRigParams = serde_json::from_str(json).unwrap();
    assert_eq!(params.baseline, 0.07);
    assert_eq!(params.width, 320);
    let valid = params.check().unwrap();
    assert_eq!(valid.pan_range_deg(), Bounds::symmetric(10.0));
    assert!((valid.focal_px() - 160.0).abs() < 1e-12);
    assert!(serde_json::from_str::<EyeRigParams>(r#"{ "basline": 0.07 }"#).is_err());
}
