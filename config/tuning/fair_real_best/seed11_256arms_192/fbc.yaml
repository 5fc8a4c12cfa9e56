# ridc-tune fair_real.yaml: law fbc, best of 192 trials x 256 arms, seed 11 (trial 168, objective 0.102846);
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
    kp: [235.38322864649248, 235.38322864649248]
    kv: [23.921482975590084, 23.921482975590084]
    hinf:
      q: [11360.358952338282, 11360.358952338282, 1.1159004801089853, 1.1159004801089853]
      r: [0.00088086913566028, 0.00088086913566028]
      rho2: 0.6927725342699976
    fuzzy:
      centres: [-1.0, -0.5, 0.0, 0.5, 1.0]
      sigma: 0.2124
      input_scale: [0.285837018610877, 4.541470363268393, 0.285837018610877, 4.541470363268393]
    adaptation: {lambda: 0.5953413970205454, l: 202.0678662493828, eps_f: 1.262119268121619}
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
