# ridc-tune fair_real.yaml: law ffc, best of 96 trials x 256 arms, seed 12 (trial 73, objective 0.138292);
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
    kp: [147.95150748633324, 147.95150748633324]
    kv: [14.44525811065652, 14.44525811065652]
    hinf:
      q: [22430.788998711283, 22430.788998711283, 1.1330616346830786, 1.1330616346830786]
      r: [0.0015424024728992515, 0.0015424024728992515]
      rho2: 0.6677632472110097
    fuzzy:
      centres: [-1.0, -0.5, 0.0, 0.5, 1.0]
      sigma: 0.2124
      input_scale: [4.647119024970133, 1.4003320171642952, 4.647119024970133, 1.4003320171642952]
    adaptation: {lambda: 41.24930165428313, l: 4291.191126764171, eps_f: 1888.2726286043608}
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
