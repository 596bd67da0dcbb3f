# Auto exposure and auto white balance of a phone or RGB-D camera's colour stream, changing from
# frame to frame (sizes are this project's choice: no published figure of ScanNet's).
suffix: "-exposure_drift"
exposure:
  auto_strength: 0.5  # each frame's exposure moves this share (in EV) towards the sequence's median brightness
  drift_ev: 0.2  # RMS of a random walk of the exposure, in EV
  white_balance_drift: 0.04  # RMS of the red and blue gains' walks against green (log gain)
  gamma: ${scene.render.gamma}
