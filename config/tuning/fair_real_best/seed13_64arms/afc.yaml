# Tuned for the real loop of config/tuning/fair_real.yaml (2 ms control, model error, delay,
# encoder, noise; its uncertainty.set and parameters): seed 13, 96 trials x 64 training arms
# (--samples 64; docs/fair_comparison.md, "64 training arms"); the plant: section below is the
# study scenario's ideal loop: only the controller: values were tuned.
# ridc-tune fair_real.yaml: law afc, best of 96 trials x 64 arms, seed 13 (trial 68, objective 0.122168);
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
    kp: [73.17900617334632, 73.17900617334632]
    kv: [6.032767384209345, 6.032767384209345]
    hinf:
      q: [1658092.7996027218, 1658092.7996027218, 1337.7332749075372, 1337.7332749075372]
      r: [0.004132589264384359, 0.004132589264384359]
      rho2: 9.504114141276556
    fuzzy:
      centres: [-1.0, -0.5, 0.0, 0.5, 1.0]
      sigma: 0.2124
      input_scale: [7.712525693914325, 7.98200945259201, 7.712525693914325, 7.98200945259201]
    adaptation: {lambda: 2.910260971513641, l: 419.23205098527046, eps_f: 37775.99956660975}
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
