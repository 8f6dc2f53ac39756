//! MCAP run recordings that ROS 2 tools (rosbag2, Foxglove, `mcap`, `rosbags`) read.
//!
//! A recording is written in two ways that can be combined in one file:
//! - **live**, while a loop runs: [`RunRecorder`] hands out device wrappers
//!   ([`RecordedRobot`], [`RecordedSensor`], [`RecordedPerceiver`]) that the loop's tapper and
//!   perceiver are built from; they write every commanded pose, every raw tap with the
//!   measured pose, and the belief after every tap (and every prior a decision episode starts
//!   from) as they happen, without touching the loop itself; a `follow` also hands it each step
//!   and decision as the loop logs them ([`RunRecorder::follow_step`], from the loop's
//!   `FollowHooks::on_step`), so finishing has less left to write;
//! - **from the run log** when the run ends ([`RunRecorder::finish`]): the `run.json` value a
//!   command writes (`follow`, `manipulate`, `collect`) becomes typed messages — the steps and
//!   decisions not recorded live, the run status, the object's outline and the vision contour
//!   — and every other key of the log is kept as JSON in the MCAP metadata record
//!   `activetouch_run`, so the MCAP holds everything the JSON log holds ([`read_recording`]
//!   gives the log back).
//!
//! Messages are CDR (`message_encoding` `cdr`) with `ros2msg` schemas, as rosbag2 writes them.
//! Topics are listed in [`topics`]. A recording error does not stop a run: the first one is kept
//! and returned by [`RunRecorder::finish`].
//!
//! A live recording is written by a thread of its own (kept for the process's next
//! recording): the wrappers only copy the values the messages are built from (without
//! allocating, for the messages of every tap) and hand them over in batches to a writer that
//! polls for them while they keep coming, so the loop pays neither for building, encoding,
//! CRCs and file writes nor for waking the writer. Finishing (or dropping the last handle, as
//! when a run panics) hands over what is left and waits for the file to be closed, so a run
//! that fails mid-way still leaves a readable recording of everything up to the failure.

use crate::convert::{self, from_nan, or_nan, point_xy, WORK_OBJECT_FRAME};
use crate::msg::{self, Definition, RosMessage};
use crate::CdrError;
use activetouch_control::{ControlError, DecisionRecord, FollowStep, ManipulateStep, Perceiver};
use activetouch_control::{Fill, TrueEdge};
use activetouch_devices::{DeviceError, Pose, Robot, Speed, TactileSensor, TapContext};
use activetouch_perception::Tap;
use serde::Deserialize;
use serde_json::Value;
use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::sync::mpsc::{Receiver, Sender, SyncSender, TryRecvError};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{SystemTime, UNIX_EPOCH};
use thiserror::Error;

/// The topics of a run recording.
pub mod topics {
    /// `activetouch_msgs/msg/Tap`: every raw tap with the robot-reported pose.
    pub const TAP: &str = "/activetouch/tap";
    /// `activetouch_msgs/msg/Belief`: the belief's marginals after every tap.
    pub const BELIEF: &str = "/activetouch/belief";
    /// `activetouch_msgs/msg/Belief`: the prior each decision episode started from, when it
    /// was not uniform (the visual prior of `follow --vision`).
    pub const PRIOR: &str = "/activetouch/vision/prior";
    /// `geometry_msgs/msg/PolygonStamped`: the visual contour of `follow --vision`.
    pub const CONTOUR: &str = "/activetouch/vision/contour";
    /// `geometry_msgs/msg/PolygonStamped`: the object's true outline (simulation).
    pub const OUTLINE: &str = "/activetouch/object/outline";
    /// `geometry_msgs/msg/PoseStamped`: every pose the robot was commanded to.
    pub const POSE_COMMANDED: &str = "/activetouch/pose/commanded";
    /// `geometry_msgs/msg/PoseStamped`: the robot-reported pose at the bottom of every tap.
    pub const POSE_MEASURED: &str = "/activetouch/pose/measured";
    /// `activetouch_msgs/msg/FollowStep`: the edge follower's log, one per tap.
    pub const FOLLOW_STEP: &str = "/activetouch/follow/step";
    /// `activetouch_msgs/msg/Decision`: the edge follower's decisions.
    pub const DECISION: &str = "/activetouch/decision";
    /// `activetouch_msgs/msg/TrajectoryStep`: the manipulation loop's log, one per step.
    pub const TRAJECTORY_STEP: &str = "/activetouch/manipulate/step";
    /// `activetouch_msgs/msg/RunStatus`: how the run ended (once, at the end).
    pub const STATUS: &str = "/activetouch/status";
    /// `sensor_msgs/msg/Image` (`16UC1`, mm): depth frames.
    pub const DEPTH: &str = "/activetouch/depth/image_raw";
}

/// Name of the MCAP metadata record holding the run log's other keys (each value JSON).
pub const RUN_METADATA: &str = "activetouch_run";

#[derive(Debug, Error)]
pub enum RecordError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: MCAP: {source}")]
    Mcap {
        path: PathBuf,
        source: mcap::McapError,
    },
    #[error("{path}: topic {topic}: {source}")]
    Cdr {
        path: PathBuf,
        topic: String,
        source: CdrError,
    },
    /// The run log handed to the recorder, or read back from a recording, is not what a run
    /// command writes; the message names the key.
    #[error("run log: {0}")]
    Log(String),
    /// The recording's writer thread could not be started or stopped unexpectedly.
    #[error("{path}: recording thread: {reason}")]
    Writer { path: PathBuf, reason: String },
}

fn now_ns() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_nanos() as u64)
        .unwrap_or(0)
}

/// Bytes written to the file at a time: a TacTip run is megabytes, and each write a system call.
const WRITE_BUFFER: usize = 1 << 20;

/// An MCAP file being written: one schema and channel per message type and topic.
pub struct McapRecorder {
    path: PathBuf,
    writer: mcap::Writer<BufWriter<File>>,
    channels: HashMap<String, (u16, u32)>,
    schemas: HashMap<&'static str, u16>,
}

impl McapRecorder {
    /// Creates (truncates) the MCAP file at `path`.
    pub fn create(path: &Path) -> Result<Self, RecordError> {
        let file = File::create(path).map_err(|source| RecordError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_file(path, file)
    }

    /// Writes an MCAP into `file` (empty, positioned at its start); `path` names it in errors.
    fn from_file(path: &Path, file: File) -> Result<Self, RecordError> {
        let writer = mcap::WriteOptions::new()
            .compression(None)
            .profile("ros2")
            .library(concat!("activetouch-ros ", env!("CARGO_PKG_VERSION")))
            .create(BufWriter::with_capacity(WRITE_BUFFER, file))
            .map_err(|source| RecordError::Mcap {
                path: path.to_path_buf(),
                source,
            })?;
        Ok(Self {
            path: path.to_path_buf(),
            writer,
            channels: HashMap::new(),
            schemas: HashMap::new(),
        })
    }

    fn mcap_err(&self) -> impl Fn(mcap::McapError) -> RecordError + '_ {
        |source| RecordError::Mcap {
            path: self.path.clone(),
            source,
        }
    }

    /// Writes `message` on `topic`, stamped (log and publish time) `time_ns` since the epoch.
    pub fn write<M: RosMessage>(
        &mut self,
        topic: &str,
        time_ns: u64,
        message: &M,
    ) -> Result<(), RecordError> {
        self.write_cdr(topic, &M::DEFINITION, time_ns, &message.to_cdr())
    }

