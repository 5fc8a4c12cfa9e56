# ridc-tune fair_real.yaml: law fbc, best of 96 trials x 256 arms, seed 11 (trial 66, objective 0.110801);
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
    kp: [187.07135969066766, 187.07135969066766]
    kv: [35.75468919448958, 35.75468919448958]
    hinf:
      q: [11771.792569841895, 11771.792569841895, 1.7758663933306118, 1.7758663933306118]
      r: [0.0008121528880348028, 0.0008121528880348028]
      rho2: 0.4674057866522009
    fuzzy:
      centres: [-1.0, -0.5, 0.0, 0.5, 1.0]
      sigma: 0.2124
      input_scale: [0.45950416969811814, 5.302808074354222, 0.45950416969811814, 5.302808074354222]
    adaptation: {lambda: 0.7533798605995319, l: 293.27946209360226, eps_f: 1.0136920020757534}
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
