//! Runs a planned exercise to its end on a simulated patient.

use exoarm_control::device::DeviceDescription;
use exoarm_control::exercise::ExercisePlan;
use exoarm_control::patient::PatientParams;
use exoarm_control::runtime::{ExerciseOutcome, Sample};
use exoarm_control::sim::simulated_patient_hardware;
use exoarm_control::simulation::{SimulationResult, run_exercise};

/// Runs `plan` on the device `d` describes with a simulated `patient` (motor noise seeded by
/// `seed`) through the headless simulation, every sample to `sink`; fails the test (naming
/// `what` and the safety events) unless the exercise completed.
pub fn run_to_completion(
    d: &DeviceDescription,
    plan: ExercisePlan,
    patient: PatientParams,
    seed: u64,
    what: &str,
    sink: &mut dyn FnMut(&Sample),
) -> SimulationResult {
    let hardware = simulated_patient_hardware(d, patient, seed);
    let r = run_exercise(d.clone(), hardware, plan, sink).unwrap();
    assert_eq!(
        r.outcome,
        Some(ExerciseOutcome::Completed),
        "{what}: {:?}",
        r.events
    );
    r
}
