# ridc-tune fair_real.yaml: law ffc, best of 384 trials x 64 arms, seed 12 (trial 294, objective 0.0871767);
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
    kp: [384.65796856383906, 384.65796856383906]
    kv: [6.144885141233943, 6.144885141233943]
    hinf:
      q: [94087.32854159396, 94087.32854159396, 1.2394786431017002, 1.2394786431017002]
      r: [0.0040215303660626174, 0.0040215303660626174]
      rho2: 2.0223509654275946
    fuzzy:
      centres: [-1.0, -0.5, 0.0, 0.5, 1.0]
      sigma: 0.2124
      input_scale: [0.845698699806021, 0.776001697258195, 0.845698699806021, 0.776001697258195]
    adaptation: {lambda: 2.291313202056765, l: 107.24736128148574, eps_f: 6360.260395573691}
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
