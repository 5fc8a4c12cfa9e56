# ridc-tune fair_real.yaml: law afc, best of 768 trials x 64 arms, seed 13 (trial 717, objective 0.0733512);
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
    kp: [243.10329501148095, 243.10329501148095]
    kv: [6.19752989608615, 6.19752989608615]
    hinf:
      q: [4230398.727818229, 4230398.727818229, 183.72447120139057, 183.72447120139057]
      r: [0.004357722975240182, 0.004357722975240182]
      rho2: 0.5934218965784117
    fuzzy:
      centres: [-1.0, -0.5, 0.0, 0.5, 1.0]
      sigma: 0.2124
      input_scale: [5.986445869765387, 7.986275515830526, 5.986445869765387, 7.986275515830526]
    adaptation: {lambda: 4.07689408560132, l: 707.5140677889087, eps_f: 81245.57517602207}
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
