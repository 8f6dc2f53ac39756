//! The faulty-link soak: `follow` over EGM against `activetouch abb serve` with faults drawn at
//! random per episode (independent drops, bursts of loss, duplicates, delays that reorder,
//! corrupt datagrams, and in some episodes a silence: the link cut for 0.3–1.5 s), then the
//! same over RAPID with the connection dropped after a random request. Each episode checks:
//!
//! - the run either ends well (`budget` / `closed`, exit 0) or fails on a *detected* loss
//!   (`failed`, the error names the lost link / connection, nonzero exit, the loss counted);
//! - the safety envelope was never exceeded (every tap inside the object's box ± 60 mm, every
//!   move ≤ 40 mm, no refusal by the safety layer);
//! - no motion after a detected loss: when a run failed on a silence, the controller's TCP
//!   travels 0 mm after the silence ends (over RAPID: no second connection and no request
//!   after the dropped one);
//! - the counters add up: the client's `received = answered + malformed + rejected`, every
//!   answer it sent reached the controller, it saw no more malformed datagrams than were
//!   corrupted;
//! - every completed tap is in the run log (as many steps as `tap N at` log lines).
//!
//! `ACTIVETOUCH_SOAK_S` sets the total time (default 40 s; `docs/reliability.md` gives the
//! 10-minute command and its last figures); the totals are printed at the end.

mod common;

use serde_json::Value;
use std::io::{BufRead, BufReader, Read};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

fn bin() -> &'static str {
    env!("CARGO_BIN_EXE_activetouch")
}

fn soak_seconds() -> f64 {
    std::env::var("ACTIVETOUCH_SOAK_S")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(40.0)
}

/// A small deterministic generator, so an episode's faults can be replayed from its number.
struct Rng(u64);

impl Rng {
    fn unit(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }
}

/// A virtual controller process: stopped with SIGINT (it then prints its statistics), killed
/// if a test fails part-way.
struct Controller {
    child: Child,
    stdout: BufReader<std::process::ChildStdout>,
    started: Instant,
    ready: Value,
}

impl Controller {
    fn spawn(args: &[String]) -> Self {
        let mut child = Command::new(bin())
            .args(["abb", "serve"])
            .args(args)
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        let mut stdout = BufReader::new(child.stdout.take().unwrap());
        let mut line = String::new();
        stdout.read_line(&mut line).unwrap();
        let ready = serde_json::from_str(&line).unwrap_or_else(|e| panic!("{e}: {line:?}"));
        Self {
            child,
            stdout,
            started: Instant::now(),
            ready,
        }
    }

    /// Stops the server and returns the statistics it prints.
    fn stop(mut self) -> Value {
        let pid = self.child.id().to_string();
        assert!(Command::new("kill")
            .args(["-INT", &pid])
            .status()
            .unwrap()
            .success());
        let mut line = String::new();
        self.stdout.read_line(&mut line).unwrap();
        let _ = self.child.wait();
        serde_json::from_str(&line).unwrap_or_else(|e| panic!("stats {e}: {line:?}"))
    }
}

impl Drop for Controller {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// Runs `follow` on the 20 mm disk over `robot` for at most `max_taps` taps, with the per-tap
/// log on; returns its exit status, run log and stderr.
fn follow(robot: &str, max_taps: u32, out: &std::path::Path) -> (Option<i32>, Value, String) {
    let mut child = Command::new(bin())
        .args(["follow", "--object", "disk:radius=20", "--seed", "1"])
        .args(["--max-taps", &max_taps.to_string(), "--robot", robot])
        .args(["--log", "activetouch_control=info"])
        .arg("--out")
        .arg(out)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut stderr = String::new();
    child
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut stderr)
        .unwrap();
    let status = child.wait().unwrap();
    let log = std::fs::read(out)
        .map(|b| serde_json::from_slice(&b).unwrap())
        .unwrap_or(Value::Null);
    (status.code(), log, stderr)
}

/// Totals over all episodes, printed at the end.
#[derive(Default, Debug)]
struct Totals {
    episodes: u64,
    taps: u64,
    completed_runs: u64,
    detected_losses: u64,
    silences: u64,
    egm_sent: u64,
    egm_dropped: u64,
    egm_bursts: u64,
    egm_duplicated: u64,
    egm_corrupted: u64,
    egm_delayed: u64,
    client_answered: u64,
    client_malformed: u64,
    client_rejected: u64,
    rapid_disconnects: u64,
    max_travel_after_silence_mm: f64,
    losses_before_the_first_tap: u64,
    exit_codes_on_loss: Vec<i32>,
}

