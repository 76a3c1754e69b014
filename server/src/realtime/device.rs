//! [`DeviceHandle`]: the async side's view of one device and its loop thread.

use std::collections::HashMap;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering::Relaxed};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use exoarm_control::device::DeviceDescription;
use exoarm_control::exercise::ExercisePlan;
use exoarm_control::hardware::Hardware;
use exoarm_control::runtime::{
    Command, CommandError, DeviceRuntime, DeviceState, ProtectiveStopStatus, SafetyKind, Sample,
};
use exoarm_control::sim::faults::{Fault, FaultSwitch};
use tokio::sync::{broadcast, oneshot, watch};

use super::loop_thread::{self, LoopMessage, LoopParts};
use super::stats::LoopStats;

/// Capacity of the ring from the loop to the async side: 4 s of samples at 1 kHz.
const OUT_RING_CAPACITY: usize = 4096;
/// Capacity of the command ring into the loop.
const COMMAND_RING_CAPACITY: usize = 64;
/// Messages kept for WebSocket subscribers that fall behind (about 5 s of batches).
const HUB_CAPACITY: usize = 256;
/// How long an HTTP request waits for the loop to acknowledge a command.
const COMMAND_TIMEOUT: Duration = Duration::from_secs(2);
/// Heartbeat records older than this are forgotten.
const HEARTBEAT_MEMORY: Duration = Duration::from_secs(10);

/// What the hub fans out to WebSocket clients.
#[derive(Debug, Clone)]
pub enum HubMessage {
    Samples(Arc<Vec<Sample>>),
    State(DeviceState),
    /// A safety event in the therapist's words; `count` > 1: the same as the one before,
    /// repeated (merged, not listed again).
    Safety {
        kind: SafetyKind,
        detail: String,
        count: u32,
    },
    ExerciseEnded {
        exercise_id: String,
        state: &'static str,
    },
    /// The protective stop in progress changed (began, came to hold, ended).
    ProtectiveStop(Option<ProtectiveStopStatus>),
}

/// The exercise now on a device: which session and row its samples belong to.
#[derive(Debug, Clone, PartialEq)]
pub struct CurrentExercise {
    pub session_id: String,
    pub exercise_id: String,
    pub token: u64,
    /// Its validated plan (checked again when the patient's prescription changes).
    pub plan: ExercisePlan,
    /// The login that started it ([`crate::auth::CurrentUser::login`]): only its heartbeats
    /// feed the exercise's deadman.
    pub owner: String,
}

/// Registered before the start command is sent, so the pump can record from the
/// first sample carrying `token`.
#[derive(Debug, Clone)]
pub struct RecordingSpec {
    pub session_id: String,
    pub exercise_id: String,
    pub dofs: Vec<usize>,
    pub n_forces: usize,
    pub plan: ExercisePlan,
}

#[derive(Debug, thiserror::Error)]
pub enum SendError {
    #[error("the device refused the command: {0}")]
    Refused(CommandError),
    #[error("the device loop did not acknowledge the command in time")]
    Timeout,
    #[error("the device loop's command queue is full")]
    QueueFull,
}

/// How a device's loop is set up besides its hardware.
#[derive(Debug, Clone, Default)]
pub struct SpawnOptions {
    /// Fault injection into simulated hardware (tests); `None` for real hardware.
    pub faults: Option<Arc<FaultSwitch>>,
    /// Real-time scheduling of the loop thread.
    pub realtime: super::scheduling::RealtimeSettings,
    /// The device's position among the hosted ones (core pinning).
    pub index: usize,
}

pub struct DeviceHandle {
    pub id: String,
    pub description: DeviceDescription,
    pub stats: Arc<LoopStats>,
    pub hub: broadcast::Sender<HubMessage>,
    /// Fault injection into a simulated device (tests); `None` for real hardware.
    faults: Option<Arc<FaultSwitch>>,
    /// The open therapy session using this device, if any.
    pub session: Mutex<Option<String>>,
    pub current: Mutex<Option<CurrentExercise>>,
    /// The protective stop (category 2) in progress, as the loop last reported it.
    pub protective_stop: Mutex<Option<ProtectiveStopStatus>>,
    /// Held across an exercise command and the stored state it leads to: one at a time per
    /// device, so the database never contradicts the loop (a pause and a resume racing).
    pub exercise_control: tokio::sync::Mutex<()>,
    /// When each login last sent a heartbeat over this device's telemetry WebSocket.
    heartbeats: Mutex<HashMap<String, std::time::Instant>>,
    recordings: Mutex<HashMap<u64, RecordingSpec>>,
    pending: Mutex<HashMap<u64, oneshot::Sender<Result<(), CommandError>>>>,
    commands: Mutex<rtrb::Producer<(u64, Command)>>,
    state: watch::Receiver<DeviceState>,
    next_request_id: AtomicU64,
    next_token: AtomicU64,
    shutdown: Arc<AtomicBool>,
    thread: Mutex<Option<std::thread::JoinHandle<()>>>,
}

