# ridc-tune fair_real.yaml: law ffc, best of 192 trials x 256 arms, seed 11 (trial 150, objective 0.119451);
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
    kp: [90.52244256804481, 90.52244256804481]
    kv: [33.19355832482337, 33.19355832482337]
    hinf:
      q: [51983.3738450206, 51983.3738450206, 1.448651881715088, 1.448651881715088]
      r: [0.0024655474986532313, 0.0024655474986532313]
      rho2: 0.10075947324162111
    fuzzy:
      centres: [-1.0, -0.5, 0.0, 0.5, 1.0]
      sigma: 0.2124
      input_scale: [0.3373315598850619, 0.5059464171211279, 0.3373315598850619, 0.5059464171211279]
    adaptation: {lambda: 20.21860962577712, l: 181.4369838120915, eps_f: 1.5502520729156946}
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
