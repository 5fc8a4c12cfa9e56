# ridc-tune fair_real.yaml: law fbc, best of 192 trials x 64 arms, seed 11 (trial 101, objective 0.178299);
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
    kp: [95.41120345497369, 95.41120345497369]
    kv: [33.57198518414363, 33.57198518414363]
    hinf:
      q: [14802.523397553068, 14802.523397553068, 1.1104746723040098, 1.1104746723040098]
      r: [0.0013589280199840905, 0.0013589280199840905]
      rho2: 0.246798259284932
    fuzzy:
      centres: [-1.0, -0.5, 0.0, 0.5, 1.0]
      sigma: 0.2124
      input_scale: [0.6722917350606865, 5.738203101920264, 0.6722917350606865, 5.738203101920264]
    adaptation: {lambda: 0.5446260908508217, l: 245.51342140378063, eps_f: 4.497620339934785}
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
