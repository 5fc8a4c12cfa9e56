# ridc-tune fair_real.yaml: law afc, best of 96 trials x 256 arms, seed 13 (trial 82, objective 0.195259);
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
    kp: [296.97911612070084, 296.97911612070084]
    kv: [15.836101345761353, 15.836101345761353]
    hinf:
      q: [2115504.65916756, 2115504.65916756, 684.909637069197, 684.909637069197]
      r: [0.0017879809497961456, 0.0017879809497961456]
      rho2: 0.10703620688057232
    fuzzy:
      centres: [-1.0, -0.5, 0.0, 0.5, 1.0]
      sigma: 0.2124
      input_scale: [5.547120749686663, 6.711906647748085, 5.547120749686663, 6.711906647748085]
    adaptation: {lambda: 12.054353031395198, l: 1402.9022747818967, eps_f: 39157.712431478925}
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
