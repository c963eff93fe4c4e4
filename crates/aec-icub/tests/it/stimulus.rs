//! Stimulus motion, its conventions relative to the eyes, the training draw and the ground
//! truth.

use aec_icub::{
    Bounds, EyeRig, EyeRigParams, GroundTruth, IcubError, IcubParamsError, RigState, Stimulus,
    StimulusParams, StimulusShape, StimulusState, TrainingDrawParams, TrainingDrawValidParams,
    fixation_vergence_deg,
};
use glam::DVec3;
use proptest::prelude::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn stimulus(state: StimulusState) -> Stimulus {
    Stimulus::new(StimulusParams::default().check().unwrap(), state).unwrap()
}

#[test]
fn stimulus_moves_by_velocity_times_time_and_reverses_at_each_bound() {
    let mut s = stimulus(StimulusState {
        azimuth_velocity: 7.5,
        elevation_velocity: -5.0,
        depth_velocity: 0.375,
        ..StimulusState::at(29.5, -29.8, 2.4)
    });
    let reversals = s.step(0.1);
    let st = s.state();
    // 29.5 + 0.75 = 30.25 -> reflected to 29.75; -29.8 - 0.5 -> -29.7; 2.4375 stays.
    assert!((st.azimuth_deg - 29.75).abs() < 1e-12);
    assert_eq!(st.azimuth_velocity, -7.5);
    assert!((st.elevation_deg + 29.7).abs() < 1e-12);
    assert_eq!(st.elevation_velocity, 5.0);
    assert!((st.distance - 2.4375).abs() < 1e-12);
    assert_eq!(st.depth_velocity, 0.375);
    assert!(reversals.azimuth && reversals.elevation && !reversals.depth);
    // Free motion away from the bounds.
    let mut s = stimulus(StimulusState {
        azimuth_velocity: 3.0,
        ..StimulusState::at(0.0, 0.0, 1.5)
    });
    for _ in 0..10 {
        s.step(0.1);
    }
    assert!((s.state().azimuth_deg - 3.0).abs() < 1e-12);
}

proptest! {
    #[test]
    fn the_stimulus_never_leaves_its_ranges(
        az in -30.0..=30.0f64, el in -30.0..=30.0f64, d in 1.0..=2.5f64,
        vaz in -200.0..200.0f64, vel in -200.0..200.0f64, vd in -20.0..20.0f64,
        steps in 1usize..50,
    ) {
        let mut s = stimulus(StimulusState {
            azimuth_velocity: vaz,
            elevation_velocity: vel,
            depth_velocity: vd,
            ..StimulusState::at(az, el, d)
        });
        for _ in 0..steps {
            s.step(0.1);
            let st = s.state();
            prop_assert!((-30.0..=30.0).contains(&st.azimuth_deg));
            prop_assert!((-30.0..=30.0).contains(&st.elevation_deg));
            prop_assert!((1.0..=2.5).contains(&st.distance));
            prop_assert_eq!(st.azimuth_velocity.abs(), vaz.abs());
            prop_assert_eq!(st.depth_velocity.abs(), vd.abs());
        }
    }

    #[test]
    fn pan_and_tilt_equal_to_azimuth_and_elevation_look_at_the_stimulus(
        az in -15.0..=15.0f64, el in -15.0..=15.0f64, d in 1.0..=2.5f64,
    ) {
        let s = stimulus(StimulusState::at(az, el, d));
        let mut rig = EyeRig::new(EyeRigParams::default().check().unwrap(), 1.0).unwrap();
        rig.set_state(RigState { pan: az, tilt: el, vergence: 2.0, pan_velocity: 0.0, tilt_velocity: 0.0 }).unwrap();
        prop_assert!((rig.gaze_direction() - s.direction()).length() < 1e-12);
        // The plane faces the cyclopean point: its normal is along the line of sight, and it
        // is upright for the gaze.
        let m = s.orientation();
        prop_assert!((m.col(2) - s.direction()).length() < 1e-12);
        prop_assert!((s.centre() - d * s.direction()).length() < 1e-12);
    }
}

#[test]
fn slant_and_tilt_turn_the_plane_about_its_own_axes() {
    let s = stimulus(StimulusState {
        slant_deg: 30.0,
        tilt_deg: 0.0,
        ..StimulusState::at(0.0, 0.0, 2.0)
    });
    let m = s.orientation();
    // Positive slant brings the right edge nearer.
    assert!(m.col(0).z < 0.0 && m.col(0).x > 0.0);
    assert!((m.col(1) - DVec3::Y).length() < 1e-12);
    let s = stimulus(StimulusState {
        tilt_deg: 20.0,
        ..StimulusState::at(0.0, 0.0, 2.0)
    });
    let m = s.orientation();
    // Positive tilt brings the top edge nearer (the down axis points away).
    assert!(m.col(1).z > 0.0);
    assert!((m.col(0) - DVec3::X).length() < 1e-12);
}

#[test]
fn a_sphere_stimulus_has_its_nearest_point_at_the_object_distance() {
    let params = StimulusParams {
        shape: StimulusShape::Sphere { diameter: 0.5 },
        ..StimulusParams::default()
    }
    .check()
    .unwrap();
    let s = Stimulus::new(params, StimulusState::at(10.0, 0.0, 1.2)).unwrap();
    assert!((s.centre().length() - 1.45).abs() < 1e-12);
    assert!((s.target_point().length() - 1.2).abs() < 1e-12);
    assert_eq!(s.object_distance(), 1.2);
}

