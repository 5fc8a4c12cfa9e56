# ridc-tune fair_real.yaml: law fbc, best of 768 trials x 64 arms, seed 13 (trial 766, objective 0.0856393);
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
    kp: [29.676197971591936, 29.676197971591936]
    kv: [22.069328109860106, 22.069328109860106]
    hinf:
      q: [15894.275692620797, 15894.275692620797, 1.0179423155474316, 1.0179423155474316]
      r: [0.0013861447854486406, 0.0013861447854486406]
      rho2: 0.430996110198374
    fuzzy:
      centres: [-1.0, -0.5, 0.0, 0.5, 1.0]
      sigma: 0.2124
      input_scale: [1.72064004985313, 7.144104669581707, 1.72064004985313, 7.144104669581707]
    adaptation: {lambda: 0.08932909173966228, l: 2283.5462934681427, eps_f: 74031.11043782996}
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
