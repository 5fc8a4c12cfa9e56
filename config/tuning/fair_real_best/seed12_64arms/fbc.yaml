# Tuned for the real loop of config/tuning/fair_real.yaml (2 ms control, model error, delay,
# encoder, noise; its uncertainty.set and parameters): seed 12, 96 trials x 64 training arms
# (--samples 64; docs/fair_comparison.md, "64 training arms"); the plant: section below is the
# study scenario's ideal loop: only the controller: values were tuned.
# ridc-tune fair_real.yaml: law fbc, best of 96 trials x 64 arms, seed 12 (trial 71, objective 0.0954737);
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
    kp: [44.98140934875327, 44.98140934875327]
    kv: [6.765387045734977, 6.765387045734977]
    hinf:
      q: [6542.286283665813, 6542.286283665813, 1.5847203727421437, 1.5847203727421437]
      r: [0.00045611610391523125, 0.00045611610391523125]
      rho2: 3.8792207247136945
    fuzzy:
      centres: [-1.0, -0.5, 0.0, 0.5, 1.0]
      sigma: 0.2124
      input_scale: [0.3900806393024155, 3.2567429975633475, 0.3900806393024155, 3.2567429975633475]
    adaptation: {lambda: 0.6627016370915454, l: 28545.941213746635, eps_f: 9619.304607288881}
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
