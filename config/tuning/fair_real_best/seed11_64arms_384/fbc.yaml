# ridc-tune fair_real.yaml: law fbc, best of 384 trials x 64 arms, seed 11 (trial 369, objective 0.173734);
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
    kp: [121.72874457502678, 121.72874457502678]
    kv: [27.574500729754277, 27.574500729754277]
    hinf:
      q: [21295.029375344686, 21295.029375344686, 1.023440855753342, 1.023440855753342]
      r: [0.001893973922383228, 0.001893973922383228]
      rho2: 0.7381738120552387
    fuzzy:
      centres: [-1.0, -0.5, 0.0, 0.5, 1.0]
      sigma: 0.2124
      input_scale: [0.7678702457089057, 4.84349492886146, 0.7678702457089057, 4.84349492886146]
    adaptation: {lambda: 1.3724232590853438, l: 163.59567590743075, eps_f: 3.8032807881792725}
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