    /// Writes the CDR message `data` of type `def` on `topic`.
    fn write_cdr(
        &mut self,
        topic: &str,
        def: &Definition,
        time_ns: u64,
        data: &[u8],
    ) -> Result<(), RecordError> {
        let (channel_id, sequence) = match self.channels.get_mut(topic) {
            Some((id, seq)) => {
                *seq += 1;
                (*id, *seq)
            }
            None => {
                let described = described(def);
                let schema_id = match self.schemas.get(def.name) {
                    Some(&id) => id,
                    None => {
                        let id = self
                            .writer
                            .add_schema(def.name, "ros2msg", described.text.as_bytes())
                            .map_err(self.mcap_err())?;
                        self.schemas.insert(def.name, id);
                        id
                    }
                };
                // rosbag2 keeps the type's REP-2011 hash with each topic.
                let metadata = match &described.hash {
                    Some(hash) => BTreeMap::from([("topic_type_hash".to_string(), hash.clone())]),
                    None => BTreeMap::new(),
                };
                let id = self
                    .writer
                    .add_channel(schema_id, topic, "cdr", &metadata)
                    .map_err(self.mcap_err())?;
                self.channels.insert(topic.to_string(), (id, 0));
                (id, 0)
            }
        };
        let header = mcap::records::MessageHeader {
            channel_id,
            sequence,
            log_time: time_ns,
            publish_time: time_ns,
        };
        self.writer
            .write_to_known_channel(&header, data)
            .map_err(self.mcap_err())
    }

    /// Ends the chunk being written and hands the file what it holds so far.
    pub fn flush(&mut self) -> Result<(), RecordError> {
        self.writer.flush().map_err(self.mcap_err())
    }

    pub fn write_metadata(
        &mut self,
        name: &str,
        values: BTreeMap<String, String>,
    ) -> Result<(), RecordError> {
        let record = mcap::records::Metadata {
            name: name.to_string(),
            metadata: values,
        };
        self.writer.write_metadata(&record).map_err(self.mcap_err())
    }

    /// Writes the summary and footer and hands the file to the operating system: complete for
    /// every reader from then on, and kept if the process dies. It is not synced to the disk
    /// (that took longer than a whole simulated run's recording; the run's JSON log is not
    /// synced either).
    pub fn finish(mut self) -> Result<(), RecordError> {
        self.writer.finish().map_err(|source| RecordError::Mcap {
            path: self.path.clone(),
            source,
        })?;
        let file = self.writer.into_inner();
        file.into_inner().map(drop).map_err(|e| RecordError::Io {
            path: self.path.clone(),
            source: e.into_error(),
        })
    }
}

/// What a recording writes about a message type the first time it is used: its `ros2msg`
/// schema and its REP-2011 hash.
struct Described {
    text: String,
    hash: Option<String>,
}

/// Described types, by name: worked out once per process. The hash alone is about 30 µs, and
/// the types first written at the end of a run (its status, the outline) would otherwise
/// cost that while the loop waits for the file to close.
static DESCRIBED: Mutex<BTreeMap<&'static str, Arc<Described>>> = Mutex::new(BTreeMap::new());

fn described(def: &Definition) -> Arc<Described> {
    let mut cache = DESCRIBED.lock().unwrap_or_else(|e| e.into_inner());
    Arc::clone(cache.entry(def.name).or_insert_with(|| {
        Arc::new(Described {
            text: def.schema_text(),
            hash: crate::type_hash::rihs01(def).ok(),
        })
    }))
}

/// The types a recording first writes when the run has ended, described by the writer while
/// the run goes on.
fn describe_end_of_run_types() {
    for def in [
        msg::RunStatus::DEFINITION,
        msg::PolygonStamped::DEFINITION,
        msg::TrajectoryStep::DEFINITION,
    ] {
        described(&def);
    }
}

/// A message on its way to the writer thread, encoded there.
trait Encode: Send {
    fn definition(&self) -> Definition;
    /// The CDR message, written into `buffer` (emptied first; reused from message to message).
    fn cdr(&self, buffer: Vec<u8>) -> Vec<u8>;
}

impl<M: RosMessage + Send> Encode for M {
    fn definition(&self) -> Definition {
        M::DEFINITION
    }
    fn cdr(&self, buffer: Vec<u8>) -> Vec<u8> {
        let mut w = crate::CdrWriter::with_buffer(buffer);
        self.write(&mut w);
        w.finish()
    }
}

/// What the loop hands the writer. The messages of every tap (the tap, its poses, the
/// belief, the follower's step and decision) travel as the values they are built from, which
/// the loop copies without allocating; the writer builds and encodes the ROS messages on its
/// own thread. An allocation on the loop's thread is also a free there when the batch comes
/// back, of memory the writer's core touched last: about 20 of each per tap cost the loop
/// more than the rest of the recording.
enum Job {
    /// A raw tap with the robot-reported pose: [`topics::TAP`], then [`topics::POSE_MEASURED`].
    Tap {
        time_ns: u64,
        index: u32,
        sensor: Arc<str>,
        pose: Pose,
        tap: Tap,
    },
    /// A commanded pose ([`topics::POSE_COMMANDED`]).
    Commanded {
        time_ns: u64,
        pose: Pose,
    },
    /// A belief (or prior) over `grid`, as its marginals.
    Belief {
        topic: &'static str,
        time_ns: u64,
        tap: u32,
        grid: Arc<BeliefGrid>,
        probabilities: Vec<f64>,
    },
    Step {
        time_ns: u64,
        step: FollowStep,
    },
    Decision {
        time_ns: u64,
        decision: DecisionRecord,
    },
    Message {
        topic: &'static str,
        time_ns: u64,
        message: Box<dyn Encode>,
    },
    Metadata {
        name: &'static str,
        values: BTreeMap<String, String>,
    },
    /// The run log, written as [`RunRecorder::finish`] would write it (the recording's last
    /// job, see [`RunRecorder::finish_in_background`]).
    Log {
        command: String,
        log: Box<dyn SharedLog>,
        stamps: Box<Stamps>,
    },
}

/// Writes a run log given as JSON and the lengths of the arrays left out of it.
type WriteLog<'a> = dyn FnMut(&Value, &BTreeMap<String, usize>) -> Result<(), RecordError> + 'a;

/// A run log shared with the writer thread ([`RunRecorder::finish_in_background`]).
trait SharedLog: Send {
    /// Calls `write` with the log as a JSON value, from which the top-level arrays `left_out`
    /// names with their length may be missing; `write` is also given the lengths of those
    /// left out.
    fn with_value(
        &self,
        left_out: &[(&str, usize)],
        write: &mut WriteLog<'_>,
    ) -> Result<(), RecordError>;
}

impl<T: serde::Serialize + Send + Sync + 'static> SharedLog for Arc<T> {
    fn with_value(
        &self,
        left_out: &[(&str, usize)],
        write: &mut WriteLog<'_>,
    ) -> Result<(), RecordError> {
        let log: &T = self;
        if let Some(value) = (log as &dyn std::any::Any).downcast_ref::<Value>() {
            return write(value, &BTreeMap::new());
        }
        let head = crate::log_head::to_value_without(log, left_out)
            .map_err(|e| RecordError::Log(format!("the run log: {e}")))?;
        write(&head.value, &head.left_out)
    }
}

