# ridc-tune fair_real.yaml: law afc, best of 384 trials x 64 arms, seed 13 (trial 249, objective 0.0869573);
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
    kp: [152.35776778358368, 152.35776778358368]
    kv: [5.8374371052349, 5.8374371052349]
    hinf:
      q: [2117363.182060301, 2117363.182060301, 436.4642550487744, 436.4642550487744]
      r: [0.0031448893772947645, 0.0031448893772947645]
      rho2: 1.1343533926748235
    fuzzy:
      centres: [-1.0, -0.5, 0.0, 0.5, 1.0]
      sigma: 0.2124
      input_scale: [7.1329345030839715, 7.957303018840783, 7.1329345030839715, 7.957303018840783]
    adaptation: {lambda: 6.46698731816954, l: 1309.0159323428093, eps_f: 54076.86741353735}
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
