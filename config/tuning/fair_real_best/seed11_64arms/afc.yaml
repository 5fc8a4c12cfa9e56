# Tuned for the real loop of config/tuning/fair_real.yaml (2 ms control, model error, delay,
# encoder, noise; its uncertainty.set and parameters): seed 11, 96 trials x 64 training arms
# (--samples 64; docs/fair_comparison.md, "64 training arms"); the plant: section below is the
# study scenario's ideal loop: only the controller: values were tuned.
# ridc-tune fair_real.yaml: law afc, best of 96 trials x 64 arms, seed 11 (trial 84, objective 0.519904);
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
    kp: [377.6206978055289, 377.6206978055289]
    kv: [18.392445791484857, 18.392445791484857]
    hinf:
      q: [3557.196024712407, 3557.196024712407, 6.427421320275505, 6.427421320275505]
      r: [0.00019691413217970977, 0.00019691413217970977]
      rho2: 0.8463857438785853
    fuzzy:
      centres: [-1.0, -0.5, 0.0, 0.5, 1.0]
      sigma: 0.2124
      input_scale: [2.195856207927198, 0.29428843421479517, 2.195856207927198, 0.29428843421479517]
    adaptation: {lambda: 0.49465148926269986, l: 996.8218007118592, eps_f: 74.97551503590164}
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
