# Tuned for the real loop of config/tuning/fair_real.yaml (2 ms control, model error, delay,
# encoder, noise; its uncertainty.set and parameters): seed 13 resumed to 384 trials
# (docs/fair_comparison.md, "384 trials"); the plant: section below is the study
# scenario's ideal loop: only the controller: values were tuned.
# ridc-tune fair_real.yaml: law ffc, best of 384 trials x 16 arms, seed 13 (trial 344, objective 0.00966128);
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
    kp: [51.45262568164411, 51.45262568164411]
    kv: [31.477638108320388, 31.477638108320388]
    hinf:
      q: [61450.18474192018, 61450.18474192018, 1.1240498127099354, 1.1240498127099354]
      r: [0.000996847256369299, 0.000996847256369299]
      rho2: 0.2986615037755037
    fuzzy:
      centres: [-1.0, -0.5, 0.0, 0.5, 1.0]
      sigma: 0.2124
      input_scale: [0.34282305507186833, 0.35835721219758826, 0.34282305507186833,
        0.35835721219758826]
    adaptation: {lambda: 29.796254146023642, l: 5912.5589511135095, eps_f: 100.32355372851485}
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