impl std::fmt::Debug for DeviceHandle {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("DeviceHandle")
            .field("id", &self.id)
            .finish_non_exhaustive()
    }
}

/// What the loop thread produces, for the telemetry pump (`telemetry::pump::run`, started
/// by `startup`): its ring of samples and events, and the device state to publish.
#[derive(Debug)]
pub struct LoopOutput {
    pub ring: rtrb::Consumer<LoopMessage>,
    pub state: watch::Sender<DeviceState>,
}

impl DeviceHandle {
    /// Starts the loop thread of one device; its output is for the pump.
    pub fn spawn<H: Hardware + Send + 'static>(
        id: String,
        description: DeviceDescription,
        hardware: H,
        options: SpawnOptions,
    ) -> anyhow::Result<(Arc<Self>, LoopOutput)> {
        let SpawnOptions {
            faults,
            realtime,
            index,
        } = options;
        let runtime = DeviceRuntime::new(description.clone(), hardware);
        let (state_tx, state_rx) = watch::channel(runtime.state());
        let (cmd_tx, cmd_rx) = rtrb::RingBuffer::new(COMMAND_RING_CAPACITY);
        let (out_tx, out_rx) = rtrb::RingBuffer::<LoopMessage>::new(OUT_RING_CAPACITY);
        let (hub, _) = broadcast::channel(HUB_CAPACITY);
        let stats = Arc::new(LoopStats::default());
        let shutdown = Arc::new(AtomicBool::new(false));
        let handle = Arc::new(Self {
            id: id.clone(),
            description,
            stats: stats.clone(),
            hub,
            faults: faults.clone(),
            session: Mutex::new(None),
            current: Mutex::new(None),
            protective_stop: Mutex::new(None),
            exercise_control: tokio::sync::Mutex::new(()),
            heartbeats: Mutex::new(HashMap::new()),
            recordings: Mutex::new(HashMap::new()),
            pending: Mutex::new(HashMap::new()),
            commands: Mutex::new(cmd_tx),
            state: state_rx,
            next_request_id: AtomicU64::new(1),
            next_token: AtomicU64::new(1),
            shutdown: shutdown.clone(),
            thread: Mutex::new(None),
        });
        let parts = LoopParts {
            runtime,
            commands: cmd_rx,
            out: out_tx,
            stats,
            shutdown,
            faults,
            spin_ns: loop_thread::SPIN_NORMAL_NS,
            phase: loop_thread::phase_for(index),
        };
        let loop_id = id.clone();
        let thread = std::thread::Builder::new()
            .name(format!("loop-{id}"))
            .spawn(move || {
                let mut parts = parts;
                if super::scheduling::apply(realtime, index, &loop_id).fifo {
                    parts.spin_ns = loop_thread::SPIN_FIFO_NS;
                }
                loop_thread::run(parts)
            })?;
        *handle.thread.lock().unwrap() = Some(thread);
        Ok((
            handle,
            LoopOutput {
                ring: out_rx,
                state: state_tx,
            },
        ))
    }

    /// Publishes `message` to the device's WebSocket subscribers (none listening is fine).
    pub fn publish(&self, message: HubMessage) {
        let _ = self.hub.send(message);
    }

    /// The recording registered for the exercise `token`, handed over once.
    pub fn take_recording(&self, token: u64) -> Option<RecordingSpec> {
        self.recordings.lock().unwrap().remove(&token)
    }

    /// The loop answered the command `request_id`: wakes the request waiting for it.
    pub fn resolve_command(&self, request_id: u64, result: Result<(), CommandError>) {
        if let Some(tx) = self.pending.lock().unwrap().remove(&request_id) {
            let _ = tx.send(result);
        }
    }

    /// The exercise `token` ended: it is no longer the device's current exercise.
    pub fn exercise_ended(&self, token: u64) {
        let mut current = self.current.lock().unwrap();
        if current.as_ref().is_some_and(|c| c.token == token) {
            *current = None;
        }
    }

    /// The session and exercise a safety event now belongs to (the exercise's session, or
    /// the session open on the device).
    pub fn event_context(&self) -> (Option<String>, Option<String>) {
        let current = self.current.lock().unwrap().clone();
        let session = self.session.lock().unwrap().clone();
        match current {
            Some(c) => (Some(c.session_id), Some(c.exercise_id)),
            None => (session, None),
        }
    }

    /// The loop reported the protective stop in progress.
    pub fn set_protective_stop(&self, stop: Option<ProtectiveStopStatus>) {
        *self.protective_stop.lock().unwrap() = stop;
    }

    pub fn state(&self) -> DeviceState {
        *self.state.borrow()
    }

    pub fn watch_state(&self) -> watch::Receiver<DeviceState> {
        self.state.clone()
    }

    pub fn new_token(&self) -> u64 {
        self.next_token.fetch_add(1, Relaxed)
    }

    pub fn register_recording(&self, token: u64, spec: RecordingSpec) {
        self.recordings.lock().unwrap().insert(token, spec);
    }

    /// Sends a command to the loop and waits for its acknowledgement.
    pub async fn send(&self, command: Command) -> Result<(), SendError> {
        let request_id = self.next_request_id.fetch_add(1, Relaxed);
        let (tx, rx) = oneshot::channel();
        self.pending.lock().unwrap().insert(request_id, tx);
        let pushed = self.commands.lock().unwrap().push((request_id, command));
        if pushed.is_err() {
            self.pending.lock().unwrap().remove(&request_id);
            return Err(SendError::QueueFull);
        }
        match tokio::time::timeout(COMMAND_TIMEOUT, rx).await {
            Ok(Ok(Ok(()))) => Ok(()),
            Ok(Ok(Err(e))) => Err(SendError::Refused(e)),
            Ok(Err(_)) | Err(_) => {
                self.pending.lock().unwrap().remove(&request_id);
                Err(SendError::Timeout)
            }
        }
    }

    /// Switches an injected fault on (or off with [`Fault::None`]); `false` on a device
    /// without fault injection (real hardware).
    pub fn inject_fault(&self, fault: Fault) -> bool {
        match &self.faults {
            Some(switch) => {
                tracing::warn!(device = %self.id, fault = fault.as_str(), "fault injected");
                switch.set(fault);
                true
            }
            None => false,
        }
    }

    /// Pushes a command without waiting for its acknowledgement; `false` if the queue is full.
    pub fn fire(&self, command: Command) -> bool {
        // Request id 0 is never awaited (ids count from 1).
        self.commands.lock().unwrap().push((0, command)).is_ok()
    }

    /// A heartbeat from `login`'s telemetry WebSocket: remembered (so an exercise this login
    /// starts is armed at once, see [`Self::arm_deadman_for`]) and passed to the loop when
    /// the running exercise is that login's.
    pub fn heartbeat(&self, login: &str) {
        let now = std::time::Instant::now();
        {
            let mut beats = self.heartbeats.lock().unwrap();
            beats.retain(|_, t| now.duration_since(*t) < HEARTBEAT_MEMORY);
            beats.insert(login.to_owned(), now);
        }
        let owned = self
            .current
            .lock()
            .unwrap()
            .as_ref()
            .is_some_and(|c| c.owner == login);
        if owned {
            self.fire(Command::Heartbeat);
        }
    }

    /// Right after `login` started an exercise: if that login is beating now (its dashboard
    /// has the telemetry open), the deadman is armed from the first tick rather than from
    /// its next heartbeat.
    pub fn arm_deadman_for(&self, login: &str) {
        if self.is_beating(login) {
            self.fire(Command::Heartbeat);
        }
    }

    /// Whether `login`'s telemetry WebSocket sent a heartbeat within the deadman's timeout.
    pub fn is_beating(&self, login: &str) -> bool {
        self.heartbeats
            .lock()
            .unwrap()
            .get(login)
            .is_some_and(|t| t.elapsed().as_secs_f64() < exoarm_control::runtime::DEADMAN_TIMEOUT_S)
    }

    /// Asks the loop to bring the device to rest and stop; returns once the thread ended.
    pub fn shutdown(&self) {
        self.shutdown.store(true, Relaxed);
        if let Some(t) = self.thread.lock().unwrap().take() {
            let _ = t.join();
        }
    }
}

impl Drop for Devices {
    /// Without a clean shutdown (e.g. the server's runtime dropped), the loops are told to
    /// bring their devices to rest and end; nothing waits for them here.
    fn drop(&mut self) {
        for d in &self.list {
            d.shutdown.store(true, Relaxed);
        }
    }
}

/// Every device this server hosts, in a stable order.
#[derive(Debug, Default)]
pub struct Devices {
    list: Vec<Arc<DeviceHandle>>,
}

impl Devices {
    pub fn new(list: Vec<Arc<DeviceHandle>>) -> Self {
        Self { list }
    }

    pub fn all(&self) -> &[Arc<DeviceHandle>] {
        &self.list
    }

    pub fn get(&self, id: &str) -> Option<&Arc<DeviceHandle>> {
        self.list.iter().find(|d| d.id == id)
    }

    pub fn shutdown(&self) {
        for d in &self.list {
            d.shutdown();
        }
    }
}
