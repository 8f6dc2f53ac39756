use activetouch_hal::tactip::{DetectorConfig, GrayFrame, PinDetector};
use std::path::PathBuf;

fn real_frame() -> Option<GrayFrame> {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/fixtures/real/tactip-331-raw.png");
    if !path.exists() {
        eprintln!("SKIPPED: real TacTip frame not found at {}", path.display());
        return None;
    }
    Some(GrayFrame::load_png(&path).expect("the real frame loads"))
}

#[test]
fn real_frame_has_331_pins() {
    let Some(frame) = real_frame() else { return };
    let mut det = PinDetector::new(DetectorConfig::default()).unwrap();
    let dome = det.find_dome(&frame).unwrap();
    eprintln!("{dome:?}");
    let pins = det.detect(&frame).unwrap();
    eprintln!("{}", pins.len());
    let mut areas: Vec<u32> = pins.iter().map(|p| p.area_px).collect();
    areas.sort();
    eprintln!("{areas:?}");
    let mut rs: Vec<(f32,f32,f32,u32,f32)> = pins.iter().map(|p| (dome.normalised_radius2(p.x,p.y).sqrt(), p.x, p.y, p.area_px, p.contrast)).collect();
    rs.sort_by(|a,b| b.0.total_cmp(&a.0));
    for r in &rs[..30] { eprintln!("{r:?}"); }
    let mut img = frame.clone();
    for p in &pins { let (x,y)=(p.x.round() as usize, p.y.round() as usize); for d in 0..4 { for (xx,yy) in [(x+d,y),(x-d,y),(x,y+d),(x,y-d)] { if let Some(v)=img.pixels_mut().get_mut(yy*640+xx) { *v = 0; } } } }
    img.save_png("/tmp/hal-overlay.png").unwrap();
    for p in &pins { if p.area_px < 20 || dome.normalised_radius2(p.x,p.y) > 0.7 { eprintln!("{p:?} r2={}", dome.normalised_radius2(p.x,p.y)); } }
    assert_eq!(pins.len(), 331);
}
