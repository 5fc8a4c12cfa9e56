# ridc-tune fair_real.yaml: law ffc, best of 768 trials x 64 arms, seed 13 (trial 766, objective 0.0842687);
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
    kp: [382.8989397819226, 382.8989397819226]
    kv: [9.549397838548153, 9.549397838548153]
    hinf:
      q: [46818.36310341599, 46818.36310341599, 1.3211095904629857, 1.3211095904629857]
      r: [0.004492239608765926, 0.004492239608765926]
      rho2: 0.1131816082790775
    fuzzy:
      centres: [-1.0, -0.5, 0.0, 0.5, 1.0]
      sigma: 0.2124
      input_scale: [0.9861817663574703, 0.26576666242614133, 0.9861817663574703, 0.26576666242614133]
    adaptation: {lambda: 0.027930241609337984, l: 348.4234778900179, eps_f: 3548.154367077231}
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
