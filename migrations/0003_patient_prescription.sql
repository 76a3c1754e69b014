-- Editable patients with per-movement prescription limits.
-- `prescription`: a JSON object keyed by joint movement (any subset of
-- shoulder_flexion_extension, shoulder_abduction_adduction, internal_external_rotation,
-- elbow_flexion_extension, pronation_supination), each {"min_rad": .., "max_rad": ..} in
-- anatomical angles; NULL when the patient has no limits. The server enforces it when an
-- exercise starts (exoarm_control::exercise::prescription).
-- `updated_at`: RFC 3339 UTC of the last PATCH; NULL if never edited.
ALTER TABLE patients ADD COLUMN prescription TEXT;
ALTER TABLE patients ADD COLUMN updated_at TEXT;
