//! Vision pipeline budget (docs/STATUS.md): PlanePCA normals + region growing on a 512×424 frame
//! ≤ 30 ms on one core. The frame is a simulated Kinect V2 view of a 50 mm disk (default oblique
//! setup), rendered once outside the timed loops. Also reports the median CPU time per frame
//! (robust to the shared machine's load) to `target/criterion/summary-extra.txt`.

use activetouch_devices::DepthCamera;
use activetouch_sim::kinect::{ExtrudedObject, KinectNoise, SimKinect};
use activetouch_vision::{
    estimate_normals, grow_region, DepthImage, Intrinsics, NeighbourSearch, NormalParams,
    OrganizedCloud, PixelRect, RegionParams, Seeds,
};
use criterion::{criterion_group, criterion_main, Criterion};
use std::hint::black_box;

fn frame() -> (OrganizedCloud, Intrinsics) {
    let obj = ExtrudedObject::disk([0.0, 0.0], 50.0, 10.0, 360).expect("disk");
    let mut cam = SimKinect::oblique(obj, KinectNoise::default(), 1).expect("camera");
    let f = cam.capture().expect("frame");
    let depth =
        DepthImage::from_u16_mm(f.width as usize, f.height as usize, &f.depth_mm).expect("depth");
    let k = Intrinsics::kinect2();
    (OrganizedCloud::from_depth(&depth, &k).expect("cloud"), k)
}

fn bench(c: &mut Criterion) {
    let (cloud, k) = frame();
    // One thread: the budget is per core.
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("pool");
    let params = NormalParams::default();
    let seeds = Seeds::Auto {
        roi: Some(PixelRect::central(k.width, k.height, 0.25)),
    };
    let region = RegionParams::default();
    cpu_time_per_frame(&cloud, &params, &region, &seeds);
    let mut g = c.benchmark_group("vision");
    g.sample_size(20);
    g.bench_function("normals_default_window5x5_512x424", |b| {
        b.iter(|| black_box(estimate_normals(black_box(&cloud), &params).expect("normals")))
    });
    let wknn = NormalParams {
        search: NeighbourSearch::WindowKnn {
            half_width: 2,
            k: 16,
        },
        ..NormalParams::default()
    };
    g.bench_function("normals_wknn16_5x5_512x424", |b| {
        b.iter(|| black_box(estimate_normals(black_box(&cloud), &wknn).expect("normals")))
    });
    let normals = estimate_normals(&cloud, &params).expect("normals");
    g.bench_function("region_growing_auto_seed", |b| {
        b.iter(|| {
            black_box(grow_region(&cloud, black_box(&normals), &region, &seeds).expect("region"))
        })
    });
    g.bench_function("normals_plus_region_512x424", |b| {
        b.iter(|| {
            let n = estimate_normals(black_box(&cloud), &params).expect("normals");
            black_box(grow_region(&cloud, &n, &region, &seeds).expect("region"))
        })
    });
    let kd = NormalParams {
        search: NeighbourSearch::KdTree { k: 16 },
        ..NormalParams::default()
    };
    g.sample_size(10);
    g.bench_function("normals_kdtree_k16_512x424_1thread", |b| {
        b.iter(|| {
            pool.install(|| black_box(estimate_normals(black_box(&cloud), &kd).expect("normals")))
        })
    });
    g.finish();
}

/// Median CPU time (ms) of one normals + region-growing frame over 7 batches of 8 frames, written to
/// `target/criterion/summary-extra.txt` for `cargo xtask bench`.
fn cpu_time_per_frame(
    cloud: &OrganizedCloud,
    params: &NormalParams,
    region: &RegionParams,
    seeds: &Seeds,
) {
    let ms = |f: &mut dyn FnMut()| -> Option<f64> {
        let mut v = Vec::new();
        for _ in 0..7 {
            let t0 = activetouch_benches::thread_cpu_ns()?;
            for _ in 0..8 {
                f();
            }
            v.push((activetouch_benches::thread_cpu_ns()? - t0) as f64 * 1e-6 / 8.0);
        }
        v.sort_by(f64::total_cmp);
        Some(v[v.len() / 2])
    };
    let normals = estimate_normals(cloud, params).expect("normals");
    let (Some(n), Some(r), Some(both)) = (
        ms(&mut || {
            black_box(estimate_normals(black_box(cloud), params).expect("normals"));
        }),
        ms(&mut || {
            black_box(grow_region(cloud, black_box(&normals), region, seeds).expect("region"));
        }),
        ms(&mut || {
            let n = estimate_normals(black_box(cloud), params).expect("normals");
            black_box(grow_region(cloud, &n, region, seeds).expect("region"));
        }),
    ) else {
        return;
    };
    let line = format!(
        "vision: normals {n:.1} ms + region growing {r:.1} ms = {both:.1} ms of CPU time per 512x424 frame (median of 7 batches of 8; budget <= 30 ms)"
    );
    eprintln!("{line}");
    activetouch_benches::write_summary_line(&line);
}

criterion_group!(benches, bench);
criterion_main!(benches);
