# Tuned for the real loop of config/tuning/fair_real.yaml (2 ms control, model error, delay,
# encoder, noise; its uncertainty.set and parameters): seed 13 resumed to 384 trials
# (docs/fair_comparison.md, "384 trials"); the plant: section below is the study
# scenario's ideal loop: only the controller: values were tuned.
# ridc-tune fair_real.yaml: law fbc, best of 384 trials x 16 arms, seed 13 (trial 342, objective 0.00834348);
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
    kp: [34.35668127689829, 34.35668127689829]
    kv: [27.959941395970848, 27.959941395970848]
    hinf:
      q: [61794.05725664146, 61794.05725664146, 1.1601888161815093, 1.1601888161815093]
      r: [0.0008674719992338528, 0.0008674719992338528]
      rho2: 4.024774627767367
    fuzzy:
      centres: [-1.0, -0.5, 0.0, 0.5, 1.0]
      sigma: 0.2124
      input_scale: [1.367488002837951, 2.4421774742192106, 1.367488002837951, 2.4421774742192106]
    adaptation: {lambda: 5.372041878786796, l: 2536.144967067749, eps_f: 14704.070607442718}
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
