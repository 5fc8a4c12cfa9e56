# Tuned for the real loop of config/tuning/fair_real.yaml (2 ms control, model error, delay,
# encoder, noise; its uncertainty.set and parameters): seed 13, 96 trials x 64 training arms
# (--samples 64; docs/fair_comparison.md, "64 training arms"); the plant: section below is the
# study scenario's ideal loop: only the controller: values were tuned.
# ridc-tune fair_real.yaml: law fbc, best of 96 trials x 64 arms, seed 13 (trial 52, objective 0.109318);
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
    kp: [28.002691675186664, 28.002691675186664]
    kv: [37.48195617008281, 37.48195617008281]
    hinf:
      q: [3784.9975264410423, 3784.9975264410423, 1.1190196636170318, 1.1190196636170318]
      r: [0.0002482047789063289, 0.0002482047789063289]
      rho2: 0.3463539088413424
    fuzzy:
      centres: [-1.0, -0.5, 0.0, 0.5, 1.0]
      sigma: 0.2124
      input_scale: [1.7841146876469085, 2.3882752056177647, 1.7841146876469085, 2.3882752056177647]
    adaptation: {lambda: 0.17071420075358387, l: 36839.53519770007, eps_f: 10818.554436093154}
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
