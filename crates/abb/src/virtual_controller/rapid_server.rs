//! The virtual controller's RAPID socket server: one client at a time, one request per receive,
//! dispatch on the first two bytes, replies exactly as the protocol describes.

use super::{lock, sleep_unless_shutdown, Shared, ZoneViolation};
use crate::rapid::{encode_ack, encode_reply, RapidCommand, RapidReply, RapidRequest, Zone};
use activetouch_devices::Pose;
use std::io::{ErrorKind, Read, Write};
use std::net::{TcpListener, TcpStream};
use std::sync::atomic::Ordering;
use std::sync::Arc;
use std::time::{Duration, Instant};

pub(super) fn serve(listener: TcpListener, shared: Arc<Shared>) {
    if let Err(e) = listener.set_nonblocking(true) {
        tracing::error!("virtual controller: RAPID listener unusable: {e}");
        return;
    }
    while !shared.shutdown.load(Ordering::SeqCst) {
        match listener.accept() {
            Ok((stream, peer)) => {
                tracing::info!("virtual controller: RAPID client {peer} connected");
                lock(&shared.rapid_stats).connections += 1;
                shared.disconnect_rapid.store(false, Ordering::SeqCst);
                serve_client(stream, &shared);
                tracing::info!("virtual controller: RAPID client {peer} gone; listening again");
            }
            Err(e) if e.kind() == ErrorKind::WouldBlock => {
                std::thread::sleep(Duration::from_millis(5));
            }
            Err(e) => {
                tracing::warn!("virtual controller: accept failed: {e}");
                std::thread::sleep(Duration::from_millis(20));
            }
        }
    }
}

enum Outcome {
    Reply(Vec<u8>),
    /// Close the connection without replying.
    Close,
}

fn wire_pose(p: [f32; 7]) -> Option<Pose> {
    Pose::from_wire(p.map(f64::from))
}

fn pose_to_wire(p: &Pose) -> [f32; 7] {
    p.to_wire().map(|v| v as f32)
}

fn serve_client(mut stream: TcpStream, shared: &Shared) {
    let _ = stream.set_nodelay(true);
    let _ = stream.set_nonblocking(false);
    if stream
        .set_read_timeout(Some(Duration::from_millis(20)))
        .is_err()
    {
        return;
    }
    let mut buf = [0u8; 4096];
    let mut served: u64 = 0;
    loop {
        if shared.shutdown.load(Ordering::SeqCst)
            || shared.disconnect_rapid.swap(false, Ordering::SeqCst)
        {
            lock(&shared.rapid_stats).dropped_connections += 1;
            return;
        }
        let n = match stream.read(&mut buf) {
            Ok(0) => return,
            Ok(n) => n,
            Err(e)
                if matches!(
                    e.kind(),
                    ErrorKind::WouldBlock | ErrorKind::TimedOut | ErrorKind::Interrupted
                ) =>
            {
                continue
            }
            Err(_) => return,
        };
        let mut request = buf[..n].to_vec();
        // The real server takes one receive as one request. A request split by TCP is completed
        // here (briefly) so that a slow link does not turn into a RAPID error.
        if request.len() >= 2 {
            let code = u16::from_be_bytes([request[0], request[1]]);
            if let Some(cmd) = RapidCommand::from_code(code) {
                let deadline = Instant::now() + Duration::from_millis(200);
                while request.len() < cmd.request_len() && Instant::now() < deadline {
                    match stream.read(&mut buf) {
                        Ok(0) => return,
                        Ok(m) => request.extend_from_slice(&buf[..m]),
                        Err(e)
                            if matches!(
                                e.kind(),
                                ErrorKind::WouldBlock
                                    | ErrorKind::TimedOut
                                    | ErrorKind::Interrupted
                            ) => {}
                        Err(_) => return,
                    }
                }
                if request.len() > cmd.request_len() {
                    lock(&shared.rapid_stats).trailing_bytes += 1;
                }
            }
        }
        let decoded = match RapidRequest::decode(&request) {
            Ok(r) => r,
            Err(e) => {
                // Unpacking a short request is a RAPID error: the server closes.
                tracing::warn!("virtual controller: {e}; closing the connection");
                let mut stats = lock(&shared.rapid_stats);
                stats.truncated_requests += 1;
                stats.dropped_connections += 1;
                return;
            }
        };
        lock(&shared.rapid_stats).requests += 1;
        served += 1;
        let outcome = handle(decoded, served, shared, &stream);
        let reply_delay = lock(&shared.rapid_faults).reply_delay_ms;
        match outcome {
            Outcome::Close => {
                if decoded != RapidRequest::Close {
                    lock(&shared.rapid_stats).dropped_connections += 1;
                }
                return;
            }
            Outcome::Reply(bytes) => {
                if reply_delay > 0
                    && !sleep_unless_shutdown(shared, Duration::from_millis(reply_delay))
                {
                    return;
                }
                if bytes.len() == 2 && bytes == encode_ack(false) {
                    lock(&shared.rapid_stats).ack_zero += 1;
                }
                if stream.write_all(&bytes).is_err() {
                    return;
                }
            }
        }
    }
}

