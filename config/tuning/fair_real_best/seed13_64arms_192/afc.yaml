# ridc-tune fair_real.yaml: law afc, best of 192 trials x 64 arms, seed 13 (trial 187, objective 0.0913311);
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
    law: afc
    dt: 0.001
    nominal: {m1: 1.9, m2: 1.2, r1: 0.08, r2: 0.1, g: 9.81}
    kp: [154.31365611375992, 154.31365611375992]
    kv: [5.687752462851945, 5.687752462851945]
    hinf:
      q: [2052391.3129221257, 2052391.3129221257, 545.6410852057098, 545.6410852057098]
      r: [0.0034130127405499777, 0.0034130127405499777]
      rho2: 0.9595912284448428
    fuzzy:
      centres: [-1.0, -0.5, 0.0, 0.5, 1.0]
      sigma: 0.2124
      input_scale: [7.607529346365749, 7.965539925714856, 7.607529346365749, 7.965539925714856]
    adaptation: {lambda: 7.3208665994751945, l: 1446.940185611807, eps_f: 63068.582942039}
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