impl Job {
    /// Builds the job's messages and writes them (`buffer`: the CDR bytes, reused).
    fn write(&mut self, mcap: &mut McapRecorder, buffer: &mut Vec<u8>) -> Result<(), RecordError> {
        let mut encoded = |topic: &str, time_ns: u64, message: &dyn Encode| {
            *buffer = message.cdr(std::mem::take(buffer));
            mcap.write_cdr(topic, &message.definition(), time_ns, buffer)
        };
        let header = |t: u64| convert::header(t, WORK_OBJECT_FRAME);
        match self {
            Job::Tap {
                time_ns,
                index,
                sensor,
                pose,
                tap,
            } => {
                let pose = convert::pose(pose);
                let m = msg::Tap {
                    header: header(*time_ns),
                    index: *index,
                    sensor: sensor.to_string(),
                    pose,
                    n_samples: tap.n_samples() as u32,
                    n_dims: tap.n_dims() as u32,
                    values: tap.shared_values(),
                };
                encoded(topics::TAP, *time_ns, &m)?;
                let m = msg::PoseStamped {
                    header: m.header,
                    pose,
                };
                encoded(topics::POSE_MEASURED, *time_ns, &m)
            }
            Job::Commanded { time_ns, pose } => {
                let m = msg::PoseStamped {
                    header: header(*time_ns),
                    pose: convert::pose(pose),
                };
                encoded(topics::POSE_COMMANDED, *time_ns, &m)
            }
            Job::Belief {
                topic,
                time_ns,
                tap,
                grid,
                probabilities,
            } => {
                let m = marginals(grid, probabilities, *tap, *time_ns);
                encoded(topic, *time_ns, &m)
            }
            Job::Step { time_ns, step } => encoded(
                topics::FOLLOW_STEP,
                *time_ns,
                &follow_step_msg(step, header(*time_ns)),
            ),
            Job::Decision { time_ns, decision } => encoded(
                topics::DECISION,
                *time_ns,
                &decision_msg(decision, header(*time_ns)),
            ),
            Job::Message {
                topic,
                time_ns,
                message,
            } => encoded(topic, *time_ns, message.as_ref()),
            Job::Metadata { name, values } => mcap.write_metadata(name, std::mem::take(values)),
            Job::Log {
                command,
                log,
                stamps,
            } => {
                let mut first_error = None;
                let mut write = |mut job: Job, _bytes: usize| {
                    if let Err(e) = job.write(mcap, buffer) {
                        first_error.get_or_insert(e);
                    }
                };
                // What was recorded live is not turned into JSON only to be skipped.
                let live = [
                    ("steps", stamps.steps_live),
                    ("decisions", stamps.decisions_live),
                ];
                let left_out: &[(&str, usize)] = if command == "follow" { &live } else { &[] };
                log.with_value(left_out, &mut |log, lengths| {
                    write_log(stamps, &mut write, command, log, lengths)
                })?;
                first_error.map_or(Ok(()), Err)
            }
        }
    }
}

/// The classes a perceiver's beliefs range over, in the units of [`msg::Belief`] (m, rad):
/// the same for every belief of a run, so built once and shared.
struct BeliefGrid {
    locations_mm: Vec<f64>,
    identities_deg: Vec<f64>,
    locations_m: Vec<f64>,
    identities_rad: Vec<f64>,
}

impl BeliefGrid {
    fn new(locations_mm: &[f64], identities_deg: &[f64]) -> Self {
        Self {
            locations_mm: locations_mm.to_vec(),
            identities_deg: identities_deg.to_vec(),
            locations_m: locations_mm.iter().map(|&l| convert::m(l)).collect(),
            identities_rad: identities_deg.iter().map(|&a| convert::rad(a)).collect(),
        }
    }

    fn is(&self, locations_mm: &[f64], identities_deg: &[f64]) -> bool {
        self.locations_mm == locations_mm && self.identities_deg == identities_deg
    }
}

/// Messages are handed to the writer in batches of about this many bytes (ten TacTip taps).
const BATCH_BYTES: usize = 256 * 1024;
/// … or of this many messages (the iCub's taps are small).
const BATCH_MESSAGES: usize = 64;
/// How often the writer looks for batches while they keep coming, and how many looks in a
/// row find none before it blocks instead.
const POLL_INTERVAL: std::time::Duration = std::time::Duration::from_micros(500);
const IDLE_POLLS: u32 = 100;
/// Belief buffers kept for reuse at most.
const SPARE_BELIEFS: usize = 128;
/// Batches waiting for the writer at most; beyond, the loop waits for the disk (a few MB).
const QUEUED_BATCHES: usize = 16;

/// `file` (opened at `path`) emptied for a new recording. A regular file with contents is
/// replaced by a new one at the same path rather than truncated in place: truncating a file
/// that was just written makes the file system (ext4's replace-by-truncate heuristic) write
/// the whole new recording back when it is closed, which the run would then wait for, and the
/// old pages are freed here, on the writer thread, either way. Where the old file cannot be
/// removed it is truncated.
fn emptied(path: &Path, file: File) -> Result<File, RecordError> {
    let io = |source| RecordError::Io {
        path: path.to_path_buf(),
        source,
    };
    let meta = file.metadata().map_err(io)?;
    if meta.len() == 0 {
        return Ok(file);
    }
    let regular = std::fs::symlink_metadata(path).is_ok_and(|m| m.file_type().is_file());
    if regular && std::fs::remove_file(path).is_ok() {
        drop(file);
        return std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(path)
            .map_err(io);
    }
    file.set_len(0).map_err(io)?;
    Ok(file)
}

/// One recording for a writer thread.
struct WriterTask {
    path: PathBuf,
    file: File,
    jobs: Receiver<Vec<Job>>,
    written: Sender<Vec<Job>>,
    /// Told how the recording ended, once the file is closed.
    closed: SyncSender<Result<(), RecordError>>,
}

/// Writer threads done with their recording, waiting for the next (rendezvous channels, so a
/// task is either taken by a live thread or handed back): a process that records many runs —
/// a Python session, a benchmark — starts a thread once, not per run (≈ 0.1 ms of the loop's
/// time, and a new allocator arena and cold buffers for the writer).
static IDLE_WRITERS: Mutex<Vec<(SyncSender<WriterTask>, std::thread::Thread)>> =
    Mutex::new(Vec::new());

/// How long a writer thread waits for another recording before it exits.
const WRITER_IDLE: std::time::Duration = std::time::Duration::from_secs(10);

/// Hands `task` to an idle writer thread, or starts one; returns the thread (to wake it).
fn start_writer(mut task: WriterTask) -> std::io::Result<std::thread::Thread> {
    loop {
        let idle = IDLE_WRITERS.lock().unwrap_or_else(|e| e.into_inner()).pop();
        let Some((to_thread, thread)) = idle else {
            break;
        };
        match to_thread.send(task) {
            Ok(()) => return Ok(thread),
            // It timed out and exited: try the next one.
            Err(std::sync::mpsc::SendError(back)) => task = back,
        }
    }
    let handle = std::thread::Builder::new()
        .name("mcap-writer".into())
        .spawn(move || writer_thread(task))?;
    Ok(handle.thread().clone())
}

/// A writer thread: writes its task's recording, offers itself for another, and exits after
/// [`WRITER_IDLE`] without one.
fn writer_thread(first: WriterTask) {
    let (to_me, tasks) = std::sync::mpsc::sync_channel::<WriterTask>(0);
    let mut task = first;
    loop {
        let WriterTask {
            path,
            file,
            jobs,
            written,
            closed,
        } = task;
        let result = write_jobs(path, file, jobs, written);
        // Offered before the loop hears the file is closed, so its next recording finds it.
        IDLE_WRITERS
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .push((to_me.clone(), std::thread::current()));
        let _ = closed.send(result);
        match tasks.recv_timeout(WRITER_IDLE) {
            Ok(next) => task = next,
            Err(_) => return,
        }
    }
}

