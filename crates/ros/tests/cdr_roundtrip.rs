//! CDR round trips of every message type, and no byte string makes a decoder panic.

use activetouch_ros::msg::*;
use activetouch_ros::RosMessage;
use proptest::prelude::*;

fn header() -> impl Strategy<Value = Header> {
    (any::<i32>(), 0u32..1_000_000_000, "[a-z_/]{0,12}").prop_map(|(sec, nanosec, frame_id)| {
        Header {
            stamp: Time { sec, nanosec },
            frame_id,
        }
    })
}

fn point() -> impl Strategy<Value = Point> {
    (any::<f64>(), any::<f64>(), any::<f64>()).prop_map(|(x, y, z)| Point { x, y, z })
}

fn pose() -> impl Strategy<Value = Pose> {
    (point(), any::<[f64; 4]>()).prop_map(|(position, [x, y, z, w])| Pose {
        position,
        orientation: Quaternion { x, y, z, w },
    })
}

fn truth() -> impl Strategy<Value = TrueEdge> {
    (any::<f64>(), any::<f64>(), point()).prop_map(|(signed_distance, tangent, nearest)| TrueEdge {
        signed_distance,
        tangent,
        nearest,
    })
}

/// Bitwise equality (NaN payloads included) through the encoding.
fn same_bytes<M: RosMessage>(m: &M) {
    let bytes = m.to_cdr();
    let back = M::from_cdr(&bytes).expect("decodes what it encoded");
    assert_eq!(back.to_cdr(), bytes);
}

proptest! {
    #[test]
    fn pose_stamped_round_trips(h in header(), p in pose()) {
        same_bytes(&PoseStamped { header: h, pose: p });
    }

    #[test]
    fn taps_round_trip(h in header(), p in pose(), n_samples in 0u32..6, n_dims in 0u32..7,
                       sensor in "[a-z-]{0,10}", index: u32, seed: u64) {
        let values = std::sync::Arc::new((0..n_samples * n_dims).map(|k| (seed.wrapping_mul(k as u64 + 1) >> 40) as f32 * 0.5).collect());
        let tap = Tap { header: h, index, sensor, pose: p, n_samples, n_dims, values };
        let back = Tap::from_cdr(&tap.to_cdr()).unwrap();
        prop_assert_eq!(back.values.len(), tap.values.len());
        same_bytes(&tap);
    }

    #[test]
    fn follow_steps_and_decisions_round_trip(h in header(), a in point(), b in point(), c in point(),
            x in any::<[f64; 6]>(), flags in any::<[bool; 3]>(), t in truth(), tap: u32, taps: u32) {
        same_bytes(&FollowStep {
            header: h.clone(), tap, commanded: a, sensor: b, radial_estimate: x[0], map_angle: x[1],
            confidence: x[2], believed_edge: c, decided: flags[0],
            move_: Vector3 { x: x[3], y: x[4], z: x[5] }, has_truth: flags[1], truth: t,
        });
        same_bytes(&Decision {
            header: h, tap, sensor: a, angle: x[0], probability: x[1], radial_estimate: x[2], taps,
            forced: flags[0], has_truth: flags[2], truth: t, angle_error: x[4], radial_error: x[5],
        });
    }

    #[test]
    fn beliefs_round_trip(h in header(), tap: u32,
            l in prop::collection::vec(any::<f64>(), 0..20), i in prop::collection::vec(any::<f64>(), 0..9)) {
        same_bytes(&Belief { header: h, tap, locations: l.clone(), identities: i.clone(),
                             location_marginal: l, identity_marginal: i });
    }

    #[test]
    fn status_trajectory_polygon_and_images_round_trip(h in header(), s in "\\PC{0,20}", x in any::<[f64; 9]>(),
            m: i64, w in 0u32..5, rows in 0u32..4, pts in prop::collection::vec(any::<[f32; 3]>(), 0..6)) {
        same_bytes(&RunStatus { header: h.clone(), command: "follow".into(), status: s.clone(),
            reason: s.clone(), error: String::new(), n_taps: w, n_decisions: rows });
        same_bytes(&TrajectoryStep { header: h.clone(), step: w, time_from_start: x[0], target: x[1],
            commanded: x[2], believed: x[3], true_location: x[4], move_classes: m,
            map_probability: x[5], credible_90_low: x[6], credible_90_high: x[7] });
        same_bytes(&PolygonStamped { header: h.clone(),
            points: pts.iter().map(|p| Point32 { x: p[0], y: p[1], z: p[2] }).collect() });
        same_bytes(&Image { header: h, height: rows, width: w, encoding: "16UC1".into(), is_bigendian: 0,
            step: 2 * w, data: vec![7; (2 * w * rows) as usize] });
    }

    #[test]
    fn no_bytes_make_a_decoder_panic(bytes in prop::collection::vec(any::<u8>(), 0..200)) {
        let mut b = bytes.clone();
        if b.len() >= 2 { b[0] = 0; b[1] = 1; }
        for buf in [&bytes, &b] {
            let _ = PoseStamped::from_cdr(buf);
            let _ = Tap::from_cdr(buf);
            let _ = FollowStep::from_cdr(buf);
            let _ = Decision::from_cdr(buf);
            let _ = Belief::from_cdr(buf);
            let _ = TrajectoryStep::from_cdr(buf);
            let _ = RunStatus::from_cdr(buf);
            let _ = Image::from_cdr(buf);
            let _ = PolygonStamped::from_cdr(buf);
        }
    }

    #[test]
    fn truncated_messages_are_errors(h in header(), p in pose(), cut in 1usize..60) {
        let bytes = PoseStamped { header: h, pose: p }.to_cdr();
        let cut = cut.min(bytes.len() - 4);
        prop_assert!(PoseStamped::from_cdr(&bytes[..bytes.len() - cut]).is_err());
    }
}

/// A PoseStamped laid out byte by byte as rmw writes it (XCDR1 LE), against the encoder.
#[test]
fn pose_stamped_has_the_rmw_layout() {
    let m = PoseStamped {
        header: Header {
            stamp: Time { sec: 1, nanosec: 2 },
            frame_id: "map".into(),
        },
        pose: Pose {
            position: Point {
                x: 0.5,
                y: -1.0,
                z: 2.0,
            },
            orientation: Quaternion {
                x: 0.0,
                y: 0.0,
                z: 0.0,
                w: 1.0,
            },
        },
    };
    let mut want = vec![0u8, 1, 0, 0];
    want.extend_from_slice(&1i32.to_le_bytes());
    want.extend_from_slice(&2u32.to_le_bytes());
    want.extend_from_slice(&4u32.to_le_bytes());
    want.extend_from_slice(b"map\0");
    // 16 bytes so far: the doubles start aligned, no padding needed.
    for v in [0.5f64, -1.0, 2.0, 0.0, 0.0, 0.0, 1.0] {
        want.extend_from_slice(&v.to_le_bytes());
    }
    assert_eq!(m.to_cdr(), want);
    // With a 1-byte frame id the header ends at offset 14: 2 bytes of padding before the doubles.
    let m2 = PoseStamped {
        header: Header {
            frame_id: "w".into(),
            ..m.header.clone()
        },
        ..m.clone()
    };
    let bytes = m2.to_cdr();
    assert_eq!(bytes.len(), 4 + 16 + 56);
    assert_eq!(&bytes[18..20], &[0; 2]);
    assert_eq!(&bytes[20..28], &0.5f64.to_le_bytes());
}
