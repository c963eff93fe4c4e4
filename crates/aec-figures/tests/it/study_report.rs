//! The study report of a small study (studies/smoke.toml, one seed), with and without the joint
//! fits: every section written, and no joint table or figure without them.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use aec_analysis::GaborFitParams;
use aec_experiment::study::{Study, StudyOptions};
use aec_figures::report::{ReportOptions, write_study_report};

fn smoke_study(root: &Path) -> Study {
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../studies/smoke.toml");
    let options = StudyOptions {
        seeds: Some(1),
        ..StudyOptions::default()
    };
    let study = Study::load(&file, &options)
        .expect("load")
        .store(root)
        .expect("store");
    let interrupt = Arc::new(AtomicBool::new(false));
    // Trained members first: the test-only ones evaluate them.
    for train in [true, false] {
        for member in study.members_of_kind(train) {
            study
                .run_member(root, member, &interrupt, &mut |_| {})
                .expect("member");
        }
    }
    study
}

fn report(root: &Path, study: &Study, joint: bool) -> (String, PathBuf) {
    let out = root.join(format!("report-joint-{joint}"));
    let opts = ReportOptions {
        fit: GaborFitParams {
            starts: 1,
            max_iterations: 30,
            joint,
            ..GaborFitParams::default()
        }
        .check()
        .expect("fit options"),
        rearing: Default::default(),
        preamble: Some("**A reading written by hand.**".into()),
    };
    write_study_report(root, study, &out, "report.md", &opts, &mut |_| {}).expect("report");
    let text = std::fs::read_to_string(out.join("report.md")).expect("report.md");
    (text, out)
}

#[test]
fn a_study_report_has_every_section_and_the_joint_part_only_with_joint_fits() {
    let root = std::env::temp_dir().join(format!("aec-study-report-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    let study = smoke_study(&root);
    for joint in [false, true] {
        let (text, out) = report(&root, &study, joint);
        assert!(
            text.contains("**A reading written by hand.**"),
            "the preamble is kept"
        );
        for heading in [
            "## The dictionaries (section 3.1)",
            "## The dictionaries over training",
            "### Binocularity (Klimmasch et al. 2021)",
            "### Orientation of the left eye's fits (Klimmasch et al. 2021)",
        ] {
            assert!(text.contains(heading), "{heading} missing (joint {joint})");
        }
        assert!(out.join("report/development/development.png").is_file());
        // Every binocularity row has its 7 bins after condition, scale, form, seeds, counted;
        // every orientation row its 12 after condition, seeds, counted.
        let rows = |form: &str| -> Vec<usize> {
            text.lines()
                .filter(|l| l.contains(form))
                .map(|l| l.matches('|').count() - 1)
                .collect()
        };
        let binocularity = rows("| eq. 11 |");
        assert!(!binocularity.is_empty() && binocularity.iter().all(|&n| n == 5 + 7));
        assert!(rows("| norms |").iter().all(|&n| n == 5 + 7));
        let joint_table = text.contains("read as the lab's MATLAB analysis");
        let joint_figure = out
            .join("report/development/development-joint.png")
            .exists();
        assert_eq!(joint_table, joint, "joint table with joint fits only");
        assert_eq!(joint_figure, joint, "joint figure with joint fits only");
    }
    let _ = std::fs::remove_dir_all(&root);
}
