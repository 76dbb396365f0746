# footms simulate MODEL --config configs/simulate.yaml   (forward simulation, OpenSim Manager semantics)
# Example: the embedded Gait2392 hanging from a held pelvis, legs released from a stride pose:
#   footms simulate gait2392 --config configs/simulate.yaml --out out/simulate
simulate:
  name: legs_swing              # output prefix: <name>_states.sto, ..._simulation.png
  time_range: [0.0, 0.5]        # s
  report_interval: 0.005        # s (the integrator picks its own internal steps)
  gravity_scale: 1.0            # factor on the model's gravity (seed 004: 1.0 ... 0.2)
  integrator: cvodes            # cvodes (BDF) | idas (DAE) | collocation (fixed-step Radau)
  accuracy: 1.0e-6              # relative and absolute tolerance (OpenSim: setIntegratorAccuracy)
  initial:
    in_degrees: true            # rotational values below in deg and deg/s
    coordinates: {hip_flexion_r: 30, knee_angle_r: -40, hip_flexion_l: -10, ankle_angle_l: 15}
    speeds: {hip_flexion_r: -100}
    # motion: ik.mot            # or: the state of an IK frame (speeds from its spline)
    # time: 0.40                # that frame's time, s (default: time_range start)
  locked: [pelvis_tilt, pelvis_list, pelvis_rotation, pelvis_tx, pelvis_ty, pelvis_tz]
  # prescribed:                 # coordinates driven by a motion (e.g. the other limb)
  #   motion: ik.mot
  #   coordinates: [hip_flexion_l, knee_angle_l, ankle_angle_l]
  ignore: [muscles]             # footms does not simulate muscles: leave them out knowingly
  max_penetration: 1.0          # a contact sphere sunk this fraction of its radius stops the run
  compile: null                 # native code: true / false; null: footms' default ($FOOTMS_NATIVE; small models compiled once, cached)
  figure: true