#[test]
fn stimulus_states_and_params_outside_their_ranges_are_errors() {
    let params = StimulusParams::default().check().unwrap();
    assert!(matches!(
        Stimulus::new(params.clone(), StimulusState::at(31.0, 0.0, 1.5)),
        Err(IcubError::StimulusOutOfRange {
            field: "azimuth_deg",
            ..
        })
    ));
    assert!(Stimulus::new(params.clone(), StimulusState::at(0.0, 0.0, 0.9)).is_err());
    assert!(
        Stimulus::new(
            params,
            StimulusState {
                depth_velocity: f64::NAN,
                ..StimulusState::at(0.0, 0.0, 1.5)
            }
        )
        .is_err()
    );
    assert!(matches!(
        StimulusParams {
            shape: StimulusShape::Plane { width: 0.0 },
            ..StimulusParams::default()
        }
        .check(),
        Err(IcubParamsError::NotPositive {
            name: "shape.width",
            ..
        })
    ));
    assert!(matches!(
        StimulusParams {
            distance_range: Bounds::new(0.0, 2.0),
            ..StimulusParams::default()
        }
        .check(),
        Err(IcubParamsError::NotPositive { .. })
    ));
}

#[test]
fn the_training_draw_is_seeded_centred_and_within_the_paper_ranges() {
    let draw = TrainingDrawValidParams::default();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let mut seen = [false; 5];
    let mut sum_velocity = 0.0;
    for _ in 0..400 {
        let setup = draw.draw(5, &mut rng).unwrap();
        seen[setup.texture] = true;
        let s = setup.stimulus;
        assert_eq!((s.azimuth_deg, s.elevation_deg), (0.0, 0.0));
        assert!((1.0..=2.5).contains(&s.distance));
        assert!((0.3..=3.0).contains(&setup.fixation_distance));
        assert!(s.azimuth_velocity.abs() <= 7.5 && s.elevation_velocity.abs() <= 7.5);
        assert!(s.depth_velocity.abs() <= 0.375);
        assert_eq!((s.slant_deg, s.tilt_deg), (0.0, 0.0));
        sum_velocity += s.azimuth_velocity;
    }
    assert!(seen.iter().all(|&x| x), "every texture is drawn");
    assert!((sum_velocity / 400.0).abs() < 1.0, "velocities are centred");
    // Same seed, same intervals.
    let a: Vec<_> = (0..10)
        .scan(ChaCha8Rng::seed_from_u64(3), |r, _| draw.draw(100, r).ok())
        .collect();
    let b: Vec<_> = (0..10)
        .scan(ChaCha8Rng::seed_from_u64(3), |r, _| draw.draw(100, r).ok())
        .collect();
    assert_eq!(a, b);
    assert_eq!(draw.draw(0, &mut rng), Err(IcubError::NoTextures));
}

#[test]
fn the_slanted_variant_draws_slant_and_tilt() {
    let draw = TrainingDrawParams {
        distance_range: Bounds::new(0.3, 1.5),
        slant_range_deg: Some(Bounds::symmetric(45.0)),
        tilt_range_deg: Some(Bounds::symmetric(30.0)),
        ..TrainingDrawParams::default()
    }
    .check()
    .unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let setups: Vec<_> = (0..50).map(|_| draw.draw(1, &mut rng).unwrap()).collect();
    assert!(setups.iter().all(|s| s.stimulus.slant_deg.abs() <= 45.0
        && s.stimulus.tilt_deg.abs() <= 30.0
        && (0.3..=1.5).contains(&s.stimulus.distance)));
    assert!(setups.iter().any(|s| s.stimulus.slant_deg != 0.0));
    assert!(
        TrainingDrawParams {
            slant_range_deg: Some(Bounds::new(-90.0, 10.0)),
            ..TrainingDrawParams::default()
        }
        .check()
        .is_err()
    );
}

#[test]
fn ground_truth_errors_follow_eq_15_and_the_velocity_definition() {
    let mut rig = EyeRig::new(EyeRigParams::default().check().unwrap(), 1.0).unwrap();
    rig.set_state(RigState {
        pan: 2.0,
        tilt: -1.0,
        vergence: 3.0,
        pan_velocity: 4.0,
        tilt_velocity: -1.0,
    })
    .unwrap();
    let s = stimulus(StimulusState {
        azimuth_velocity: 6.0,
        elevation_velocity: -3.0,
        ..StimulusState::at(3.0, -0.5, 2.0)
    });
    let gt = GroundTruth::of(&rig, &s);
    let desired = fixation_vergence_deg(0.068, 2.0);
    assert!((gt.desired_vergence_deg - desired).abs() < 1e-12);
    assert!((gt.vergence_error_deg - (3.0 - desired)).abs() < 1e-12);
    // (6 - 4) deg/s * 0.1 s and (-3 - -1) deg/s * 0.1 s.
    assert!((gt.pan_velocity_error - 0.2).abs() < 1e-12);
    assert!((gt.tilt_velocity_error + 0.2).abs() < 1e-12);
    assert!((gt.azimuth_error_deg - 1.0).abs() < 1e-12);
    assert!((gt.elevation_error_deg - 0.5).abs() < 1e-12);
    assert_eq!(gt.object_distance, 2.0);
}
