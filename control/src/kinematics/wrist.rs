//! Forearm–wrist spherical module of AssistOn-Arm (000 §2.3.3, kinematics.md §3).
