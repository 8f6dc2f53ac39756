//! A simulated follow recorded live into an MCAP holds everything its JSON log holds, and what
//! it recorded live (taps, poses, beliefs) agrees with the log.

mod common;

use activetouch_ros::msg::RosMessage;
use activetouch_ros::record::{record_run_log, topics};
use activetouch_ros::{msg, read_recording};
use common::{assert_json_close, follow_disk, follow_disk_unfinished, follow_disk_with};
use serde_json::json;

#[test]
fn a_recorded_follow_gives_back_its_json_log_and_agrees_with_it() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    let (run, log) = follow_disk(Some(&path), None);
    assert!(run.steps.len() > 20, "a run of {} taps", run.steps.len());
    assert!(!run.decisions.is_empty());

    let rec = read_recording(&path).unwrap();
    assert_eq!(rec.command, "follow");
    assert_json_close(&rec.log, &log, "log");

    // What the wrappers saw live is what the loop logged.
    assert_eq!(rec.taps.len(), run.steps.len());
    assert_eq!(rec.measured.len(), run.steps.len());
    assert_eq!(rec.beliefs.len(), run.steps.len());
    for ((tap, pose), step) in rec.taps.iter().zip(&rec.measured).zip(&run.steps) {
        assert_eq!(tap.index as usize, step.tap);
        assert_eq!(tap.values.len(), (tap.n_samples * tap.n_dims) as usize);
        assert_eq!(tap.pose, pose.pose);
        let p = &pose.pose.position;
        assert!(
            (p.x * 1000.0 - step.sensor_mm[0]).abs() < 1e-9,
            "tap {}",
            step.tap
        );
        assert!(
            (p.y * 1000.0 - step.sensor_mm[1]).abs() < 1e-9,
            "tap {}",
            step.tap
        );
    }
    for (belief, step) in rec.beliefs.iter().zip(&run.steps) {
        let sum: f64 = belief.identity_marginal.iter().sum();
        assert!((sum - 1.0).abs() < 1e-9);
        assert_eq!(belief.location_marginal.len(), belief.locations.len());
        // The MAP angle the loop logged is the mode of the recorded marginal.
        let (k, _) = belief
            .identity_marginal
            .iter()
            .enumerate()
            .fold((0, f64::MIN), |b, (k, &v)| if v > b.1 { (k, v) } else { b });
        assert!(
            (belief.identities[k].to_degrees() - step.map_angle_deg).abs() < 1e-9,
            "tap {}: MAP {}° recorded, {}° logged",
            step.tap,
            belief.identities[k].to_degrees(),
            step.map_angle_deg
        );
    }
    // Every tap was commanded: lift, travel, press and lift again.
    assert!(rec.commanded.len() >= 2 * run.steps.len());
    let status = rec.status.unwrap();
    assert_eq!(status.status, json!(run.status).as_str().unwrap());
    assert_eq!(status.n_taps as usize, run.steps.len());
    assert_eq!(status.n_decisions as usize, run.decisions.len());
    assert_eq!(rec.counts[topics::OUTLINE], 1);
    // Taps are stamped in order.
    assert!(rec
        .taps
        .windows(2)
        .all(|w| w[0].header.stamp.as_nanos() <= w[1].header.stamp.as_nanos()));
}

#[test]
fn steps_recorded_live_or_from_the_log_make_the_same_recording() {
    let dir = tempfile::tempdir().unwrap();
    let (live, from_log) = (dir.path().join("live.mcap"), dir.path().join("log.mcap"));
    let (run, log) = follow_disk_with(Some(&live), None, true);
    let (run_again, _) = follow_disk_with(Some(&from_log), None, false);
    assert_eq!(run, run_again);
    let (a, b) = (
        read_recording(&live).unwrap(),
        read_recording(&from_log).unwrap(),
    );
    assert_json_close(&a.log, &log, "live");
    assert_json_close(&b.log, &log, "from the log");
    assert_eq!(a.log["steps"].as_array().unwrap().len(), run.steps.len());
    assert_eq!(
        a.log["decisions"].as_array().unwrap().len(),
        run.decisions.len()
    );
    // each step and decision once, live or not
    for topic in [topics::FOLLOW_STEP, topics::DECISION, topics::TAP] {
        assert_eq!(a.counts[topic], b.counts[topic], "{topic}");
    }
    assert_eq!(a.counts[topics::FOLLOW_STEP], run.steps.len());
    assert_eq!(a.counts[topics::DECISION], run.decisions.len());
}