/// The writer of one recording: empties `file`, writes every job into it, and closes it when
/// the loop hangs up. Returns the first error; after one it keeps taking jobs (and writing, if the
/// MCAP writer still can), so the loop never blocks on a dead writer.
fn write_jobs(
    path: PathBuf,
    file: File,
    jobs: Receiver<Vec<Job>>,
    written: Sender<Vec<Job>>,
) -> Result<(), RecordError> {
    let opened = emptied(&path, file).and_then(|file| McapRecorder::from_file(&path, file));
    let mut mcap = match opened {
        Ok(mcap) => mcap,
        Err(e) => {
            for _ in jobs {}
            return Err(e);
        }
    };
    describe_end_of_run_types();
    let mut first_error = None;
    let mut buffer = Vec::new();
    let mut unflushed = false;
    let mut idle_polls = 0;
    loop {
        let mut batch = match jobs.try_recv() {
            Ok(batch) => batch,
            Err(TryRecvError::Disconnected) => break,
            Err(TryRecvError::Empty) => {
                // Waiting for the loop: close the chunk, so everything recorded so far is
                // complete in the file (and finishing has less left to write).
                if std::mem::take(&mut unflushed) {
                    if let Err(e) = mcap.flush() {
                        first_error.get_or_insert(e);
                    }
                }
                // While batches keep coming, poll for them: a writer blocked in `recv` has to
                // be woken by the loop's send, a system call (and in a VM an interrupt to
                // this core) that cost the loop about 20 µs per batch. After a while without
                // any (a real rig taps about once a second) it blocks and takes that wake-up.
                if idle_polls < IDLE_POLLS {
                    idle_polls += 1;
                    std::thread::park_timeout(POLL_INTERVAL);
                    continue;
                }
                match jobs.recv() {
                    Ok(batch) => batch,
                    Err(_) => break,
                }
            }
        };
        idle_polls = 0;
        unflushed = true;
        for job in &mut batch {
            if let Err(e) = job.write(&mut mcap, &mut buffer) {
                first_error.get_or_insert(e);
            }
        }
        // Back to the loop, which frees the messages (and the taps' values they share) on
        // its own thread: freed here, they would go back to the loop's allocator arena from
        // another core, and the loop's next taps would be written into memory this core holds.
        let _ = written.send(batch);
    }
    let closed = mcap.finish();
    match first_error {
        Some(e) => Err(e),
        None => closed,
    }
}

struct Live {
    path: PathBuf,
    /// Recorded, not yet handed to the writer.
    pending: Vec<Job>,
    pending_bytes: usize,
    to_writer: Option<SyncSender<Vec<Job>>>,
    /// Batches the writer is done with, to be freed here (see [`write_jobs`]).
    written: Receiver<Vec<Job>>,
    /// The writer thread, and where it says how the recording ended once the file is closed
    /// (waiting for that, not for the thread to exit, saves the loop a few hundred µs).
    writer: Option<(std::thread::Thread, Receiver<Result<(), RecordError>>)>,
    stamps: Stamps,
    beliefs: u32,
    /// The grid of the beliefs recorded so far.
    grid: Option<Arc<BeliefGrid>>,
    /// Belief buffers back from the writer, for the next beliefs.
    spare_beliefs: Vec<Vec<f64>>,
    first_error: Option<RecordError>,
}

/// What the run log's messages are stamped from, and which of them were recorded live.
#[derive(Default)]
struct Stamps {
    start_ns: u64,
    /// When each tap was recorded (live), so the log's step k carries tap k's time.
    tap_times: Vec<u64>,
    /// Steps and decisions of a `follow` recorded live ([`RunRecorder::follow_step`]): the
    /// log's first ones, which finishing does not write again.
    steps_live: usize,
    decisions_live: usize,
}

impl Stamps {
    /// The time of tap `k`: when it was recorded live, or (a log without live taps) 1 µs
    /// per tap after the start.
    fn stamp(&self, k: usize) -> u64 {
        self.tap_times
            .get(k)
            .copied()
            .unwrap_or(self.start_ns + 1000 * k as u64)
    }
}

/// A job writing `message` on `topic`.
fn message_job<M: RosMessage + Send + 'static>(
    topic: &'static str,
    time_ns: u64,
    message: M,
) -> Job {
    Job::Message {
        topic,
        time_ns,
        message: Box::new(message),
    }
}

impl Live {
    fn stamp(&self, k: usize) -> u64 {
        self.stamps.stamp(k)
    }

    /// Records the belief `p` over the perceiver's classes on `topic`.
    fn belief(
        &mut self,
        topic: &'static str,
        time_ns: u64,
        tap: u32,
        (locations_mm, identities_deg): (&[f64], &[f64]),
        p: &[f64],
    ) {
        let grid = match &self.grid {
            Some(g) if g.is(locations_mm, identities_deg) => Arc::clone(g),
            _ => {
                let g = Arc::new(BeliefGrid::new(locations_mm, identities_deg));
                self.grid = Some(Arc::clone(&g));
                g
            }
        };
        let mut probabilities = self.spare_beliefs.pop().unwrap_or_default();
        probabilities.clear();
        probabilities.extend_from_slice(p);
        let bytes = 8 * (2 * p.len() + grid.locations_m.len() + grid.identities_rad.len());
        let job = Job::Belief {
            topic,
            time_ns,
            tap,
            grid,
            probabilities,
        };
        self.push_job(job, bytes);
    }

    fn keep<T>(&mut self, r: Result<T, RecordError>) {
        if let Err(e) = r {
            self.first_error.get_or_insert(e);
        }
    }

    /// Records `message` on `topic`; `bytes` is about its size.
    fn push<M: RosMessage + Send + 'static>(
        &mut self,
        topic: &'static str,
        time_ns: u64,
        message: M,
        bytes: usize,
    ) {
        self.push_job(message_job(topic, time_ns, message), bytes);
    }

    /// Records `job`; `bytes` is about the size of its messages.
    fn push_job(&mut self, job: Job, bytes: usize) {
        self.pending.push(job);
        self.pending_bytes += bytes;
        if self.pending_bytes >= BATCH_BYTES || self.pending.len() >= BATCH_MESSAGES {
            self.hand_over();
        }
    }

    fn hand_over(&mut self) {
        if self.pending.is_empty() {
            return;
        }
        let mut next = Vec::new();
        while let Ok(mut done) = self.written.try_recv() {
            for job in done.drain(..) {
                if let Job::Belief { probabilities, .. } = job {
                    if self.spare_beliefs.len() < SPARE_BELIEFS {
                        self.spare_beliefs.push(probabilities);
                    }
                }
            }
            next = done;
        }
        let batch = std::mem::replace(&mut self.pending, next);
        self.pending_bytes = 0;
        let sent = self.to_writer.as_ref().map(|w| w.send(batch));
        if !matches!(sent, Some(Ok(()))) {
            let e = RecordError::Writer {
                path: self.path.clone(),
                reason: "it stopped before the recording was finished".into(),
            };
            self.first_error.get_or_insert(e);
        }
    }

    /// Hands over what is left and tells the writer there is no more: it closes the file.
    fn hang_up(&mut self) {
        self.hand_over();
        drop(self.to_writer.take());
        if let Some((thread, _)) = &self.writer {
            // A polling writer would notice the hang-up only at its next poll.
            thread.unpark();
        }
    }

    /// [`close`](Self::close), then the first error of the whole recording.
    fn close_with_first_error(&mut self) -> Result<(), RecordError> {
        let closed = self.close();
        match self.first_error.take() {
            Some(e) => Err(e),
            None => closed,
        }
    }

    /// Hands over what is left, lets the writer close the file and waits for it.
    fn close(&mut self) -> Result<(), RecordError> {
        self.hang_up();
        match self.writer.take() {
            Some((_, closed)) => closed_soon(&closed).unwrap_or_else(|| {
                Err(RecordError::Writer {
                    path: self.path.clone(),
                    reason: "it panicked".into(),
                })
            }),
            None => Ok(()),
        }
    }
}

