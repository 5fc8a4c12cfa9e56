# ridc-tune fair_real.yaml: law fbc, best of 192 trials x 64 arms, seed 12 (trial 188, objective 0.0847632);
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
    kp: [25.483998181753318, 25.483998181753318]
    kv: [6.437841632906577, 6.437841632906577]
    hinf:
      q: [12231.117372815852, 12231.117372815852, 1.0657034759021706, 1.0657034759021706]
      r: [0.0006467590369272209, 0.0006467590369272209]
      rho2: 5.411355344330579
    fuzzy:
      centres: [-1.0, -0.5, 0.0, 0.5, 1.0]
      sigma: 0.2124
      input_scale: [1.0454358810154047, 2.268935496564126, 1.0454358810154047, 2.268935496564126]
    adaptation: {lambda: 0.3400751127043052, l: 11897.167861785898, eps_f: 52373.012977893595}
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