/// The checks every run log must pass, whatever the faults.
fn check_run_log(what: &str, code: Option<i32>, log: &Value, stderr: &str, loss_words: &[&str]) {
    assert!(!stderr.contains("panicked"), "{what}: {stderr}");
    assert!(log.is_object(), "{what}: no run log; stderr: {stderr}");
    let status = log["status"].as_str().unwrap();
    match status {
        "closed" => assert_eq!(code, Some(0), "{what}: {stderr}"),
        // a run that spent its budget or lost the edge completed, but did not succeed
        "budget" | "lost" => assert_eq!(code, Some(3), "{what}: {stderr}"),
        "failed" => {
            // a lost link is a device failure (docs/exit-codes.md)
            assert_eq!(code, Some(4), "{what}: {stderr}");
            let error = log["error"].as_str().unwrap_or_default();
            assert!(
                loss_words.iter().any(|w| error.contains(w)),
                "{what}: failed for another reason than a lost link: {error}"
            );
        }
        other => panic!("{what}: unexpected status {other}: {}", log["reason"]),
    }
    let error = log["error"].as_str().unwrap_or_default();
    assert!(
        !error.contains("safety") && !error.contains("envelope"),
        "{what}: {error}"
    );
    // the envelope `follow` puts around the object: its outline's box ± 60 mm, steps ≤ 40 mm
    let outline = log["outline_mm"].as_array().unwrap();
    let coordinate = |p: &Value, k: usize| p[k].as_f64().unwrap();
    let (lo, hi) = outline.iter().fold(
        ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]),
        |(mut lo, mut hi), p| {
            for k in 0..2 {
                lo[k] = lo[k].min(coordinate(p, k));
                hi[k] = hi[k].max(coordinate(p, k));
            }
            (lo, hi)
        },
    );
    let steps = log["steps"].as_array().unwrap();
    for step in steps {
        for k in 0..2 {
            let x = coordinate(&step["sensor_mm"], k);
            assert!(
                x >= lo[k] - 60.0 && x <= hi[k] + 60.0,
                "{what}: tap {} at {x} mm, outside the envelope",
                step["tap"]
            );
        }
        let step_mm = coordinate(&step["move_mm"], 0).hypot(coordinate(&step["move_mm"], 1));
        assert!(step_mm <= 40.0 + 1e-9, "{what}: a move of {step_mm} mm");
    }
    // every completed tap is in the log
    let logged = stderr.lines().filter(|l| is_tap_line(l)).count();
    assert_eq!(
        logged,
        steps.len(),
        "{what}: {logged} taps in the log lines, {} in the run log",
        steps.len()
    );
}

/// A per-tap log line of the follow loop: `… tap N at …`.
fn is_tap_line(line: &str) -> bool {
    line.match_indices("tap ").any(|(i, _)| {
        let rest = &line[i + 4..];
        let digits = rest.bytes().take_while(u8::is_ascii_digit).count();
        digits > 0 && rest[digits..].starts_with(" at ")
    })
}

