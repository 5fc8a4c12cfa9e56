# ridc-tune fair_real.yaml: law afc, best of 96 trials x 256 arms, seed 12 (trial 92, objective 0.233488);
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
    kp: [155.41583829066155, 155.41583829066155]
    kv: [38.141886092008455, 38.141886092008455]
    hinf:
      q: [5843782.809914477, 5843782.809914477, 21.134832008096193, 21.134832008096193]
      r: [0.00011866275502256631, 0.00011866275502256631]
      rho2: 0.008690211309318817
    fuzzy:
      centres: [-1.0, -0.5, 0.0, 0.5, 1.0]
      sigma: 0.2124
      input_scale: [5.1489314130480945, 7.673285206733257, 5.1489314130480945, 7.673285206733257]
    adaptation: {lambda: 0.09856582197866672, l: 618.8483628835255, eps_f: 83255.8324655827}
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
