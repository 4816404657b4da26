# The same run-up as runup_healthy.yaml with a spall on tooth 40 of the upper face
# gear, present from the start: it meets all five pinions once per face-gear revolution.
name: runup_spall_upper_face_gear
description: run-up 1000 -> 9000 rpm over 8 s, spall on upper face gear tooth 40
duration_s: 10.0
initial: {speed_rpm: 1000.0}
speed:
  - {t_s: 1.0, type: ramp, rpm: 9000.0, ramp_s: 8.0}
sensors:
  seed: 2
  accelerometers: {gears: all, gain: 1.0e-2, resonance_hz: 6000.0, damping_ratio: 0.05,
                   noise_m_s2: 1.0, quantization_m_s2: 0.01}
  tachometers: {members: [left_input_shaft, right_input_shaft, upper_face_gear, tail],
                counts_per_rev: 4096}
  torque: {noise_Nm: 2.0, quantization_Nm: 0.1}
faults:
  - {type: spall, gear: upper_face_gear, tooth: 40, severity: 1.0}