fn egm_episode(episode: u64, dir: &std::path::Path, totals: &mut Totals) {
    let mut rng = Rng(0x5EED_0000 + episode * 0x9E37_79B9);
    // `follow` takes a few seconds to train its model before it commands the robot
    let silence = (rng.unit() < 0.5).then(|| (rng.range(2.0, 9.0), rng.range(0.3, 1.5)));
    let faults = format!(
        "[egm_faults]\ndrop_probability = {:.4}\nduplicate_probability = {:.4}\n\
         corrupt_probability = {:.4}\ndelay_probability = {:.4}\ndelay_ms = {}\n\
         burst_probability = {:.4}\nburst_len = {}\nseed = {episode}\n{}",
        rng.range(0.0, 0.03),
        rng.range(0.0, 0.03),
        rng.range(0.0, 0.03),
        rng.range(0.0, 0.02),
        rng.range(5.0, 40.0) as u64,
        rng.range(0.0, 0.01),
        2 + (rng.unit() * 7.0) as u32,
        silence.map_or(String::new(), |(after, len)| format!(
            "silence_after_s = {after:.3}\nsilence_for_s = {len:.3}\n"
        )),
    );
    let config = dir.join(format!("egm-{episode}.toml"));
    std::fs::write(&config, &faults).unwrap();
    let port = std::net::UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let controller = Controller::spawn(&[
        "--config".into(),
        config.display().to_string(),
        "--egm-to".into(),
        format!("127.0.0.1:{port}"),
    ]);
    assert!(controller.ready["egm_to"].is_string());
    let out = dir.join(format!("egm-{episode}.json"));
    let what = format!("EGM episode {episode} ({})", faults.replace('\n', " "));
    let (code, log, stderr) = follow(&format!("egm://127.0.0.1:{port}"), 6, &out);
    let ended_s = controller.started.elapsed().as_secs_f64();
    if let Some((after, len)) = silence {
        // let the controller run on past the silence, so motion after it would be seen
        let until = Duration::from_secs_f64(after + len + 0.5);
        while controller.started.elapsed() < until {
            std::thread::sleep(Duration::from_millis(20));
        }
    }
    let stats = controller.stop();
    if let Some((after, _)) = silence {
        if after < ended_s {
            totals.silences += 1;
        }
    }
    if log.is_null() {
        // lost while approaching the start point: no tap was made, so there is no run log;
        // the command must say why, and the robot must not move afterwards
        assert!(!stderr.contains("panicked"), "{what}: {stderr}");
        assert_ne!(code, Some(0), "{what}");
        assert!(stderr.contains("link lost"), "{what}: {stderr}");
        let travel = stats["egm"]["travel_after_silence_mm"].as_f64().unwrap();
        if silence.is_some() {
            assert!(
                travel < 0.05,
                "{what}: the robot moved {travel} mm after the lost link"
            );
            totals.max_travel_after_silence_mm = totals.max_travel_after_silence_mm.max(travel);
        }
        totals.episodes += 1;
        totals.detected_losses += 1;
        totals.losses_before_the_first_tap += 1;
        totals.exit_codes_on_loss.push(code.unwrap_or(-1));
        return;
    }
    check_run_log(&what, code, &log, &stderr, &["link lost"]);
    let status = log["status"].as_str().unwrap();
    // A run that failed on its lost link detected it during the silence (bursts alone stay
    // under the tolerated seqno gap): from then on nothing may move the robot. (A silence
    // before the run started commanding, or after it ended, is no loss to the run.)
    let travel = stats["egm"]["travel_after_silence_mm"].as_f64().unwrap();
    let reason = log["error"].as_str().unwrap_or_default();
    if silence.is_some() && status == "failed" && reason.contains("no valid EgmRobot for") {
        assert!(
            travel < 0.05,
            "{what}: the robot moved {travel} mm after the lost link ({reason})"
        );
        totals.max_travel_after_silence_mm = totals.max_travel_after_silence_mm.max(travel);
    }
    let c = &log["egm"]["counters"];
    let n = |v: &Value, k: &str| v[k].as_u64().unwrap_or_else(|| panic!("{k} in {v}"));
    assert_eq!(
        n(c, "received"),
        n(c, "answered") + n(c, "malformed") + n(c, "rejected"),
        "{what}: {c}"
    );
    let s = &stats["egm"];
    // The run log's counters are read when the run ends; the client keeps answering (holding
    // the pose) until the process exits, so the controller may count a few cycles more — never
    // fewer (loopback loses nothing), and not more than a second's worth (250 cycles).
    let at_controller = n(s, "answers") + n(s, "extra_answers") + n(s, "bad_answers");
    let answered = n(c, "answered");
    assert!(
        (answered..=answered + 250).contains(&at_controller),
        "{what}: answers sent by the client ({answered}) and received by the controller \
         ({at_controller}): {c} {s}"
    );
    assert_eq!(n(s, "bad_answers"), 0, "{what}: {s}");
    assert!(n(c, "malformed") <= n(s, "corrupted"), "{what}: {c} {s}");
    assert!(
        n(c, "received") <= n(s, "sent") + n(s, "duplicated") + n(s, "delayed"),
        "{what}: {c} {s}"
    );
    // a failed run detected its loss; a loss once the run was done (the silence after the
    // last tap) is counted without failing it
    assert!(n(c, "link_losses") <= 1, "{what}: {c}");
    if status == "failed" {
        assert_eq!(n(c, "link_losses"), 1, "{what}: {c}");
    }

    totals.episodes += 1;
    totals.taps += log["steps"].as_array().unwrap().len() as u64;
    if status == "failed" {
        totals.detected_losses += 1;
        totals.exit_codes_on_loss.push(code.unwrap_or(-1));
    } else {
        totals.completed_runs += 1;
    }
    totals.egm_sent += n(s, "sent");
    totals.egm_dropped += n(s, "dropped");
    totals.egm_bursts += n(s, "bursts");
    totals.egm_duplicated += n(s, "duplicated");
    totals.egm_corrupted += n(s, "corrupted");
    totals.egm_delayed += n(s, "delayed");
    totals.client_answered += n(c, "answered");
    totals.client_malformed += n(c, "malformed");
    totals.client_rejected += n(c, "rejected");
}