/// How long the loop spins for the writer to close the file before it blocks: about what
/// closing takes (its last messages, the summary). A blocked thread is woken by a system call
/// from the writer, which in a VM is also an interrupt to this core: tens of µs more.
const CLOSE_SPIN: std::time::Duration = std::time::Duration::from_millis(2);

/// What the writer says once it has closed the file (`None`: it died without saying).
fn closed_soon(closed: &Receiver<Result<(), RecordError>>) -> Option<Result<(), RecordError>> {
    let spin_until = std::time::Instant::now() + CLOSE_SPIN;
    loop {
        match closed.try_recv() {
            Ok(result) => return Some(result),
            Err(TryRecvError::Disconnected) => return None,
            Err(TryRecvError::Empty) if std::time::Instant::now() < spin_until => {
                std::hint::spin_loop()
            }
            Err(TryRecvError::Empty) => return closed.recv().ok(),
        }
    }
}

impl Drop for Live {
    /// A recording nobody finished (a panic unwinding through the run) is still closed, so
    /// what it holds stays readable.
    fn drop(&mut self) {
        let _ = self.close();
    }
}

/// A run's MCAP recording: shared by the device wrappers while the run goes on, then finished
/// with the run log. Cloning gives another handle to the same recording.
#[derive(Clone)]
pub struct RunRecorder {
    live: Arc<Mutex<Option<Live>>>,
}

impl RunRecorder {
    /// Creates (replaces) the MCAP file at `path` and starts its writer thread. A file that
    /// cannot be opened for writing is an error here; replacing it is left to the writer.
    pub fn create(path: &Path) -> Result<Self, RecordError> {
        let io = |source| RecordError::Io {
            path: path.to_path_buf(),
            source,
        };
        let file = std::fs::OpenOptions::new()
            .write(true)
            .create(true)
            .truncate(false)
            .open(path)
            .map_err(io)?;
        let (to_writer, jobs) = std::sync::mpsc::sync_channel(QUEUED_BATCHES);
        let (written_tx, written) = std::sync::mpsc::channel();
        let (closed_tx, closed) = std::sync::mpsc::sync_channel(1);
        let task = WriterTask {
            path: path.to_path_buf(),
            file,
            jobs,
            written: written_tx,
            closed: closed_tx,
        };
        let writer = start_writer(task).map_err(io)?;
        let live = Live {
            path: path.to_path_buf(),
            pending: Vec::new(),
            pending_bytes: 0,
            to_writer: Some(to_writer),
            written,
            writer: Some((writer, closed)),
            stamps: Stamps {
                start_ns: now_ns(),
                ..Stamps::default()
            },
            beliefs: 0,
            grid: None,
            spare_beliefs: Vec::new(),
            first_error: None,
        };
        Ok(Self {
            live: Arc::new(Mutex::new(Some(live))),
        })
    }

    fn lock(&self) -> MutexGuard<'_, Option<Live>> {
        // A panic elsewhere while holding the lock leaves the data usable: keep recording.
        self.live.lock().unwrap_or_else(|e| e.into_inner())
    }

    fn with<F: FnOnce(&mut Live)>(&self, f: F) {
        if let Some(live) = self.lock().as_mut() {
            f(live)
        }
    }

    /// Wraps the robot so every commanded pose is recorded.
    pub fn robot<R: Robot>(&self, robot: R) -> RecordedRobot<R> {
        RecordedRobot {
            inner: robot,
            recorder: self.clone(),
        }
    }

    /// Wraps the sensor so every tap is recorded with the pose it was taken at.
    pub fn sensor<S: TactileSensor>(&self, sensor: S) -> RecordedSensor<S> {
        RecordedSensor {
            inner: sensor,
            recorder: self.clone(),
            name: None,
        }
    }

    /// Wraps the perceiver so the belief after every tap, and every non-uniform prior, is
    /// recorded.
    pub fn perceiver<P: Perceiver>(&self, perceiver: P) -> RecordedPerceiver<P> {
        RecordedPerceiver {
            inner: perceiver,
            recorder: self.clone(),
        }
    }

    /// Records a depth frame (`16UC1`, mm) on [`topics::DEPTH`].
    pub fn depth_frame(&self, frame: &activetouch_devices::DepthFrame) {
        self.with(|live| {
            let t = now_ns();
            let image = convert::depth_image(frame, t);
            let bytes = image.data.len();
            live.push(topics::DEPTH, t, image, bytes);
        });
    }

    /// Records a `follow` step as it is logged, and the decision it made if any (the hook
    /// [`FollowHooks::on_step`](activetouch_control::FollowHooks::on_step)): finishing then
    /// writes only the log's steps and decisions that were not recorded live.
    pub fn follow_step(&self, step: &FollowStep, decision: Option<&DecisionRecord>) {
        self.with(|live| {
            let time_ns = live.stamp(step.tap);
            if let Some(d) = decision {
                let decision = d.clone();
                live.push_job(Job::Decision { time_ns, decision }, 256);
                live.stamps.decisions_live += 1;
            }
            let step = step.clone();
            live.push_job(Job::Step { time_ns, step }, 256);
            live.stamps.steps_live += 1;
        });
    }

    /// Taps recorded live so far.
    pub fn taps_recorded(&self) -> usize {
        self.lock().as_ref().map_or(0, |l| l.stamps.tap_times.len())
    }

    /// Writes the run log (`run.json`'s value) as typed messages and metadata, closes the file,
    /// and returns the first error of the whole recording. `command` is `follow`, `manipulate`
    /// or `collect`; the log's `steps` and `decisions` must have the shapes those commands
    /// write. Calling it a second time is an error.
    pub fn finish(&self, command: &str, log: &Value) -> Result<(), RecordError> {
        // Written on this thread: handing `log` to the writer would mean copying it.
        let Some(mut live) = self.lock().take() else {
            return Err(RecordError::Log(
                "the recording was already finished".into(),
            ));
        };
        let stamps = std::mem::take(&mut live.stamps);
        let result = write_log(
            &stamps,
            &mut |job, bytes| live.push_job(job, bytes),
            command,
            log,
            &BTreeMap::new(),
        );
        live.keep(result);
        live.close_with_first_error()
    }

    /// [`finish`](Self::finish) on the writer thread: it writes the run log and closes the
    /// file while the caller goes on (a command writes its JSON log meanwhile), and
    /// [`Finishing::wait`] returns what `finish` would have. `log` is the run log as a JSON
    /// [`Value`], or the value the command serializes as its log (then turned into JSON on the
    /// writer thread too).
    pub fn finish_in_background<T: serde::Serialize + Send + Sync + 'static>(
        &self,
        command: &str,
        log: Arc<T>,
    ) -> Finishing {
        let Some(mut live) = self.lock().take() else {
            return Finishing {
                live: Err(RecordError::Log(
                    "the recording was already finished".into(),
                )),
            };
        };
        let stamps = Box::new(std::mem::take(&mut live.stamps));
        let command = command.to_string();
        live.pending.push(Job::Log {
            command,
            log: Box::new(log),
            stamps,
        });
        live.hang_up();
        Finishing { live: Ok(live) }
    }
}

