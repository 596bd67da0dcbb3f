# ScanNet-like depth from a Kinect-class structured-light sensor (data_modules/procedural/sensor.py).
suffix: "-structured_light"
depth:
  sensor_width_px: 640  # the sensor's own width: the lateral noise is in its pixels (ScanNet: 640x480 depth)
  lateral_px: 0.8  # sd of the lateral noise at edges, sensor pixels (Nguyen, Izadi and Lovell 2012: 0.8 px up to 70 deg)
  edge_jump_relative: 0.05  # a depth jump of this share of the depth makes an edge
  axial:  # sd = base + quadratic (z - reference)^2 + angle theta^2 / (pi/2 - theta)^2 / sqrt(z) (Nguyen et al. 2012)
    base_m: 0.0012
    quadratic_m: 0.0019
    reference_m: 0.4
    angle_m: 0.0001
  quantisation:  # the matcher's disparity steps (Khoshelham and Oude Elberink 2012: Kinect v1's IR
    #              camera focal 580 px, 7.5 cm projector baseline, 1/8 px disparity), then millimetres
    focal_px: 580.0
    baseline_m: 0.075  # also the projector's offset, which casts its shadow beside near objects
    disparity_step_px: 0.125
    stored_step_m: 0.001  # ScanNet's depth PNGs: uint16 millimetres, 0 = missing
  range_m: [0.4, 4.0]  # PrimeSense's near limit; Kinect v1's specified far limit
  max_incidence_deg: 80.0  # no return at grazing incidence (Nguyen et al.'s model holds to about 70 deg)
  shadow_tolerance_px: 0.25
  dark:  # dark, absorbing surfaces return too little of the pattern (Mallick, Das and Majumdar 2014,
    #      a review of Kinect depth noise); threshold and share are this project's choice
    luminance: 0.02  # linear luminance of the rendered pixel
    dropout: 0.5
  dropout: 0.005  # isolated missing pixels anywhere (this project's choice)
  gamma: ${scene.render.gamma}  # the renderer's encoding, to read linear luminance
