# ridc-tune fair_real.yaml: law afc, best of 192 trials x 256 arms, seed 11 (trial 118, objective 0.423452);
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
    kp: [398.8431372899915, 398.8431372899915]
    kv: [19.22763082121419, 19.22763082121419]
    hinf:
      q: [7798.827591038252, 7798.827591038252, 2.4448735476292347, 2.4448735476292347]
      r: [5.0176409305028044e-05, 5.0176409305028044e-05]
      rho2: 0.0934698726425008
    fuzzy:
      centres: [-1.0, -0.5, 0.0, 0.5, 1.0]
      sigma: 0.2124
      input_scale: [3.097814150282012, 0.3524233606638096, 3.097814150282012, 0.3524233606638096]
    adaptation: {lambda: 1.6536031981366728, l: 7128.51495762675, eps_f: 1485.0755221165166}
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