/// A recording its writer thread is completing from the run log
/// ([`RunRecorder::finish_in_background`]). Dropping it waits, as [`Finishing::wait`] does.
pub struct Finishing {
    live: Result<Live, RecordError>,
}

impl Finishing {
    /// Waits for the file to be closed; returns the first error of the whole recording.
    pub fn wait(self) -> Result<(), RecordError> {
        self.live?.close_with_first_error()
    }
}

/// Writes a recording of a finished run from its log alone (no live taps, beliefs or poses):
/// messages are stamped from now, one microsecond per tap apart.
pub fn record_run_log(path: &Path, command: &str, log: &Value) -> Result<(), RecordError> {
    RunRecorder::create(path)?.finish(command, log)
}

/// [`record_run_log`] of a follow run's library-side log alone (status, reason, summary,
/// decisions, steps); the CLI's run log adds the object, the settings and the links.
pub fn record_follow_run(
    path: &Path,
    run: &activetouch_control::FollowRun,
) -> Result<(), RecordError> {
    let log = serde_json::json!({
        "status": run.status,
        "reason": run.reason,
        "summary": run.summary,
        "decisions": run.decisions,
        "steps": run.steps,
    });
    record_run_log(path, "follow", &log)
}

fn log_field<T: serde::de::DeserializeOwned>(log: &Value, key: &str) -> Result<T, RecordError> {
    let empty = Value::Array(Vec::new());
    let v = log.get(key).unwrap_or(&empty);
    // Read in place: a long run's steps are not copied first.
    T::deserialize(v).map_err(|e| RecordError::Log(format!("`{key}`: {e}")))
}

/// The array at `key` of the log (empty when there is none).
fn log_array<'a>(log: &'a Value, key: &str) -> Result<&'a [Value], RecordError> {
    match log.get(key) {
        None | Some(Value::Null) => Ok(&[]),
        Some(Value::Array(a)) => Ok(a),
        Some(_) => Err(RecordError::Log(format!("`{key}`: not an array"))),
    }
}

/// Element `k` of the log's array `key`, read in place.
fn log_element<T: serde::de::DeserializeOwned>(
    v: &Value,
    key: &str,
    k: usize,
) -> Result<T, RecordError> {
    T::deserialize(v).map_err(|e| RecordError::Log(format!("`{key}[{k}]`: {e}")))
}

fn true_edge(t: &Option<TrueEdge>) -> (bool, msg::TrueEdge) {
    match t {
        Some(t) => (
            true,
            msg::TrueEdge {
                signed_distance: convert::m(t.signed_distance_mm),
                tangent: convert::rad(t.tangent_deg),
                nearest: point_xy(t.nearest_mm),
            },
        ),
        None => (false, msg::TrueEdge::default()),
    }
}

fn write_log(
    stamps: &Stamps,
    emit: &mut dyn FnMut(Job, usize),
    command: &str,
    log: &Value,
    left_out: &BTreeMap<String, usize>,
) -> Result<(), RecordError> {
    let Some(object) = log.as_object() else {
        return Err(RecordError::Log("not a JSON object".into()));
    };
    let header = |t: u64| convert::header(t, WORK_OBJECT_FRAME);
    let mut n_taps = stamps.tap_times.len();
    let mut n_decisions = 0;
    let mut typed = vec!["steps"];
    match command {
        "follow" => {
            typed.push("decisions");
            // Those recorded live are not read again (they came typed from the loop).
            let steps = log_array(log, "steps")?;
            let decisions = log_array(log, "decisions")?;
            for (k, v) in steps.iter().enumerate().skip(stamps.steps_live) {
                let step: FollowStep = log_element(v, "steps", k)?;
                let time_ns = stamps.stamp(step.tap);
                emit(Job::Step { time_ns, step }, 256);
            }
            for (k, v) in decisions.iter().enumerate().skip(stamps.decisions_live) {
                let decision: DecisionRecord = log_element(v, "decisions", k)?;
                let time_ns = stamps.stamp(decision.tap);
                emit(Job::Decision { time_ns, decision }, 256);
            }
            // A follow's arrays recorded live whole may have been left out of `log`.
            n_taps = left_out.get("steps").copied().unwrap_or(steps.len());
            n_decisions = left_out
                .get("decisions")
                .copied()
                .unwrap_or(decisions.len());
        }
        "manipulate" => {
            let steps: Vec<ManipulateStep> = log_field(log, "steps")?;
            for (k, s) in steps.iter().enumerate() {
                let t = stamps.stamp(k);
                let m = trajectory_step_msg(k, s, header(t));
                emit(message_job(topics::TRAJECTORY_STEP, t, m), 256);
            }
            n_taps = steps.len();
        }
        "collect" => typed.clear(),
        other => {
            return Err(RecordError::Log(format!(
                "unknown command {other:?} (follow, manipulate or collect)"
            )))
        }
    }
    let end = now_ns().max(stamps.stamp(n_taps));
    let start_ns = stamps.start_ns;
    let polygon =
        |key: &str, value: Option<&Value>| -> Result<Option<msg::PolygonStamped>, RecordError> {
            match value {
                None | Some(Value::Null) => Ok(None),
                Some(v) => {
                    let points = Vec::<[f64; 2]>::deserialize(v)
                        .map_err(|e| RecordError::Log(format!("`{key}`: {e}")))?;
                    Ok(Some(msg::PolygonStamped {
                        header: header(start_ns),
                        points: convert::polygon(&points),
                    }))
                }
            }
        };
    if let Some(p) = polygon("outline_mm", object.get("outline_mm"))? {
        let bytes = 12 * p.points.len();
        emit(message_job(topics::OUTLINE, start_ns, p), bytes);
    }
    let contour = object.get("vision").and_then(|v| v.get("contour_mm"));
    if let Some(p) = polygon("vision.contour_mm", contour)? {
        let bytes = 12 * p.points.len();
        emit(message_job(topics::CONTOUR, start_ns, p), bytes);
    }
    let text = |key: &str| match object.get(key) {
        Some(Value::String(s)) => s.clone(),
        Some(Value::Null) | None => String::new(),
        Some(v) => v.to_string(),
    };
    let status = msg::RunStatus {
        header: header(end),
        command: command.to_string(),
        status: text("status"),
        reason: text("reason"),
        error: text("error"),
        n_taps: n_taps as u32,
        n_decisions: n_decisions as u32,
    };
    emit(message_job(topics::STATUS, end, status), 256);
    let mut meta = BTreeMap::new();
    meta.insert("command".to_string(), command.to_string());
    for (k, v) in object {
        if !typed.contains(&k.as_str()) {
            meta.insert(format!("log.{k}"), v.to_string());
        }
    }
    emit(
        Job::Metadata {
            name: RUN_METADATA,
            values: meta,
        },
        0,
    );
    Ok(())
}

