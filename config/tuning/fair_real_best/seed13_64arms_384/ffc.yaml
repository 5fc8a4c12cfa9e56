# ridc-tune fair_real.yaml: law ffc, best of 384 trials x 64 arms, seed 13 (trial 357, objective 0.0939514);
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
    kp: [265.8800871766366, 265.8800871766366]
    kv: [8.39200151155848, 8.39200151155848]
    hinf:
      q: [39186.18177016024, 39186.18177016024, 1.033458011603385, 1.033458011603385]
      r: [0.002412780888103393, 0.002412780888103393]
      rho2: 0.05445655165781783
    fuzzy:
      centres: [-1.0, -0.5, 0.0, 0.5, 1.0]
      sigma: 0.2124
      input_scale: [1.2834184752573259, 0.35511477919932355, 1.2834184752573259, 0.35511477919932355]
    adaptation: {lambda: 0.016795629385705974, l: 186.74389964760348, eps_f: 1983.2248597541811}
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
