# ridc-tune fair_real.yaml: law ffc, best of 192 trials x 64 arms, seed 13 (trial 90, objective 0.0957302);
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
    kp: [220.9346837610627, 220.9346837610627]
    kv: [7.018341481425889, 7.018341481425889]
    hinf:
      q: [35169.93303028528, 35169.93303028528, 1.1417176448088147, 1.1417176448088147]
      r: [0.0018954654290157238, 0.0018954654290157238]
      rho2: 0.03973015202431192
    fuzzy:
      centres: [-1.0, -0.5, 0.0, 0.5, 1.0]
      sigma: 0.2124
      input_scale: [1.6469167485006426, 0.4094024298288952, 1.6469167485006426, 0.4094024298288952]
    adaptation: {lambda: 0.03638081854763771, l: 121.81632643897284, eps_f: 1244.3145985007905}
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