fn rapid_episode(episode: u64, dir: &std::path::Path, totals: &mut Totals) {
    let mut rng = Rng(0xCAFE_0000 + episode * 0x9E37_79B9);
    // setting up and approaching the start point takes about 40 requests, a tap about 6
    let disconnect_after = 30 + (rng.unit() * 120.0) as u64;
    let delay_ms = (rng.unit() * 3.0) as u64;
    let controller = Controller::spawn(&[
        "--rapid".into(),
        "127.0.0.1:0".into(),
        "--time-scale".into(),
        "100".into(),
        "--disconnect-after".into(),
        disconnect_after.to_string(),
        "--reply-delay-ms".into(),
        delay_ms.to_string(),
    ]);
    let addr = controller.ready["rapid"].as_str().unwrap().to_string();
    let out = dir.join(format!("rapid-{episode}.json"));
    let what = format!("RAPID episode {episode} (disconnect after {disconnect_after} requests)");
    let (code, log, stderr) = follow(&format!("rapid://{addr}"), 6, &out);
    let stats = controller.stop();
    // a refused first connection leaves no run log: the run never started
    if log.is_null() {
        assert!(!stderr.contains("panicked"), "{what}: {stderr}");
        assert_ne!(code, Some(0), "{what}");
        totals.episodes += 1;
        totals.detected_losses += 1;
        totals.losses_before_the_first_tap += 1;
        totals.exit_codes_on_loss.push(code.unwrap_or(-1));
        return;
    }
    check_run_log(
        &what,
        code,
        &log,
        &stderr,
        &[
            "connection",
            "closed",
            "reset",
            "broken pipe",
            "RAPID",
            "rapid",
        ],
    );
    let r = &stats["rapid"];
    // no reconnection behind the user's back, nothing after the dropped request
    assert_eq!(r["connections"], 1, "{what}: {r}");
    let requests = r["requests"].as_u64().unwrap();
    assert!(requests <= disconnect_after + 1, "{what}: {r}");
    totals.episodes += 1;
    totals.taps += log["steps"].as_array().unwrap().len() as u64;
    if log["status"] == "failed" {
        totals.detected_losses += 1;
        totals.rapid_disconnects += 1;
        totals.exit_codes_on_loss.push(code.unwrap_or(-1));
    } else {
        totals.completed_runs += 1;
    }
}

#[test]
fn follow_survives_a_faulty_egm_link_and_rapid_disconnects() {
    let dir = tempfile::tempdir().unwrap();
    let budget = soak_seconds();
    let started = Instant::now();
    let mut egm = Totals::default();
    let mut episode = 0;
    while started.elapsed().as_secs_f64() < 0.75 * budget || episode < 2 {
        egm_episode(episode, dir.path(), &mut egm);
        episode += 1;
    }
    let egm_s = started.elapsed().as_secs_f64();
    let mut rapid = Totals::default();
    let mut episode = 0;
    while started.elapsed().as_secs_f64() < budget || episode < 2 {
        rapid_episode(episode, dir.path(), &mut rapid);
        episode += 1;
    }
    let rapid_s = started.elapsed().as_secs_f64() - egm_s;
    println!("soak over EGM, {egm_s:.0} s: {egm:#?}");
    println!("soak over RAPID, {rapid_s:.0} s: {rapid:#?}");
    assert!(egm.taps > 0 && rapid.taps > 0, "the soak ran no taps");
}
