# ridc-tune fair_real.yaml: law fbc, best of 96 trials x 256 arms, seed 12 (trial 85, objective 0.141539);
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
    kp: [50.920634639817436, 50.920634639817436]
    kv: [8.524158254184997, 8.524158254184997]
    hinf:
      q: [4968.986879424075, 4968.986879424075, 1.2550391234713834, 1.2550391234713834]
      r: [0.0006477336936402102, 0.0006477336936402102]
      rho2: 2.6520657529708065
    fuzzy:
      centres: [-1.0, -0.5, 0.0, 0.5, 1.0]
      sigma: 0.2124
      input_scale: [0.3021227190481301, 3.670155202255645, 0.3021227190481301, 3.670155202255645]
    adaptation: {lambda: 0.7182196993498791, l: 10527.32497256094, eps_f: 23250.176042256146}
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
