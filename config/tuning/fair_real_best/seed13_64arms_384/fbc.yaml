# ridc-tune fair_real.yaml: law fbc, best of 384 trials x 64 arms, seed 13 (trial 263, objective 0.0937677);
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
    kp: [25.255319685181338, 25.255319685181338]
    kv: [24.06903009283386, 24.06903009283386]
    hinf:
      q: [7073.116045193212, 7073.116045193212, 1.0532835101528895, 1.0532835101528895]
      r: [0.0004482601925638171, 0.0004482601925638171]
      rho2: 0.6201368774252638
    fuzzy:
      centres: [-1.0, -0.5, 0.0, 0.5, 1.0]
      sigma: 0.2124
      input_scale: [1.993783538910748, 7.513424713610912, 1.993783538910748, 7.513424713610912]
    adaptation: {lambda: 0.018594461634518614, l: 10250.579663206878, eps_f: 49030.32158061268}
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
