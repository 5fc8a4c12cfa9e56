# ridc-tune fair_real.yaml: law fbc, best of 192 trials x 256 arms, seed 13 (trial 178, objective 0.124923);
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
    kp: [34.41440736038559, 34.41440736038559]
    kv: [22.871431879737102, 22.871431879737102]
    hinf:
      q: [8026.965510664054, 8026.965510664054, 1.0975019862617839, 1.0975019862617839]
      r: [0.0005528250901036499, 0.0005528250901036499]
      rho2: 0.12748503586334559
    fuzzy:
      centres: [-1.0, -0.5, 0.0, 0.5, 1.0]
      sigma: 0.2124
      input_scale: [1.2860102985755986, 0.4198416656020377, 1.2860102985755986, 0.4198416656020377]
    adaptation: {lambda: 17.143885055736586, l: 21657.228349413872, eps_f: 37624.128570743174}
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
