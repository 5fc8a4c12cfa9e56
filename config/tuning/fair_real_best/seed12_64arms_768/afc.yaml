# ridc-tune fair_real.yaml: law afc, best of 768 trials x 64 arms, seed 12 (trial 642, objective 0.0601076);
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
    kp: [345.29051718693836, 345.29051718693836]
    kv: [22.81664239920251, 22.81664239920251]
    hinf:
      q: [7396808.174231884, 7396808.174231884, 43.877106664520795, 43.877106664520795]
      r: [0.0004826992720052267, 0.0004826992720052267]
      rho2: 0.001086948773048855
    fuzzy:
      centres: [-1.0, -0.5, 0.0, 0.5, 1.0]
      sigma: 0.2124
      input_scale: [1.7238988623212586, 7.837105701225625, 1.7238988623212586, 7.837105701225625]
    adaptation: {lambda: 6.417940610529153, l: 2493.247292864161, eps_f: 36919.96994804122}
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
