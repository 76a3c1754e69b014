//! The whole AssistOn-Arm chain: hand pose, 6×11 Jacobian, numeric inverse (000 §2.3.4, kinematics.md §4).
