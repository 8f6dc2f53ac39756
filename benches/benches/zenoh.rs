//! A tap over Zenoh on loopback (feature `zenoh`): the loop's `Tapper` drives a robot node and
//! a sensor node (each its own session, listening on 127.0.0.1 TCP) through `ZenohRobot` and
//! `ZenohSensor` — travel, begin, press, record, lift: five queries per tap, the poses the
//! tapper reads coming with the moves' replies — against the same tap on the same simulated
//! devices in-process. Besides criterion's estimates, the bench prints p50 and p99 of 2000
//! interleaved taps each way and of their difference, the transport's cost on top of the
//! device time (target p99 ≤ 1 ms), and the queries the taps took.
//!
//! `cargo bench -p activetouch-benches --features zenoh --bench zenoh`

use activetouch_devices::{Robot, TactileSensor, Tapper};
use activetouch_experiments::common;
use activetouch_ros::zenoh_link::{self, LinkConfig, ZenohRobot, ZenohSensor};
use activetouch_sim::{Object, SensorKind, SimWorld};
use criterion::{criterion_group, criterion_main, Criterion};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .expect("a free port")
        .local_addr()
        .expect("address")
        .port()
}

fn world() -> SimWorld {
    let setup = common::edge_setup(SensorKind::IcubEdge);
    SimWorld::physics_edge(setup, Object::disk([0.0, 0.0], 20.0).expect("disk"), 1)
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    sorted[((sorted.len() - 1) as f64 * p).round() as usize]
}

fn zenoh(c: &mut Criterion) {
    let stop = Arc::new(AtomicBool::new(false));
    let (robot_port, sensor_port) = (free_port(), free_port());
    let mut nodes = Vec::new();
    for (port, is_robot) in [(robot_port, true), (sensor_port, false)] {
        let stop = stop.clone();
        nodes.push(std::thread::spawn(move || {
            let link = LinkConfig {
                listen: vec![format!("tcp/127.0.0.1:{port}")],
                ..Default::default()
            };
            let session = link.open().expect("node session");
            let w = world();
            let done = || stop.load(Ordering::Relaxed);
            if is_robot {
                let mut robot = w.robot();
                zenoh_link::serve_robot(&session, "arm", &mut robot, &done).expect("robot node");
            } else {
                let mut sensor = w.sensor();
                zenoh_link::serve_sensor(&session, "probe", &mut sensor, &done)
                    .expect("sensor node");
            }
        }));
    }
    let link = LinkConfig {
        connect: vec![
            format!("tcp/127.0.0.1:{robot_port}"),
            format!("tcp/127.0.0.1:{sensor_port}"),
        ],
        ..Default::default()
    };
    let session = link.open().expect("loop session");
    let connect = || loop {
        // The nodes may still be starting.
        match (
            ZenohRobot::connect(session.clone(), "arm", Duration::from_secs(2)),
            ZenohSensor::connect(session.clone(), "probe", Duration::from_secs(2)),
        ) {
            (Ok(r), Ok(s)) => return (r, s),
            _ => std::thread::sleep(Duration::from_millis(100)),
        }
    };
    let (robot, sensor) = connect();
    let motion = common::edge_motion(&common::edge_setup(SensorKind::IcubEdge));
    let mut remote = Tapper::new(robot, sensor, motion).expect("tapper");
    let local_world = world();
    let mut local: Tapper<Box<dyn Robot>, Box<dyn TactileSensor>> = Tapper::new(
        Box::new(local_world.robot()) as Box<dyn Robot>,
        Box::new(local_world.sensor()) as Box<dyn TactileSensor>,
        motion,
    )
    .expect("tapper");
    // Taps around the rim, so every tap travels.
    let at = |k: usize| {
        let a = k as f64 * 0.3;
        (20.0 * a.cos(), 20.0 * a.sin())
    };

    let n = 2000;
    let queries = |t: &Tapper<ZenohRobot, ZenohSensor>| t.robot.queries() + t.sensor.queries();
    let queries_before = queries(&remote);
    let (mut t_remote, mut t_local) = (Vec::with_capacity(n), Vec::with_capacity(n));
    for k in 0..n {
        let (x, y) = at(k);
        let t = Instant::now();
        remote.tap_at(x, y).expect("tap over zenoh");
        t_remote.push(t.elapsed().as_secs_f64() * 1e6);
        let t = Instant::now();
        local.tap_at(x, y).expect("local tap");
        t_local.push(t.elapsed().as_secs_f64() * 1e6);
    }
    let per_tap = (queries(&remote) - queries_before) as f64 / n as f64;
    let mut overhead: Vec<f64> = t_remote.iter().zip(&t_local).map(|(r, l)| r - l).collect();
    for v in [&mut t_remote, &mut t_local, &mut overhead] {
        v.sort_by(f64::total_cmp);
    }
    for (what, v) in [
        ("tap over zenoh", &t_remote),
        ("tap in-process", &t_local),
        ("zenoh on top of device time", &overhead),
    ] {
        println!(
            "zenoh/loopback {what}: p50 {:.0} µs, p99 {:.0} µs ({n} taps)",
            percentile(v, 0.5),
            percentile(v, 0.99)
        );
    }
    println!("zenoh/loopback queries per tap over zenoh: {per_tap:.2}");

    let mut group = c.benchmark_group("zenoh/loopback_tap");
    group.sample_size(50);
    let mut k = 0;
    group.bench_function("zenoh", |b| {
        b.iter(|| {
            k += 1;
            let (x, y) = at(k);
            remote.tap_at(x, y).expect("tap over zenoh")
        })
    });
    group.bench_function("in_process", |b| {
        b.iter(|| {
            k += 1;
            let (x, y) = at(k);
            local.tap_at(x, y).expect("local tap")
        })
    });
    group.finish();
    stop.store(true, Ordering::Relaxed);
    for node in nodes {
        let _ = node.join();
    }
}

criterion_group!(benches, zenoh);
criterion_main!(benches);
