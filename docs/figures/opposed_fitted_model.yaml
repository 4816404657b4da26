# Fitted by python -m cfgstts_ros.studies calibrate
# targets: 18 frequencies from Table 4 (opposed variant, cold start)
# fitted: support.pinion_xy_N_m, support.pinion_z_N_m, support.face_gear_xy_N_m, support.face_gear_z_N_m, inertia.pinion_polar_kg_m2, inertia.face_gear_polar_kg_m2, inertia.input_shaft_polar_kg_m2, shaft.torsional_stiffness_Nm_rad
# RMS error 13.064 %, worst 41.147 %, 24 starts
schema_version: 1
geometry:
  variant: opposed
  module_m: 0.00375
  pressure_angle_deg: 25.0
  pinion_teeth: 23
  face_gear_teeth: 143
  distribution_angle_deg: [245.455, 114.545, 303.375, 56.643, 0.0]
  face_gear_moment_arm: tooth_ratio
inertia: {pinion_mass_kg: 1.515, face_gear_mass_kg: 27.54, pinion_polar_kg_m2: 0.001272244367183679,
  face_gear_polar_kg_m2: 0.7321305633291484, pinion_tilt_kg_m2: 0.001225, face_gear_tilt_kg_m2: 0.95,
  input_shaft_polar_kg_m2: 9.914071958181566e-05}
support: {pinion_xy_N_m: 31947998.845107596, pinion_z_N_m: 145515816.85127723, face_gear_xy_N_m: 631220390.367942,
  face_gear_z_N_m: 1017032217.1835666}
shaft: {torsional_stiffness_Nm_rad: 577297.2972974516}
mesh:
  mean_stiffness_N_m: 411780000.0
  stiffness_harmonics_rel:
  - [0.1, 0.0]
  te_mean_m: 2.0e-05
  te_harmonics_m:
  - [2.5e-05, 0.0]
  backlash_half_m: 1.0e-05
  damping_mode: value
  damping_N_s_m: 1200.0
  damping_ratio: 0.025
  damping_in_gap: false
rated:
  speed_rpm: 7600.0
  input_torque_Nm: [2136.0, 2136.0]
  load_torque_Nm: [19530.0, 1130.0]
governor: {kp_Nm_s_rad: 5.0, ki_Nm_rad: 110.0, max_correction_Nm: 5000.0}
integrator: {steps_per_mesh_period: 25.0, stability_fraction: 0.5, blowup_factor: 1000.0}
