# ridc-tune fair_real.yaml: law fbc, best of 768 trials x 64 arms, seed 12 (trial 743, objective 0.0725658);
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
    kp: [26.885916922846864, 26.885916922846864]
    kv: [5.2187499643609705, 5.2187499643609705]
    hinf:
      q: [29930.547552530235, 29930.547552530235, 1.0227608451615975, 1.0227608451615975]
      r: [0.002023683948167686, 0.002023683948167686]
      rho2: 6.256147289047598
    fuzzy:
      centres: [-1.0, -0.5, 0.0, 0.5, 1.0]
      sigma: 0.2124
      input_scale: [0.45550341492390833, 2.3689607534484236, 0.45550341492390833,
        2.3689607534484236]
    adaptation: {lambda: 0.10783804188012801, l: 4745.97847041868, eps_f: 59986.18317032863}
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
