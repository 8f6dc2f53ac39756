//! TacTip pin detection + tracking on a 640×480 frame with 331 pins (budget: ≥ 500 frames/s on
//! one core, i.e. ≤ 2 ms per frame), plus the iCub CAN decoding path.

use activetouch_hal::icub::{encode, FingertipAssembler, SkinId};
use activetouch_hal::tactip::{
    hex_lattice, render_frame, DetectorConfig, GrayFrame, PinDetector, PinReference, PinTracker,
    RenderConfig, TrackerConfig,
};
use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use std::hint::black_box;

fn frames() -> Vec<GrayFrame> {
    let reference = hex_lattice(10, 17.0, [322.3, 241.6]);
    (0..8)
        .map(|t| {
            let s = (std::f32::consts::PI * t as f32 / 7.0).sin();
            let pins: Vec<[f32; 2]> = reference
                .iter()
                .map(|p| [p[0] + 2.0 * s, p[1] - 1.0 * s])
                .collect();
            render_frame(&pins, &RenderConfig::default(), t as u64).expect("render")
        })
        .collect()
}

fn bench_pins(c: &mut Criterion) {
    let frames = frames();
    let mut detector = PinDetector::new(DetectorConfig::default()).unwrap();
    let dome = detector.find_dome(&frames[0]).unwrap();
    detector.set_dome(Some(dome));
    let reference = PinReference::from_frame(&mut detector, &frames[0], Some(331)).unwrap();
    let mut tracker = PinTracker::new(reference, TrackerConfig::default()).unwrap();
    let mut detections = Vec::new();

    // The machine is shared, so wall-clock numbers swing with the load; also report frames per
    // second of this thread's CPU time (from /proc, 10 ms ticks, over ~1000 frames).
    if let Some(t0) = thread_cpu_seconds() {
        let n = 1000;
        let wall = std::time::Instant::now();
        for k in 0..n {
            detector
                .detect_into(&frames[k % frames.len()], &mut detections)
                .unwrap();
            black_box(tracker.update(&detections).unwrap());
        }
        let wall = wall.elapsed().as_secs_f64();
        if let Some(t1) = thread_cpu_seconds() {
            let cpu = (t1 - t0).max(0.01);
            let line = format!(
                "pins: detect+track 640x480, 331 pins: {:.0} frames/s of CPU time ({:.0} frames/s wall; budget >= 500)",
                n as f64 / cpu,
                n as f64 / wall
            );
            eprintln!("{line}");
            activetouch_benches::write_summary_line(&line);
        }
    }

    let mut group = c.benchmark_group("pins");
    group.throughput(Throughput::Elements(1));
    let mut k = 0usize;
    group.bench_function("detect_track_640x480_331", |b| {
        b.iter(|| {
            let frame = &frames[k % frames.len()];
            k += 1;
            detector
                .detect_into(black_box(frame), &mut detections)
                .unwrap();
            black_box(tracker.update(&detections).unwrap())
        })
    });
    group.bench_function("detect_640x480_331", |b| {
        b.iter(|| {
            detector
                .detect_into(black_box(&frames[1]), &mut detections)
                .unwrap();
            black_box(detections.len())
        })
    });
    group.bench_function("find_dome_640x480", |b| {
        b.iter(|| black_box(detector.find_dome(black_box(&frames[0])).unwrap()))
    });
    // The real frame, when the shared fixtures are there.
    let real = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../shared/fixtures/real/tactip-331-raw.png");
    if let Ok(frame) = GrayFrame::load_png(&real) {
        let mut det = PinDetector::new(DetectorConfig::default()).unwrap();
        det.set_dome(Some(det.find_dome(&frame).unwrap()));
        let reference = PinReference::from_frame(&mut det, &frame, Some(331)).unwrap();
        let mut trk = PinTracker::new(reference, TrackerConfig::default()).unwrap();
        group.bench_function("detect_track_real_331", |b| {
            b.iter(|| {
                det.detect_into(black_box(&frame), &mut detections).unwrap();
                black_box(trk.update(&detections).unwrap())
            })
        });
    } else {
        eprintln!(
            "pins bench: real frame not at {} — skipping detect_track_real_331",
            real.display()
        );
    }
    group.finish();

    let id = SkinId {
        class: 4,
        board: 14,
        triangle: 0,
    };
    let can_frames: Vec<_> = (0..100u8)
        .flat_map(|i| encode(id, &[245 - i % 50; 12], None))
        .collect();
    let mut g = c.benchmark_group("icub");
    g.throughput(Throughput::Elements(can_frames.len() as u64));
    g.bench_function("assemble_200_frames", |b| {
        b.iter(|| {
            let mut asm = FingertipAssembler::new(Some((14, 0)));
            let mut n = 0;
            for f in &can_frames {
                n += asm.push(black_box(f), None).is_some() as usize;
            }
            black_box(n)
        })
    });
    g.finish();
}

/// CPU time of the calling thread (s).
fn thread_cpu_seconds() -> Option<f64> {
    activetouch_benches::thread_cpu_ns().map(|ns| ns as f64 * 1e-9)
}

criterion_group!(benches, bench_pins);
criterion_main!(benches);
