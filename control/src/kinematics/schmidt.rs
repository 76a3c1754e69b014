//! Schmidt-coupling elbow of AssistOn-Arm (000 §2.3.2, kinematics.md §2).
