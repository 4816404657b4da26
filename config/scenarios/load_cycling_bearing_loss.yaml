# Load cycling at rated speed (steps, a ramp and a sinusoid of the output torques)
# while the bearing of the right idler loses stiffness from 2 s on.
name: load_cycling_bearing_loss
description: rated speed, load steps/ramp/sine; right idler bearing stiffness loss from 2 s
duration_s: 10.0
load_torque:
  - {t_s: 1.0, type: step, value_Nm: [9765.0, 565.0]}
  - {t_s: 3.0, type: ramp, value_Nm: [19530.0, 1130.0], ramp_s: 2.0}
  - {t_s: 6.0, type: sine, amplitude_Nm: [4000.0, 230.0], frequency_hz: 1.0}
input_torque:
  - {t_s: 1.0, type: step, value_Nm: [1068.0, 1068.0]}
  - {t_s: 3.0, type: ramp, value_Nm: [2136.0, 2136.0], ramp_s: 2.0}
  - {t_s: 6.0, type: sine, amplitude_Nm: [437.5, 437.5], frequency_hz: 1.0}
sensors:
  seed: 3
  accelerometers: {gears: all, gain: 1.0e-2, resonance_hz: 6000.0, damping_ratio: 0.05,
                   noise_m_s2: 1.0, quantization_m_s2: 0.01}
  torque: {noise_Nm: 2.0, quantization_Nm: 0.1}
faults:
  - {type: bearing_stiffness_loss, gear: right_idler, onset_s: 2.0, severity: 1.0, ramp_s: 4.0}
