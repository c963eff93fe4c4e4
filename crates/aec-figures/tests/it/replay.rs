//! `aec replay` on the tiny run: the recorded trials are the testing protocol's (each ends with
//! the row `tests.csv` has for it at the last test point, to the last digit), and the GIF holds
//! one frame per iteration of every trial, of the size the layout gives.

use std::fs;

use aec_experiment::agent::Model;
use aec_experiment::run_data::TrainedRun;
use aec_experiment::testing::{csv_row, test_trials};
use aec_experiment::textures::TextureSet;
use aec_figures::replay::{ReplayAgent, ReplayOptions, draw_replay, record_trials, spread_trials};
use image::AnimationDecoder;
use image::codecs::gif::GifDecoder;

use crate::figures::{temp, tiny_run};

#[test]
fn a_replay_ends_each_trial_with_the_errors_of_tests_csv() {
    let run = TrainedRun::open(tiny_run()).expect("open");
    let config = &run.config;
    let textures = TextureSet::load(config).expect("textures");
    let all = test_trials(config, textures.test.len());
    let trials = spread_trials(&all, 3);
    assert_eq!(trials.len(), 3);
    assert_eq!(trials[0].index, 0);
    assert!(trials.windows(2).all(|w| w[0].index < w[1].index));

    let recorded = record_trials(config, &textures, &run.state.model, &trials).expect("record");
    let csv = fs::read_to_string(tiny_run().join("tests.csv")).expect("tests.csv");
    for r in &recorded {
        assert_eq!(r.frames.len() as u64, config.config().testing.iterations);
        let row = csv_row(run.state.iteration, &r.result);
        assert!(
            csv.lines().any(|line| line == row),
            "trial {}: replay ends with\n{row}\nwhich tests.csv does not have",
            r.trial.index
        );
        // What the eyes saw is an image, and every scale has its input and reconstruction.
        let f = &r.frames[0];
        assert_eq!(
            f.left.len(),
            config.config().agent.view * config.config().agent.view
        );
        assert!(f.left.iter().any(|&v| v != f.left[0]));
        assert_eq!(f.scales.len(), config.config().scales.len());
        for s in &f.scales {
            assert_eq!(s.input.len(), s.side * s.side);
            assert_eq!(s.reconstruction.len(), s.side * s.side);
            assert!(s.reconstruction.iter().any(|&v| v != 0.0));
        }
    }
    // The untrained agent starts where the trained one started (the first frame's views and
    // errors are the world's), and the trained one is not the untrained one.
    let initial = Model::new(config, run.seed).expect("initial model");
    let untrained = record_trials(config, &textures, &initial, &trials).expect("record");
    assert_eq!(untrained[0].frames[0].left, recorded[0].frames[0].left);
    assert_eq!(untrained[0].frames[0].truth, recorded[0].frames[0].truth);

    let dir = temp("replay");
    fs::create_dir_all(&dir).expect("dir");
    let gif = dir.join("replay.gif");
    let agents = [
        ReplayAgent {
            label: "trained".into(),
            trials: recorded.clone(),
        },
        ReplayAgent {
            label: "untrained".into(),
            trials: untrained,
        },
    ];
    let options = ReplayOptions {
        zoom: 1,
        frames_dir: Some(dir.join("frames")),
        ..ReplayOptions::default()
    };
    let mut calls = 0;
    let info = draw_replay(config, &agents, &options, &gif, &mut |_, _| calls += 1).expect("draw");
    let n = 3 * config.config().testing.iterations as usize;
    assert_eq!(info.frames, n);
    assert_eq!(calls, n);
    assert_eq!(info.bytes, fs::metadata(&gif).expect("gif").len());
    let frames = GifDecoder::new(std::io::BufReader::new(fs::File::open(&gif).expect("open")))
        .expect("a GIF")
        .into_frames()
        .collect_frames()
        .expect("frames");
    assert_eq!(frames.len(), n);
    assert_eq!(frames[0].buffer().dimensions(), info.size);
    // Every frame as a whole (unchanged pixels are sent transparent and the GIF keeps the
    // frame below) is the PNG of that frame, pixel for pixel: one fixed palette holds every
    // colour drawn, so nothing is quantised.
    for (k, frame) in frames.iter().enumerate() {
        let png = image::open(dir.join("frames").join(format!("frame-{:04}.png", k + 1)))
            .expect("png")
            .to_rgb8();
        assert_eq!((png.width(), png.height()), info.size);
        let same = png
            .pixels()
            .zip(frame.buffer().pixels())
            .filter(|(p, g)| p.0 == [g.0[0], g.0[1], g.0[2]])
            .count();
        let all = (png.width() * png.height()) as usize;
        assert_eq!(same, all, "frame {k}: {same} of {all} pixels as drawn");
    }
    // One row more for the second agent than for one.
    let single = draw_replay(
        config,
        &agents[..1],
        &options,
        &dir.join("one.gif"),
        &mut |_, _| {},
    )
    .expect("draw one");
    assert_eq!(single.size.0, info.size.0);
    assert!(single.size.1 < info.size.1);

    // Agents of different trials cannot share a frame.
    let mut other = agents[1].clone();
    other.trials.pop();
    assert!(
        draw_replay(
            config,
            &[agents[0].clone(), other],
            &options,
            &gif,
            &mut |_, _| {}
        )
        .is_err()
    );
    let _ = fs::remove_dir_all(&dir);
}
