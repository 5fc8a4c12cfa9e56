# ridc-tune fair_real.yaml: law fbc, best of 192 trials x 256 arms, seed 12 (trial 160, objective 0.138059);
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
    kp: [27.657294784865236, 27.657294784865236]
    kv: [10.266348085740686, 10.266348085740686]
    hinf:
      q: [4091.825784159741, 4091.825784159741, 1.0121118664292585, 1.0121118664292585]
      r: [0.0005908795925484259, 0.0005908795925484259]
      rho2: 6.616112723658865
    fuzzy:
      centres: [-1.0, -0.5, 0.0, 0.5, 1.0]
      sigma: 0.2124
      input_scale: [0.27606807970476444, 2.492761529097552, 0.27606807970476444, 2.492761529097552]
    adaptation: {lambda: 2.6715861557801466, l: 18427.484948436457, eps_f: 52837.10734921703}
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
