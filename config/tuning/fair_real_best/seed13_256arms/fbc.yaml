# ridc-tune fair_real.yaml: law fbc, best of 96 trials x 256 arms, seed 13 (trial 29, objective 0.129062);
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
    kp: [46.535544764818574, 46.535544764818574]
    kv: [27.46065848820317, 27.46065848820317]
    hinf:
      q: [6937.786170088883, 6937.786170088883, 1.206846120139164, 1.206846120139164]
      r: [0.0005348609616800925, 0.0005348609616800925]
      rho2: 1.0275668901767323
    fuzzy:
      centres: [-1.0, -0.5, 0.0, 0.5, 1.0]
      sigma: 0.2124
      input_scale: [1.4366946614699496, 0.364704368063355, 1.4366946614699496, 0.364704368063355]
    adaptation: {lambda: 5.194142381128625, l: 25956.25635409769, eps_f: 27553.65737983621}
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
