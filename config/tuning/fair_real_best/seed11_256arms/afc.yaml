# ridc-tune fair_real.yaml: law afc, best of 96 trials x 256 arms, seed 11 (trial 17, objective 0.447696);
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
    kp: [395.66904460666785, 395.66904460666785]
    kv: [8.941363675540003, 8.941363675540003]
    hinf:
      q: [10063.224695493363, 10063.224695493363, 4.262099946757137, 4.262099946757137]
      r: [0.00013693955048305997, 0.00013693955048305997]
      rho2: 0.3885768932739816
    fuzzy:
      centres: [-1.0, -0.5, 0.0, 0.5, 1.0]
      sigma: 0.2124
      input_scale: [4.75197934095578, 0.33293062282512526, 4.75197934095578, 0.33293062282512526]
    adaptation: {lambda: 0.7942810973543593, l: 1033.6070829675036, eps_f: 533.3475651479747}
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
