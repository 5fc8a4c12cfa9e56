# ridc-tune fair_real.yaml: law fbc, best of 384 trials x 64 arms, seed 12 (trial 374, objective 0.0787677);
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
    kp: [33.534581259771514, 33.534581259771514]
    kv: [5.623918553985331, 5.623918553985331]
    hinf:
      q: [16340.028421904834, 16340.028421904834, 1.0938144195049386, 1.0938144195049386]
      r: [0.001410735938228478, 0.001410735938228478]
      rho2: 6.460406489262646
    fuzzy:
      centres: [-1.0, -0.5, 0.0, 0.5, 1.0]
      sigma: 0.2124
      input_scale: [0.7970842121954737, 2.365353165109764, 0.7970842121954737, 2.365353165109764]
    adaptation: {lambda: 0.1666041618173482, l: 13480.644656112108, eps_f: 45271.78118567618}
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
