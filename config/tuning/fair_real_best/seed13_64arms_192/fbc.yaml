# ridc-tune fair_real.yaml: law fbc, best of 192 trials x 64 arms, seed 13 (trial 163, objective 0.102844);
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
    law: fbc
    dt: 0.001
    nominal: {m1: 1.9, m2: 1.2, r1: 0.08, r2: 0.1, g: 9.81}
    kp: [32.17599382864389, 32.17599382864389]
    kv: [24.19934592992018, 24.19934592992018]
    hinf:
      q: [2927.535372918461, 2927.535372918461, 1.1272111758980905, 1.1272111758980905]
      r: [0.000296847718559421, 0.000296847718559421]
      rho2: 1.3586012163088494
    fuzzy:
      centres: [-1.0, -0.5, 0.0, 0.5, 1.0]
      sigma: 0.2124
      input_scale: [1.1649894704365966, 4.941845598805301, 1.1649894704365966, 4.941845598805301]
    adaptation: {lambda: 0.019655476723526834, l: 8868.183268682495, eps_f: 48634.29779295227}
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