fn handle(request: RapidRequest, served: u64, shared: &Shared, stream: &TcpStream) -> Outcome {
    let ack0 = Outcome::Reply(encode_ack(false).to_vec());
    let ack1 = Outcome::Reply(encode_ack(true).to_vec());
    let Some(command) = request.command() else {
        lock(&shared.rapid_stats).unknown_codes += 1;
        return ack0;
    };
    {
        let mut faults = lock(&shared.rapid_faults);
        if let Some(n) = faults.disconnect_after_requests {
            if served > n {
                faults.disconnect_after_requests = None;
                tracing::info!("virtual controller: fault injection: disconnecting");
                return Outcome::Close;
            }
        }
        if faults.drop_on.contains(&command) {
            tracing::info!("virtual controller: fault injection: drop on {command}");
            return Outcome::Close;
        }
        if faults.ack_zero_on.contains(&command) {
            tracing::info!("virtual controller: fault injection: ack 0 on {command}");
            return ack0;
        }
    }
    let now = Instant::now();
    match request {
        RapidRequest::GetInfo => {
            let c = &shared.config;
            let ip = stream
                .local_addr()
                .map(|a| a.ip().to_string())
                .unwrap_or_else(|_| "127.0.0.1".into());
            let text = format!(
                "{}, {}, {}, {}",
                c.serial, c.software_version, c.robot_type, ip
            );
            Outcome::Reply(encode_reply(&RapidReply::Info(text)))
        }
        RapidRequest::MoveJoints { joints_deg } => {
            let joints = joints_deg.map(f64::from);
            if joints.iter().any(|j| !j.is_finite()) {
                return Outcome::Close;
            }
            let plan = shared.arm().move_joints(now, &joints);
            finish_motion(plan, shared)
        }
        RapidRequest::MoveLinear { pose } => {
            let Some(target) = wire_pose(pose) else {
                return Outcome::Close;
            };
            let plan = shared.arm().move_linear(now, &target);
            finish_motion(plan, shared)
        }
        RapidRequest::MoveCircular { via, end } => {
            let (Some(via), Some(end)) = (wire_pose(via), wire_pose(end)) else {
                return Outcome::Close;
            };
            let plan = shared.arm().move_circular(now, &via, &end);
            finish_motion(plan, shared)
        }
        RapidRequest::SetTool { tool } | RapidRequest::SetWorkObject { work_object: tool } => {
            let Some(frame) = wire_pose(tool) else {
                return Outcome::Close;
            };
            // The frame applies to the next move: let a blended move finish first.
            if !wait_until_still(shared) {
                return Outcome::Close;
            }
            let mut arm = shared.arm();
            if matches!(request, RapidRequest::SetTool { .. }) {
                arm.tool = frame;
            } else {
                arm.work_object = frame;
            }
            ack1
        }
        RapidRequest::SetSpeed {
            linear_mm_s,
            angular_deg_s,
        } => {
            let ok = |v: f32| v.is_finite() && v > 0.0;
            if !ok(linear_mm_s) || !ok(angular_deg_s) {
                return ack0;
            }
            let mut arm = shared.arm();
            arm.linear_speed_mm_s = f64::from(linear_mm_s);
            arm.angular_speed_deg_s = f64::from(angular_deg_s);
            ack1
        }
        RapidRequest::SetZone {
            fine,
            pzone_tcp_mm,
            pzone_ori_mm,
            zone_ori_deg,
        } => {
            let ok = |v: f32| v.is_finite() && v >= 0.0;
            let zone_ok = ok(pzone_tcp_mm) && ok(pzone_ori_mm) && ok(zone_ori_deg);
            if !(fine || zone_ok) {
                return ack0;
            }
            shared.arm().zone = Zone {
                fine,
                pzone_tcp_mm,
                pzone_ori_mm,
                zone_ori_deg,
            };
            ack1
        }
        RapidRequest::GetJoints => {
            let mut arm = shared.arm();
            arm.update(now);
            let j = arm.joints().map(|v| v as f32);
            Outcome::Reply(encode_reply(&RapidReply::Joints(j)))
        }
        RapidRequest::GetPose => {
            let mut arm = shared.arm();
            arm.update(now);
            Outcome::Reply(encode_reply(&RapidReply::Pose(pose_to_wire(&arm.tcp()))))
        }
        RapidRequest::Close => Outcome::Close,
        RapidRequest::Unknown { .. } => ack0,
    }
}

fn wait_until_still(shared: &Shared) -> bool {
    let remaining = {
        let mut arm = shared.arm();
        let now = Instant::now();
        arm.update(now);
        arm.remaining(now)
    };
    sleep_unless_shutdown(shared, remaining)
}

fn finish_motion(plan: super::arm::MotionPlan, shared: &Shared) -> Outcome {
    if !sleep_unless_shutdown(shared, plan.ack_after) {
        return Outcome::Close;
    }
    match plan.stopped_by {
        None => Outcome::Reply(encode_ack(true).to_vec()),
        Some(why) => {
            tracing::warn!("virtual controller: motion stopped: {why}");
            shared.arm().halt(Instant::now());
            match shared.config.zone_violation {
                ZoneViolation::Drop => Outcome::Close,
                ZoneViolation::AckZero => Outcome::Reply(encode_ack(false).to_vec()),
            }
        }
    }
}
