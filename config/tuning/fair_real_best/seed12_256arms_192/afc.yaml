# ridc-tune fair_real.yaml: law afc, best of 192 trials x 256 arms, seed 12 (trial 149, objective 0.163464);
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
    kp: [275.1912700055686, 275.1912700055686]
    kv: [33.57334466410549, 33.57334466410549]
    hinf:
      q: [7991802.271175686, 7991802.271175686, 13.27185174258183, 13.27185174258183]
      r: [6.0307451374804114e-05, 6.0307451374804114e-05]
      rho2: 0.005166608051068385
    fuzzy:
      centres: [-1.0, -0.5, 0.0, 0.5, 1.0]
      sigma: 0.2124
      input_scale: [4.2687097927626, 7.99531450070915, 4.2687097927626, 7.99531450070915]
    adaptation: {lambda: 0.14448863092756584, l: 523.6566683860408, eps_f: 30248.96856833474}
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
