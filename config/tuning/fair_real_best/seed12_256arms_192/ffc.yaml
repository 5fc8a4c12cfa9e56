# ridc-tune fair_real.yaml: law ffc, best of 192 trials x 256 arms, seed 12 (trial 176, objective 0.13508);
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
    kp: [119.19860002340094, 119.19860002340094]
    kv: [17.134865386932326, 17.134865386932326]
    hinf:
      q: [47897.816654921546, 47897.816654921546, 1.0855975590985891, 1.0855975590985891]
      r: [0.004053537139049769, 0.004053537139049769]
      rho2: 1.1867654009412398
    fuzzy:
      centres: [-1.0, -0.5, 0.0, 0.5, 1.0]
      sigma: 0.2124
      input_scale: [2.230721874836388, 5.33869488283323, 2.230721874836388, 5.33869488283323]
    adaptation: {lambda: 3.851673199480657, l: 238.0926925440142, eps_f: 2295.809002796646}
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
