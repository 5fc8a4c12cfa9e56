# ridc-tune fair_real.yaml: law afc, best of 384 trials x 64 arms, seed 11 (trial 265, objective 0.46961);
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
    kp: [388.4380052736277, 388.4380052736277]
    kv: [11.44899797214792, 11.44899797214792]
    hinf:
      q: [5961.563101739458, 5961.563101739458, 4.2535026437518475, 4.2535026437518475]
      r: [0.0002181865114704626, 0.0002181865114704626]
      rho2: 0.792549186884623
    fuzzy:
      centres: [-1.0, -0.5, 0.0, 0.5, 1.0]
      sigma: 0.2124
      input_scale: [2.588228862249596, 0.25605612962464025, 2.588228862249596, 0.25605612962464025]
    adaptation: {lambda: 0.43430289313315207, l: 1037.9945036269955, eps_f: 125.35452314794232}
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