fn follow_step_msg(s: &FollowStep, header: msg::Header) -> msg::FollowStep {
    let (has_truth, truth) = true_edge(&s.truth);
    msg::FollowStep {
        header,
        tap: s.tap as u32,
        commanded: point_xy(s.commanded_mm),
        sensor: point_xy(s.sensor_mm),
        radial_estimate: convert::m(s.radial_estimate_mm),
        map_angle: convert::rad(s.map_angle_deg),
        confidence: s.confidence,
        believed_edge: point_xy(s.believed_edge_mm),
        decided: s.decided,
        move_: msg::Vector3 {
            x: convert::m(s.move_mm[0]),
            y: convert::m(s.move_mm[1]),
            z: 0.0,
        },
        has_truth,
        truth,
    }
}

fn decision_msg(d: &DecisionRecord, header: msg::Header) -> msg::Decision {
    let (has_truth, truth) = true_edge(&d.truth);
    msg::Decision {
        header,
        tap: d.tap as u32,
        sensor: point_xy(d.sensor_mm),
        angle: convert::rad(d.angle_deg),
        probability: d.probability,
        radial_estimate: convert::m(d.radial_estimate_mm),
        taps: d.taps as u32,
        forced: d.forced,
        has_truth,
        truth,
        angle_error: or_nan(d.angle_error_deg.map(convert::rad)),
        radial_error: or_nan(d.radial_error_mm.map(convert::m)),
    }
}

fn trajectory_step_msg(k: usize, s: &ManipulateStep, header: msg::Header) -> msg::TrajectoryStep {
    let ci = s
        .credible_90_mm
        .map(|[a, b]| [convert::m(a), convert::m(b)]);
    msg::TrajectoryStep {
        header,
        step: k as u32,
        time_from_start: s.t_s,
        target: convert::m(s.target_mm),
        commanded: convert::m(s.commanded_mm),
        believed: convert::m(s.believed_mm),
        true_location: or_nan(s.true_mm.map(convert::m)),
        move_classes: s.move_classes,
        map_probability: or_nan(s.map_probability),
        credible_90_low: ci.map_or(f64::NAN, |c| c[0]),
        credible_90_high: ci.map_or(f64::NAN, |c| c[1]),
    }
}

fn truth_back(has: bool, t: &msg::TrueEdge) -> Option<TrueEdge> {
    has.then(|| TrueEdge {
        signed_distance_mm: convert::mm(t.signed_distance),
        tangent_deg: convert::deg(t.tangent),
        nearest_mm: convert::xy_mm(&t.nearest),
    })
}

/// A step message back to the run log's form (mm, degrees).
pub fn follow_step_from_msg(m: &msg::FollowStep) -> FollowStep {
    FollowStep {
        tap: m.tap as usize,
        commanded_mm: convert::xy_mm(&m.commanded),
        sensor_mm: convert::xy_mm(&m.sensor),
        radial_estimate_mm: convert::mm(m.radial_estimate),
        map_angle_deg: convert::deg(m.map_angle),
        confidence: m.confidence,
        believed_edge_mm: convert::xy_mm(&m.believed_edge),
        decided: m.decided,
        move_mm: [convert::mm(m.move_.x), convert::mm(m.move_.y)],
        truth: truth_back(m.has_truth, &m.truth),
    }
}

/// A decision message back to the run log's form (mm, degrees).
pub fn decision_from_msg(m: &msg::Decision) -> DecisionRecord {
    DecisionRecord {
        tap: m.tap as usize,
        sensor_mm: convert::xy_mm(&m.sensor),
        angle_deg: convert::deg(m.angle),
        probability: m.probability,
        radial_estimate_mm: convert::mm(m.radial_estimate),
        taps: m.taps as usize,
        forced: m.forced,
        truth: truth_back(m.has_truth, &m.truth),
        angle_error_deg: from_nan(m.angle_error).map(convert::deg),
        radial_error_mm: from_nan(m.radial_error).map(convert::mm),
    }
}

/// A trajectory step message back to the run log's form (mm).
pub fn manipulate_step_from_msg(m: &msg::TrajectoryStep) -> ManipulateStep {
    let ci = match (from_nan(m.credible_90_low), from_nan(m.credible_90_high)) {
        (Some(a), Some(b)) => Some([convert::mm(a), convert::mm(b)]),
        _ => None,
    };
    ManipulateStep {
        t_s: m.time_from_start,
        target_mm: convert::mm(m.target),
        commanded_mm: convert::mm(m.commanded),
        believed_mm: convert::mm(m.believed),
        true_mm: from_nan(m.true_location).map(convert::mm),
        move_classes: m.move_classes,
        map_probability: from_nan(m.map_probability),
        credible_90_mm: ci,
    }
}

/// Everything a recording holds, decoded.
#[derive(Debug, Default)]
pub struct Recording {
    /// The run log, rebuilt from the typed messages and the `activetouch_run` metadata.
    pub log: Value,
    pub command: String,
    pub taps: Vec<msg::Tap>,
    pub beliefs: Vec<msg::Belief>,
    pub priors: Vec<msg::Belief>,
    pub commanded: Vec<msg::PoseStamped>,
    pub measured: Vec<msg::PoseStamped>,
    pub status: Option<msg::RunStatus>,
    pub depth: Vec<msg::Image>,
    /// Messages per topic.
    pub counts: BTreeMap<String, usize>,
}

