# ridc-tune fair_real.yaml: law ffc, best of 768 trials x 64 arms, seed 11 (trial 681, objective 0.183141);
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
    law: ffc
    dt: 0.001
    nominal: {m1: 1.9, m2: 1.2, r1: 0.08, r2: 0.1, g: 9.81}
    kp: [107.96977959325022, 107.96977959325022]
    kv: [11.130172387692193, 11.130172387692193]
    hinf:
      q: [32483.66411623871, 32483.66411623871, 1.0099103127355937, 1.0099103127355937]
      r: [0.0046692255020313635, 0.0046692255020313635]
      rho2: 0.26411396282756866
    fuzzy:
      centres: [-1.0, -0.5, 0.0, 0.5, 1.0]
      sigma: 0.2124
      input_scale: [0.32796533665723343, 0.5067351632706372, 0.32796533665723343,
        0.5067351632706372]
    adaptation: {lambda: 21.3046791868617, l: 109.72196402906964, eps_f: 1.186790127397163}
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
