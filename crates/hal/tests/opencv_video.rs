//! OpenCV capture (feature `opencv`): rendered TacTip frames written to an MJPEG AVI with
//! OpenCV, read back through `OpenCvCamera`, and tracked.
#![cfg(feature = "opencv")]

use activetouch_hal::camera::{CameraConfig, CameraSource, OpenCvCamera};
use activetouch_hal::tactip::{
    hex_lattice, render_frame, track_frames, DetectorConfig, FrameSource, RenderConfig,
    TrackerConfig,
};
use opencv::core::{Mat, Size};
use opencv::prelude::*;
use opencv::{imgproc, videoio};

#[test]
fn video_file_roundtrip_is_tracked() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("tap.avi");
    let pins = hex_lattice(10, 17.0, [322.3, 241.6]);
    let config = RenderConfig::default();
    let frames: Vec<_> = (0..6)
        .map(|t| {
            let moved: Vec<[f32; 2]> = pins.iter().map(|p| [p[0] + 0.5 * t as f32, p[1]]).collect();
            render_frame(&moved, &config, t).unwrap()
        })
        .collect();
    let fourcc = videoio::VideoWriter::fourcc('M', 'J', 'P', 'G').unwrap();
    let mut writer =
        videoio::VideoWriter::new(&path, fourcc, 30.0, Size::new(640, 480), true).unwrap();
    assert!(
        writer.is_opened().unwrap(),
        "OpenCV cannot write MJPEG AVI here"
    );
    for f in &frames {
        let gray = Mat::new_rows_cols_with_data(480, 640, f.pixels()).unwrap();
        let mut bgr = Mat::default();
        imgproc::cvt_color_def(&gray, &mut bgr, imgproc::COLOR_GRAY2BGR).unwrap();
        writer.write(&bgr).unwrap();
    }
    writer.release().unwrap();

    let mut camera = OpenCvCamera::open(CameraConfig {
        source: CameraSource::File(path.clone()),
        ..CameraConfig::default()
    })
    .unwrap();
    let reference = camera.next_frame().unwrap().expect("first frame");
    assert_eq!((reference.width(), reference.height()), (640, 480));
    let result = track_frames(
        &reference,
        &mut camera,
        DetectorConfig::default(),
        TrackerConfig::default(),
        Some(331),
    )
    .unwrap();
    assert_eq!(result.n_frames, 5);
    // Frame k moved every pin by 0.5·k px in x; JPEG costs some accuracy.
    let last = &result.displacements[4 * 662..5 * 662];
    let mean_dx: f32 = last.chunks(2).map(|d| d[0]).sum::<f32>() / 331.0;
    assert!((mean_dx - 2.5).abs() < 0.1, "mean dx {mean_dx}");

    assert!(OpenCvCamera::open(CameraConfig {
        source: CameraSource::File(dir.path().join("missing.avi")),
        ..CameraConfig::default()
    })
    .is_err());
}