#[test]
fn finishing_in_the_background_makes_the_same_recording() {
    let dir = tempfile::tempdir().unwrap();
    let (here, background) = (dir.path().join("here.mcap"), dir.path().join("bg.mcap"));
    let (_, log) = follow_disk(Some(&here), None);
    let (_, log_again, recorder) = follow_disk_unfinished(Some(&background), None, true);
    assert_eq!(log, log_again);
    let recorder = recorder.unwrap();
    // Not a `Value`: turned into one on the writer thread.
    let map = log_again.as_object().unwrap().clone();
    let finishing = recorder.finish_in_background("follow", std::sync::Arc::new(map));
    // Finished once only, however it was asked.
    assert!(recorder.finish("follow", &log).is_err());
    finishing.wait().unwrap();
    let (a, b) = (
        read_recording(&here).unwrap(),
        read_recording(&background).unwrap(),
    );
    assert_json_close(&a.log, &b.log, "log");
    assert_eq!(a.counts, b.counts);
    assert_eq!(a.status.unwrap().n_taps, b.status.unwrap().n_taps);
    assert_eq!(a.taps.len(), b.taps.len());

    // A bad log is reported by the wait, and what was recorded live is kept.
    let bad = dir.path().join("bad.mcap");
    let (run, _, recorder) = follow_disk_unfinished(Some(&bad), None, true);
    let finishing = recorder
        .unwrap()
        .finish_in_background("follow", std::sync::Arc::new(json!({"steps": 3})));
    let err = finishing.wait().unwrap_err();
    assert!(err.to_string().contains("`steps`"), "{err}");
    assert_eq!(read_recording(&bad).unwrap().taps.len(), run.steps.len());
}

#[test]
fn recording_does_not_change_the_run() {
    let dir = tempfile::tempdir().unwrap();
    let (recorded, _) = follow_disk(Some(&dir.path().join("run.mcap")), None);
    let (plain, _) = follow_disk(None, None);
    assert_eq!(recorded, plain);
}

#[test]
fn a_run_failing_mid_way_keeps_its_taps_and_says_failed() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    let (run, log) = follow_disk(Some(&path), Some(15));
    assert_eq!(json!(run.status), json!("failed"));
    assert_eq!(run.steps.len(), 15);
    let rec = read_recording(&path).unwrap();
    assert_json_close(&rec.log, &log, "log");
    assert_eq!(rec.taps.len(), 15);
    let status = rec.status.unwrap();
    assert_eq!(status.status, "failed");
    assert!(status.error.contains("link dropped"), "{}", status.error);
}

#[test]
fn a_recording_nobody_finished_is_closed_when_dropped_and_replaces_an_older_file() {
    use activetouch_devices::Tapper;
    use activetouch_ros::RunRecorder;
    use activetouch_sim::{Object, SimWorld};
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    // An older, longer file at the path: the recording replaces all of it.
    let old = vec![0xAB; 4 << 20];
    std::fs::write(&path, &old).unwrap();
    let (setup, _) = common::trained();
    let world = SimWorld::physics_edge(
        setup.clone(),
        Object::disk([0.0, 0.0], 30.0).unwrap(),
        common::SEED,
    );
    let motion = activetouch_experiments::common::edge_motion(setup);
    let n = 150;
    {
        let rec = RunRecorder::create(&path).unwrap();
        let mut tapper =
            Tapper::new(rec.robot(world.robot()), rec.sensor(world.sensor()), motion).unwrap();
        for k in 0..n {
            tapper.tap_at(30.0 - 0.01 * k as f64, 0.0).unwrap();
        }
        assert_eq!(rec.taps_recorded(), n);
        // Dropped here without `finish`, as when a panic unwinds through a run.
    }
    let rec = read_recording(&path).unwrap();
    assert_eq!(rec.taps.len(), n);
    assert_eq!(rec.measured.len(), n);
    assert!(rec
        .taps
        .iter()
        .enumerate()
        .all(|(k, t)| t.index as usize == k));
    assert!(rec.status.is_none(), "no run log was handed over");
    assert!(std::fs::metadata(&path).unwrap().len() < old.len() as u64);
}

