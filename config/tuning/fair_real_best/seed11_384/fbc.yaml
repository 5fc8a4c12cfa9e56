# Tuned for the real loop of config/tuning/fair_real.yaml (2 ms control, model error, delay,
# encoder, noise; its uncertainty.set and parameters): seed 11 resumed to 384 trials
# (docs/fair_comparison.md, "384 trials"); the plant: section below is the study
# scenario's ideal loop: only the controller: values were tuned.
# ridc-tune fair_real.yaml: law fbc, best of 384 trials x 16 arms, seed 11 (trial 371, objective 0.0247002);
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
    kp: [224.3323640816842, 224.3323640816842]
    kv: [20.485684973490695, 20.485684973490695]
    hinf:
      q: [83007.6159533419, 83007.6159533419, 1.934343107614014, 1.934343107614014]
      r: [0.003161824873036719, 0.003161824873036719]
      rho2: 1.0486329227755908
    fuzzy:
      centres: [-1.0, -0.5, 0.0, 0.5, 1.0]
      sigma: 0.2124
      input_scale: [1.8216003552223277, 2.0736308845295914, 1.8216003552223277, 2.0736308845295914]
    adaptation: {lambda: 0.5391913432069106, l: 175.67655535314168, eps_f: 19.47415645123112}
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
