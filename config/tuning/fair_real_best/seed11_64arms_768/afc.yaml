# ridc-tune fair_real.yaml: law afc, best of 768 trials x 64 arms, seed 11 (trial 747, objective 0.44282);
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
    kp: [394.0399266687291, 394.0399266687291]
    kv: [15.186083462161614, 15.186083462161614]
    hinf:
      q: [9337.1486435707, 9337.1486435707, 3.686239550388623, 3.686239550388623]
      r: [0.0003252914204648723, 0.0003252914204648723]
      rho2: 1.05952645707237
    fuzzy:
      centres: [-1.0, -0.5, 0.0, 0.5, 1.0]
      sigma: 0.2124
      input_scale: [2.170643056436881, 0.2817948434793242, 2.170643056436881, 0.2817948434793242]
    adaptation: {lambda: 2.4018608322641404, l: 1888.5237760722237, eps_f: 346.452035345306}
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
