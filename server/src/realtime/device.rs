//! [`DeviceHandle`]: the async side's view of one device and its loop thread.

use std::collections::HashMap;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering::Relaxed};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use exoarm_control::device::DeviceDescription;
use exoarm_control::exercise::ExercisePlan;
use exoarm_control::hardware::Hardware;
use exoarm_control::runtime::{
    Command, CommandError, DeviceRuntime, DeviceState, SafetyKind, Sample,
};
use tokio::sync::{broadcast, oneshot, watch};

use super::loop_thread::{self, LoopMessage, LoopParts};
use super::stats::LoopStats;
use crate::telemetry::pump;
use crate::telemetry::recorder::Recorder;

/// Capacity of the ring from the loop to the async side: 4 s of samples at 1 kHz.
const OUT_RING_CAPACITY: usize = 4096;
/// Capacity of the command ring into the loop.
const COMMAND_RING_CAPACITY: usize = 64;
/// Messages kept for WebSocket subscribers that fall behind (about 5 s of batches).
const HUB_CAPACITY: usize = 256;
/// How long an HTTP request waits for the loop to acknowledge a command.
const COMMAND_TIMEOUT: Duration = Duration::from_secs(2);

/// What the hub fans out to WebSocket clients.
#[derive(Debug, Clone)]
pub enum HubMessage {
    Samples(Arc<Vec<Sample>>),
    State(DeviceState),
    Safety {
        kind: SafetyKind,
        detail: &'static str,
    },
    ExerciseEnded {
        exercise_id: String,
        state: &'static str,
    },
}

/// The exercise now on a device: which session and row its samples belong to.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CurrentExercise {
    pub session_id: String,
    pub exercise_id: String,
    pub token: u64,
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

pub struct DeviceHandle {
    pub id: String,
    pub description: DeviceDescription,
    pub stats: Arc<LoopStats>,
    pub hub: broadcast::Sender<HubMessage>,
    /// The open therapy session using this device, if any.
    pub session: Mutex<Option<String>>,
    pub current: Mutex<Option<CurrentExercise>>,
    pub(crate) recordings: Mutex<HashMap<u64, RecordingSpec>>,
    pub(crate) pending: Mutex<HashMap<u64, oneshot::Sender<Result<(), CommandError>>>>,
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

impl DeviceHandle {
    /// Starts the loop thread and the telemetry pump of one device.
    pub fn spawn<H: Hardware + Send + 'static>(
        id: String,
        description: DeviceDescription,
        hardware: H,
        recorder: Recorder,
    ) -> anyhow::Result<Arc<Self>> {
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
            session: Mutex::new(None),
            current: Mutex::new(None),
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
        };
        let thread = std::thread::Builder::new()
            .name(format!("loop-{id}"))
            .spawn(move || loop_thread::run(parts))?;
        *handle.thread.lock().unwrap() = Some(thread);
        tokio::spawn(pump::run(handle.clone(), out_rx, state_tx, recorder));
        Ok(handle)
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
