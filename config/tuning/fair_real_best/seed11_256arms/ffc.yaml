# ridc-tune fair_real.yaml: law ffc, best of 96 trials x 256 arms, seed 11 (trial 92, objective 0.124019);
# the study scenario with the tuned controller values.
plant:
  ros__parameters:
    scenario: study
    arm: {m1: 2.74, m2: 2.01, r1: 0.115, r2: 0.13, g: 9.81}
    friction:
      coulomb: [4.0, 4.0]
      viscous: [0.5, 0.5]
      sign: tanh
      v_scale: 0.001
    disturbance:
      amplitude: [1.0, 1.0]
    torque_limit: [20.0, 20.0]
    initial:
      q: [4.0, 4.0]
      qd: [0.0, 0.0]
    integrator: moreau
    substeps: 2
    dt: 0.001
controller:
  ros__parameters:
    law: ffc
    dt: 0.001
    nominal: {m1: 1.9, m2: 1.2, r1: 0.08, r2: 0.1, g: 9.81}
    kp: [101.0611981275523, 101.0611981275523]
    kv: [31.669262475268972, 31.669262475268972]
    hinf:
      q: [70863.75669001616, 70863.75669001616, 1.052355787042596, 1.052355787042596]
      r: [0.0023444513856411193, 0.0023444513856411193]
      rho2: 0.04789223244598189
    fuzzy:
      centres: [-1.0, -0.5, 0.0, 0.5, 1.0]
      sigma: 0.2124
      input_scale: [0.3156918825348586, 0.47107796055564, 0.3156918825348586, 0.47107796055564]
    adaptation: {lambda: 26.417603826869684, l: 147.1686284609679, eps_f: 4.022010407230657}
trajectory:
  ros__parameters:
    trajectory: sine
    dt: 0.001
    sine:
      amplitude: [1.0, 1.0]
      omega: [1.0, 1.0]
      phase: [0.0, 1.5707963267948966]
      offset: [0.0, 0.0]
    circle:
      center: [0.12, 0.08]
      radius: 0.05
      omega: 1.0
      link_lengths: [0.115, 0.13]
      elbow: 1.0
    quintic:
      start: [0.0, 0.0]
      goal: [1.0, -1.0]
      move_time: 5.0
