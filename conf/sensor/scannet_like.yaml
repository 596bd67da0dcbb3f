# Everything a ScanNet capture hands over at once: structured-light depth, poses off by about
# 2 cm and 1 degree, and exposure and white balance drifting.
defaults:
  - structured_light
  - pose_noise
  - exposure_drift
  - _self_

suffix: "-scannet_like"
