# ridc-tune fair_real.yaml: law afc, best of 192 trials x 256 arms, seed 13 (trial 114, objective 0.165651);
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
    kp: [232.617296245585, 232.617296245585]
    kv: [14.53198609325518, 14.53198609325518]
    hinf:
      q: [5609486.093530822, 5609486.093530822, 1567.8920720220394, 1567.8920720220394]
      r: [0.0024644068069634784, 0.0024644068069634784]
      rho2: 0.13191506600090644
    fuzzy:
      centres: [-1.0, -0.5, 0.0, 0.5, 1.0]
      sigma: 0.2124
      input_scale: [6.823913202025125, 7.553245997866423, 6.823913202025125, 7.553245997866423]
    adaptation: {lambda: 25.80854524328014, l: 2300.2893716878766, eps_f: 96447.0197255396}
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
