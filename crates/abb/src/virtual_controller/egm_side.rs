//! The virtual controller's EGM robot side: sends `EgmRobot` every cycle, follows the targets of
//! the `EgmSensor` answers, measures each answer's round trip, and injects datagram faults.

use super::{lock, Shared};
use crate::egm::{decode_sensor, pose_from_egm, pose_to_egm, proto};
use prost::Message;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::VecDeque;
use std::net::{SocketAddr, UdpSocket};
use std::sync::atomic::Ordering;
use std::sync::Arc;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

/// Asks the running EGM loop to reseed its fault generator from the current faults' seed.
pub(super) fn reseed(shared: &Shared) {
    shared.egm_reseed.store(true, Ordering::SeqCst);
}

pub(super) fn run(socket: UdpSocket, to: SocketAddr, shared: Arc<Shared>) {
    let config = shared.config.clone();
    let period = Duration::from_secs_f64(config.egm_period_ms / 1000.0);
    let comm_timeout = Duration::from_millis(config.egm_comm_timeout_ms);
    let started = Instant::now();
    let mut rng = ChaCha8Rng::seed_from_u64(lock(&shared.egm_faults).seed);
    let mut seqno: u32 = 0;
    let mut next_send = Instant::now();
    let mut last_step = Instant::now();
    // Send times of datagrams the sensor should answer, oldest first: each answer is matched to
    // the oldest one, so a late answer is not credited to the next cycle.
    let mut pending: VecDeque<Instant> = VecDeque::new();
    let expire = period * 25;
    let mut last_answer: Option<Instant> = None;
    let mut last_sensor_seqno: Option<u32> = None;
    let mut delayed: Vec<(Instant, Vec<u8>)> = Vec::new();
    // datagrams still to drop in the current burst of loss
    let mut burst_left: u32 = 0;
    let mut previous_tcp: Option<nalgebra::Vector3<f64>> = None;
    let mut buf = vec![0u8; 65_536];
    lock(&shared.egm_stats).sessions += 1;
    while !shared.shutdown.load(Ordering::SeqCst) {
        // Receive answers until the next send is due.
        loop {
            let now = Instant::now();
            if now >= next_send {
                break;
            }
            let wait = (next_send - now).max(Duration::from_micros(100));
            if socket.set_read_timeout(Some(wait)).is_err() {
                break;
            }
            match socket.recv_from(&mut buf) {
                Ok((n, _src)) => {
                    let t = Instant::now();
                    let mut stats = lock(&shared.egm_stats);
                    match decode_sensor(&buf[..n]) {
                        Err(e) => {
                            stats.bad_answers += 1;
                            tracing::debug!("virtual controller: undecodable EgmSensor: {e}");
                        }
                        Ok(msg) => {
                            let header = msg.header.unwrap_or_default();
                            if header.mtype
                                != Some(proto::egm_header::MessageType::MsgtypeCorrection as i32)
                            {
                                stats.wrong_mtype += 1;
                            }
                            let s = header.seqno.unwrap_or(0);
                            if s == 0 && last_sensor_seqno.is_some_and(|l| l != 0) {
                                // The sensor restarted its numbering (new session).
                            } else if last_sensor_seqno.is_some_and(|l| s <= l) {
                                stats.seqno_violations += 1;
                            }
                            last_sensor_seqno = Some(s);
                            while pending.front().is_some_and(|s| t - *s > expire) {
                                pending.pop_front();
                            }
                            match pending.pop_front() {
                                Some(sent_at) => {
                                    let rtt = t - sent_at;
                                    stats.answers += 1;
                                    stats.round_trip.record(rtt);
                                    if rtt <= period {
                                        stats.answered_within_cycle += 1;
                                    }
                                }
                                None => stats.extra_answers += 1,
                            }
                            drop(stats);
                            last_answer = Some(t);
                            if let Some(target) = msg
                                .planned
                                .as_ref()
                                .and_then(|p| p.cartesian.as_ref())
                                .and_then(pose_from_egm)
                            {
                                *lock(&shared.egm_target) = Some(target);
                            }
                        }
                    }
                }
                Err(e)
                    if matches!(
                        e.kind(),
                        std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                    ) => {}
                // ICMP port unreachable (nobody listening yet) shows up as an error here.
                Err(_) => std::thread::sleep(Duration::from_micros(200)),
            }
        }
        let now = Instant::now();
        next_send += period;
        if now > next_send + period {
            // Fell behind (machine busy): resynchronise instead of bursting.
            next_send = now + period;
        }

        if shared.egm_reseed.swap(false, Ordering::SeqCst) {
            rng = ChaCha8Rng::seed_from_u64(lock(&shared.egm_faults).seed);
        }
        if shared.egm_restart.swap(false, Ordering::SeqCst) {
            seqno = 0;
            lock(&shared.egm_stats).sessions += 1;
        }

        // Motion: follow the latest target while answers are fresh and the states allow it.
        let states = *lock(&shared.egm_states);
        let fresh = last_answer.is_some_and(|t| now - t <= comm_timeout);
        let dt = (now - last_step).as_secs_f64().min(0.05);
        last_step = now;
        let target = *lock(&shared.egm_target);
        let (tcp, joints, speed) = {
            let mut arm = shared.arm();
            if let (true, true, Some(target)) = (states.ready(), fresh, target) {
                arm.egm_step(
                    now,
                    &target,
                    dt,
                    config.egm_max_speed_mm_s,
                    config.egm_max_accel_mm_s2,
                    config.egm_max_angular_speed_deg_s,
                );
            } else {
                arm.update(now);
            }
            // EGM's frame is fixed (the base frame), not the RAPID program's work object.
            (arm.tcp_base(), arm.known_joints(), arm.egm_speed_mm_s())
        };

        // Flush held-back datagrams that are due.
        let mut i = 0;
        while i < delayed.len() {
            if delayed[i].0 <= now {
                let (_, bytes) = delayed.swap_remove(i);
                let _ = socket.send_to(&bytes, to);
            } else {
                i += 1;
            }
        }

        let paused = {
            let mut p = lock(&shared.egm_pause_until);
            match *p {
                Some(until) if now < until => true,
                Some(_) => {
                    *p = None;
                    false
                }
                None => false,
            }
        };
        let faults = lock(&shared.egm_faults).clone();
        let elapsed_s = (now - started).as_secs_f64();
        let silenced = faults
            .silence_after_s
            .is_some_and(|t| elapsed_s >= t && elapsed_s < t + faults.silence_for_s);
        let after_silence = faults
            .silence_after_s
            .is_some_and(|t| elapsed_s >= t + faults.silence_for_s);
        if after_silence {
            if let Some(previous) = previous_tcp {
                lock(&shared.egm_stats).travel_after_silence_mm +=
                    (tcp.position_mm - previous).norm();
            }
        }
        previous_tcp = Some(tcp.position_mm);
        if paused || silenced {
            continue;
        }

        let wall = SystemTime::now()
            .duration_since(UNIX_EPOCH)
            .unwrap_or_default();
        let converged = target.is_some_and(|t| (t.position_mm - tcp.position_mm).norm() < 0.5);
        let msg = proto::EgmRobot {
            header: Some(proto::EgmHeader {
                seqno: Some(seqno),
                tm: Some((now - started).as_millis() as u32),
                mtype: Some(proto::egm_header::MessageType::MsgtypeData as i32),
            }),
            feed_back: Some(proto::EgmFeedBack {
                joints: joints.map(|j| proto::EgmJoints { joints: j.to_vec() }),
                cartesian: Some(pose_to_egm(&tcp)),
                external_joints: None,
                time: Some(proto::EgmClock {
                    sec: wall.as_secs(),
                    usec: u64::from(wall.subsec_micros()),
                }),
            }),
            planned: Some(proto::EgmPlanned {
                joints: None,
                cartesian: Some(pose_to_egm(&target.unwrap_or(tcp))),
                external_joints: None,
                time: None,
            }),
            motor_state: Some(proto::EgmMotorState {
                state: if states.motors_on {
                    proto::egm_motor_state::MotorStateType::MotorsOn
                } else {
                    proto::egm_motor_state::MotorStateType::MotorsOff
                } as i32,
            }),
            mci_state: Some(proto::EgmMciState {
                state: if states.mci_running {
                    proto::egm_mci_state::MciStateType::MciRunning
                } else {
                    proto::egm_mci_state::MciStateType::MciStopped
                } as i32,
            }),
            mci_convergence_met: Some(converged),
            test_signals: None,
            rapid_exec_state: Some(proto::EgmRapidCtrlExecState {
                state: if states.rapid_running {
                    proto::egm_rapid_ctrl_exec_state::RapidCtrlExecStateType::RapidRunning
                } else {
                    proto::egm_rapid_ctrl_exec_state::RapidCtrlExecStateType::RapidStopped
                } as i32,
            }),
            utilization_rate: Some(100.0 * speed / config.egm_max_speed_mm_s),
        };
        let mut bytes = msg.encode_to_vec();
        seqno = seqno.wrapping_add(1);

        let mut stats = lock(&shared.egm_stats);
        if burst_left == 0 && faults.burst_len > 0 && rng.random_bool(faults.burst_probability) {
            stats.bursts += 1;
            burst_left = faults.burst_len;
        }
        if burst_left > 0 {
            burst_left -= 1;
            stats.dropped += 1;
            continue;
        }
        if rng.random_bool(faults.drop_probability) {
            stats.dropped += 1;
            continue;
        }
        let corrupt = rng.random_bool(faults.corrupt_probability);
        if corrupt {
            stats.corrupted += 1;
            // Field 0 with wire type 7 is invalid in every protobuf decoder.
            bytes[0] = 0x07;
            for _ in 0..3 {
                let k = rng.random_range(0..bytes.len());
                bytes[k] ^= 1 << rng.random_range(0..8);
            }
            bytes[0] = 0x07;
        }
        if rng.random_bool(faults.delay_probability) {
            stats.delayed += 1;
            delayed.push((now + Duration::from_millis(faults.delay_ms), bytes));
            continue;
        }
        let duplicate = rng.random_bool(faults.duplicate_probability);
        drop(stats);
        if socket.send_to(&bytes, to).is_ok() {
            let sent_at = Instant::now();
            if !corrupt {
                pending.push_back(sent_at);
            }
            let mut stats = lock(&shared.egm_stats);
            stats.sent += 1;
            if duplicate && socket.send_to(&bytes, to).is_ok() {
                stats.duplicated += 1;
                if !corrupt {
                    pending.push_back(sent_at);
                }
            }
        }
    }
}
