//! Runs the pipeline on a depth PNG of a disk seen from the default simulated camera
//! (`activetouch vision render --object disk:radius=R`) and prints how far inside the true
//! outline the contour lies.
//!
//! `cargo run -p activetouch-vision --example disk_contour -- depth.png [radius_mm] [search]`
//! with `search` = `window:H`, `wknn:H:K` or `kd:K`.

use activetouch_vision::*;

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let path = args.get(1).map(String::as_str).unwrap_or("depth.png");
    let radius: f64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(50.0);
    let search = match args.get(3).map(|s| s.split(':').collect::<Vec<_>>()) {
        Some(v) if v[0] == "window" => NeighbourSearch::Window {
            half_width: v[1].parse().unwrap_or(2),
        },
        Some(v) if v[0] == "wknn" => NeighbourSearch::WindowKnn {
            half_width: v[1].parse().unwrap_or(2),
            k: v[2].parse().unwrap_or(16),
        },
        Some(v) if v[0] == "kd" => NeighbourSearch::KdTree {
            k: v[1].parse().unwrap_or(16),
        },
        _ => NormalParams::default().search,
    };
    let angle: f64 = args.get(4).and_then(|s| s.parse().ok()).unwrap_or(8.0);
    let d0: f64 = args
        .get(5)
        .and_then(|s| s.parse().ok())
        .unwrap_or(RegionParams::default().d0_percent_of_range);
    let depth = io::read_depth_png(std::path::Path::new(path))?;
    // Default camera of activetouch-sim's `SimKinect::oblique`: 1.2 m, 40° elevation, −y side,
    // aimed at the disk's top centre (thickness 10 mm).
    let (d, el, az) = (1200.0f64, 40f64.to_radians(), -90f64.to_radians());
    let target = [0.0, 0.0, 10.0];
    let eye = [
        target[0] + d * el.cos() * az.cos(),
        target[1] + d * el.cos() * az.sin(),
        target[2] + d * el.sin(),
    ];
    let extrinsics = Extrinsics::look_at(eye, target, [0.0, 0.0, 1.0])?;
    let params = PipelineParams {
        normals: NormalParams {
            search,
            ..Default::default()
        },
        region: RegionParams {
            normal_angle_max_deg: angle,
            d0_percent_of_range: d0,
            ..Default::default()
        },
        seeds: if std::env::var("AUTO").is_ok() {
            Seeds::Auto {
                roi: Some(PixelRect::central(512, 424, 0.25)),
            }
        } else {
            Seeds::Pixels(vec![(255, 205)])
        },
    };
    if std::env::var("DEBUG_REGION").is_ok() {
        let cloud = OrganizedCloud::from_depth(&depth, &Intrinsics::kinect2())?;
        let normals = estimate_normals(&cloud, &params.normals)?;
        let mut p = params.region;
        p.min_region_pixels = 0;
        debug_region(&cloud, &normals, (255, 205), &p);
        return Ok(());
    }
    let t = std::time::Instant::now();
    let out = extract_contour(&depth, &Intrinsics::kinect2(), &extrinsics, &params)?;
    let dt = t.elapsed();
    let inside: Vec<f64> = out
        .contour
        .robot_mm
        .iter()
        .map(|p| radius - p[0].hypot(p[1]))
        .collect();
    let mean = inside.iter().sum::<f64>() / inside.len() as f64;
    println!(
        "{search:?}: region {} px, {} contour points, mean {mean:.2} mm inside (min {:.2}, max {:.2}), tilt {:.2}°, {:?}",
        out.stats.region_pixels,
        out.contour.len(),
        inside.iter().cloned().fold(f64::INFINITY, f64::min),
        inside.iter().cloned().fold(f64::NEG_INFINITY, f64::max),
        out.stats.region_tilt_deg,
        dt
    );
    Ok(())
}

/// Debug view: writes `region_debug.png`, an 8-bit crop around the image centre (3× enlarged):
/// region pixels white, others shaded by the normal's tilt from the image's dominant normal.
#[allow(dead_code)]
pub fn debug_region(
    cloud: &OrganizedCloud,
    normals: &SurfaceNormals,
    seed: (usize, usize),
    params: &RegionParams,
) {
    let region = region::grow_region_unchecked(cloud, normals, params, &[seed]).unwrap();
    let mask = region.mask.clone();
    let (cw, ch, s) = (160usize, 120usize, 3usize);
    let (u0, v0) = (256 - cw / 2, 212 - ch / 2);
    let mut img = vec![0u8; cw * ch * s * s];
    for y in 0..ch * s {
        for x in 0..cw * s {
            let (u, v) = (u0 + x / s, v0 + y / s);
            let i = v * cloud.width() + u;
            let val = if mask[i] {
                255
            } else if normals.is_valid(i) {
                let c = (normals.curvature[i] * 2000.0).min(200.0);
                30 + c as u8
            } else {
                0
            };
            img[y * cw * s + x] = val;
        }
    }
    let f = std::fs::File::create("region_debug.png").unwrap();
    let mut e = png::Encoder::new(f, (cw * s) as u32, (ch * s) as u32);
    e.set_color(png::ColorType::Grayscale);
    e.set_depth(png::BitDepth::Eight);
    e.write_header().unwrap().write_image_data(&img).unwrap();
    println!("{:?}", region.pixel_count);
}
