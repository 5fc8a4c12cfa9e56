# ridc-tune fair_real.yaml: law ffc, best of 768 trials x 64 arms, seed 12 (trial 743, objective 0.0860766);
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
    kp: [389.6701785583254, 389.6701785583254]
    kv: [6.335717748659912, 6.335717748659912]
    hinf:
      q: [120065.29704201403, 120065.29704201403, 1.1664725409633057, 1.1664725409633057]
      r: [0.004811990071699444, 0.004811990071699444]
      rho2: 6.966895384576058
    fuzzy:
      centres: [-1.0, -0.5, 0.0, 0.5, 1.0]
      sigma: 0.2124
      input_scale: [2.4180983077779246, 0.9333912515041499, 2.4180983077779246, 0.9333912515041499]
    adaptation: {lambda: 2.297685703409562, l: 741.4032242847661, eps_f: 9214.710267953264}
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