/// Reads a recording back (in log-time order within each topic as written).
pub fn read_recording(path: &Path) -> Result<Recording, RecordError> {
    let bytes = std::fs::read(path).map_err(|source| RecordError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let mcap_err = |source| RecordError::Mcap {
        path: path.to_path_buf(),
        source,
    };
    let mut rec = Recording::default();
    let mut steps = Vec::new();
    let mut decisions = Vec::new();
    let mut manip = Vec::new();
    for message in mcap::MessageStream::new(&bytes).map_err(mcap_err)? {
        let message = message.map_err(mcap_err)?;
        let topic = message.channel.topic.clone();
        let data = &message.data;
        let cdr = |source| RecordError::Cdr {
            path: path.to_path_buf(),
            topic: topic.clone(),
            source,
        };
        match topic.as_str() {
            topics::TAP => rec.taps.push(msg::Tap::from_cdr(data).map_err(cdr)?),
            topics::BELIEF => rec.beliefs.push(msg::Belief::from_cdr(data).map_err(cdr)?),
            topics::PRIOR => rec.priors.push(msg::Belief::from_cdr(data).map_err(cdr)?),
            topics::POSE_COMMANDED => rec
                .commanded
                .push(msg::PoseStamped::from_cdr(data).map_err(cdr)?),
            topics::POSE_MEASURED => rec
                .measured
                .push(msg::PoseStamped::from_cdr(data).map_err(cdr)?),
            topics::FOLLOW_STEP => steps.push(follow_step_from_msg(
                &msg::FollowStep::from_cdr(data).map_err(cdr)?,
            )),
            topics::DECISION => decisions.push(decision_from_msg(
                &msg::Decision::from_cdr(data).map_err(cdr)?,
            )),
            topics::TRAJECTORY_STEP => manip.push(manipulate_step_from_msg(
                &msg::TrajectoryStep::from_cdr(data).map_err(cdr)?,
            )),
            topics::STATUS => rec.status = Some(msg::RunStatus::from_cdr(data).map_err(cdr)?),
            topics::DEPTH => rec.depth.push(msg::Image::from_cdr(data).map_err(cdr)?),
            _ => {}
        }
        *rec.counts.entry(topic).or_default() += 1;
    }
    let summary = mcap::Summary::read(&bytes)
        .map_err(mcap_err)?
        .ok_or_else(|| RecordError::Log("the recording has no summary section".into()))?;
    let mut log = serde_json::Map::new();
    for index in &summary.metadata_indexes {
        if index.name != RUN_METADATA {
            continue;
        }
        let meta = mcap::read::metadata(&bytes, index).map_err(mcap_err)?;
        for (k, v) in meta.metadata {
            if k == "command" {
                rec.command = v;
            } else if let Some(key) = k.strip_prefix("log.") {
                let value = serde_json::from_str(&v)
                    .map_err(|e| RecordError::Log(format!("metadata `{k}`: {e}")))?;
                log.insert(key.to_string(), value);
            }
        }
    }
    fn to_value<T: serde::Serialize>(v: &T) -> Result<Value, RecordError> {
        serde_json::to_value(v).map_err(|e| RecordError::Log(e.to_string()))
    }
    match rec.command.as_str() {
        "follow" => {
            log.insert("steps".into(), to_value(&steps)?);
            log.insert("decisions".into(), to_value(&decisions)?);
        }
        "manipulate" => {
            log.insert("steps".into(), to_value(&manip)?);
        }
        _ => {}
    }
    rec.log = Value::Object(log);
    Ok(rec)
}

/// A robot whose commanded poses are recorded on [`topics::POSE_COMMANDED`].
pub struct RecordedRobot<R> {
    inner: R,
    recorder: RunRecorder,
}

impl<R> RecordedRobot<R> {
    pub fn inner(&self) -> &R {
        &self.inner
    }
    pub fn into_inner(self) -> R {
        self.inner
    }
}

impl<R: Robot> Robot for RecordedRobot<R> {
    fn name(&self) -> &str {
        self.inner.name()
    }
    fn pose(&mut self) -> Result<Pose, DeviceError> {
        self.inner.pose()
    }
    fn move_linear(&mut self, target: &Pose) -> Result<(), DeviceError> {
        self.recorder.with(|live| {
            let (time_ns, pose) = (now_ns(), *target);
            live.push_job(Job::Commanded { time_ns, pose }, 128);
        });
        self.inner.move_linear(target)
    }
    fn move_joints(&mut self, joints_deg: &[f64; 6]) -> Result<(), DeviceError> {
        self.inner.move_joints(joints_deg)
    }
    fn set_speed(&mut self, speed: Speed) -> Result<(), DeviceError> {
        self.inner.set_speed(speed)
    }
    fn set_tcp(&mut self, tool: &Pose) -> Result<(), DeviceError> {
        self.inner.set_tcp(tool)
    }
    fn set_work_object(&mut self, work_object: &Pose) -> Result<(), DeviceError> {
        self.inner.set_work_object(work_object)
    }
    fn stop(&mut self) -> Result<(), DeviceError> {
        self.inner.stop()
    }
}

/// A tactile sensor whose taps are recorded on [`topics::TAP`], with the robot-reported pose
/// of each on [`topics::POSE_MEASURED`].
pub struct RecordedSensor<S> {
    inner: S,
    recorder: RunRecorder,
    /// The sensor's name, shared by its tap messages.
    name: Option<Arc<str>>,
}

impl<S> RecordedSensor<S> {
    pub fn inner(&self) -> &S {
        &self.inner
    }
    pub fn into_inner(self) -> S {
        self.inner
    }
}

impl<S: TactileSensor> TactileSensor for RecordedSensor<S> {
    fn name(&self) -> &str {
        self.inner.name()
    }
    fn n_dims(&self) -> usize {
        self.inner.n_dims()
    }
    fn begin_tap(&mut self, context: &TapContext) -> Result<(), DeviceError> {
        self.inner.begin_tap(context)
    }
    fn record_tap(&mut self, context: &TapContext) -> Result<Tap, DeviceError> {
        let tap = self.inner.record_tap(context)?;
        let sensor = match &self.name {
            Some(name) if **name == *self.inner.name() => Arc::clone(name),
            _ => Arc::clone(self.name.insert(Arc::from(self.inner.name()))),
        };
        self.recorder.with(|live| {
            let time_ns = now_ns();
            let index = live.stamps.tap_times.len() as u32;
            live.stamps.tap_times.push(time_ns);
            let bytes = 4 * tap.n_samples() * tap.n_dims() + 128;
            let job = Job::Tap {
                time_ns,
                index,
                sensor,
                pose: context.pose,
                tap: tap.clone(),
            };
            live.push_job(job, bytes);
        });
        Ok(tap)
    }
}

/// A perceiver whose belief after every tap is recorded on [`topics::BELIEF`], and every prior
/// it is reset to on [`topics::PRIOR`].
pub struct RecordedPerceiver<P> {
    inner: P,
    recorder: RunRecorder,
}

impl<P> RecordedPerceiver<P> {
    pub fn inner(&self) -> &P {
        &self.inner
    }
    pub fn into_inner(self) -> P {
        self.inner
    }
}

fn marginals(grid: &BeliefGrid, p: &[f64], tap: u32, t: u64) -> msg::Belief {
    let n_id = grid.identities_rad.len().max(1);
    let total: f64 = p.iter().sum();
    let scale = if total > 0.0 { 1.0 / total } else { 0.0 };
    let location_marginal = p
        .chunks(n_id)
        .map(|r| r.iter().sum::<f64>() * scale)
        .collect();
    let mut identity_marginal = vec![0.0; n_id];
    for row in p.chunks(n_id) {
        for (o, v) in identity_marginal.iter_mut().zip(row) {
            *o += v * scale;
        }
    }
    msg::Belief {
        header: convert::header(t, WORK_OBJECT_FRAME),
        tap,
        locations: grid.locations_m.clone(),
        identities: grid.identities_rad.clone(),
        location_marginal,
        identity_marginal,
    }
}

impl<P: Perceiver> Perceiver for RecordedPerceiver<P> {
    fn locations_mm(&self) -> &[f64] {
        self.inner.locations_mm()
    }
    fn identities_deg(&self) -> &[f64] {
        self.inner.identities_deg()
    }
    fn reset(&mut self, prior: Option<&[f64]>) -> Result<(), ControlError> {
        self.inner.reset(prior)?;
        if let Some(weights) = prior {
            let grid = (self.inner.locations_mm(), self.inner.identities_deg());
            self.recorder.with(|live| {
                let tap = live.beliefs;
                live.belief(topics::PRIOR, now_ns(), tap, grid, weights);
            });
        }
        Ok(())
    }
    fn observe(&mut self, tap: &Tap) -> Result<(), ControlError> {
        self.inner.observe(tap)?;
        let inner = &self.inner;
        self.recorder.with(|live| {
            live.beliefs += 1;
            let (tap, grid) = (live.beliefs, (inner.locations_mm(), inner.identities_deg()));
            live.belief(topics::BELIEF, now_ns(), tap, grid, inner.probabilities());
        });
        Ok(())
    }
    fn probabilities(&self) -> &[f64] {
        self.inner.probabilities()
    }
    fn shift_locations(&mut self, delta: i64, fill: Fill) {
        self.inner.shift_locations(delta, fill)
    }
    fn temper(&mut self, alpha: f64) {
        self.inner.temper(alpha)
    }
    fn n_locations(&self) -> usize {
        self.inner.n_locations()
    }
    fn n_identities(&self) -> usize {
        self.inner.n_identities()
    }
    fn location_step_mm(&self) -> f64 {
        self.inner.location_step_mm()
    }
}