#[test]
fn a_manipulation_log_round_trips() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    let log = json!({
        "alpha": 0.95,
        "seed": 3,
        "status": "finished",
        "summary": {"n_steps": 2, "mean_tracking_error_mm": 1.25, "mean_perception_error_mm": null},
        "steps": [
            {"t_s": 0.0, "target_mm": 0.0, "commanded_mm": 0.5, "believed_mm": -1.5, "true_mm": 0.25,
             "move_classes": 2, "map_probability": 0.5, "credible_90_mm": [-3.0, 2.0]},
            {"t_s": 1.0, "target_mm": 3.1, "commanded_mm": 2.5, "believed_mm": 2.0, "true_mm": null,
             "move_classes": -1, "map_probability": null, "credible_90_mm": null}
        ],
    });
    record_run_log(&path, "manipulate", &log).unwrap();
    let rec = read_recording(&path).unwrap();
    assert_json_close(&rec.log, &log, "log");
    assert_eq!(rec.counts[topics::TRAJECTORY_STEP], 2);
}

#[test]
fn many_recordings_in_one_process_in_turn_and_at_once_are_each_complete() {
    // Writer threads are reused from one recording to the next: each file must still hold
    // exactly its own run, whether the recordings follow each other or overlap.
    let dir = tempfile::tempdir().unwrap();
    let log = |k: usize| {
        json!({
            "status": "finished", "seed": k,
            "steps": (0..k + 1).map(|i| json!({
                "t_s": i as f64, "target_mm": 0.0, "commanded_mm": 0.0, "believed_mm": 0.0,
                "true_mm": null, "move_classes": 0, "map_probability": null,
                "credible_90_mm": null}))
            .collect::<Vec<_>>(),
        })
    };
    let record = |k: usize| {
        let path = dir.path().join(format!("run{k}.mcap"));
        record_run_log(&path, "manipulate", &log(k)).unwrap();
        path
    };
    let in_turn: Vec<_> = (0..12).map(record).collect();
    let at_once: Vec<_> = std::thread::scope(|s| {
        let handles: Vec<_> = (12..20).map(|k| s.spawn(move || record(k))).collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    for (k, path) in in_turn.iter().chain(&at_once).enumerate() {
        let rec = read_recording(path).unwrap();
        assert_eq!(
            rec.counts[topics::TRAJECTORY_STEP],
            k + 1,
            "{}",
            path.display()
        );
        assert_eq!(rec.log["seed"], k, "{}", path.display());
    }
}

#[test]
fn a_log_of_the_wrong_shape_is_an_error_naming_the_key() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    let err = record_run_log(&path, "follow", &json!({"steps": [{"tap": "x"}]})).unwrap_err();
    assert!(err.to_string().contains("`steps[0]`"), "{err}");
    let err = record_run_log(&path, "dance", &json!({})).unwrap_err();
    assert!(err.to_string().contains("dance"), "{err}");
    std::fs::write(&path, b"not an mcap").unwrap();
    assert!(read_recording(&path).is_err());
}

#[test]
fn schemas_are_the_msg_files_with_their_dependencies() {
    let text = msg::FollowStep::DEFINITION.schema_text();
    assert!(text
        .starts_with(include_str!("../../../ros/activetouch_msgs/msg/FollowStep.msg").trim_end()));
    let sections: Vec<&str> = text
        .lines()
        .filter_map(|l| l.strip_prefix("MSG: "))
        .collect();
    assert_eq!(
        sections,
        [
            "std_msgs/Header",
            "builtin_interfaces/Time",
            "geometry_msgs/Point",
            "geometry_msgs/Vector3",
            "activetouch_msgs/TrueEdge"
        ]
    );
    assert_eq!(text.matches(&"=".repeat(80)).count(), 5);
}
