//! The loop thread allocates nothing once running: a counting global allocator tallies the
//! allocations made on the loop thread only, across idle ticks, an exercise start, pause,
//! resume, heartbeats, stop and the return home (about 4 s of 1 kHz ticks with a simulated
//! patient strapped in, as `exoarm serve` runs it).
// A global allocator is `unsafe impl` by definition; it only forwards to `System`.
#![allow(unsafe_code)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering::Relaxed};
use std::time::Duration;

use exoarm_control::device::{DeviceDescription, DeviceModel};
use exoarm_control::exercise::ParamValue::Number as N;
use exoarm_control::exercise::{ExerciseType, Mode, ParamList, plan_exercise};
use exoarm_control::patient::PatientParams;
use exoarm_control::runtime::{Command, DeviceRuntime};
use exoarm_control::sim::faults::{FaultSwitch, FaultyHardware};
use exoarm_control::sim::simulated_patient_hardware;
use exoarm_server::realtime::LoopMessage;
use exoarm_server::realtime::loop_thread::{self, LoopParts};
use exoarm_server::realtime::stats::LoopStats;

struct Counting;

thread_local! {
    static TRACKED: Cell<bool> = const { Cell::new(false) };
}
static LOOP_ALLOCATIONS: AtomicU64 = AtomicU64::new(0);

fn count() {
    if TRACKED.try_with(Cell::get).unwrap_or(false) {
        LOOP_ALLOCATIONS.fetch_add(1, Relaxed);
    }
}

// SAFETY: every call is forwarded unchanged to the system allocator.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        // SAFETY: same contract as ours.
        unsafe { System.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as ours.
        unsafe { System.dealloc(ptr, layout) }
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        count();
        // SAFETY: same contract as ours.
        unsafe { System.alloc_zeroed(layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        // SAFETY: same contract as ours.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn the_running_loop_thread_never_allocates() {
    let model = DeviceModel::AssistOnArm;
    let d = DeviceDescription::for_model(model);
    let switch = Arc::new(FaultSwitch::default());
    let hw = simulated_patient_hardware(&d, PatientParams::preset("mild_hemiparesis").unwrap(), 5);
    let runtime = DeviceRuntime::new(d.clone(), FaultyHardware::new(hw, &d, switch.clone()));
    let (mut commands, cmd_rx) = rtrb::RingBuffer::new(64);
    let (out_tx, mut out_rx) = rtrb::RingBuffer::<LoopMessage>::new(4096);
    let stats = Arc::new(LoopStats::default());
    let shutdown = Arc::new(AtomicBool::new(false));
    let parts = LoopParts {
        runtime,
        commands: cmd_rx,
        out: out_tx,
        stats: stats.clone(),
        shutdown: shutdown.clone(),
        faults: Some(switch),
        spin_ns: loop_thread::SPIN_NORMAL_NS,
        phase: loop_thread::phase_for(0),
    };
    let loop_thread = std::thread::spawn(move || {
        TRACKED.with(|t| t.set(true));
        loop_thread::run(parts);
    });
    let draining = Arc::new(AtomicBool::new(true));
    let drain_flag = draining.clone();
    let drain = std::thread::spawn(move || {
        let mut seen = 0u64;
        while drain_flag.load(Relaxed) {
            while out_rx.pop().is_ok() {
                seen += 1;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        seen
    });

    // Warm-up: the histograms and first-tick state are allocated at start.
    std::thread::sleep(Duration::from_millis(900));
    let before = LOOP_ALLOCATIONS.load(Relaxed);
    let ticks_before = stats.ticks.load(Relaxed);

    let params = [
        ("center_rad", N(1.3)),
        ("amplitude_rad", N(0.3)),
        ("frequency_hz", N(0.5)),
        ("repetitions", N(2.0)),
    ];
    let plan = plan_exercise(
        &d,
        ExerciseType::ElbowFlexionExtension,
        Mode::ActiveAssisted,
        &ParamList(&params),
    )
    .expect("a valid plan");
    commands
        .push((1, Command::Start { token: 3, plan }))
        .unwrap();
    // `exoarm bench` opens measurement windows while the loop runs: that must not allocate.
    stats.open_window();
    for (wait_ms, command) in [
        (800, Command::Heartbeat),
        (200, Command::Pause),
        (600, Command::Resume),
        (200, Command::Heartbeat),
        (600, Command::Stop),
    ] {
        std::thread::sleep(Duration::from_millis(wait_ms));
        commands.push((0, command)).unwrap();
    }
    std::thread::sleep(Duration::from_millis(1500));

    let after = LOOP_ALLOCATIONS.load(Relaxed);
    let ticks = stats.ticks.load(Relaxed) - ticks_before;
    shutdown.store(true, Relaxed);
    loop_thread.join().expect("the loop ends without a panic");
    draining.store(false, Relaxed);
    let messages = drain.join().unwrap();
    assert!(ticks > 3000, "the loop ran: {ticks} ticks");
    assert!(messages > 3000, "samples left the loop: {messages}");
    assert_eq!(
        after - before,
        0,
        "allocations on the loop thread over {ticks} ticks"
    );
}
