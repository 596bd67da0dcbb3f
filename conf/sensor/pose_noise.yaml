# Poses as a tracker hands them over (BundleFusion for ScanNet, COLMAP, ARKit): per-frame jitter
# plus a random walk along the trajectory, whose RMS sizes add up to about 2 cm and 1 degree (the
# errors of those trackers on room-scale captures are centimetres and about a degree). The true
# poses stay beside, for scoring only.
suffix: "-pose_noise"
pose:
  jitter_cm: 1.0  # RMS length of a frame's own position error
  jitter_deg: 0.5
  drift_cm: 1.73  # RMS length of the drifting walk over the trajectory (sqrt(1^2 + 1.73^2) = 2 cm)
  drift_deg: 0.87
